"""Zero tracking, for orders with no usable commensurate form (0.6662, 1.234, sqrt(2) ...).

The orders are approximated by multiples of ``1/m'`` with a small ``m'`` (order error <= 0.005
where possible, ``m' deg P <= 120``); the approximate zeros (roots of the ``w'``-polynomial with
``|arg w'| < 1.5 pi/m'``) are followed by Newton continuation in ``u = Log s`` (steps of at most
0.002 in the orders) while the orders move to their exact values.  Zeros with
``-pi < Im u <= pi`` are the principal-sheet zeros of ``P``; each is checked by its backward
error.  Paths that merge are (near-)multiple zeros: they are tracked again as clusters, each
with its multiplicity and the modified Newton step ``k F/F'``, and the argument principle then
certifies the count; unconverged paths make the method fail (then: inconclusive).
"""

from __future__ import annotations

import math

import numpy as np

from .zeros import Zeros, newton_polish, newton_step, poly_roots, principal, reach_radius

__all__ = ["TRACK_MAX_DEGREE", "TRACK_ORDER_ERR", "TRACK_STEP", "approximation", "track"]

#: degree cap of the approximating w'-polynomial, target order error, continuation step size
TRACK_MAX_DEGREE = 120
TRACK_ORDER_ERR = 5e-3
TRACK_STEP = 2e-3
#: paths closer than this (relative, in Log s) at the end are one (multiple) zero; a k-fold
#: zero is computed only to about eps^(1/k) (1e-4 for k = 4)
_CLUSTER_TOL = 1e-4


