"""Data-driven starting values of the fit.

From the record: the gain from the final values (when the input settles), the delay from the
first visible move of the output after the input's first change, the time constant from the
time the output reaches 63 % of its final value after that delay. Around these, a small grid
of time constants (and orders) is scored with the gain solved by linear least squares (the
static gain enters every built-in template linearly), and the best distinct points start the
nonlinear fits.
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np

__all__ = ["step_features", "starts"]


def step_features(t: np.ndarray, u: np.ndarray, y: np.ndarray) -> dict[str, float]:
    """Gain, delay and 63 % time constant read off the record (module docstring)."""
    n = t.size
    tail = slice(max(n - max(n // 10, 3), 0), n)
    span = float(t[-1] - t[0])
    u_end = float(np.mean(u[tail]))
    settled = np.ptp(u[tail]) <= 1e-9 * max(np.abs(u).max(), 1e-300) and u_end != 0
    gain = float(np.mean(y[tail]) / u_end) if settled else float(
        np.dot(u, y) / max(np.dot(u, u), 1e-300))
    moved = np.flatnonzero(np.abs(u) > 0.5 * np.abs(u).max())
    t_in = float(t[moved[0]]) if moved.size else float(t[0])
    ymax = np.abs(y).max()
    noise = float(np.std(np.diff(y))) / np.sqrt(2.0)
    level = max(0.1 * ymax, 3.0 * noise)
    out_idx = np.flatnonzero((np.abs(y) > level) & (t >= t_in))
    t_out = float(t[out_idx[0]]) if out_idx.size else t_in
    delay = max(t_out - t_in - 0.05 * span, 0.0)
    final = float(np.mean(y[tail]))
    hit = np.flatnonzero((np.abs(y) >= 0.63 * abs(final)) & (t >= t_in + delay))
    tau = float(t[hit[0]] - t_in - delay) if settled and hit.size else 0.1 * span
    h = span / max(n - 1, 1)
    return {"gain": gain, "delay": min(delay, 0.5 * span), "tau": max(tau, 2.0 * h),
            "span": span, "h": h, "settled": float(settled)}


def _grid(name: str, f: dict[str, float], base: np.ndarray | None) -> list[list[float]]:
    """Candidate parameter vectors with K = 1 (solved for later)."""
    taus = sorted({f["tau"], *np.geomspace(3 * f["h"], 0.5 * f["span"], 4)})
    delays = sorted({0.0, 0.5 * f["delay"], f["delay"]})
    if name == "fopdt":
        return [[1.0, T, L] for T, L in itertools.product(taus, delays)]
    if name == "fo1":
        return [[1.0, T, a, L] for T, a, L in itertools.product(taus, (0.5, 0.8, 1.0), delays)]
    K, T, a1, L = base if base is not None else (1.0, f["tau"], 1.0, f["delay"])
    out = []
    for alpha, beta, c in itertools.product((1.5 * a1, 2.0, 1.2), (0.5 * a1, 0.9 * a1), (0.3, 1.0)):
        if alpha > beta:
            out.append([1.0, T ** (alpha / a1), alpha, c * T ** (beta / a1), beta, L])
    return out


def best_gain(sim: Any, r: np.ndarray, y: np.ndarray) -> tuple[float, np.ndarray]:
    """The factor K that fits ``K r`` to ``y`` best and ``K r`` (the simulator's own rule when
    it has one: a shift of ln|G| for a frequency response)."""
    if hasattr(sim, "solve_gain"):
        return sim.solve_gain(r, y)
    k = float(np.dot(r, y) / max(np.dot(r, r), 1e-300))
    return k, k * r


def starts(template: Any, sim: Any, y: np.ndarray, features: dict[str, float],
           lower: np.ndarray, upper: np.ndarray, base: np.ndarray | None = None,
           keep: int = 3) -> list[np.ndarray]:
    """The ``keep`` best grid points (gain solved linearly), clipped into the bounds; the
    user's starting values replace grid values; a free template starts at its bounds' middle
    (or 1) and at the named-parameter guesses (K gain, L delay, T/a time constant)."""
    if template.name not in ("fopdt", "fo1", "fo2"):
        return [_free_start(template, features, lower, upper)]
    scored = []
    k = template.gain_index
    for x in _grid(template.name, features, base):
        x = np.clip(np.asarray(x, float), lower, upper)
        for name, value in template.start.items():
            x[template.params.index(name)] = value
        try:
            r = sim.response(template.build(x))
        except Exception:  # noqa: BLE001 - a candidate the model cannot take is skipped
            continue
        if "K" not in template.start:  # the gain enters linearly: y ~ (K / x[k]) r
            factor, r = best_gain(sim, r, y)
            x[k] *= factor or 1.0
        cost = float(np.sum((r - y) ** 2))
        scored.append((cost, x))
    scored.sort(key=lambda p: p[0])
    return [x for _, x in scored[:keep]] or [np.clip(np.ones(len(lower)), lower, upper)]


def _free_start(template: Any, f: dict[str, float], lower: np.ndarray,
                upper: np.ndarray) -> np.ndarray:
    guess = {"K": f["gain"], "L": f["delay"], "T": f["tau"], "tau": f["tau"], "a": f["tau"]}
    x = []
    for name, lo, hi in zip(template.params, lower, upper, strict=True):
        v = template.start.get(name, guess.get(name, 1.0))
        if not lo <= v <= hi:
            v = 0.5 * (lo + hi) if np.isfinite(lo) and np.isfinite(hi) else min(max(v, lo), hi)
        x.append(v)
    return np.asarray(x, dtype=float)
