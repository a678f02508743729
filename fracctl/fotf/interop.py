"""Integer-order models of FO transfer functions for python-control.

:func:`approximate` replaces every s^alpha of N(s) and D(s) by one Oustaloup or Matsuda filter
per fractional part (:mod:`fracctl.fotf.approximations`) and returns the rational model with its
:class:`~fracctl.fotf.approximations.ApproximationReport` against the exact frequency response.
The model is returned in zero-pole-gain form and realised as a cascade of first- and
second-order state-space sections (never a companion form of the whole polynomial, whose
step response is destroyed by rounding at orders beyond about 15); the report also carries the
time-domain error of the model's step response against the exact one (:func:`step_response`),
and a ``UserWarning`` is raised when that error exceeds 1 % of the final value.
An integer-order transfer function converts exactly.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..polynomial import FOPolynomial
from . import approximations as _approx

__all__ = [
    "Approximation", "STEP_ERROR_WARN", "approximate", "integer_coefficients",
    "modal_statespace", "rational_approximation",
]


def integer_coefficients(p: FOPolynomial) -> np.ndarray:
    """Integer-order polynomial as coefficients, highest power first."""
    deg = int(round(p.degree))
    c = np.zeros(deg + 1)
    for coef, a in p.terms:
        c[deg - int(round(a))] += coef
    return c


def rational_approximation(
    num: FOPolynomial, den: FOPolynomial, band: tuple[float, float], order: int, method: str
) -> tuple[np.ndarray, np.ndarray]:
    """Replace s^a in N and D by one shared filter per fractional part; return (num, den).

    N ~= sum_f A_f(s) F_f(s) and D ~= sum_f B_f(s) F_f(s) with F_f = n_f/d_f the filter of s^f
    and A_f, B_f integer-order polynomials; both are multiplied by prod_f d_f, which cancels.
    """
    fracs: dict[float, None] = {}
    for p in (num, den):
        for _, a in p.terms:
            f = round(a - math.floor(a + 1e-12), 12)
            fracs[f if f > 1e-12 else 0.0] = None
    filt = {}
    for f in fracs:
        filt[f] = (
            (np.array([1.0]), np.array([1.0]))
            if f == 0.0
            else _approx.fractional_power(f, band, order, method)
        )

    def build(p: FOPolynomial) -> np.ndarray:
        total = np.zeros(1)
        for f, (nf, _) in filt.items():
            terms = [(c, a) for c, a in p.terms if abs((a - f) - round(a - f)) < 1e-9]
            if not terms:
                continue
            deg = max(int(round(a - f)) for _, a in terms)
            a_f = np.zeros(deg + 1)
            for c, a in terms:
                a_f[deg - int(round(a - f))] += c
            prod = np.polymul(a_f, nf)
            for g, (_, dg) in filt.items():
                if g != f:
                    prod = np.polymul(prod, dg)
            total = np.polyadd(total, prod)
        return np.trim_zeros(total, "f")

    return build(num), build(den)




@dataclass(frozen=True, eq=False)
class Approximation:
    """An integer-order model, its rational form and its :class:`ApproximationReport`.

    Attributes
    ----------
    tf : control.TransferFunction
        The rational function as polynomial coefficients (for inspection; do not simulate a
        high-order one: its companion realisation is ill-conditioned).
    report : ApproximationReport
        Frequency-domain errors over the band and the step-response error of ``model``.
    model : control.StateSpace or control.TransferFunction
        What :meth:`~fracctl.fotf.FOTransferFunction.to_control` returns: a real modal
        (block-diagonal) state space for an FO transfer function, the exact transfer function
        for an integer-order one.
    """

    tf: Any
    report: _approx.ApproximationReport
    model: Any = None

    def to_dict(self) -> dict:
        """JSON-ready dict (the report and the polynomial coefficients)."""
        return {
            "report": self.report.to_dict(),
            "num": np.asarray(self.tf.num_array[0, 0], dtype=float),
            "den": np.asarray(self.tf.den_array[0, 0], dtype=float),
        }


#: Relative step-response error of a model above which :func:`approximate` warns.
STEP_ERROR_WARN = 1e-2


def approximate(
    G: Any, method: str = "oustaloup", band: tuple[float, float] = (1e-3, 1e3),
    order: int = 5, *, grid: int = 2000,
) -> Approximation:
    """Integer-order approximation of the FO transfer function ``G`` and its error report.

    See :meth:`fracctl.fotf.FOTransferFunction.approximate`. A delay has no rational form here:
    approximate ``G`` without it (``FOTransferFunction(G.num, G.den)``) and add a Pade factor.
    The report's ``step_error`` is max |y_model - y_exact| / max |y_exact| of python-control's
    step response of ``model`` against :func:`~fracctl.fotf.step_response` on the default
    horizon; above :data:`STEP_ERROR_WARN` a ``UserWarning`` says so.
    """
    import control

    from ..errors import ConfigError

    if getattr(G, "delay", 0.0):
        raise ConfigError(
            f"a delayed transfer function (L = {G.delay:g} s) has no rational approximation "
            "here; approximate it without the delay and add control.pade(L, n)"
        )
    m = _approx.validate_method(method)
    wb_wh = _approx.validate_band(band)
    n_order = _approx.validate_order(order)
    if G.is_integer_order:
        tf = control.tf(integer_coefficients(G.num), integer_coefficients(G.den))
        model, m = tf, "exact"
        evaluate = _tf_response(tf)
    else:
        num, den = rational_approximation(G.num, G.den, wb_wh, n_order, m)
        tf = control.tf(num, den)
        zeros, poles, gain = np.roots(num), np.roots(den), num[0] / den[0]
        model = modal_statespace(zeros, poles, gain)
        evaluate = _zpk_response(zeros, poles, gain)
    report = _approx.approximation_error(
        G.frequency_response,
        evaluate,
        wb_wh,
        method=m,
        order=n_order,
        grid=grid,
    )
    horizon, err = _step_error(G, model)
    report = replace(report, step_error=err, step_horizon=horizon)
    if err > STEP_ERROR_WARN:
        warnings.warn(
            f"the integer-order model's step response is off by {100 * err:.3g} % of the exact "
            f"one over [0, {horizon:g}] s ({report}); widen the band or raise the order, or "
            "use fracctl.fotf.step_response", UserWarning, stacklevel=3,
        )
    return Approximation(tf, report, model)


def _tf_response(tf: Any) -> Any:
    return lambda w: np.asarray(tf(1j * np.asarray(w)), dtype=complex)


def _zpk_response(zeros: np.ndarray, poles: np.ndarray, gain: float) -> Any:
    """The model's frequency response in zero-pole-gain form (equal to the modal realisation
    to rounding, and fast to evaluate at single points)."""

    def response(w: Any) -> np.ndarray:
        jw = 1j * np.atleast_1d(np.asarray(w, dtype=float))[:, None]
        return gain * np.prod(jw - zeros, axis=1) / np.prod(jw - poles, axis=1)

    return response


def _step_error(G: Any, model: Any) -> tuple[float, float]:
    import control

    from .cq import DEFAULT_ORDER, _horizon, response_samples

    if not G.is_proper:
        return math.nan, math.nan
    fine = np.linspace(0.0, _horizon(G), 20_001)  # fine enough that the exact one is exact
    exact = response_samples(G, "step", fine, DEFAULT_ORDER)[::10]
    t = fine[::10]  # python-control's step is exact at any spacing (zero-order hold)
    with np.errstate(all="ignore"):
        y = np.squeeze(np.asarray(control.step_response(model, t).outputs))
    scale = float(np.max(np.abs(exact)))
    if not np.all(np.isfinite(y)) or scale == 0:
        return float(t[-1]), math.inf
    return float(t[-1]), float(np.max(np.abs(y - exact)) / scale)


def modal_statespace(zeros: np.ndarray, poles: np.ndarray, gain: float) -> Any:
    """Real modal (block-diagonal) ``control.StateSpace`` of ``gain prod(s - z) / prod(s - p)``.

    G = d + sum_i r_i / (s - p_i) with the residues r_i; a real pole is a 1x1 block, a complex
    pair [[a, b], [-b, a]] with input [0, 1] and output [-2 Im r, 2 Re r]. Distinct poles only
    (the Oustaloup and Matsuda filters' are); repeated poles fall back to python-control's
    realisation of the polynomial form.
    """
    import control

    p, z = np.asarray(poles, complex), np.asarray(zeros, complex)
    n = p.size
    gaps = np.abs(p[:, None] - p[None, :])
    np.fill_diagonal(gaps, np.inf)
    if n and np.min(gaps / np.maximum(np.abs(p)[:, None], 1e-300)) < 1e-8:
        return control.ss(control.zpk(z, p, gain))
    res = np.array([gain * np.prod(pi - z) / np.prod(pi - np.delete(p, i)) for i, pi in
                    enumerate(p)])
    a_m, b_m, c_m = np.zeros((n, n)), np.zeros((n, 1)), np.zeros((1, n))
    used, j = np.zeros(n, bool), 0
    for idx in np.argsort(np.abs(p)):
        if used[idx]:
            continue
        pi, ri = p[idx], res[idx]
        used[idx] = True
        if abs(pi.imag) <= 1e-9 * max(1.0, abs(pi)):
            a_m[j, j], b_m[j, 0], c_m[0, j] = pi.real, 1.0, ri.real
            j += 1
            continue
        mate = int(np.argmin(np.where(used, np.inf, np.abs(p - pi.conjugate()))))
        used[mate] = True
        r = ri if pi.imag > 0 else ri.conjugate()
        a, b = pi.real, abs(pi.imag)
        a_m[j : j + 2, j : j + 2] = [[a, b], [-b, a]]
        b_m[j + 1, 0] = 1.0
        c_m[0, j : j + 2] = [-2 * r.imag, 2 * r.real]
        j += 2
    d = gain if z.size == n else 0.0
    return control.ss(a_m, b_m, c_m, [[d]])