def approximation(alpha: np.ndarray) -> tuple[int, np.ndarray, float] | None:
    """``(m', e, error)``: orders ``alpha ~ e/m'`` kept distinct (and positive ones positive),
    the least error of order <= 0.005 with the smallest ``m'``; None when none exists."""
    degree = float(alpha.max())
    m_max = max(1, int(min(2 * TRACK_MAX_DEGREE, TRACK_MAX_DEGREE // degree)))
    ms = np.arange(1, m_max + 1)
    scaled = np.rint(np.multiply.outer(ms, alpha))
    err = np.max(np.abs(alpha[None, :] - scaled / ms[:, None]), axis=1)
    distinct = np.array([len(set(row)) == len(alpha) for row in scaled.tolist()])
    keeps_zero = np.all((scaled > 0) | (alpha[None, :] == 0), axis=1)
    valid = distinct & keeps_zero
    if not valid.any():
        return None
    good = valid & (err <= TRACK_ORDER_ERR)
    i = int(np.argmax(good)) if good.any() else int(np.argmin(np.where(valid, err, np.inf)))
    return int(ms[i]), scaled[i].astype(int), float(err[i])


def _start(coef: np.ndarray, m1: int, e1: np.ndarray) -> np.ndarray:
    """Zeros (in ``u = Log s``) of the approximating polynomial near the principal sheet."""
    n_deg = int(e1.max())
    c = np.zeros(n_deg + 1)
    log_abs = np.log(np.abs(coef))
    log_rho = (log_abs[e1 == 0][0] - log_abs[e1 == n_deg][0]) / n_deg
    lc = log_abs + e1 * log_rho
    c[n_deg - e1] = np.sign(coef) * np.exp(lc - lc.max())
    z = poly_roots(c)
    if z is None:
        return np.zeros(0, complex)
    with np.errstate(divide="ignore", invalid="ignore"):
        u0 = m1 * (np.log(z.astype(complex)) + log_rho)
    u0 = u0[np.isfinite(u0)]
    return u0[np.abs(u0.imag) < 1.5 * math.pi]


def _clusters(u: np.ndarray, tol: float) -> tuple[np.ndarray, np.ndarray]:
    """Group points within ``tol (1 + |u|)`` of each other: (mean of each group, its size).
    The mean of the k computed copies of a k-fold zero is accurate where each copy is not."""
    label = np.full(u.size, -1)
    centres: list[complex] = []
    mult: list[int] = []
    for i in range(u.size):
        if label[i] >= 0:
            continue
        near = (np.abs(u - u[i]) <= tol * (1 + abs(u[i]))) & (label < 0)
        label[near] = len(centres)
        centres.append(u[near].mean())
        mult.append(int(near.sum()))
    return np.asarray(centres, complex), np.asarray(mult, int)


def _crowded(u: np.ndarray) -> np.ndarray:
    """Paths within ``_CLUSTER_TOL`` (relative) of another path."""
    if u.size < 2:
        return np.zeros(u.shape, bool)
    gap = np.abs(u[:, None] - u[None, :])
    np.fill_diagonal(gap, np.inf)
    return gap.min(axis=1) <= _CLUSTER_TOL * (1 + np.abs(u))


def _continue(coef, alpha, alpha1, u, steps, merging: bool) -> tuple[np.ndarray, str]:
    """Newton continuation of ``u`` from orders ``alpha1`` to ``alpha`` in ``steps`` equal
    steps; returns the end points and a failure text or ''.  With ``merging``, paths may meet
    (a multiple zero), and need only converge to ``_CLUSTER_TOL``; the argument principle then
    certifies the count."""
    for tau in np.linspace(0.0, 1.0, steps + 1)[1:]:
        expo = alpha1 + tau * (alpha - alpha1)
        converged = np.zeros(u.shape, bool)
        step = np.zeros(u.shape, complex)
        for _ in range(60 if merging else 40):
            step = newton_step(coef, expo, u)
            u = u - np.where(converged, 0, step)
            converged |= np.abs(step) <= 1e-13 * (1 + np.abs(u))
            if converged.all() or not np.all(np.isfinite(u)):
                break
        if merging and np.all(np.isfinite(u)):
            # a k-fold zero: Newton converges linearly, and only to about eps^(1/k)
            converged |= np.abs(step) <= _CLUSTER_TOL * (1 + np.abs(u))
        if not (converged.all() and np.all(np.isfinite(u))):
            return u, f"Newton continuation did not converge ({steps} steps)"
        if not merging and u.size > 1:
            gap = np.abs(u[:, None] - u[None, :])
            np.fill_diagonal(gap, np.inf)
            if gap.min() <= 1e-7 * (1 + np.abs(u).max()):
                return u, f"two tracked zeros merged ({steps} steps)"
    return u, ""


def _follow(coef, alpha, alpha1, u0, base_steps, merging) -> tuple[np.ndarray, str, int]:
    """Continuation with 1x, 4x and 16x the base number of steps until one succeeds."""
    u, failure, steps = u0, "", 0
    for steps in (base_steps, 4 * base_steps, 16 * base_steps) if base_steps else ():
        u, failure = _continue(coef, alpha, alpha1, u0.copy(), steps, merging)
        if not failure:
            break
    return u, failure, steps


def track(coef: np.ndarray, alpha: np.ndarray, opts: dict) -> Zeros:
    """Principal-sheet zeros of ``sum_k coef_k s^alpha_k`` (``alpha`` reduced: min 0)."""
    approx = approximation(alpha)
    if approx is None:
        m_max = max(1, int(min(2 * TRACK_MAX_DEGREE, TRACK_MAX_DEGREE // float(alpha.max()))))
        return Zeros("zero-tracking", np.zeros(0, complex), np.zeros(0), np.zeros(0), ok=False,
                     reason=f"no approximation of the orders by multiples of 1/m' (m' <= "
                     f"{m_max}) keeps them apart and positive", info={"too_fine": True})
    m1, e1, err = approx
    alpha1 = e1 / m1
    u0 = _start(coef, m1, e1)
    info = {"m_approx": m1, "order_error": err}
    base_steps = math.ceil(err / TRACK_STEP)  # 0: the approximation is exact
    mult = np.ones(u0.size, int)
    u, failure, steps = _follow(coef, alpha, alpha1, u0, base_steps, merging=False)
    if failure or _crowded(u).any():
        # (near-)multiple zeros: let paths meet, then list each zero once with its multiplicity
        u_m, fail_m, steps_m = _follow(coef, alpha, alpha1, u0, base_steps, merging=True)
        if not fail_m:
            u_m = newton_polish(coef, alpha, u_m, 3)[0]
            centres, k = _clusters(u_m, _CLUSTER_TOL)
            if k.max() > 1:
                u, mult, failure, steps = centres, k, "", steps_m
                info["clustered"] = True
    info["continuation_steps"] = steps
    u, eta, derivs, scale = newton_polish(coef, alpha, u, 3)
    keep = principal(u.imag, 0)
    u, eta, mult = u[keep], eta[keep], mult[keep]
    derivs, scale = [d[keep] for d in derivs], scale[keep]
    reach = reach_radius(derivs, scale, opts["boundary_tol"] + eta)
    zeros = Zeros("zero-tracking", u, reach, eta, mult=mult, info=info)
    if failure:
        zeros.ok, zeros.reason = False, f"zero tracking failed: {failure}"
    elif eta.size and eta.max() > opts["residual_tol"]:
        zeros.ok = False
        zeros.reason = (
            f"a tracked zero has backward error {eta.max():.1e} > residual_tol = "
            f"{opts['residual_tol']:g}"
        )
    return zeros
