"""Stability of fractional-order characteristic equations ``P(s) = sum_k a_k s^alpha_k = 0``.

``check_stability(poly)`` decides whether ``1/P(s)`` is BIBO stable: whether ``P`` has no zero
with ``|arg s| <= pi/2`` on the principal Riemann sheet (``-pi < arg s <= pi``), including
``s = 0``.  It answers ``"stable"``, ``"unstable"``, ``"marginal"`` or ``"inconclusive"``, and
every ``stable``/``unstable`` answer has been reached by two independent methods.

Methods
-------
``riemann-sheet`` (eqs (32)-(34) of the paper; Matignon's theorem)
    Orders are read as fractions ``p_k/q_k`` (tolerance ``rational_tol``); ``m`` is the LCM of
    the denominators, ``w = s^(1/m)`` turns ``P`` into the integer polynomial
    ``Q(w) = sum_k a_k w^(m alpha_k)`` whose roots are computed as companion-matrix eigenvalues
    (``numpy.roots``, after scaling ``w`` when the coefficients span a wide range), polished
    by Newton's method and checked by their backward error.  The principal sheet is
    ``-pi/m < arg w <= pi/m`` (a zero on the cut, ``arg s = pi``, counted once; with ``m = 1``
    there is no cut); its roots map to the s-plane zeros ``s = w^m``.  The system is stable iff
    every root has ``|arg w| > pi/(2m)`` (the paper's lemma (32) with ``alpha = 1/m``).  Used
    when ``m <= max_sheets`` and ``deg Q <= max_degree``; if its residuals are too large, zero
    tracking takes over.
``zero-tracking`` (orders with no usable commensurate form: 0.6662, 1.234, sqrt(2), pi/2 ...)
    The orders are approximated by multiples of ``1/m'`` with a small ``m'`` (order error
    <= 0.005 where possible, ``m' deg P <= 120``); the approximate zeros (roots of the
    ``w'``-polynomial with ``|arg w'| < 1.5 pi/m'``) are followed by Newton continuation in
    ``u = Log s`` (steps of at most 0.002 in the orders) while the orders move to their exact
    values.  ``F(u) = sum_k a_k exp(alpha_k u)`` is entire, so the branch cut is no obstacle.
    Zeros with ``-pi < Im u <= pi`` are the principal-sheet zeros of ``P``; each is checked by
    its backward error; merged or unconverged paths make the method fail (then: inconclusive).
``argument-principle`` (the cross-check, independent of both: no roots, no rational forms)
    The number of zeros of ``P`` in the sector ``|arg s| < theta`` of the principal sheet is the
    winding number of ``P`` along the sector's boundary: a large arc where the leading term
    dominates and a small arc where the constant dominates (both by Rouche, in closed form) and
    the ray ``arg s = theta``, sampled in ``log |s|`` with every step certified by a bound on
    ``|P'|`` or on ``|P''|`` around the tangent (the image of the step provably avoids 0, so the
    change of ``arg P`` is known exactly).  A sample with ``|P| <= boundary_tol sum|a_k s^a_k|``
    is a zero on the ray.  It uses the float orders (the fractions ``e_k/m`` when it checks the
    Riemann-sheet test, so that both judge the same polynomial).  For the axis itself
    (``theta = pi/2``) this counts the zeros in the closed right half-plane; when zeros lie on
    the axis, a second sector just inside it checks the count of the unstable ones.

Three-way honesty
-----------------
``marginal``: a zero at ``s = 0`` (no constant term), or a zero within reach of the boundary
``|arg s| = pi/2``: a relative perturbation of the coefficients of at most ``boundary_tol``
moves it onto the boundary.  The reach is estimated per zero from the Taylor coefficients of
``P`` (``min_j (j! eps S / |P^(j)|)^(1/j)`` in ``Log s``, which also covers multiple zeros), so
the tolerance scales with the zero's conditioning.  ``inconclusive``: large residuals, a failed
method, or two methods that disagree; ``reason`` says which.  ``unstable`` wins over
``marginal`` when both apply.

Margin
------
``margin`` (radians) is, with a commensurate form, ``min over all w-roots of |arg w| - pi/(2m)``
(the paper's rule, roots on every sheet; 0.3051 for eq (55)); without one it is the equivalent
s-plane angle margin ``min over principal-sheet zeros of |arg s| - pi/2``, and ``pi/2`` when
there are none (the value a zero has when it leaves the principal sheet through the cut).
``margin_s`` is that s-plane margin in both cases (capped at ``pi/2``): it does not depend on
``m`` and is continuous in coefficients and orders, so it is the better tuning constraint.  A
zero at ``s = 0`` gives margin 0.  Both are negative exactly when there is a zero in the open
right half-plane.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from fractions import Fraction
from functools import lru_cache
from types import MappingProxyType
from typing import Any

import numpy as np

from ._validate import positive
from .errors import CommensurateOrderError, ConfigError, OrderError, UnknownOptionError
from .io import to_jsonable
from .polynomial import FOPolynomial, as_polynomial

__all__ = ["check_stability", "StabilityReport", "DEFAULTS"]

#: Documented default options of :func:`check_stability` (read-only).
DEFAULTS: Mapping[str, Any] = MappingProxyType(
    {
        # an order alpha is the fraction p/q (q <= max_sheets) when |alpha - p/q| <= rational_tol
        "rational_tol": 1e-9,
        # the largest m (number of Riemann sheets) the Riemann-sheet test accepts
        "max_sheets": 1000,
        # the largest degree of the w-polynomial rooted by the Riemann-sheet test
        "max_degree": 300,
        # relative coefficient perturbation that may move a zero onto the boundary: marginal
        "boundary_tol": 1e-9,
        # largest acceptable relative backward error |P(z)| / sum_k |a_k| |z^alpha_k| of a zero
        "residual_tol": 1e-10,
    }
)

_METHODS = ("auto", "riemann-sheet", "zero-tracking")
_VERDICTS = ("stable", "unstable", "marginal", "inconclusive")
_HALF_PI = 0.5 * math.pi
_EPS = float(np.finfo(float).eps)
# zero-tracking: degree cap of the approximating w'-polynomial, target order error, step size
_TRACK_MAX_DEGREE = 120
_TRACK_ORDER_ERR = 5e-3
_TRACK_STEP = 2e-3
# argument principle: sample budget
_WIND_MAX_POINTS = 200_000
_WIND_MAX_ROUNDS = 200


# --------------------------------------------------------------------------- report
@dataclass(frozen=True, eq=False)
class StabilityReport:
    """The verdict of :func:`check_stability` and the evidence for it.

    Attributes
    ----------
    polynomial : FOPolynomial
        The characteristic pseudo-polynomial ``P(s)`` that was checked.
    verdict : str
        ``"stable"``, ``"unstable"``, ``"marginal"`` or ``"inconclusive"``.
    stable : bool
        ``verdict == "stable"``.
    sheets : int or None
        ``m``, the number of Riemann sheets of the commensurate form ``w = s^(1/m)``; None when
        no commensurate form was used (zero tracking).
    roots : ndarray of complex
        With a commensurate form: every root of the w-polynomial (eq (56)), in the order of
        ``numpy.roots``, zero roots (from a zero at ``s = 0``) last.  Without one: the zeros of
        ``P`` on the principal sheet in the s-plane (``w = s``).
    margin : float
        Radians; see the module docstring.  0.3051 for eq (55).
    margin_s : float
        s-plane angle margin ``min |arg s| - pi/2`` over principal-sheet zeros, capped at
        ``pi/2``; independent of ``m`` and continuous.
    method : str
        The method that located the zeros: ``"riemann-sheet"``, ``"zero-tracking"`` or
        ``"structure"`` (a monomial ``a s^alpha``: only the zero at the origin).
    methods_agreed : tuple of str
        The methods whose results agree with the verdict (two for every stable/unstable verdict).
    reason : str
        Why the verdict was reached, in one or two sentences.
    poles : ndarray of complex
        Zeros of ``P`` on the principal sheet in the s-plane (the poles of ``1/P``), ``s = w^m``.
    root_abs_arg : ndarray
        ``|arg|`` of each entry of ``roots`` (``nan`` for a zero root).
    root_sheet : ndarray of int
        Riemann sheet of each root: 0 principal (``|arg w| <= pi/m``), ``k`` for
        ``(2k-1) pi/m < |arg w| <= (2k+1) pi/m``.
    n_unstable, n_boundary : int
        Principal-sheet zeros strictly inside the right half-plane, and within reach of its
        boundary (``s = 0`` counted in ``n_boundary``).
    zero_at_origin : bool
        ``P(0) = 0`` (no constant term).
    w_polynomial : FOPolynomial or None
        The integer polynomial in ``w`` (eq (56)); None without a commensurate form.
    checks : tuple of dict
        What each method found (method, sector angle, counts, notes).
    options : dict
        The tolerances used.
    """

    polynomial: FOPolynomial
    verdict: str
    sheets: int | None
    roots: np.ndarray
    margin: float
    margin_s: float
    method: str
    methods_agreed: tuple[str, ...]
    reason: str
    poles: np.ndarray
    root_abs_arg: np.ndarray
    root_sheet: np.ndarray
    n_unstable: int
    n_boundary: int
    zero_at_origin: bool
    w_polynomial: FOPolynomial | None
    checks: tuple[dict, ...] = ()
    options: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.verdict not in _VERDICTS:
            raise ConfigError(
                f"verdict must be one of {', '.join(_VERDICTS)}; got {self.verdict!r}"
            )
        for name in ("roots", "poles", "root_abs_arg", "root_sheet"):
            arr = np.array(getattr(self, name))
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @property
    def stable(self) -> bool:
        """True iff the verdict is ``"stable"``."""
        return self.verdict == "stable"

    @property
    def threshold(self) -> float:
        """The angle of the stability condition: ``pi/(2m)`` in the w-plane, else ``pi/2``."""
        return math.pi / (2 * self.sheets) if self.sheets else _HALF_PI

    def to_dict(self) -> dict[str, Any]:
        """A JSON-able dict (complex numbers as ``{"re", "im"}``)."""
        return to_jsonable(
            {
                "polynomial": str(self.polynomial),
                "terms": [[c, a] for c, a in self.polynomial.terms],
                "verdict": self.verdict,
                "stable": self.stable,
                "sheets": self.sheets,
                "w_polynomial": None if self.w_polynomial is None else _in_w(self.w_polynomial),
                "threshold": self.threshold,
                "roots": [complex(z) for z in self.roots],
                "root_abs_arg": [float(x) for x in self.root_abs_arg],
                "root_sheet": [int(k) for k in self.root_sheet],
                "poles": [complex(z) for z in self.poles],
                "margin": self.margin,
                "margin_s": self.margin_s,
                "method": self.method,
                "methods_agreed": list(self.methods_agreed),
                "reason": self.reason,
                "n_unstable": self.n_unstable,
                "n_boundary": self.n_boundary,
                "zero_at_origin": self.zero_at_origin,
                "checks": list(self.checks),
                "options": dict(self.options),
            }
        )

    def __str__(self) -> str:
        return _format_report(self)

    def __repr__(self) -> str:
        from ._display import stability_repr

        return stability_repr(self)

    def _repr_html_(self) -> str:
        from ._display import stability_html

        return stability_html(self)


# --------------------------------------------------------------------------- numerics
def _exp_sums(coef: np.ndarray, expo: np.ndarray, u: np.ndarray, nderiv: int):
    """``F^(j)(u) = sum_k coef_k expo_k^j exp(expo_k u)`` for j <= nderiv, and
    ``S(u) = sum_k |coef_k| |exp(expo_k u)|``, all divided by the same positive number per
    point (so ratios and arguments are exact and nothing overflows)."""
    u = np.asarray(u, dtype=complex)
    log_mag = np.log(np.abs(coef))[None, :] + np.multiply.outer(u.real, expo)
    log_mag -= log_mag.max(axis=1, keepdims=True)
    mag = np.exp(log_mag)
    terms = mag * (np.sign(coef)[None, :] * np.exp(1j * np.multiply.outer(u.imag, expo)))
    derivs = [terms.sum(axis=1)]
    powered = terms
    for _ in range(nderiv):
        powered = powered * expo[None, :]
        derivs.append(powered.sum(axis=1))
    return derivs, mag.sum(axis=1)


def _newton_step(coef: np.ndarray, expo: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Newton step for a zero of ``F(u) = sum_k coef_k exp(expo_k u)``, taken on the balanced
    ``G = F exp(-beta u)`` with ``beta`` the |term|-weighted mean exponent at ``u``: the same
    zeros, but no large common factor ``exp(expo u)`` whose log-derivative would cap the step
    near ``1/expo`` where two nearly equal orders balance far from the origin."""
    log_mag = np.log(np.abs(coef))[None, :] + np.multiply.outer(u.real, expo)
    log_mag -= log_mag.max(axis=1, keepdims=True)
    mag = np.exp(log_mag)
    terms = mag * (np.sign(coef)[None, :] * np.exp(1j * np.multiply.outer(u.imag, expo)))
    beta = (mag @ expo) / mag.sum(axis=1)
    f = terms.sum(axis=1)
    g_prime = terms @ expo - beta * f
    with np.errstate(divide="ignore", invalid="ignore"):
        step = f / g_prime
    return np.where(np.isfinite(step), step, np.inf)


