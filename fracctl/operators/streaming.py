"""Streaming discretised fractional operators: one sample in, one value out, fixed state.

All three operators approximate the Grünwald-Letnikov sum of eq (2) of the paper (its left side
is misprinted as ``f(t)``; it is ``aD_t^alpha f(t)``) with zero history (``x = 0`` for ``t < 0``)::

    y_k = h^-alpha sum_{j=0}^{k} w_j x_{k-j},    w_j = (-1)^j binom(alpha, j)

and share one protocol (``state_size``, ``initial_state()``, ``step``, ``casadi_function``,
``run``; listed in :class:`FullMemoryGL`): :class:`FullMemoryGL` (the reference, every past sample),
:class:`ShortMemoryGL` (the last ``window`` samples only) and :class:`SumOfExponentialsGL`
(``L`` exact recent taps plus ``p`` exponential modes of :mod:`fracctl.operators._soe`, about
``2L + 4p`` flops a step independent of ``k``, with a verified bound on its deviation from full
memory, :attr:`SumOfExponentialsGL.error_bound`; also a discrete LTI system).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .._support.validate import finite_array
from ..errors import ConfigError, DimensionError
from ._checks import check_count, check_order, check_step, check_tol
from ._soe import SOEModes, soe_modes
from .weights import gl_weights

__all__ = ["FullMemoryGL", "ShortMemoryGL", "SumOfExponentialsGL"]

#: Largest SOE state for which :meth:`SumOfExponentialsGL.step` uses the dense state-space form.
_DENSE_MAX = 160


def _signal(x: object) -> np.ndarray:
    arr = finite_array("x (the signal)", x)
    if arr.ndim != 1 or arr.size < 1:
        raise DimensionError(f"x must be a 1-D array with at least 1 sample; got shape {arr.shape}")
    return arr


class _TruncatedGL:
    """GL sum truncated after ``memory`` past samples (shared by full and short memory)."""

    alpha: float
    h: float
    _w: np.ndarray  # set by _setup (declared as init=False fields in the subclasses)
    _memory: int

    def _checked(self, field_name: str, label: str) -> None:
        """Check alpha, h and the memory field ``field_name``, then build the weights."""
        object.__setattr__(self, "alpha", check_order(self.alpha))
        object.__setattr__(self, "h", check_step(self.h))
        memory = check_count(label, getattr(self, field_name), 1)
        object.__setattr__(self, field_name, memory)
        self._setup(memory)

    def _setup(self, memory: int) -> None:
        w = gl_weights(self.alpha, memory + 1) * self.h ** (-self.alpha)
        w.flags.writeable = False
        object.__setattr__(self, "_w", w)
        object.__setattr__(self, "_memory", memory)

    @property
    def state_size(self) -> int:
        """Number of stored past samples ``x_{k-1} .. x_{k-memory}``."""
        return self._memory

    def initial_state(self) -> np.ndarray:
        """Zero history: ``np.zeros(state_size)``."""
        return np.zeros(self._memory)

    def step(self, state: np.ndarray, x: float) -> tuple[np.ndarray, float]:
        """Advance one sample: returns ``(state_next, y_k)``."""
        w = self._w
        y = float(w[0] * x + w[1:] @ state)
        new = np.empty_like(state)
        new[0] = x
        new[1:] = state[:-1]
        return new, y

    def casadi_function(self, name: str = "fo_step") -> ca.Function:
        """The update as an SX ``casadi.Function`` ``[state, x] -> [state_next, y]``."""
        n = self._memory
        state = ca.SX.sym("state", n, 1)
        x = ca.SX.sym("x", 1, 1)
        w = self._w
        y = w[0] * x + ca.mtimes(ca.DM(w[1:]).T, state)
        nxt = ca.vertcat(x, state[: n - 1]) if n > 1 else x
        return ca.Function(name, [state, x], [nxt, y], ["state", "x"], ["state_next", "y"])

    def run(self, x: object) -> np.ndarray:
        """Stream ``x`` from the zero state; returns ``y`` like ``x`` (zero-padded FFT)."""
        from scipy.signal import fftconvolve  # lazy: scipy.signal costs 0.5 s of start-up

        arr = _signal(x)
        return fftconvolve(arr, self._w)[: arr.size]


@dataclass(frozen=True)
class FullMemoryGL(_TruncatedGL):
    """Full-memory GL operator (the reference): stores the last ``n_steps`` samples.

    Exact evaluation of the GL sum of eq (2) for ``k <= n_steps``; beyond, samples older than
    ``n_steps`` are forgotten.  Cost and state grow with ``n_steps``.

    Parameters
    ----------
    alpha : float
        Order in (-2, 2], nonzero (negative: RL integral).
    h : float
        Step (s), > 0.
    n_steps : int
        Memory length in samples, >= 1 (set it to the number of steps simulated).

    Notes
    -----
    The protocol shared by the three streaming operators:

    ``state_size``
        length of the state vector;
    ``initial_state()``
        the zero-history state, ``ndarray (state_size,)``;
    ``step(state, x) -> (state_next, y)``
        NumPy update with the newest sample ``x = x_k`` (no input checks, for speed);
    ``casadi_function(name="fo_step")``
        the same update as a ``casadi.Function`` ``[state (state_size, 1), x (1, 1)] ->
        [state_next (state_size, 1), y (1, 1)]`` built from SX, callable on SX and MX symbols;
    ``run(x)``
        stream a whole signal from the zero state: the same recursion, vectorised (it agrees with a
        loop over ``step`` to rounding).
    """

    alpha: float
    h: float
    n_steps: int
    _w: np.ndarray = field(init=False, repr=False, compare=False)
    _memory: int = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        self._checked("n_steps", "n_steps")


@dataclass(frozen=True)
class ShortMemoryGL(_TruncatedGL):
    """Short-memory GL operator: the GL sum truncated to the last ``window`` samples.

    Parameters
    ----------
    alpha : float
        Order in (-2, 2], nonzero.
    h : float
        Step (s), > 0.
    window : int
        Number of past samples kept (the memory is ``window * h`` seconds), >= 1.  For a memory of
        ``T`` seconds pass ``round(T / h)``.
    """

    alpha: float
    h: float
    window: int
    _w: np.ndarray = field(init=False, repr=False, compare=False)
    _memory: int = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        self._checked("window", "window (samples)")


@dataclass(frozen=True)
class SumOfExponentialsGL:
    """Long-memory GL operator with fixed state: ``recent`` exact taps plus exponential modes.

    ``y_k = h^-alpha (sum_{j<=L} w_j x_{k-j} + sum_i c_i m_i)``, with modes
    ``m_i <- lambda_i m_i + x_{k-L}`` taken from the trapezoidal rule of the exact integral form
    of the GL weights (no fitting).  Orders ``alpha <= -1/2`` use the order ``alpha + k`` and
    ``k`` running sums (exact identity); integer base orders need no modes.

    State layout: ``[x_{k-1} .. x_{k-L}, m_1 .. m_p, (running sums)]``.

    Parameters
    ----------
    alpha : float
        Order in (-2, 2], nonzero.
    h : float
        Step (s), > 0.
    tol : float
        Max relative error of the weights ``w_j``, ``L < j <= n_steps``, in (0, 1); the
        construction measures it (:attr:`weight_error`) and refines until it holds.
    n_steps : int
        Horizon (samples) over which ``tol`` is guaranteed (default 1e6).
    recent : int
        Number ``L`` of exact recent taps, >= 2 (default 16).
    modes : SOEModes, optional
        Precomputed, verified modes of order ``alpha`` (from
        :meth:`fracctl.operators.SOEFamily.modes`); default: built for this order.

    Notes
    -----
    Deviation from full-memory GL, for ``k <= n_steps``:
    ``|y_k - y_k^full| <= error_bound * max_j |x_j|`` with
    ``error_bound = weight_error * h^-alpha * sum_{L < j <= n_steps} |w_j|``.  This worst case
    assumes every error adds up; for smooth signals the observed deviation is far smaller.
    """

    alpha: float
    h: float
    tol: float = 1e-10
    n_steps: int = 1_000_000
    recent: int = 16
    modes: SOEModes | None = field(default=None, repr=False, compare=False)
    _taps: np.ndarray = field(init=False, repr=False, compare=False)
    _lam: np.ndarray = field(init=False, repr=False, compare=False)
    _coef: np.ndarray = field(init=False, repr=False, compare=False)
    _sums: int = field(init=False, repr=False, compare=False)
    _modes: SOEModes = field(init=False, repr=False, compare=False)
    _ss: tuple | None = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        a = check_order(self.alpha)
        h = check_step(self.h)
        object.__setattr__(self, "alpha", a)
        object.__setattr__(self, "h", h)
        object.__setattr__(self, "tol", check_tol(self.tol))
        object.__setattr__(self, "n_steps", check_count("n_steps", self.n_steps, 1))
        object.__setattr__(self, "recent", check_count("recent (exact taps)", self.recent, 2))
        modes = self.modes or soe_modes(a, self.recent, self.n_steps, self.tol)
        if modes.base_order - modes.n_sums != a or modes.taps.size != self.recent + 1:
            raise ConfigError(
                f"modes must be those of alpha = {a!r} with recent = {self.recent}; got order "
                f"{modes.base_order - modes.n_sums!r} with {modes.taps.size - 1} taps"
            )
        scale = h ** (-modes.base_order)
        taps = modes.taps * scale
        coef = modes.coef * scale
        for arr in (taps, coef):
            arr.flags.writeable = False
        object.__setattr__(self, "_modes", modes)
        object.__setattr__(self, "_taps", taps)
        object.__setattr__(self, "_lam", modes.lam)
        object.__setattr__(self, "_coef", coef)
        object.__setattr__(self, "_sums", modes.n_sums)
        dense = self._build_state_space() if self.state_size <= _DENSE_MAX else None
        object.__setattr__(self, "_ss", dense)

    # -- description -------------------------------------------------------------------------
    @property
    def n_modes(self) -> int:
        """Number ``p`` of exponential modes."""
        return int(self._lam.size)

    @property
    def state_size(self) -> int:
        """``recent + n_modes`` (+ number of running sums for orders <= -1/2)."""
        return self.recent + self.n_modes + self._sums

    @property
    def weight_error(self) -> float:
        """Measured max relative error of the weights over ``recent < j <= n_steps``."""
        return self._modes.rel_error

    @property
    def error_bound(self) -> float:
        """Bound on ``|y - y_full| / max|x|`` over ``n_steps`` steps (see Notes)."""
        return self._modes.rel_error * self.h ** (-self.alpha) * self._modes.tail_l1

    @property
    def flops_per_step(self) -> int:
        """Multiply-adds counted as two flops: ``2 (L + 1) + 4 p`` (+ 2 per running sum)."""
        return 2 * (self.recent + 1) + 4 * self.n_modes + 2 * self._sums

    # -- protocol ----------------------------------------------------------------------------
    def initial_state(self) -> np.ndarray:
        """Zero history: ``np.zeros(state_size)``."""
        return np.zeros(self.state_size)

    def _build_state_space(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        L, p, h = self.recent, self._lam.size, self.h
        n = self.state_size
        a_mat = np.zeros((n, n))
        b_vec = np.zeros(n)
        a_mat[1:L, : L - 1] = np.eye(L - 1)  # shift the recent samples
        b_vec[0] = 1.0
        a_mat[L : L + p, L : L + p] = np.diag(self._lam)  # m_i <- lambda_i m_i + x_{k-L}
        a_mat[L : L + p, L - 1] = 1.0
        c_vec = np.concatenate([self._taps[1:], self._coef, np.zeros(self._sums)])
        d = float(self._taps[0])
        for i in range(self._sums):  # acc_i <- acc_i + h * (output of the previous level)
            row = L + p + i
            c_vec = h * c_vec
            c_vec[row] = 1.0
            d = h * d
            a_mat[row] = c_vec
            b_vec[row] = d
        for arr in (a_mat, b_vec, c_vec):
            arr.flags.writeable = False
        return a_mat, b_vec, c_vec, d

    def state_space(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        """The operator as a discrete LTI system: ``s' = A s + B x``, ``y = C s + D x``.

        Returns
        -------
        A : ndarray (state_size, state_size)
        B, C : ndarray (state_size,)
        D : float
        """
        a_mat, b_vec, c_vec, d = self._ss or self._build_state_space()
        return a_mat.copy(), b_vec.copy(), c_vec.copy(), d

    def step(self, state: np.ndarray, x: float) -> tuple[np.ndarray, float]:
        """Advance one sample: returns ``(state_next, y_k)`` (no input checks, for speed).

        Uses the dense state-space form (one matrix-vector product: fewer Python-level calls
        than the structured update of :meth:`casadi_function`) up to 160 states, the structured
        update beyond.
        """
        if self._ss is None:  # large state: structured update, O(L + p) work
            L, p = self.recent, self._lam.size
            new = np.empty_like(state)
            new[0] = x
            new[1:L] = state[: L - 1]
            np.multiply(self._lam, state[L : L + p], out=new[L : L + p])
            new[L : L + p] += state[L - 1]
            taps = self._taps
            y = float(taps[0] * x + taps[1:] @ state[:L] + self._coef @ state[L : L + p])
            for i in range(self._sums):
                y = float(state[L + p + i] + self.h * y)
                new[L + p + i] = y
            return new, y
        a_mat, b_vec, c_vec, d = self._ss
        y = float(c_vec @ state + d * x)
        if self._sums:
            return a_mat @ state + b_vec * x, y
        new = a_mat @ state
        new[0] = x
        return new, y

    def casadi_function(self, name: str = "fo_step") -> ca.Function:
        """The update as an SX ``casadi.Function`` ``[state, x] -> [state_next, y]``.

        Same arithmetic as :meth:`step`; callable on SX or MX symbols inside a larger step.
        """
        L, p = self.recent, self._lam.size
        state = ca.SX.sym("state", self.state_size, 1)
        x = ca.SX.sym("x", 1, 1)
        buf = state[:L]
        taps = self._taps
        y = taps[0] * x + ca.mtimes(ca.DM(taps[1:]).T, buf)
        parts = [x, buf[: L - 1]]
        if p:
            m = state[L : L + p]
            y = y + ca.mtimes(ca.DM(self._coef).T, m)
            parts.append(ca.DM(self._lam) * m + buf[L - 1])
        for i in range(self._sums):
            y = state[L + p + i] + self.h * y
            parts.append(y)
        nxt = ca.vertcat(*parts)
        return ca.Function(name, [state, x], [nxt, y], ["state", "x"], ["state_next", "y"])

    def run(self, x: object) -> np.ndarray:
        """Stream ``x`` from the zero state; returns ``y`` like ``x``.

        Vectorised form of :meth:`step`: the taps by a short convolution, each mode by a
        first-order recursive filter (``scipy.signal.lfilter``), the running sums by ``cumsum``.
        """
        arr = _signal(x)
        n, L = arr.size, self.recent
        y = np.convolve(arr, self._taps)[:n]
        if self._lam.size and n > L + 1:
            # m_i(k) = lambda_i m_i(k-1) + x_{k-L-1}, m_i(k) = 0 for k <= L
            from scipy.signal import lfilter

            drive = arr[: n - L - 1]
            tail = np.zeros(n - L - 1)
            for lam_i, c_i in zip(self._lam, self._coef, strict=True):
                tail += c_i * lfilter([1.0], [1.0, -lam_i], drive)
            y[L + 1 :] += tail
        for _ in range(self._sums):
            y = np.cumsum(self.h * y)
        return y
