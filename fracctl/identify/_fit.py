"""Least-squares fit of one template to a record: several starts, trust region, bounds.

Each start (:mod:`._starts`) runs ``scipy.optimize.least_squares`` (method ``trf``, the
trust-region reflective method that keeps every iterate inside the bounds; ``x_scale="jac"``;
forward-difference Jacobian) on the residual ``y_model(t) - y(t)`` of
:class:`~._simulate.Simulator`; the start with the smallest cost wins. A fit whose best
start stopped on its evaluation budget is reported as not converged, with its best point.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .._support.validate import integer
from ..errors import FracctlError
from ._starts import best_gain

__all__ = ["Fit", "fit_template", "DEFAULT_MAX_EVALUATIONS"]

#: Model evaluations allowed per start (before the Jacobian's): ample for 6 parameters.
DEFAULT_MAX_EVALUATIONS = 400
#: Residual of a parameter vector the template cannot evaluate (keeps the solver away).
_PENALTY = 1e6


@dataclass(frozen=True, eq=False)
class Fit:
    """The best point of one template's fit.

    Attributes
    ----------
    x : ndarray
        Parameters (template order).
    residual : ndarray
        ``y_model - y`` at ``x``.
    jac : ndarray
        Jacobian of the residual at ``x`` (N x p).
    converged : bool
        The solver met a tolerance (not its evaluation budget).
    nfev : int
        Model evaluations over every start.
    message : str
        The solver's message of the best start.
    starts : int
        Starts run.
    """

    x: np.ndarray
    residual: np.ndarray
    jac: np.ndarray
    converged: bool
    nfev: int
    message: str
    starts: int


def _bounds(template: Any, features: dict[str, float]) -> tuple[np.ndarray, np.ndarray]:
    """The template's bounds, the delay kept within half the record and time constants below
    a hundred records (the data say nothing beyond)."""
    lo = np.array(template.lower, float)
    hi = np.array(template.upper, float)
    if template.name in ("fopdt", "fo1", "fo2"):
        for name, cap in (("L", 0.5 * features["span"]), ("T", 1e3 * features["span"]),
                          ("a", 1e6 * features["span"] ** 3), ("b", 1e6 * features["span"] ** 3)):
            if name in template.params:
                i = template.params.index(name)
                hi[i] = min(hi[i], cap)
    return lo, hi


def residual_function(template: Any, sim: Any, y: np.ndarray, gain: int | None = None):
    """``r(x) = y_model(x) - y``; a vector the model cannot take gives a large residual.

    With ``gain`` (the index of K) ``x`` leaves K out and the residual is that of the best K
    for the rest (variable projection: K enters linearly, or additively in ln|G|)."""

    def fun(x: np.ndarray) -> np.ndarray:
        full = np.insert(x, gain, 1.0) if gain is not None else x
        try:
            r = sim.response(template.build(full))
        except FracctlError:
            return np.full(y.size, _PENALTY)
        if not np.all(np.isfinite(r)):
            return np.full(y.size, _PENALTY)
        return (best_gain(sim, r, y)[1] if gain is not None else r) - y

    return fun


def _projects(template: Any, lo: np.ndarray, hi: np.ndarray) -> int | None:
    k = template.gain_index
    if k is None or "K" in template.start or np.isfinite(lo[k]) or np.isfinite(hi[k]):
        return None
    return k


def jacobian(fun: Any, x: np.ndarray, f0: np.ndarray, lo: np.ndarray,
             hi: np.ndarray) -> np.ndarray:
    """Central-difference Jacobian of ``fun`` at ``x`` (one-sided at a bound)."""
    J = np.empty((f0.size, x.size))
    for j in range(x.size):
        step = 1e-5 * max(abs(x[j]), 1e-3)
        up, down = x.copy(), x.copy()
        up[j] = min(x[j] + step, hi[j])
        down[j] = max(x[j] - step, lo[j])
        fu = fun(up) if up[j] != x[j] else f0
        fd = fun(down) if down[j] != x[j] else f0
        J[:, j] = (fu - fd) / (up[j] - down[j])
    return J


def fit_template(template: Any, sim: Any, y: np.ndarray, features: dict[str, float], *,
                 base: np.ndarray | None = None, max_evaluations: int | None = None,
                 x0: np.ndarray | None = None) -> Fit:
    """Fit ``template`` to the output deviations ``y`` simulated by ``sim`` (module docstring).

    The static gain K of a built-in template is eliminated (variable projection), the solver
    sees the other parameters only; the Jacobian of the covariance is the full one, by
    central differences at the optimum. ``x0`` replaces the data-driven starts (the
    bootstrap restarts at the optimum)."""
    from scipy.optimize import least_squares

    from ._starts import starts

    lo, hi = _bounds(template, features)
    k = _projects(template, lo, hi)
    fun = residual_function(template, sim, y, k)
    points = [np.clip(x0, lo, hi)] if x0 is not None else \
        starts(template, sim, y, features, lo, hi, base=base)
    budget = DEFAULT_MAX_EVALUATIONS if max_evaluations is None else \
        integer("max_evaluations", max_evaluations, 1)
    keep = np.arange(lo.size) != (k if k is not None else -1)
    best, nfev = None, 0
    for p in points:
        p = _interior(p, lo, hi)[keep]
        res = least_squares(fun, p, bounds=(lo[keep], hi[keep]), method="trf",
                            x_scale="jac", max_nfev=budget)
        nfev += int(res.nfev) + int(res.njev or 0) * int(keep.sum())
        if best is None or res.cost < best.cost:
            best = res
    assert best is not None  # starts() gives at least one point; x0 gives one
    x = best.x
    if k is not None:
        x = np.insert(x, k, 1.0)
        x[k] = best_gain(sim, sim.response(template.build(x)), y)[0]
    full = residual_function(template, sim, y)
    f0 = full(x)
    J = jacobian(full, x, f0, lo, hi)
    x, perm = template.canonical(x)
    return Fit(x, f0, J[:, perm], bool(best.status > 0), nfev + 2 * x.size, str(best.message),
               len(points))


def _interior(x: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """``x`` moved strictly inside finite bounds (trf starts from an interior point)."""
    x = np.asarray(x, float).copy()
    width = np.where(np.isfinite(hi - lo), hi - lo, np.maximum(np.abs(x), 1.0))
    return np.clip(x, lo + 1e-10 * width, hi - 1e-10 * width)