def _reach(derivs: list[np.ndarray], scale: np.ndarray, eps: np.ndarray) -> np.ndarray:
    """Radius (in the log variable) within which a relative coefficient perturbation ``eps``
    can move a zero: ``min_j (j! eps S / |F^(j)|)^(1/j)`` for j = 1..4, at most pi."""
    out = np.full(scale.shape, math.pi)
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        for j in range(1, len(derivs)):
            est = (math.factorial(j) * eps * scale / np.abs(derivs[j])) ** (1.0 / j)
            out = np.fmin(out, np.where(np.isfinite(est), est, math.pi))
    return out


def _newton_polish(coef, expo, u, iterations):
    """Newton steps ``u -= F/F'`` kept only where they lower the backward error.

    Returns ``(u, eta, derivs, scale)``: the zeros, their backward errors, and
    :func:`_exp_sums` with four derivatives at the returned zeros (for :func:`_reach`)."""
    derivs, scale = _exp_sums(coef, expo, u, 4)
    f, df = derivs[0], derivs[1]
    eta = np.abs(f) / scale
    moved = False
    for _ in range(iterations):
        todo = eta > 8 * _EPS * len(coef)
        if not todo.any():
            break
        with np.errstate(divide="ignore", invalid="ignore"):
            step = np.where(todo, f / df, 0)
        cand = u - np.where(np.isfinite(step), step, 0)
        (f2, df2), scale2 = _exp_sums(coef, expo, cand, 1)
        eta2 = np.abs(f2) / scale2
        better = todo & (eta2 < eta)
        if not better.any():
            break
        moved = True
        u = np.where(better, cand, u)
        f = np.where(better, f2, f)
        df = np.where(better, df2, df)
        eta = np.where(better, eta2, eta)
    if moved:
        derivs, scale = _exp_sums(coef, expo, u, 4)
    return u, eta, derivs, scale


