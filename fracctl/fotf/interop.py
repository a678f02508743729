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
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..polynomial import FOPolynomial
from . import approximations as _approx

__all__ = ["Approximation", "integer_coefficients", "rational_approximation"]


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
    """An integer-order ``control.TransferFunction`` and its :class:`ApproximationReport`."""

    tf: Any
    report: _approx.ApproximationReport

    def to_dict(self) -> dict:
        """JSON-ready dict (the report and the polynomial coefficients)."""
        return {
            "report": self.report.to_dict(),
            "num": np.asarray(self.tf.num_array[0, 0], dtype=float),
            "den": np.asarray(self.tf.den_array[0, 0], dtype=float),
        }


def approximate(
    G: Any, method: str = "oustaloup", band: tuple[float, float] = (1e-3, 1e3),
    order: int = 5, *, grid: int = 2000,
) -> Approximation:
    """Integer-order approximation of the FO transfer function ``G`` and its error report.

    See :meth:`fracctl.fotf.FOTransferFunction.approximate`. A delay has no rational form here:
    approximate ``G`` without it (``FOTransferFunction(G.num, G.den)``) and add a Pade factor.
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
        m = "exact"
    else:
        num, den = rational_approximation(G.num, G.den, wb_wh, n_order, m)
        tf = control.tf(num, den)
    report = _approx.approximation_error(
        G.frequency_response,
        lambda w: np.asarray(tf(1j * np.asarray(w)), dtype=complex),
        wb_wh,
        method=m,
        order=n_order,
        grid=grid,
    )
    return Approximation(tf, report)
