"""Bounded-memory discrete forms of the fractional operators, as discrete LTI systems.

Each method turns ``s^alpha`` (sampled at step ``h``, input held between samples) into a
:class:`DiscreteLTI` ``x' = A x + B u, y = C x + D u`` with a fixed number of states:

``soe``
    sum of exponentials.  For the robot's ``D^gamma`` the simulator's own operator: the
    Grünwald-Letnikov series (eq 2) with ``recent`` exact taps and exponential modes for its
    tail (:class:`fracctl.operators.SumOfExponentialsGL`, weight error ``tol`` over the
    horizon).  For a continuous-time design (an FO-PID) the diffusive form of the kernel,
    ``s^-nu = sin(nu pi)/pi int_0^inf r^-nu / (s + r) dr`` (0 < nu < 1), by the trapezoidal
    rule in ``log r`` (step 0.6: error ~ exp(-pi^2 / 0.6) ~ 1e-7), cut at ``r_min =
    eps^(1/(2-nu)) / T`` (the modes below become one integrator) and ``r_max = 1e3 / h``
    (those above, one feed-through), each mode held exactly by the zero-order hold.
``oustaloup``
    Oustaloup's filter (:func:`fracctl.fotf.approximations.oustaloup`) on the band
    ``[0.01 / T, 10 / h]``: its 2N + 1 first-order sections mapped by Tustin and paired into
    second-order IIR sections (:func:`oustaloup_sos`, as FOMCON's digital implementation) for
    the robot's ``D^gamma``; inside an FO-PID the filter joins the branch's integrators and
    derivative filter as one continuous system held exactly by the zero-order hold.
``gl-short``
    the Grünwald-Letnikov series truncated to its last ``window`` samples (FIR).

:func:`operator_error` measures any of them against the exact operator: the worst relative
error of the response to a unit step, ``t^-alpha / Gamma(1 - alpha)``, over samples 10 .. N.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

__all__ = ["DiscreteLTI", "ContinuousLTI", "Cascade", "oustaloup_sos", "METHODS",
           "gl_operator", "fractional_power", "operator_error", "series", "parallel", "zoh",
           "gain"]

#: the fractional-memory methods of an export (module docstring)
METHODS = ("soe", "oustaloup", "gl-short")
#: trapezoid step in log r of the diffusive SOE, and the relative weight of its cut tails
DIFFUSIVE_DU = 0.6
DIFFUSIVE_EPS = 1e-7
#: samples kept by ``gl-short`` when no window is given (a state budget sets its own)
DEFAULT_WINDOW = 1000
#: Oustaloup's order N (2N + 1 pole-zero pairs) on the band [0.01 / T, 10 / h]
OUSTALOUP_ORDER = 6


@dataclass(frozen=True, eq=False)
class ContinuousLTI:
    """``x_dot = A x + B u, y = C x + D u`` (single input, single output)."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: float

    @property
    def states(self) -> int:
        """Number of states."""
        return int(self.B.size)


