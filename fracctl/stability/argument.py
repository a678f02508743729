"""The argument principle: the cross-check, independent of roots and of rational forms.

The number of zeros of ``P`` in the sector ``|arg s| < theta`` of the principal sheet is the
winding number of ``P`` along the sector's boundary: a large arc where the leading term
dominates and a small arc where the constant dominates (both by Rouche, in closed form), and
the ray ``arg s = theta``, sampled in ``log |s|`` with every step certified by a bound on
``|P'|`` or on ``|P''|`` around the tangent (the image of the step provably avoids 0, so the
change of ``arg P`` is known exactly).  A sample with ``|P| <= boundary_tol sum|a_k s^a_k|`` is
a zero on the ray.  For the axis (``theta = pi/2``) this counts the zeros in the closed right
half-plane; when zeros lie on the axis, a second sector just inside it checks the count.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .zeros import EPS, HALF_PI, Zeros

__all__ = ["WIND_MAX_POINTS", "WIND_MAX_ROUNDS", "Winding", "winding", "pick_sector",
           "cross_check"]

#: sample budget of one ray (times the number of terms: at most _WIND_MAX_CELLS values)
WIND_MAX_POINTS = 200_000
WIND_MAX_ROUNDS = 200
_WIND_MAX_CELLS = 20_000_000


@dataclass
class Winding:
    """What one winding-number evaluation found (``count`` None: zeros on the ray)."""

    ok: bool
    count: int | None = None
    near: list = field(default_factory=list)  # s where |P|/S <= boundary_tol on the ray
    reason: str = ""
    points: int = 0


def segment_distance(start: np.ndarray, step: np.ndarray) -> np.ndarray:
    """Distance from 0 to the segments ``start + tau * step``, ``0 <= tau <= 1``."""
    norm2 = step.real**2 + step.imag**2
    dot = start.real * step.real + start.imag * step.imag
    tau = np.clip(-dot / np.where(norm2 > 0, norm2, 1.0), 0.0, 1.0)
    return np.abs(start + tau * step)


def _radii(log_abs: np.ndarray, alpha: np.ndarray) -> tuple[float, float]:
    """``log |s|`` of the small and the large arc (Rouche: one term dominates beyond them)."""
    n = alpha.size
    top, bottom = int(np.argmax(alpha)), int(np.argmin(alpha))
    others = np.arange(n) != top
    gap = alpha[top] - alpha[others]
    log_big = float(np.max((math.log(2 * (n - 1)) + log_abs[others] - log_abs[top]) / gap))
    pos = np.arange(n) != bottom
    log_small = float(np.min((log_abs[bottom] - math.log(2 * (n - 1)) - log_abs[pos]) / alpha[pos]))
    return log_small, log_big


class _Ray:
    """Samples of ``f(t) = P(e^(t + i theta))`` and ``f'(t)``, relative to the dominant term
    (divided by ``|a_j| e^(alpha_j t) > 0``, so that arguments are unchanged)."""

    def __init__(self, coef, alpha, theta, boundary_tol, t):
        self.log_abs, self.alpha, self.tol = np.log(np.abs(coef)), alpha, boundary_tol
        self.phase = np.sign(coef) * np.exp(1j * theta * alpha)
        self.t = t
        self.f, self.fp, self.mag, self.dom, self.near = self._evaluate(t)

    def _evaluate(self, t):
        log_mag = self.log_abs[None, :] + np.multiply.outer(t, self.alpha)
        dom = np.argmax(log_mag, axis=1)
        mag = np.exp(log_mag - log_mag[np.arange(t.size), dom][:, None])
        f = mag @ self.phase
        fp = (mag * (self.alpha[None, :] - self.alpha[dom][:, None])) @ self.phase
        return f, fp, mag, dom, np.abs(f) <= self.tol * mag.sum(axis=1)

    def add(self, mid: np.ndarray) -> None:
        new = self._evaluate(mid)
        order = np.argsort(np.concatenate([self.t, mid]), kind="stable")
        self.t = np.concatenate([self.t, mid])[order]
        self.f, self.fp, self.mag, self.dom, self.near = (
            np.concatenate([old, add])[order]
            for old, add in zip((self.f, self.fp, self.mag, self.dom, self.near), new,
                                strict=True)
        )

    def uncertified(self) -> np.ndarray:
        """Steps whose image is not yet proven to avoid 0 (and that touch no near-zero)."""
        alpha, mag, dom, f, fp = self.alpha, self.mag, self.dom, self.f, self.fp
        h = np.diff(self.t)
        hh = h[:, None]
        absf = np.abs(f)
        noise = 16 * EPS * alpha.size * mag.sum(axis=1)
        with np.errstate(over="ignore", invalid="ignore"):
            dl = alpha[None, :] - alpha[dom[:-1]][:, None]
            dr = alpha[None, :] - alpha[dom[1:]][:, None]
            # first order: |g(t) - g(t_i)| <= sum_k |b_k| |expm1(dalpha_k h)|
            bound_l = np.sum(mag[:-1] * np.abs(np.expm1(dl * hh)), axis=1)
            bound_r = np.sum(mag[1:] * np.abs(np.expm1(-dr * hh)), axis=1)
            certified = (bound_l < absf[:-1] - noise[:-1]) | (bound_r < absf[1:] - noise[1:])
            todo = ~certified & ~(self.near[:-1] | self.near[1:])
            if not todo.any():
                return todo
            # second order: g lies within sup|g''| h^2/2 of the tangent segment
            j = np.flatnonzero(todo)
            hj, dlj, drj = h[j], dl[j], dr[j]
            curv_l = np.sum(mag[j] * dlj**2 * np.maximum(1.0, np.exp(dlj * hj[:, None])), axis=1)
            curv_r = np.sum(
                mag[j + 1] * drj**2 * np.maximum(1.0, np.exp(-drj * hj[:, None])), axis=1
            )
            reach_l = segment_distance(f[j], fp[j] * hj) - noise[j]
            reach_r = segment_distance(f[j + 1], -fp[j + 1] * hj) - noise[j + 1]
            second = (0.5 * curv_l * hj**2 < reach_l) | (0.5 * curv_r * hj**2 < reach_r)
            todo[j[second]] = False
        return todo


def _tally(ray: _Ray, coef, alpha, theta) -> Winding:
    """The winding number of a fully certified ray plus the two arcs."""
    t, f, points = ray.t, ray.f, ray.t.size
    if ray.near.any():
        rel = np.abs(f) / ray.mag.sum(axis=1)
        idx = np.flatnonzero(ray.near)
        # one representative (the smallest |P|/S) per run of consecutive flagged samples
        runs = np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1)
        near = [complex(np.exp(t[r[np.argmin(rel[r])]] + 1j * theta)) for r in runs]
        return Winding(True, None, near, points=points)
    top, bottom = int(np.argmax(alpha)), int(np.argmin(alpha))
    swept = -float(np.sum(np.angle(f[1:] / f[:-1])))
    phase_top = np.sign(coef[top]) * np.exp(1j * theta * alpha[top])
    e_big = float(np.angle(f[-1] / phase_top))
    e_small = float(np.angle(f[0] / np.sign(coef[bottom])))
    total = (alpha[top] * theta + e_big + swept - e_small) / math.pi
    count = round(total)
    if abs(total - count) > 1e-3 or count < 0:
        return Winding(False, reason=f"winding number {total:.4f} is not an integer",
                       points=points)
    return Winding(True, int(count), points=points)


def winding(coef, alpha, theta, boundary_tol) -> Winding:
    """Number of zeros of the reduced polynomial with ``|arg s| < theta`` (argument principle)."""
    log_small, log_big = _radii(np.log(np.abs(coef)), alpha)
    span = log_big - log_small
    if not math.isfinite(span) or span * float(alpha.max()) > 1e12:
        return Winding(False, reason=f"log-radius range {span:.3g} is too wide")
    max_points = min(WIND_MAX_POINTS, max(10_000, _WIND_MAX_CELLS // alpha.size))
    t = np.linspace(log_small, log_big, max(9, min(257, int(2 * span * alpha.max()) + 9)))
    ray = _Ray(coef, alpha, theta, boundary_tol, t)
    for _ in range(WIND_MAX_ROUNDS):
        todo = ray.uncertified()
        if not todo.any():
            return _tally(ray, coef, alpha, theta)
        h = np.diff(ray.t)
        if (todo & (h <= 1e-15 * np.maximum(1.0, np.abs(ray.t[:-1])))).any():
            return Winding(False, reason="step size underflow on the ray", points=ray.t.size)
        mid = ray.t[:-1][todo] + 0.5 * h[todo]
        if ray.t.size + mid.size > max_points:
            return Winding(False, reason=f"more than {max_points} samples", points=ray.t.size)
        ray.add(mid)
    return Winding(False, reason="refinement did not finish", points=ray.t.size)


def _log(theta: float, w: Winding) -> dict:
    return {"method": "argument-principle", "sector": theta, "ok": w.ok, "count": w.count,
            "near_boundary": w.near, "samples": w.points, "note": w.reason}


def pick_sector(zeros: Zeros) -> float | None:
    """An angle just inside pi/2 that stays clear of every located zero's reach."""
    phi, reach = zeros.phi, zeros.reach
    near = np.abs(phi - HALF_PI) <= reach
    base = float(np.max(reach[near])) if near.any() else 0.0
    for g in (4 * base, 1e-6, 1e-4, 1e-3, 1e-2, 0.05, 0.2):
        theta = HALF_PI - max(g, 4 * base)
        if theta > 0 and np.all(np.abs(phi - theta) > 2 * reach + 1e-12):
            return theta
    return None


