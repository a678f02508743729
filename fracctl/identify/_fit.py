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

from ..errors import FracctlError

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


def residual_function(template: Any, sim: Any, y: np.ndarray):
    """``r(x) = y_model(x) - y``; a vector the model cannot take gives a large residual."""

    def fun(x: np.ndarray) -> np.ndarray:
        try:
            r = sim.response(template.build(x)) - y
        except FracctlError:
            return np.full(y.size, _PENALTY)
        return r if np.all(np.isfinite(r)) else np.full(y.size, _PENALTY)

    return fun


def fit_template(template: Any, sim: Any, y: np.ndarray, features: dict[str, float], *,
                 base: np.ndarray | None = None, max_evaluations: int | None = None,
                 x0: np.ndarray | None = None) -> Fit:
    """Fit ``template`` to the output deviations ``y`` simulated by ``sim`` (module docstring).

    ``x0`` replaces the data-driven starts (the bootstrap restarts at the optimum)."""
    from scipy.optimize import least_squares

    from ._starts import starts

    lo, hi = _bounds(template, features)
    fun = residual_function(template, sim, y)
    points = [np.clip(x0, lo, hi)] if x0 is not None else \
        starts(template, sim, y, features, lo, hi, base=base)
    budget = DEFAULT_MAX_EVALUATIONS if max_evaluations is None else int(max_evaluations)
    best, nfev = None, 0
    for p in points:
        p = _interior(p, lo, hi)
        res = least_squares(fun, p, bounds=(lo, hi), method="trf", x_scale="jac",
                            max_nfev=budget, ftol=1e-10, xtol=1e-10, gtol=1e-10)
        nfev += int(res.nfev)
        if best is None or res.cost < best.cost:
            best = res
    x, perm = template.canonical(best.x)
    return Fit(x, best.fun, best.jac[:, perm], bool(best.status > 0), nfev, str(best.message),
               len(points))


def _interior(x: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """``x`` moved strictly inside finite bounds (trf starts from an interior point)."""
    x = np.asarray(x, float).copy()
    width = np.where(np.isfinite(hi - lo), hi - lo, np.maximum(np.abs(x), 1.0))
    return np.clip(x, lo + 1e-10 * width, hi - 1e-10 * width)