@dataclass(frozen=True, eq=False)
class DiscreteLTI:
    """``x' = A x + B u, y = C x + D u`` (single input, single output), one sample a step."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: float
    #: optional closed-form unit-step response ``f(ks) -> y[ks]`` (the GL forms' own)
    stepper: Any = None

    @property
    def states(self) -> int:
        """Number of states."""
        return int(self.B.size)

    def casadi(self, x: Any, u: Any) -> tuple[Any, Any]:
        """``(x_next, y)`` as SX expressions, one term per nonzero (structural zeros cost
        nothing), sums in index order."""
        n = self.states
        nxt = []
        for i in range(n):
            acc = None
            for j in np.nonzero(self.A[i])[0]:
                acc = _madd(acc, float(self.A[i, j]), x[int(j)])
            if self.B[i] != 0:
                acc = _madd(acc, float(self.B[i]), u)
            nxt.append(ca.SX(0) if acc is None else acc)
        y = None
        for j in np.nonzero(self.C)[0]:
            y = _madd(y, float(self.C[j]), x[int(j)])
        if self.D != 0:
            y = _madd(y, float(self.D), u)
        return (ca.vertcat(*nxt) if nxt else ca.SX(0, 1)), (ca.SX(0) if y is None else y)

    def run(self, u: np.ndarray) -> np.ndarray:
        """Response to the samples ``u`` from the zero state."""
        x = np.zeros(self.states)
        y = np.empty(len(u))
        from scipy.sparse import csr_matrix

        A = csr_matrix(self.A)
        for k, uk in enumerate(u):
            y[k] = self.C @ x + self.D * uk
            x = A @ x + self.B * uk
        return y

    def step_response_at(self, ks: np.ndarray) -> np.ndarray:
        """Unit-step response at the samples ``ks`` (closed form by the eigenvectors of A when
        they are well conditioned, else by running the system)."""
        ks = np.asarray(ks, dtype=int)
        if self.stepper is not None:
            return self.stepper(ks)
        n = self.states
        if n == 0:
            return np.full(ks.size, self.D)
        lam, V = np.linalg.eig(self.A)
        if np.linalg.cond(V) > 1e8 or np.any(np.abs(lam - 1) < 1e-12):
            return self.run(np.ones(int(ks.max()) + 1))[ks]
        b = np.linalg.solve(V, self.B.astype(complex))
        c = self.C @ V
        # y_k = D + sum_i c_i b_i (1 - lam_i^k) / (1 - lam_i)
        g = c * b / (1 - lam)
        return np.real(self.D + (1 - lam[None, :] ** ks[:, None]) @ g)


@dataclass(frozen=True, eq=False)
class Cascade:
    """Sections in series, each a small :class:`DiscreteLTI` (second-order sections): the
    step chains them, so a step costs O(states), not the O(states^2) of the cascade's
    triangular state matrix (which :attr:`lti` gives for analysis)."""

    sections: tuple[DiscreteLTI, ...]

    @property
    def states(self) -> int:
        """Number of states."""
        return sum(sec.states for sec in self.sections)

    @property
    def lti(self) -> DiscreteLTI:
        """The cascade as one DiscreteLTI."""
        out = self.sections[0]
        for sec in self.sections[1:]:
            out = series(out, sec)
        return out

    def casadi(self, x: Any, u: Any) -> tuple[Any, Any]:
        """``(x_next, y)``: each section driven by the previous one's output."""
        nxt, i, sig = [], 0, u
        for sec in self.sections:
            xn, sig = sec.casadi(x[i : i + sec.states], sig)
            nxt.append(xn)
            i += sec.states
        return ca.vertcat(*nxt), sig

    def step_response_at(self, ks: np.ndarray) -> np.ndarray:
        """Unit-step response at the samples ``ks``."""
        return self.lti.step_response_at(ks)


def _biquad(b: np.ndarray, a: np.ndarray) -> DiscreteLTI:
    """``(b0 + b1 z^-1 + b2 z^-2) / (1 + a1 z^-1 + a2 z^-2)`` in transposed direct form II."""
    b0, b1, b2 = b
    _, a1, a2 = a
    return DiscreteLTI(np.array([[-a1, 1.0], [-a2, 0.0]]),
                       np.array([b1 - a1 * b0, b2 - a2 * b0]), np.array([1.0, 0.0]), float(b0))


