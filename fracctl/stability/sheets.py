"""The Riemann-sheet test (eqs (32)-(34) of the paper; Matignon's theorem).

Orders are read as fractions ``p_k/q_k`` (tolerance ``rational_tol``); ``m`` is the LCM of the
denominators, and ``w = s^(1/m)`` turns ``P`` into the integer polynomial
``Q(w) = sum_k a_k w^(m alpha_k)`` (eq (56)), whose roots are companion-matrix eigenvalues
(``numpy.roots``, after scaling ``w`` when the coefficients span a wide range), polished by
Newton's method and checked by their backward error.  The principal sheet is
``-pi/m < arg w <= pi/m``; its roots map to the s-plane zeros ``s = w^m``.  The system is stable
iff every root has ``|arg w| > pi/(2m)`` (the paper's lemma (32) with ``alpha = 1/m``).
"""

from __future__ import annotations

import math
from fractions import Fraction
from functools import lru_cache

import numpy as np

from .zeros import Zeros, newton_polish, poly_roots, principal, reach_radius

__all__ = ["as_fraction", "commensurate", "riemann_sheet"]


@lru_cache(maxsize=4096)
def as_fraction(order: float, tol: float, max_den: int) -> tuple[int, int] | None:
    """``(p, q)`` with ``|order - p/q| <= tol`` and ``q <= max_den``, or None."""
    frac = Fraction(order).limit_denominator(max_den)
    if abs(order - frac.numerator / frac.denominator) <= tol:
        if order > 0 and frac.numerator == 0:
            return None
        return frac.numerator, frac.denominator
    return None


def commensurate(orders: tuple[float, ...], tol: float, max_sheets: int):
    """The commensurate form: ``(m, exponents)`` with ``alpha_k ~ e_k/m``, or None."""
    m = 1
    pairs: list[tuple[int, int]] = []
    seen: set[tuple[int, int]] = set()
    for a in orders:
        pq = as_fraction(a, tol, max_sheets)
        if pq is None or pq in seen:  # distinct orders must stay distinct
            return None
        pairs.append(pq)
        seen.add(pq)
        m = m * pq[1] // math.gcd(m, pq[1])
        if m > max_sheets:
            return None
    return m, [p * (m // q) for p, q in pairs]



def riemann_sheet(coef, expo_int, m, opts):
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
        z = poly_roots(c)
        if z is None or z.size != degree:
            continue
        # work with v = Log w (= Log z + log rho): no overflow however large the roots
        with np.errstate(divide="ignore", invalid="ignore"):
            v = np.log(z.astype(complex)) + log_rho
        if not np.all(np.isfinite(v)):
            continue
        polished = newton_polish(coef, expo, v, 3)
        attempts.append(polished)
        if polished[1].max() <= opts["residual_tol"]:
            break
    if not attempts:
        zeros = Zeros("riemann-sheet", np.zeros(0, complex), np.zeros(0), np.zeros(0))
        zeros.ok, zeros.reason = False, "the w-polynomial's roots are outside the float range"
        nan = np.full(degree, complex(np.nan, np.nan))
        return zeros, nan, nan
    v, eta, derivs, scale = min(attempts, key=lambda attempt: attempt[1].max())
    with np.errstate(over="ignore", invalid="ignore"):
        w = np.exp(v)
    reach_v = reach_radius(derivs, scale, opts["boundary_tol"] + eta)
    on_sheet = principal(m * v.imag, m)
    zeros = Zeros(
        "riemann-sheet",
        u=m * v[on_sheet],
        reach=np.minimum(m * reach_v[on_sheet], math.pi),
        eta=eta[on_sheet],
        info={"m": m, "degree": degree},
    )
    if eta.max() > opts["residual_tol"]:
        zeros.ok = False
        zeros.reason = (
            f"the w-polynomial of degree {degree} is ill-conditioned: a root has backward error "
            f"{eta.max():.1e} > residual_tol = {opts['residual_tol']:g}"
        )
    return zeros, v, w