_CUT_TOL = 1e-6


def _principal(arg_s: np.ndarray, m: int) -> np.ndarray:
    """Which zeros lie on the principal sheet, ``-pi < arg s <= pi``, given ``arg s`` (``m arg w``
    or ``Im Log s``).  A zero on the cut is counted once, as the limit from above: the interval
    is ``(-pi + tol, pi + tol]`` with ``tol = 1e-6`` (a multiple zero on the cut splits into
    zeros a little above and below it).  With ``m = 1`` there is no cut: every root counts."""
    if m == 1:
        return np.ones(np.shape(arg_s), bool)
    return (arg_s > -math.pi + _CUT_TOL) & (arg_s <= math.pi + _CUT_TOL)


@lru_cache(maxsize=4096)
def _as_fraction(order: float, tol: float, max_den: int) -> tuple[int, int] | None:
    """``(p, q)`` with ``|order - p/q| <= tol`` and ``q <= max_den``, or None."""
    frac = Fraction(order).limit_denominator(max_den)
    if abs(order - frac.numerator / frac.denominator) <= tol:
        if order > 0 and frac.numerator == 0:
            return None
        return frac.numerator, frac.denominator
    return None


def _commensurate(orders: tuple[float, ...], tol: float, max_sheets: int):
    """The commensurate form: ``(m, exponents)`` with ``alpha_k ~ e_k/m``, or None."""
    m = 1
    pairs = []
    for a in orders:
        pq = _as_fraction(a, tol, max_sheets)
        if pq is None or pq in pairs:  # distinct orders must stay distinct
            return None
        pairs.append(pq)
        m = m * pq[1] // math.gcd(m, pq[1])
        if m > max_sheets:
            return None
    return m, [p * (m // q) for p, q in pairs]


# --------------------------------------------------------------------------- located zeros
@dataclass
class _Zeros:
    """Principal-sheet zeros of the reduced polynomial found by one method."""

    method: str
    u: np.ndarray  # Log s of the principal-sheet zeros
    reach: np.ndarray  # reach of each zero in Log s (angle tolerance in the s-plane)
    eta: np.ndarray  # backward error of each zero
    ok: bool = True
    reason: str = ""
    info: dict = field(default_factory=dict)

    @property
    def phi(self) -> np.ndarray:
        return np.abs(self.u.imag)

    def counts(self) -> tuple[int, int]:
        d = self.phi - _HALF_PI
        return int(np.sum(d < -self.reach)), int(np.sum(np.abs(d) <= self.reach))


def _riemann_sheet(coef, expo_int, m, opts):
    """Roots of the w-polynomial (eq (56)) of the reduced polynomial (constant term != 0)."""
    expo = np.asarray(expo_int, dtype=float)
    degree = int(max(expo_int))
    log_abs = np.log(np.abs(coef))
    idx = degree - np.asarray(expo_int)
    attempts = []
    for scaled in (False, True):
        if scaled:
            log_rho = (log_abs[expo == 0][0] - log_abs[expo == degree][0]) / degree
        else:
            log_rho = 0.0
        lc = log_abs + expo * log_rho
        c = np.zeros(degree + 1)
        c[idx] = np.sign(coef) * np.exp(lc - lc.max())
        if np.any(c[idx] == 0):  # a coefficient underflowed: only the scaled form works
            continue
        z = np.roots(c)
        if z.size != degree:
            continue
        # work with v = Log w (= Log z + log rho): no overflow however large the roots
        with np.errstate(divide="ignore", invalid="ignore"):
            v = np.log(z.astype(complex)) + log_rho
        if not np.all(np.isfinite(v)):
            continue
        polished = _newton_polish(coef, expo, v, 3)
        attempts.append(polished)
        if polished[1].max() <= opts["residual_tol"]:
            break
    if not attempts:
        zeros = _Zeros("riemann-sheet", np.zeros(0, complex), np.zeros(0), np.zeros(0))
        zeros.ok, zeros.reason = False, "the w-polynomial's roots are outside the float range"
        nan = np.full(degree, complex(np.nan, np.nan))
        return zeros, nan, nan
    v, eta, derivs, scale = min(attempts, key=lambda attempt: attempt[1].max())
    with np.errstate(over="ignore", invalid="ignore"):
        w = np.exp(v)
    reach_v = _reach(derivs, scale, opts["boundary_tol"] + eta)
    principal = _principal(m * v.imag, m)
    zeros = _Zeros(
        "riemann-sheet",
        u=m * v[principal],
        reach=np.minimum(m * reach_v[principal], math.pi),
        eta=eta[principal],
        info={"m": m, "degree": degree},
    )
    if eta.max() > opts["residual_tol"]:
        zeros.ok = False
        zeros.reason = (
            f"the w-polynomial of degree {degree} is ill-conditioned: a root has backward error "
            f"{eta.max():.1e} > residual_tol = {opts['residual_tol']:g}"
        )
    return zeros, v, w


def _track(coef, alpha, opts):
    """Zero tracking for orders with no usable commensurate form (see the module docstring)."""
    degree = float(alpha.max())
    m_max = max(1, min(2 * _TRACK_MAX_DEGREE, int(_TRACK_MAX_DEGREE // degree)))
    ms = np.arange(1, m_max + 1)
    scaled = np.rint(np.multiply.outer(ms, alpha))
    err = np.max(np.abs(alpha[None, :] - scaled / ms[:, None]), axis=1)
    distinct = np.array([len(set(row)) == len(alpha) for row in scaled.tolist()])
    keeps_zero = np.all((scaled > 0) | (alpha[None, :] == 0), axis=1)
    valid = distinct & keeps_zero
    if not valid.any():
        return _Zeros(
            "zero-tracking",
            np.zeros(0, complex),
            np.zeros(0),
            np.zeros(0),
            ok=False,
            reason=f"no approximation of the orders by multiples of 1/m' (m' <= {m_max}) keeps "
            "them apart and positive",
            info={"too_fine": True},
        )
    good = valid & (err <= _TRACK_ORDER_ERR)
    i = int(np.argmax(good)) if good.any() else int(np.argmin(np.where(valid, err, np.inf)))
    m1, e1 = int(ms[i]), scaled[i].astype(int)
    alpha1 = e1 / m1
    n_deg = int(e1.max())
    c = np.zeros(n_deg + 1)
    log_abs = np.log(np.abs(coef))
    log_rho = (log_abs[e1 == 0][0] - log_abs[e1 == n_deg][0]) / n_deg
    lc = log_abs + e1 * log_rho
    c[n_deg - e1] = np.sign(coef) * np.exp(lc - lc.max())
    with np.errstate(divide="ignore", invalid="ignore"):
        u0 = m1 * (np.log(np.roots(c).astype(complex)) + log_rho)
    u0 = u0[np.isfinite(u0)]
    u0 = u0[np.abs(u0.imag) < 1.5 * math.pi]
    info = {"m_approx": m1, "order_error": float(err[i])}
    base_steps = math.ceil(float(err[i]) / _TRACK_STEP)  # 0: the approximation is exact
    failure = ""
    u, steps = u0, 0
    for steps in (base_steps, 4 * base_steps, 16 * base_steps) if base_steps else ():
        u = u0.copy()
        failure = ""
        for tau in np.linspace(0.0, 1.0, steps + 1)[1:]:
            expo = alpha1 + tau * (alpha - alpha1)
            converged = np.zeros(u.shape, bool)
            for _ in range(40):
                step = _newton_step(coef, expo, u)
                u = u - np.where(converged, 0, step)
                converged |= np.abs(step) <= 1e-13 * (1 + np.abs(u))
                if converged.all() or not np.all(np.isfinite(u)):
                    break
            if not (converged.all() and np.all(np.isfinite(u))):
                failure = f"Newton continuation did not converge ({steps} steps)"
                break
            if u.size > 1:
                gap = np.abs(u[:, None] - u[None, :])
                np.fill_diagonal(gap, np.inf)
                if gap.min() <= 1e-7 * (1 + np.abs(u).max()):
                    failure = f"two tracked zeros merged ({steps} steps)"
                    break
        if not failure:
            break
    info["continuation_steps"] = steps
    u, eta, derivs, scale = _newton_polish(coef, alpha, u, 3)
    keep = _principal(u.imag, 0)
    u, eta = u[keep], eta[keep]
    derivs, scale = [d[keep] for d in derivs], scale[keep]
    reach = _reach(derivs, scale, opts["boundary_tol"] + eta)
    zeros = _Zeros("zero-tracking", u, reach, eta, info=info)
    if failure:
        zeros.ok, zeros.reason = False, f"zero tracking failed: {failure}"
    elif eta.size and eta.max() > opts["residual_tol"]:
        zeros.ok = False
        zeros.reason = (
            f"a tracked zero has backward error {eta.max():.1e} > residual_tol = "
            f"{opts['residual_tol']:g}"
        )
    return zeros


def _segment_distance(start: np.ndarray, step: np.ndarray) -> np.ndarray:
    """Distance from 0 to the segments ``start + tau * step``, ``0 <= tau <= 1``."""
    norm2 = step.real**2 + step.imag**2
    dot = start.real * step.real + start.imag * step.imag
    tau = np.clip(-dot / np.where(norm2 > 0, norm2, 1.0), 0.0, 1.0)
    return np.abs(start + tau * step)


@dataclass
class _Winding:
    ok: bool
    count: int | None = None
    near: list = field(default_factory=list)  # s where |P|/S <= boundary_tol on the ray
    reason: str = ""
    points: int = 0


def _winding(coef, alpha, theta, boundary_tol) -> _Winding:
    """Number of zeros of the reduced polynomial with ``|arg s| < theta`` (argument principle)."""
    n = len(coef)
    top = int(np.argmax(alpha))
    bottom = int(np.argmin(alpha))  # the constant term
    log_abs = np.log(np.abs(coef))
    others = np.arange(n) != top
    gap = alpha[top] - alpha[others]
    log_big = float(np.max((math.log(2 * (n - 1)) + log_abs[others] - log_abs[top]) / gap))
    pos = np.arange(n) != bottom
    log_small = float(np.min((log_abs[bottom] - math.log(2 * (n - 1)) - log_abs[pos]) / alpha[pos]))
    span = log_big - log_small
    if not math.isfinite(span) or span * float(alpha.max()) > 1e12:
        return _Winding(False, reason=f"log-radius range {span:.3g} is too wide")
    phase = np.sign(coef) * np.exp(1j * theta * alpha)

    def evaluate(t):
        # f(t) = P(e^(t + i theta)) and its t-derivative relative to the dominant term j,
        # both divided by |a_j| e^(alpha_j t) > 0 (so that arguments are unchanged)
        log_mag = log_abs[None, :] + np.multiply.outer(t, alpha)
        dom = np.argmax(log_mag, axis=1)
        log_mag = log_mag - log_mag[np.arange(t.size), dom][:, None]
        mag = np.exp(log_mag)
        return mag @ phase, (mag * (alpha[None, :] - alpha[dom][:, None])) @ phase, mag, dom

    t = np.linspace(log_small, log_big, max(9, min(257, int(2 * span * alpha.max()) + 9)))
    f, fp, mag, dom = evaluate(t)
    near_mask = np.abs(f) <= boundary_tol * mag.sum(axis=1)
    rounding = 16 * _EPS * n
    for _ in range(_WIND_MAX_ROUNDS):
        h = np.diff(t)
        hh = h[:, None]
        absf = np.abs(f)
        noise = rounding * mag.sum(axis=1)
        with np.errstate(over="ignore", invalid="ignore"):
            dl = alpha[None, :] - alpha[dom[:-1]][:, None]
            dr = alpha[None, :] - alpha[dom[1:]][:, None]
            # first order: |g(t) - g(t_i)| <= sum_k |b_k| |expm1(dalpha_k h)|
            bound_l = np.sum(mag[:-1] * np.abs(np.expm1(dl * hh)), axis=1)
            bound_r = np.sum(mag[1:] * np.abs(np.expm1(-dr * hh)), axis=1)
            certified = (bound_l < absf[:-1] - noise[:-1]) | (bound_r < absf[1:] - noise[1:])
            stuck = near_mask[:-1] | near_mask[1:]
            todo = ~certified & ~stuck
            if not todo.any():
                break
            # second order: g lies within sup|g''| h^2/2 of the tangent segment
            j = np.flatnonzero(todo)
            hj, dlj, drj = h[j], dl[j], dr[j]
            curv_l = np.sum(mag[j] * dlj**2 * np.maximum(1.0, np.exp(dlj * hj[:, None])), axis=1)
            curv_r = np.sum(
                mag[j + 1] * drj**2 * np.maximum(1.0, np.exp(-drj * hj[:, None])), axis=1
            )
            reach_l = _segment_distance(f[j], fp[j] * hj) - noise[j]
            reach_r = _segment_distance(f[j + 1], -fp[j + 1] * hj) - noise[j + 1]
            second = (0.5 * curv_l * hj**2 < reach_l) | (0.5 * curv_r * hj**2 < reach_r)
            todo[j[second]] = False
            if not todo.any():
                break
        tiny = h <= 1e-15 * np.maximum(1.0, np.abs(t[:-1]))
        if (todo & tiny).any():
            return _Winding(False, reason="step size underflow on the ray", points=t.size)
        mid = t[:-1][todo] + 0.5 * h[todo]
        if t.size + mid.size > _WIND_MAX_POINTS:
            return _Winding(False, reason=f"more than {_WIND_MAX_POINTS} samples", points=t.size)
        fm, fpm, magm, domm = evaluate(mid)
        t = np.concatenate([t, mid])
        order = np.argsort(t, kind="stable")
        t = t[order]
        f = np.concatenate([f, fm])[order]
        fp = np.concatenate([fp, fpm])[order]
        mag = np.concatenate([mag, magm])[order]
        dom = np.concatenate([dom, domm])[order]
        near_mask = np.concatenate([near_mask, np.abs(fm) <= boundary_tol * magm.sum(axis=1)])[
            order
        ]
    else:
        return _Winding(False, reason="refinement did not finish", points=t.size)
    if near_mask.any():
        rel = np.abs(f) / mag.sum(axis=1)
        idx = np.flatnonzero(near_mask)
        # one representative (the smallest |P|/S) per run of consecutive flagged samples
        runs = np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1)
        near = [complex(np.exp(t[r[np.argmin(rel[r])]] + 1j * theta)) for r in runs]
        return _Winding(True, None, near, points=t.size)
    ray = -float(np.sum(np.angle(f[1:] / f[:-1])))
    phase_top = np.sign(coef[top]) * np.exp(1j * theta * alpha[top])
    e_big = float(np.angle(f[-1] / phase_top))
    e_small = float(np.angle(f[0] / np.sign(coef[bottom])))
    total = (alpha[top] * theta + e_big + ray - e_small) / math.pi
    count = round(total)
    if abs(total - count) > 1e-3 or count < 0:
        return _Winding(
            False, reason=f"winding number {total:.4f} is not an integer", points=t.size
        )
    return _Winding(True, int(count), points=t.size)


# --------------------------------------------------------------------------- decision
def _validated_options(options: dict) -> dict:
    unknown = set(options) - set(DEFAULTS) - {"sheets", "method"}
    if unknown:
        raise UnknownOptionError(
            f"unknown option(s) of check_stability: {', '.join(sorted(unknown))}; "
            f"expected {', '.join(sorted(set(DEFAULTS) | {'sheets', 'method'}))}"
        )
    opts = dict(DEFAULTS)
    opts.update({k: v for k, v in options.items() if k in DEFAULTS})
    for key in ("rational_tol", "boundary_tol", "residual_tol"):
        opts[key] = positive(key, opts[key])
    for key in ("max_sheets", "max_degree"):
        val = opts[key]
        if isinstance(val, bool) or not isinstance(val, int | np.integer) or val < 1:
            raise ConfigError(f"{key} must be an integer >= 1; got {val!r}")
        opts[key] = int(val)
    method = options.get("method", "auto")
    if method not in _METHODS:
        raise ConfigError(f"method must be one of {', '.join(_METHODS)}; got {method!r}")
    opts["method"] = method
    sheets = options.get("sheets")
    if sheets is not None and (
        isinstance(sheets, bool) or not isinstance(sheets, int | np.integer) or sheets < 1
    ):
        raise ConfigError(f"sheets must be an integer >= 1 or None; got {sheets!r}")
    opts["sheets"] = None if sheets is None else int(sheets)
    if sheets is not None and method == "zero-tracking":
        raise ConfigError(
            f"sheets = {sheets} asks for a commensurate form, which method='zero-tracking' "
            "does not use; drop one of the two"
        )
    return opts


def _pick_sector(zeros: _Zeros) -> float | None:
    """An angle just inside pi/2 that stays clear of every located zero's reach."""
    phi, reach = zeros.phi, zeros.reach
    near = np.abs(phi - _HALF_PI) <= reach
    base = float(np.max(reach[near])) if near.any() else 0.0
    for g in (4 * base, 1e-6, 1e-4, 1e-3, 1e-2, 0.05, 0.2):
        theta = _HALF_PI - max(g, 4 * base)
        if theta > 0 and np.all(np.abs(phi - theta) > 2 * reach + 1e-12):
            return theta
    return None


def _cross_check(coef, alpha, zeros: _Zeros, opts) -> tuple[bool, str, list[dict]]:
    """Compare a located set of zeros with the argument principle; return (agree, why, log)."""
    n_u, n_b = zeros.counts()
    checks = []
    axis = _winding(coef, alpha, _HALF_PI, opts["boundary_tol"])
    checks.append(
        {
            "method": "argument-principle",
            "sector": _HALF_PI,
            "ok": axis.ok,
            "count": axis.count,
            "near_boundary": axis.near,
            "samples": axis.points,
            "note": axis.reason,
        }
    )
    if not axis.ok:
        return False, f"the argument principle failed ({axis.reason})", checks
    if n_b == 0:
        if axis.near:
            where = ", ".join(f"{z:.6g}" for z in axis.near[:4])
            return (
                False,
                f"the argument principle sees |P| <= boundary_tol*S on the imaginary axis "
                f"(near s = {where}) where {zeros.method} places no zero",
                checks,
            )
        if axis.count != n_u:
            return (
                False,
                f"{zeros.method} finds {n_u} zero(s) with Re s > 0 but the argument principle "
                f"counts {axis.count}",
                checks,
            )
        return True, f"the argument principle counts {axis.count} zero(s) with Re s >= 0", checks
    theta = _pick_sector(zeros)
    if theta is None:
        return False, "no sector clear of the located zeros for the cross-check", checks
    inner = _winding(coef, alpha, theta, opts["boundary_tol"])
    expected = int(np.sum(zeros.phi < theta))
    checks.append(
        {
            "method": "argument-principle",
            "sector": theta,
            "ok": inner.ok,
            "count": inner.count,
            "near_boundary": inner.near,
            "samples": inner.points,
            "note": inner.reason,
        }
    )
    if not inner.ok or inner.near or inner.count != expected:
        got = inner.reason or (f"{inner.count}" if not inner.near else "a zero on the ray")
        return (
            False,
            f"in the sector |arg s| < {theta:.6g} {zeros.method} finds {expected} zero(s), the "
            f"argument principle {got}",
            checks,
        )
    if axis.near or (axis.count is not None and n_u <= axis.count <= n_u + n_b):
        return (
            True,
            f"the argument principle counts {inner.count} zero(s) in |arg s| < {theta:.6g} "
            "and sees the zero(s) on the imaginary axis",
            checks,
        )
    return (
        False,
        f"{zeros.method} places {n_b} zero(s) on the imaginary axis, the argument principle "
        f"counts {axis.count} zero(s) with Re s > 0 and none on the axis",
        checks,
    )


def check_stability(poly: Any, **options: Any) -> StabilityReport:
    """Decide the stability of ``1/P(s)`` for a fractional-order pseudo-polynomial ``P``.

    Parameters
    ----------
    poly : str, FOPolynomial or sequence of (coefficient, order)
        The characteristic equation, e.g. ``"70s^1.8+1400s+2000"`` (eq (55)).
    rational_tol : float, default 1e-9
        An order ``alpha`` is read as ``p/q`` (``q <= max_sheets``) when
        ``|alpha - p/q| <= rational_tol``; never a coarser grid.  With the defaults at most one
        fraction qualifies (``max_sheets**2 * rational_tol < 1/2``).
    max_sheets : int, default 1000
        Largest ``m`` accepted for the commensurate form ``w = s^(1/m)``.
    max_degree : int, default 300
        Largest degree of the w-polynomial the Riemann-sheet test roots; beyond it (or without
        a commensurate form) zero tracking is used.
    boundary_tol : float, default 1e-9
        A zero is on the boundary (``marginal``) when a relative coefficient perturbation of at
        most ``boundary_tol`` can move it onto ``|arg s| = pi/2``.
    residual_tol : float, default 1e-10
        Largest relative backward error ``|P(z)| / sum_k |a_k z^alpha_k|`` accepted for a
        computed zero; above it the method has failed.
    sheets : int, optional
        Force this ``m`` (a multiple of the orders' denominators), e.g. to write the same orders
        over a finer grid.
    method : {"auto", "riemann-sheet", "zero-tracking"}, default "auto"
        Force the method that locates the zeros (the argument principle always cross-checks).

    Returns
    -------
    StabilityReport
        ``verdict``, ``stable``, ``sheets``, ``roots``, ``margin``, ``margin_s``, ``method``,
        ``methods_agreed``, ``reason``, ``to_dict()``, and the paper-style table as ``str()``.

    Raises
    ------
    ParseError, OrderError, ConfigError
        Bad polynomial text, a negative order, a non-finite coefficient, the zero or a
        constant polynomial, an unknown option.
    CommensurateOrderError
        Orders too fine for any method: no commensurate form within ``max_sheets`` and
        ``max_degree``, and no approximation by multiples of ``1/m'`` (``m' deg P <= 120``) that
        keeps the orders distinct and the positive ones positive (e.g. orders 1.0000001 and 1,
        or 1e-10); also ``method="riemann-sheet"`` or ``sheets`` with no such form.

    Examples
    --------
    >>> r = check_stability("70s^1.8+1400s+2000")       # eqs (55)-(57)
    >>> r.verdict, r.sheets, round(r.margin, 4)
    ('stable', 5, 0.3051)
    """
    p = as_polynomial(poly)
    opts = _validated_options(options)
    if p.is_zero:
        raise OrderError("the zero polynomial has no stability; got '0'")
    if p.degree == 0:
        raise OrderError(
            f"stability needs a term of positive order; got the constant polynomial '{p}'"
        )
    coef_all = p.coefficients
    orders_all = p.orders
    origin = bool(orders_all[-1] > 0)
    alpha_min = float(orders_all[-1])
    coef = coef_all
    alpha = orders_all - alpha_min
    public_opts = {k: opts[k] for k in DEFAULTS}

    # --- the commensurate form (on the original orders, so that e.g. 0.8 stays 4/5)
    form = _commensurate(tuple(orders_all.tolist()), opts["rational_tol"], opts["max_sheets"])
    if opts["sheets"] is not None:
        m_forced = opts["sheets"]
        if form is None or m_forced % form[0]:
            need = "no commensurate form" if form is None else f"m = {form[0]}"
            raise CommensurateOrderError(
                f"sheets = {m_forced} is not a commensurate form of the orders "
                f"{', '.join(map(repr, orders_all.tolist()))} ({need}; sheets must be a multiple "
                "of the LCM of their denominators)"
            )
        form = (m_forced, [e * (m_forced // form[0]) for e in form[1]])
    usable = form is not None and max(form[1]) - min(form[1]) <= opts["max_degree"]
    if opts["method"] == "riemann-sheet" and not usable:
        raise CommensurateOrderError(
            "the Riemann-sheet test needs a commensurate form with m <= max_sheets = "
            f"{opts['max_sheets']} and a w-polynomial of degree <= max_degree = "
            f"{opts['max_degree']}; the orders {', '.join(map(repr, orders_all.tolist()))} have "
            + ("none" if form is None else f"m = {form[0]}, degree {max(form[1])}")
            + f" (rational_tol = {opts['rational_tol']:g})"
        )
    if opts["method"] == "zero-tracking":
        usable = False

    m = form[0] if (form is not None and usable) else None
    w_poly = None
    roots = np.zeros(0, complex)
    root_arg = np.zeros(0)
    root_sheet = np.zeros(0, int)
    if m is not None:
        expo_int = [e - min(form[1]) for e in form[1]]
        w_poly = FOPolynomial(tuple(zip(coef_all.tolist(), map(float, form[1]), strict=True)))
    checks: list[dict] = []

    # --- a monomial: only the zero at the origin
    if len(coef) == 1:
        n_zero = form[1][0] if m is not None else 0
        roots = np.zeros(n_zero, complex)
        return StabilityReport(
            polynomial=p,
            verdict="marginal",
            sheets=m,
            roots=roots,
            margin=0.0,
            margin_s=0.0,
            method="structure",
            methods_agreed=("structure",),
            reason=f"P(s) = {p} has its only zero at s = 0 (no constant term)",
            poles=np.zeros(1, complex),
            root_abs_arg=np.full(n_zero, np.nan),
            root_sheet=np.zeros(n_zero, int),
            n_unstable=0,
            n_boundary=1,
            zero_at_origin=True,
            w_polynomial=w_poly,
            checks=(),
            options=public_opts,
        )

    def too_fine(detail: str) -> CommensurateOrderError:
        return CommensurateOrderError(
            f"the orders {', '.join(map(repr, orders_all.tolist()))} are too fine to decide: no "
            f"commensurate form with m <= {opts['max_sheets']} and degree <= "
            f"{opts['max_degree']} (rational_tol = {opts['rational_tol']:g}), and {detail}; "
            "round the orders or raise max_sheets/max_degree"
        )

    notes = []
    alpha_used = alpha
    if m is not None:
        # the orders as the fractions e_k/m that the w-polynomial uses (within rational_tol)
        alpha_used = np.asarray(expo_int, dtype=float) / m
        zeros, v, w = _riemann_sheet(coef, expo_int, m, opts)
        roots = w
        root_arg = np.abs(v.imag)
        root_sheet = np.where(
            _principal(m * v.imag, m),
            0,
            np.maximum(1, np.nan_to_num(np.ceil((root_arg * m / math.pi - 1) / 2 - 1e-12), nan=1)),
        ).astype(int)
        if not zeros.ok:
            notes.append(zeros.reason)
            if opts["method"] == "auto":
                fallback = _track(coef, alpha, opts)
                if fallback.ok:
                    zeros = fallback
                    alpha_used = alpha
                    m = None
                    w_poly = None
    else:
        zeros = _track(coef, alpha, opts)
        if zeros.info.get("too_fine"):
            raise too_fine(zeros.reason)
    if m is None:
        with np.errstate(over="ignore", invalid="ignore"):
            roots = np.exp(zeros.u) if zeros.u.size else np.zeros(0, complex)
        root_arg = np.abs(zeros.u.imag)
        root_sheet = np.zeros(roots.size, int)

    # --- margins (radians)
    phi = zeros.phi
    margin_s = float(min(_HALF_PI, float(np.min(phi - _HALF_PI)) if phi.size else _HALF_PI))
    if m is not None:
        margin = float(np.min(root_arg - math.pi / (2 * m)))
    else:
        margin = margin_s
    if origin:
        margin, margin_s = min(margin, 0.0), min(margin_s, 0.0)
    n_u, n_b = zeros.counts()
    with np.errstate(over="ignore", invalid="ignore"):
        poles = np.exp(zeros.u) if zeros.u.size else np.zeros(0, complex)
    if origin:
        n_b += 1
        poles = np.concatenate([poles, [0j]])
        if m is not None:
            roots = np.concatenate([roots, np.zeros(form[1][-1] if form else 0, complex)])
            root_arg = np.concatenate([root_arg, np.full(roots.size - root_arg.size, np.nan)])
            root_sheet = np.concatenate([root_sheet, np.zeros(roots.size - root_sheet.size, int)])

    # --- cross-check and verdict
    if zeros.ok:
        agree, why, checks = _cross_check(coef, alpha_used, zeros, opts)
        if not agree and not checks[0]["ok"] and zeros.method == "zero-tracking":
            raise too_fine(f"the argument principle failed ({checks[0]['note']})")
    else:
        agree, why = False, zeros.reason
    if agree:
        if n_u:
            verdict = "unstable"
            inside = np.flatnonzero(phi - _HALF_PI < -zeros.reach)
            where = ", ".join(f"{z:.4g}" for z in poles[inside][:6])
            reason = f"{n_u} zero(s) of P(s) in the right half-plane (s = {where}); {why}"
        elif n_b:
            verdict = "marginal"
            parts = []
            if origin:
                parts.append("a zero at s = 0 (no constant term)")
            if n_b - origin:
                on_axis = poles[: phi.size][np.abs(phi - _HALF_PI) <= zeros.reach]
                parts.append(
                    f"{n_b - origin} zero(s) on the imaginary axis within boundary_tol "
                    f"(s = {', '.join(f'{z:.4g}' for z in on_axis[:6])})"
                )
            reason = f"{' and '.join(parts)}; {why}"
        else:
            verdict = "stable"
            if m is not None:
                reason = (
                    f"all {root_arg.size} roots satisfy |arg w| > pi/(2m) = "
                    f"{math.pi / (2 * m):.4f} (margin {margin:.4f}); {why}"
                )
            else:
                reason = (
                    f"all {phi.size} principal-sheet zero(s) have |arg s| > pi/2 "
                    f"(margin {margin_s:.4f}); {why}"
                )
        agreed = (zeros.method, "argument-principle")
    else:
        verdict = "inconclusive"
        reason = "; ".join(notes + ([why] if why not in notes else []))
        agreed = ()
    return StabilityReport(
        polynomial=p,
        verdict=verdict,
        sheets=m,
        roots=roots,
        margin=margin,
        margin_s=margin_s,
        method=zeros.method,
        methods_agreed=agreed,
        reason=reason,
        poles=poles,
        root_abs_arg=root_arg,
        root_sheet=root_sheet,
        n_unstable=n_u,
        n_boundary=n_b,
        zero_at_origin=origin,
        w_polynomial=w_poly,
        checks=tuple(checks) + ({"method": zeros.method, **zeros.info},),
        options=public_opts,
    )


# --------------------------------------------------------------------------- table
def _in_w(poly: FOPolynomial) -> str:
    """The w-polynomial written in the variable w."""
    return str(poly).replace("s", "w")


def _fmt_complex(z: complex, pair: bool) -> str:
    re_, im_ = z.real, abs(z.imag)
    if pair:
        return f"{re_:8.4f} ± {im_:.4f}i"
    return (
        f"{re_:8.4f}"
        if abs(z.imag) < 5e-5
        else f"{re_:8.4f} {'+' if z.imag > 0 else '-'} {im_:.4f}i"
    )


def _group_pairs(z: np.ndarray) -> list[list[int]]:
    groups, i = [], 0
    while i < z.size:
        if (
            i + 1 < z.size
            and abs(z[i].imag) > 1e-12 * max(1.0, abs(z[i]))
            and abs(z[i] - np.conj(z[i + 1])) <= 1e-8 * max(1.0, abs(z[i]))
        ):
            groups.append([i, i + 1])
            i += 2
        else:
            groups.append([i])
            i += 1
    return groups


def _format_report(r: StabilityReport) -> str:
    lines = [f"characteristic equation: {r.polynomial} = 0"]
    m = r.sheets
    if m is not None:
        lines.append(f"commensurate form: w = s^(1/{m}), m = {m} Riemann sheets")
        lines.append(f"w-polynomial: {_in_w(r.w_polynomial)} = 0")
        lines.append(
            f"principal sheet: |arg w| < pi/m = {math.pi / m:.4f}; stability condition (32): "
            f"|arg w| > pi/(2m) = {math.pi / (2 * m):.4f} for every root"
        )
        name = "w"
    else:
        lines.append(
            "no commensurate form used: zeros of P(s) on the principal sheet (|arg s| <= pi), "
            "located directly"
        )
        lines.append("stability condition: |arg s| > pi/2 for every zero")
        name = "s"
    lines.append("")
    lines.append(f"  {'root':<8}{name:<24}{'|arg ' + name + '|':>9}   sheet")
    k = 1
    nonzero = r.roots[r.roots != 0]
    for group in _group_pairs(nonzero):
        z = nonzero[group[0]]
        pair = len(group) == 2
        label = f"{name}{k},{k + 1}" if pair else f"{name}{k}"
        k += len(group)
        sheet = int(r.root_sheet[group[0]])
        sheet_txt = "0 principal" if sheet == 0 else (f"±{sheet}" if pair else f"{sheet}")
        arg = float(r.root_abs_arg[group[0]])
        lines.append(f"  {label:<8}{_fmt_complex(z, pair):<24}{arg:9.4f}   {sheet_txt}")
    n_zero = r.roots.size - nonzero.size
    if n_zero:
        label = f"{name}{k}" if n_zero == 1 else f"{name}{k}..{k + n_zero - 1}"
        fold = "" if n_zero == 1 else f" ({n_zero}-fold)"
        lines.append(f"  {label:<8}{'0' + fold:<24}{'-':>9}   s = 0: a zero at the origin")
    if r.roots.size == 0:
        lines.append("  (none)")
    lines.append("")
    if r.poles.size:
        shown = [
            "0" if r.poles[g[0]] == 0 else _fmt_complex(r.poles[g[0]], len(g) == 2).strip()
            for g in _group_pairs(r.poles)
        ]
        via = f"s = w^{m}" if m is not None else "located directly"
        lines.append(f"s-plane poles (principal sheet, {via}): {', '.join(shown)}")
    else:
        lines.append("s-plane poles: none on the principal sheet")
    if r.zero_at_origin:
        lines.append(f"margin: {r.margin:.4f} rad (a zero at s = 0 is on the boundary)")
    elif m is not None:
        finite = r.root_abs_arg[np.isfinite(r.root_abs_arg)]
        smallest = float(finite.min()) if finite.size else float("nan")
        lines.append(
            f"margin: min |arg w| - pi/(2m) = {smallest:.4f} - {math.pi / (2 * m):.4f} = "
            f"{r.margin:.4f} rad (s-plane: {r.margin_s:.4f} rad)"
        )
    else:
        lines.append(f"margin: min |arg s| - pi/2 = {r.margin:.4f} rad")
    if len(r.methods_agreed) > 1:
        agreed = f"  [{' + '.join(r.methods_agreed)} agree]"
    elif r.methods_agreed:
        agreed = f"  [{r.methods_agreed[0]}]"
    else:
        agreed = "  [no two methods agree]"
    lines.append(f"verdict: {r.verdict}{agreed}")
    lines.append(f"reason: {r.reason}")
    return "\n".join(lines)
