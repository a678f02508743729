"""One sum-of-exponentials layout for every order in (0, 1): the order becomes a runtime input.

:class:`SumOfExponentialsGL` chooses its modes for one order, so a compiled loop that bakes them
in serves one order only.  :class:`SOEFamily` fixes the *shape* instead: ``L`` exact taps and
``P`` modes, with ``P`` a function of ``(L, n_steps, tol)`` alone.  The fast modes sit on one
trapezoid grid in ``log s`` that covers the integrand of every order ``0 < b < 1`` (see
:mod:`fracctl.operators._soe`); the slow modes (``s < K / n_steps``) are replaced by a Gauss rule
of ``m`` nodes of the order's own measure.  For one order, :meth:`SOEFamily.params` computes
the taps, decay factors and coefficients in NumPy (about 10 ms at ``n_steps = 1e5``, verified
against the exact GL weights of eq (2) over the whole horizon) and
:meth:`SOEFamily.casadi_function` takes them as an input, so one binary runs every order.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from .._support.validate import real
from ..errors import ConfigError, OrderError
from ._checks import check_count, check_step, check_tol
from ._soe import SOEModes, _gauss_discrete, _max_rel_error
from .streaming import SumOfExponentialsGL
from .weights import gl_weights

__all__ = ["SOEFamily", "ORDER_RANGE"]

#: Orders a family serves: the open interval (0, 1) (gamma of D^gamma in eqs 21 and 50).
ORDER_RANGE = (0.0, 1.0)

#: Slow modes s < _K_CUT / n_steps are replaced by _GAUSS_NODES Gauss nodes.
_K_CUT = 100.0
_GAUSS_NODES = 15
#: Grid step in log s as a fraction of the step that meets ``tol`` for one order (a margin of
#: about 10 in the weight error over every order of the range).
_DU_MARGIN = 0.85


def _grid(recent: int, n_steps: int, tol: float) -> np.ndarray:
    """Trapezoid nodes ``u = log s`` covering the integrand of every order in (0, 1)."""
    eps = tol * 1e-2
    du = _DU_MARGIN * math.pi**2 / (math.log(1.0 / tol) + 6.0)
    s_min = eps / n_steps  # the b -> 0 end: eps^(1/(1+b)) / n_steps is smallest
    s_max = (math.log(1.0 / eps) + 5.0) / recent  # the b -> 1 end of (log(1/eps)+5)/(L+1-b)
    return np.arange(math.log(s_min), math.log(s_max) + du, du)


def _split(recent: int, n_steps: int, tol: float) -> tuple[np.ndarray, np.ndarray, float]:
    u = _grid(recent, n_steps, tol)
    s_cut = _K_CUT / n_steps
    s = np.exp(u)
    return u, s >= s_cut, s_cut


def family_modes_count(recent: int, n_steps: int, tol: float) -> int:
    """Mode count ``P`` of the family: the fast grid nodes plus the Gauss nodes."""
    _, fast, _ = _split(recent, n_steps, tol)
    return int(fast.sum()) + (_GAUSS_NODES if (~fast).sum() > 0 else 0)


@lru_cache(maxsize=256)
def family_modes(alpha: float, recent: int, n_steps: int, tol: float) -> SOEModes:
    """The family's modes for one order ``0 < alpha < 1``, verified against the exact weights.

    Raises
    ------
    ConfigError
        If the measured weight error exceeds ``tol`` (below about 1e-13, or a horizon of more
        than about 2e6 steps at 1e-10).
    """
    u, fast, s_cut = _split(recent, n_steps, tol)
    du = float(u[1] - u[0])
    s = np.exp(u)
    b = alpha
    log_c = (
        math.log(math.sin(math.pi * b) / math.pi * du)
        + u
        + b * s
        + b * np.log(-np.expm1(-s))
        - (recent + 1) * s
    )
    coef = -np.exp(log_c)  # sin(pi b) > 0 on (0, 1): every coefficient is negative
    s_all = s[fast]
    c_all = coef[fast]
    if (~fast).any():
        nodes, weights = _gauss_discrete(s[~fast] / s_cut, -coef[~fast], _GAUSS_NODES)
        pad = _GAUSS_NODES - nodes.size  # a degenerate measure: pad with inert modes
        s_all = np.concatenate([nodes * s_cut, np.full(pad, s_cut), s_all])
        c_all = np.concatenate([-weights, np.zeros(pad), c_all])
    lam = np.exp(-s_all)
    taps = gl_weights(b, recent + 1)
    exact = gl_weights(b, n_steps + 1)
    rel = _max_rel_error(lam, c_all, taps, exact, recent, n_steps, 0) if n_steps > recent else 0.0
    if not rel <= tol:
        raise ConfigError(
            f"the fixed-shape sum-of-exponentials memory does not reach tol = {tol!r} over a "
            f"horizon of {n_steps} steps (relative weight error {rel:.2e} at order {alpha!r}); "
            "shorten the horizon (sim.duration / sim.h) or loosen the tolerance"
        )
    tail_l1 = float(np.sum(np.abs(exact[recent + 1 :])))
    for arr in (lam, c_all, taps):
        arr.flags.writeable = False
    return SOEModes(b, 0, taps, lam, c_all, rel, tail_l1)


@dataclass(frozen=True)
class SOEFamily:
    """The shape of a sum-of-exponentials GL operator shared by every order in (0, 1).

    Parameters
    ----------
    h : float
        Step (s), > 0.
    tol : float
        Max relative error of the weights ``w_j``, ``L < j <= n_steps``, for every order (each
        order's modes are measured against the exact weights when first asked for).
    n_steps : int
        Horizon (samples) over which ``tol`` holds.
    recent : int
        Exact recent taps ``L``, >= 2.

    Notes
    -----
    Parameter vector of one order (:meth:`params`, length :attr:`n_params`):
    ``[w_0 .. w_L, lambda_1 .. lambda_P, c_1 .. c_P]`` with ``h^-alpha`` applied to the taps and
    the coefficients; state ``[x_{k-1} .. x_{k-L}, m_1 .. m_P]`` as in
    :class:`SumOfExponentialsGL`.
    """

    h: float
    tol: float = 1e-10
    n_steps: int = 1_000_000
    recent: int = 16

    def __post_init__(self) -> None:
        object.__setattr__(self, "h", check_step(self.h))
        object.__setattr__(self, "tol", check_tol(self.tol))
        object.__setattr__(self, "n_steps", check_count("n_steps", self.n_steps, 1))
        object.__setattr__(self, "recent", check_count("recent (exact taps)", self.recent, 2))

    @property
    def n_modes(self) -> int:
        """Number ``P`` of modes, the same for every order."""
        return family_modes_count(self.recent, self.n_steps, self.tol)

    @property
    def state_size(self) -> int:
        """``recent + n_modes``."""
        return self.recent + self.n_modes

    @property
    def n_params(self) -> int:
        """Length of :meth:`params`: ``recent + 1 + 2 n_modes``."""
        return self.recent + 1 + 2 * self.n_modes

    def modes(self, alpha: object) -> SOEModes:
        """The verified modes of order ``alpha`` (unscaled, as :func:`soe_modes` returns)."""
        return family_modes(check_family_order(alpha), self.recent, self.n_steps, self.tol)

    def params(self, alpha: object) -> np.ndarray:
        """The runtime parameters of order ``alpha`` for :meth:`casadi_function`."""
        a = check_family_order(alpha)
        m = family_modes(a, self.recent, self.n_steps, self.tol)
        scale = self.h ** (-a)
        return np.concatenate([m.taps * scale, m.lam, m.coef * scale])

    def operator(self, alpha: object) -> SumOfExponentialsGL:
        """The NumPy streaming operator of order ``alpha`` with this family's modes."""
        a = check_family_order(alpha)
        return SumOfExponentialsGL(a, self.h, self.tol, self.n_steps, self.recent,
                                   modes=self.modes(a))

    def casadi_function(self, name: str = "fo_step") -> ca.Function:
        """The update as an SX Function ``[state, x, theta] -> [state_next, y]``, with
        ``theta = params(alpha)``: the arithmetic of :meth:`SumOfExponentialsGL.casadi_function`
        with the constants read from ``theta``."""
        L, P = self.recent, self.n_modes
        state = ca.SX.sym("state", self.state_size, 1)
        x = ca.SX.sym("x", 1, 1)
        theta = ca.SX.sym("theta", self.n_params, 1)
        taps, lam, coef = theta[: L + 1], theta[L + 1 : L + 1 + P], theta[L + 1 + P :]
        buf = state[:L]
        m = state[L:]
        y = taps[0] * x + dot4(taps[1:], buf) + dot4(coef, m)
        nxt = ca.vertcat(x, buf[: L - 1], lam * m + buf[L - 1])
        return ca.Function(name, [state, x, theta], [nxt, y], ["state", "x", "theta"],
                           ["state_next", "y"])


def dot4(a: ca.SX, b: ca.SX) -> ca.SX:
    """``sum_i a_i b_i`` as four interleaved partial sums ``s_r = sum_{i = r mod 4} a_i b_i``
    (each in increasing i), combined as ``(s_0 + s_1) + (s_2 + s_3)``.

    The native loop (:mod:`fracctl.simulation.native`) sums in exactly this order, so both give
    the same numbers; four short chains of additions instead of one long one keep the sum off
    the critical path of a step.
    """
    n = int(a.numel())
    if n == 0:
        return ca.SX(0)
    parts = [a[r] * b[r] for r in range(min(4, n))]
    for i in range(4, n):
        parts[i % 4] = parts[i % 4] + a[i] * b[i]
    if len(parts) == 4:
        return (parts[0] + parts[1]) + (parts[2] + parts[3])
    if len(parts) == 3:
        return (parts[0] + parts[1]) + parts[2]
    return parts[0] + parts[1] if len(parts) == 2 else parts[0]


def check_family_order(alpha: object, name: str = "alpha") -> float:
    """Return ``alpha`` as a float in the open interval (0, 1), or raise :class:`OrderError`."""
    a = real(name, alpha, OrderError)
    lo, hi = ORDER_RANGE
    if not lo < a < hi:
        raise OrderError(
            f"{name} must be in ({lo:g}, {hi:g}) for a runtime-order operator; got {a!r}"
        )
    return a
