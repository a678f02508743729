"""Shared numerics of the stability test: exponential sums in ``u = Log s``, Newton steps and
polish, the reach of a zero (how far a relative coefficient perturbation can move it), the
principal sheet, and the set of zeros one method located.

A pseudo-polynomial ``P(s) = sum_k a_k s^alpha_k`` is ``F(u) = sum_k a_k exp(alpha_k u)`` in
``u = Log s``; ``F`` is entire, so the branch cut of ``s^alpha`` is no obstacle, and zeros with
``-pi < Im u <= pi`` are the principal-sheet zeros of ``P``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import cast

import numpy as np

__all__ = ["HALF_PI", "EPS", "CUT_TOL", "exp_sums", "newton_step", "reach_radius",
           "newton_polish", "poly_roots", "principal", "Zeros"]

HALF_PI = 0.5 * math.pi
EPS = float(np.finfo(float).eps)
#: a zero within this angle above the cut arg s = -pi counts as on the cut (once)
CUT_TOL = 1e-6


def exp_sums(coef: np.ndarray, expo: np.ndarray, u: np.ndarray, nderiv: int):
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


def newton_step(coef: np.ndarray, expo: np.ndarray, u: np.ndarray) -> np.ndarray:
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


def reach_radius(derivs: list[np.ndarray], scale: np.ndarray, eps: np.ndarray) -> np.ndarray:
    """Radius (in the log variable) within which a relative coefficient perturbation ``eps``
    can move a zero: ``min_j (j! eps S / |F^(j)|)^(1/j)`` for j = 1..4, at most pi."""
    out = np.full(scale.shape, math.pi)
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        for j in range(1, len(derivs)):
            est = (math.factorial(j) * eps * scale / np.abs(derivs[j])) ** (1.0 / j)
            out = np.fmin(out, np.where(np.isfinite(est), est, math.pi))
    return out


def newton_polish(coef, expo, u, iterations):
    """Newton steps ``u -= F/F'`` kept only where they lower the backward error.

    Returns ``(u, eta, derivs, scale)``: the zeros, their backward errors, and
    :func:`exp_sums` with four derivatives at the returned zeros (for :func:`reach_radius`)."""
    derivs, scale = exp_sums(coef, expo, u, 4)
    f, df = derivs[0], derivs[1]
    eta = np.abs(f) / scale
    moved = False
    for _ in range(iterations):
        todo = eta > 8 * EPS * len(coef)
        if not todo.any():
            break
        with np.errstate(divide="ignore", invalid="ignore"):
            step = np.where(todo, f / df, 0)
        cand = u - np.where(np.isfinite(step), step, 0)
        (f2, df2), scale2 = exp_sums(coef, expo, cand, 1)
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
        derivs, scale = exp_sums(coef, expo, u, 4)
    return u, eta, derivs, scale


def poly_roots(c: np.ndarray) -> np.ndarray | None:
    """``numpy.roots(c)``, or None when its companion matrix is not finite (a leading
    coefficient so small that ``c_k / c_0`` overflows)."""
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        if not np.all(np.isfinite(c[1:] / c[0])):
            return None
    try:
        return np.roots(c)
    except np.linalg.LinAlgError:
        return None


def principal(arg_s: np.ndarray, m: int) -> np.ndarray:
    """Which zeros lie on the principal sheet, ``-pi < arg s <= pi``, given ``arg s`` (``m arg w``
    or ``Im Log s``).  A zero on the cut is counted once, as the limit from above: the interval
    is ``(-pi + tol, pi + tol]`` with ``tol = 1e-6`` (a multiple zero on the cut splits into
    zeros a little above and below it).  With ``m = 1`` there is no cut: every root counts."""
    if m == 1:
        return np.ones(np.shape(arg_s), bool)
    return (arg_s > -math.pi + CUT_TOL) & (arg_s <= math.pi + CUT_TOL)



@dataclass
class Zeros:
    """Principal-sheet zeros of the reduced polynomial found by one method.

    ``u`` are their logarithms ``Log s``; ``reach`` the radius (in ``Log s``) within which a
    relative coefficient perturbation of ``boundary_tol`` can move each; ``eta`` their backward
    errors; ``mult`` their multiplicities (1 unless a cluster of merged paths was tracked as
    one zero).  ``ok`` is False when the method failed (``reason`` says why).
    """

    method: str
    u: np.ndarray
    reach: np.ndarray
    eta: np.ndarray
    ok: bool = True
    reason: str = ""
    info: dict = field(default_factory=dict)
    mult: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.mult is None:
            self.mult = np.ones(np.shape(self.u), int)

    @property
    def multiplicity(self) -> np.ndarray:
        """``mult`` as an ndarray (``__post_init__`` replaces None by ones)."""
        return cast(np.ndarray, self.mult)

    @property
    def phi(self) -> np.ndarray:
        """``|arg s|`` of each zero."""
        return np.abs(self.u.imag)

    def counts(self) -> tuple[int, int]:
        """Zeros (with multiplicity) strictly inside the right half-plane, and within reach of
        its boundary."""
        d = self.phi - HALF_PI
        return (int(np.sum(self.multiplicity[d < -self.reach])),
                int(np.sum(self.multiplicity[np.abs(d) <= self.reach])))