def oustaloup_sos(beta: float, h: float, horizon: float) -> Cascade:
    """Oustaloup's ``s^beta`` (|beta| < 1) as second-order IIR sections: each first-order
    section ``(s + z) / (s + p)`` mapped by Tustin, the k-th slowest paired with the k-th
    fastest, the gain in the first."""
    wb, wh = 0.01 / horizon, 10.0 / h
    N = OUSTALOUP_ORDER
    kk = np.arange(-N, N + 1)
    mu = wh / wb
    zeros = wb * mu ** ((kk + N + 0.5 - beta / 2) / (2 * N + 1))
    poles = wb * mu ** ((kk + N + 0.5 + beta / 2) / (2 * N + 1))
    c = 2.0 / h
    firsts = [(np.array([c + z, z - c]) / (c + p), np.array([1.0, (p - c) / (c + p)]))
              for z, p in zip(zeros, poles, strict=True)]
    firsts[0] = (firsts[0][0] * wh**beta, firsts[0][1])
    # pair the slowest section with the fastest: two poles near z = 1 in one biquad would
    # leave 1 + a1 + a2 ~ (p h)^2 to rounding (5e-5 of the DC gain lost at 5 kHz)
    sections = []
    n = len(firsts)
    for i in range(n // 2):
        (b1, a1), (b2, a2) = firsts[i], firsts[n - 1 - i]
        sections.append(_biquad(np.convolve(b1, b2), np.convolve(a1, a2)))
    if n % 2:
        b1, a1 = firsts[n // 2]
        sections.append(_biquad(np.append(b1, 0.0), np.append(a1, 0.0)))
    return Cascade(tuple(sections))


def _madd(acc: Any, a: float, x: Any) -> Any:
    term = x if a == 1.0 else a * x
    return term if acc is None else acc + term


def gain(k: float, kind: type = ContinuousLTI) -> Any:
    """The static gain ``k`` (a continuous system, or ``kind``)."""
    return kind(np.zeros((0, 0)), np.zeros(0), np.zeros(0), float(k))


def series(first: Any, second: Any) -> Any:
    """``second(first(u))`` (two continuous or two discrete systems: the same algebra)."""
    n1, n2 = first.states, second.states
    A = np.zeros((n1 + n2, n1 + n2))
    A[:n1, :n1] = first.A
    A[n1:, :n1] = np.outer(second.B, first.C)
    A[n1:, n1:] = second.A
    B = np.concatenate([first.B, second.B * first.D])
    C = np.concatenate([second.D * first.C, second.C])
    return type(first)(A, B, C, second.D * first.D)


def parallel(*systems: ContinuousLTI | DiscreteLTI) -> Any:
    """The sum of the outputs of ``systems`` driven by one input (same kind in, same out)."""
    n = sum(s.states for s in systems)
    A = np.zeros((n, n))
    i = 0
    for s in systems:
        A[i : i + s.states, i : i + s.states] = s.A
        i += s.states
    B = np.concatenate([s.B for s in systems])
    C = np.concatenate([s.C for s in systems])
    return type(systems[0])(A, B, C, float(sum(s.D for s in systems)))


def zoh(sys: ContinuousLTI, h: float) -> DiscreteLTI:
    """The zero-order-hold equivalent at step ``h`` (exact for an input held between
    samples): ``A_d = exp(A h)``, ``B_d = int_0^h exp(A s) ds B``."""
    from scipy.linalg import expm

    n = sys.states
    if n == 0:
        return DiscreteLTI(np.zeros((0, 0)), np.zeros(0), np.zeros(0), sys.D)
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = sys.A * h
    M[:n, n] = sys.B * h
    E = expm(M)
    Ad, Bd = E[:n, :n], E[:n, n]
    Ad[np.abs(Ad) < 1e-300] = 0.0
    return DiscreteLTI(Ad, Bd, sys.C.copy(), sys.D)


def _integrator() -> ContinuousLTI:
    return ContinuousLTI(np.zeros((1, 1)), np.ones(1), np.ones(1), 0.0)


def _first_order(num_root: float, pole: float, k: float) -> ContinuousLTI:
    """``k (s + z) / (s + p)`` = ``k + k (z - p) / (s + p)``."""
    return ContinuousLTI(np.array([[-pole]]), np.ones(1), np.array([k * (num_root - pole)]),
                         float(k))


def _diffusive(nu: float, h: float, horizon: float) -> ContinuousLTI:
    """``s^-nu``, 0 < nu < 1, as a sum of first-order modes plus an integrator and a
    feed-through (module docstring)."""
    r_min = DIFFUSIVE_EPS ** (1.0 / (2.0 - nu)) / horizon
    r_max = 1e3 / h
    u = np.arange(math.log(r_min), math.log(r_max) + DIFFUSIVE_DU / 2, DIFFUSIVE_DU)
    r = np.exp(u)
    k = math.sin(nu * math.pi) / math.pi
    c = k * DIFFUSIVE_DU * r ** (1.0 - nu)
    # trapezoid end corrections: the half-weights at both ends go to the tails
    c[0] *= 0.5
    c[-1] *= 0.5
    low = k * r[0] ** (1.0 - nu) / (1.0 - nu)   # modes below r_min ~ 1/s
    high = k * r[-1] ** (-nu) / nu              # modes above r_max ~ 1/r
    n = r.size + 1
    A = np.zeros((n, n))
    A[np.arange(1, n), np.arange(1, n)] = -r
    return ContinuousLTI(A, np.ones(n), np.concatenate([[low], c]), float(high))


def _oustaloup(beta: float, h: float, horizon: float) -> ContinuousLTI:
    """Oustaloup's filter of ``s^beta``, |beta| < 1, as a cascade of first-order sections."""
    wb, wh = 0.01 / horizon, 10.0 / h
    N = OUSTALOUP_ORDER
    kk = np.arange(-N, N + 1)
    mu = wh / wb
    f = beta
    zeros = wb * mu ** ((kk + N + 0.5 - f / 2) / (2 * N + 1))
    poles = wb * mu ** ((kk + N + 0.5 + f / 2) / (2 * N + 1))
    sys = gain(wh**f)
    for z, p in zip(zeros, poles, strict=True):
        sys = series(sys, _first_order(z, p, 1.0))
    return sys


def fractional_power(alpha: float, method: str, h: float, horizon: float) -> ContinuousLTI:
    """A continuous-time, finite-state ``s^alpha`` (alpha in [-2, 2], not 0) for ``soe`` or
    ``oustaloup``: the integer part exact (integrators, or left to the caller as a rational
    factor when alpha > 0), the fractional part as in the module docstring."""
    n_int = math.floor(alpha)
    frac = alpha - n_int
    if alpha > 0:  # s^alpha = s^ceil(alpha) * s^(alpha - ceil): the caller supplies s^ceil
        raise ValueError("fractional_power takes alpha <= 0; write s^mu as s^n s^(mu - n)")
    sys = gain(1.0)
    for _ in range(-n_int - (1 if frac else 0)):
        sys = series(sys, _integrator())
    if frac:
        nu = 1.0 - frac  # s^alpha = s^-(k) s^-nu with nu in (0, 1)
        part = _diffusive(nu, h, horizon) if method == "soe" else _oustaloup(-nu, h, horizon)
        sys = series(sys, part)
    return sys


def gl_operator(alpha: float, method: str, h: float, n_steps: int, *, tol: float = 1e-10,
                recent: int = 16, window: int | None = None) -> DiscreteLTI:
    """The GL operator of order ``alpha`` at step ``h`` as a discrete LTI: ``soe`` (the
    simulator's sum-of-exponentials memory over ``n_steps``) or ``gl-short`` (``window``
    samples, default ``n_steps``)."""
    from ..operators import ShortMemoryGL, SumOfExponentialsGL

    if method == "soe":
        soe = SumOfExponentialsGL(alpha, h, tol, max(n_steps, recent + 1), recent)
        A, B, C, D = soe.state_space()
        soe_stepper = _soe_stepper(soe) if soe.state_size == recent + soe.n_modes else None
        return DiscreteLTI(A, B, C, float(D), stepper=soe_stepper)
    op = ShortMemoryGL(alpha, h, window or min(n_steps, DEFAULT_WINDOW))
    w = op._w
    n = w.size - 1
    A = np.zeros((n, n))
    A[np.arange(1, n), np.arange(n - 1)] = 1.0
    B = np.zeros(n)
    B[0] = 1.0
    csum = np.cumsum(w)

    def stepper(ks: np.ndarray) -> np.ndarray:  # y_k = sum_{j <= min(k, window)} w_j
        return csum[np.minimum(ks, n)]

    return DiscreteLTI(A, B, w[1:].copy(), float(w[0]), stepper=stepper)


def _soe_stepper(soe: Any):
    """The SOE operator's unit-step response in closed form: the exact taps' partial sums plus
    ``sum_i c_i (1 - lambda_i^(k - L)) / (1 - lambda_i)`` for the modes (k > L)."""
    taps, lam, coef, L = soe._taps, soe._lam, soe._coef, soe.recent
    ctaps = np.cumsum(taps)

    def stepper(ks: np.ndarray) -> np.ndarray:
        y = ctaps[np.minimum(ks, L)].astype(float)
        late = ks > L
        if lam.size and np.any(late):
            m = (ks[late] - L).astype(float)
            y[late] += (1.0 - lam[None, :] ** m[:, None]) @ (coef / (1.0 - lam))
        return y

    return stepper


def operator_error(op: DiscreteLTI, alpha: float, h: float, n_steps: int,
                   first: int = 10) -> float:
    """Worst relative error of ``op``'s unit-step response against ``t^-alpha /
    Gamma(1 - alpha)`` over samples ``first .. n_steps`` (log-spaced, every sample of the
    first 200)."""
    ks = np.unique(np.concatenate([np.arange(first, min(first + 200, n_steps + 1)),
                                   np.geomspace(first, max(n_steps, first), 400).astype(int)]))
    y = op.step_response_at(ks)
    exact = (ks * h) ** (-alpha) / math.gamma(1.0 - alpha)
    return float(np.max(np.abs(y - exact) / np.abs(exact)))