def cross_check(coef, alpha, zeros: Zeros, opts) -> tuple[bool, str, list[dict]]:
    """Compare a located set of zeros with the argument principle; return (agree, why, log)."""
    n_u, n_b = zeros.counts()
    checks = []
    axis = winding(coef, alpha, HALF_PI, opts["boundary_tol"])
    checks.append(_log(HALF_PI, axis))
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
        if zeros.info.get("clustered"):
            return _certify_margin(coef, alpha, zeros, opts, axis, checks)
        return True, f"the argument principle counts {axis.count} zero(s) with Re s >= 0", checks
    theta = pick_sector(zeros)
    if theta is None:
        return False, "no sector clear of the located zeros for the cross-check", checks
    inner = winding(coef, alpha, theta, opts["boundary_tol"])
    expected = int(np.sum(zeros.multiplicity[zeros.phi < theta]))
    checks.append(_log(theta, inner))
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



def _certify_margin(coef, alpha, zeros: Zeros, opts, axis: Winding, checks: list[dict]):
    """For zeros tracked as clusters: the argument principle also counts the zeros in the
    sector ``|arg s| < pi/2 + margin/2``, so that no zero between the axis and the nearest
    located one was lost when paths merged."""
    located = zeros.phi - HALF_PI
    outside = located[located > zeros.reach]
    if outside.size == 0:
        return True, f"the argument principle counts {axis.count} zero(s) with Re s >= 0", checks
    theta = min(HALF_PI + 0.5 * float(outside.min()), math.pi - 1e-3)
    wider = winding(coef, alpha, theta, opts["boundary_tol"])
    checks.append(_log(theta, wider))
    expected = int(np.sum(zeros.multiplicity[zeros.phi < theta]))
    if not wider.ok or wider.near or wider.count != expected:
        got = wider.reason or (f"{wider.count}" if not wider.near else "a zero on the ray")
        return (False, f"in |arg s| < {theta:.6g} the merged zero paths give {expected} "
                f"zero(s), the argument principle {got}", checks)
    return (True, f"the argument principle counts {axis.count} zero(s) with Re s >= 0 and "
            f"{wider.count} in |arg s| < {theta:.6g} (near-multiple zeros tracked as clusters)",
            checks)
