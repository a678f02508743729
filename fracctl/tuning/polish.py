"""Local polish of the tuner's best candidates: projected quasi-Newton steps in the unit cube.

:func:`polish` improves one feasible record by BFGS steps on ``f(u) = log J(u)`` (J the
objective's value, u the candidate in the search space's unit cube) with an Armijo
backtracking line search; a coordinate on a face of the cube whose gradient points outwards is
held there (active set), so that a design whose gains sit on their bounds is polished in the
remaining ones. A trial point that is rejected by a gate, infeasible or not better is a failed
step: the step is shortened, and after repeated failures the Hessian estimate is reset once
before the polish stops. The gradient is the evaluator's own when its metrics carry one
(``metrics["gradients"][metric][parameter]``, e.g. the exact convolution-quadrature gradient
of an FO loop, :mod:`fracctl.lti._gradient`), else forward differences evaluated in one
batch (so that the workers run them in parallel). Every trial goes through the search's engine:
the history answers repeats, the budget counts every new candidate, and the steps depend on
the results only, so a seed fixes the polish whatever the worker count.

:func:`distinct_starts` picks the starting records of a multi-start: the best feasible ones,
each at least a distance apart in the unit cube from the others and from the points earlier
polishes ended at (so that restarts explore separate parts of the stability region).

Details: ``docs/methods-tuning.md``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["PolishResult", "polish", "distinct_starts", "unit_gradient", "FD_STEP"]

#: Forward-difference step in the unit cube when the evaluator gives no gradient.
FD_STEP = 0.01
#: Largest first step (infinity norm in the unit cube) of a polish.
FIRST_STEP = 0.05
#: First-order decrease of log J the first step of a polish aims at (0.2: J down by ~18 %).
FIRST_DECREASE = 0.2
#: Smallest step (infinity norm in the unit cube) before the polish stops.
MIN_STEP = 2e-5
#: Armijo constant and backtracking factor of the line search.
ARMIJO = 1e-4
BACKTRACK = 0.3
MAX_BACKTRACKS = 6
#: Extension factor of an accepted full step, and the most extensions of one step.
EXTEND = 3.0
MAX_EXTENDS = 4

#: evaluate(points of the unit cube) -> records (None beyond the budget); supplied by the engine
EvalFn = Callable[[Sequence[np.ndarray]], Sequence[Any]]


@dataclass(frozen=True)
class PolishResult:
    """The best record a polish reached, where it ended and why it stopped."""

    best: Any
    end: np.ndarray
    steps: int
    reason: str


def _value(rec: Any) -> float:
    """log J of a feasible record with J > 0, else inf (a failed trial)."""
    if rec is None or rec.status != "feasible" or rec.objective is None:
        return math.inf
    j = float(rec.objective)
    return math.log(j) if j > 0 and math.isfinite(j) else math.inf


def unit_gradient(rec: Any, space: Any, metric: str) -> np.ndarray | None:
    """The gradient of ``log metric`` in the unit cube from a record's own gradient
    (``metrics["gradients"][metric]``), by the chain rule of each parameter's map; None when
    the record carries none for every parameter of the space."""
    grads = (rec.metrics or {}).get("gradients") if rec is not None else None
    grad = (grads or {}).get(metric) if isinstance(grads, dict) else None
    if not isinstance(grad, dict) or rec.objective is None or not float(rec.objective) > 0:
        return None
    out = []
    for p in space.parameters:
        if p.name not in grad:
            return None
        v = float(rec.params[p.name])
        dv = v * (math.log(p.hi) - math.log(p.lo)) if p.scale == "log" else p.hi - p.lo
        out.append(float(grad[p.name]) * dv)
    g = np.array(out) / float(rec.objective)
    return g if np.all(np.isfinite(g)) else None


def _fd_gradient(evaluate: EvalFn, x: np.ndarray, fx: float) -> np.ndarray | None:
    """Forward differences of log J at ``x`` (backward at the upper face), in one batch;
    a coordinate whose trial fails gets 0. None when the budget ran out."""
    n = x.size
    steps = np.where(x + FD_STEP <= 1.0, FD_STEP, -FD_STEP)
    points = [np.clip(x + steps[i] * np.eye(n)[i], 0.0, 1.0) for i in range(n)]
    recs = evaluate(points)
    if any(r is None for r in recs):
        return None
    g = np.zeros(n)
    for i, rec in enumerate(recs):
        f = _value(rec)
        if math.isfinite(f):
            g[i] = (f - fx) / steps[i]
    return g


def _free(x: np.ndarray, g: np.ndarray) -> np.ndarray:
    """Coordinates not held on a face of the cube by a gradient pointing outwards."""
    return ~(((x <= 0.0) & (g > 0)) | ((x >= 1.0) & (g < 0)))


class _Polisher:
    """State of one polish: the point, log J, its gradient and the inverse Hessian estimate."""

    def __init__(self, evaluate: EvalFn, encode: Callable[[Any], np.ndarray], space: Any,
                 metric: str) -> None:
        self.evaluate, self.encode = evaluate, encode
        self.space, self.metric = space, metric

    def gradient(self, rec: Any, x: np.ndarray, fx: float) -> np.ndarray | None:
        g = unit_gradient(rec, self.space, self.metric)
        return g if g is not None else _fd_gradient(self.evaluate, x, fx)

    def line_search(self, x: np.ndarray, fx: float, g: np.ndarray, d: np.ndarray,
                    extend: bool) -> tuple[Any, np.ndarray, float] | None | str:
        """(record, point, log J) of an accepted step; "failed" when none is; None when the
        budget ran out. With ``extend`` (a step of the scaled identity, whose length is a
        guess) the full step, when accepted, is extended (x EXTEND, at most MAX_EXTENDS
        times) while that keeps improving, so that a polish crosses a plateau."""
        a = 1.0
        for k in range(MAX_BACKTRACKS + 1):
            found = self._trial(x, fx, g, a * d)
            if found is None or found == "tiny":
                return None if found is None else "failed"
            if isinstance(found, tuple):  # not "worse": an accepted step
                return found if k or not extend else self._extend(x, fx, g, d, found)
            a *= BACKTRACK
        return "failed"

    def _trial(self, x: np.ndarray, fx: float, g: np.ndarray,
               step: np.ndarray) -> tuple[Any, np.ndarray, float] | None | str:
        trial = np.clip(x + step, 0.0, 1.0)
        if np.max(np.abs(trial - x)) < MIN_STEP:
            return "tiny"
        rec = self.evaluate([trial])[0]
        if rec is None:
            return None
        xr = self.encode(rec.params)
        f = _value(rec)
        if math.isfinite(f) and f <= fx + ARMIJO * float(g @ (xr - x)) and f < fx:
            return rec, xr, f
        return "worse"

    def _extend(self, x: np.ndarray, fx: float, g: np.ndarray, d: np.ndarray,
                found: tuple[Any, np.ndarray, float]) -> tuple[Any, np.ndarray, float]:
        a = 1.0
        for _ in range(MAX_EXTENDS):
            a *= EXTEND
            if np.array_equal(np.clip(x + a * d, 0.0, 1.0), found[1]):
                break  # stopped by the faces of the cube
            longer = self._trial(x, fx, g, a * d)
            if not isinstance(longer, tuple) or longer[2] >= found[2]:
                break
            found = longer
        return found


def _face_probes(evaluate: EvalFn, x: np.ndarray, fx: float,
                 g: np.ndarray) -> tuple[Any, float] | None:
    """The best of the points ``x`` with one coordinate moved to the face of the cube its
    gradient descends to (one batch), when it improves on log J = ``fx``; else None."""
    idx = [i for i in range(x.size) if g[i] and not (x[i] == (0.0 if g[i] > 0 else 1.0))]
    if not idx:
        return None
    points = []
    for i in idx:
        p = x.copy()
        p[i] = 0.0 if g[i] > 0 else 1.0
        points.append(p)
    recs = [r for r in evaluate(points) if r is not None]
    best = min(recs, key=_value, default=None)
    return (best, _value(best)) if best is not None and _value(best) < fx else None


def polish(start: Any, evaluate: EvalFn, encode: Callable[[Any], np.ndarray], space: Any,
           metric: str, max_steps: int, probes: int = 2) -> PolishResult:
    """Polish the feasible record ``start`` by at most ``max_steps`` accepted steps (module
    docstring); ``evaluate`` answers unit-cube points with records (None beyond the budget).

    Where the steps stop (no descent, or stationary), the points with one coordinate moved
    to the face of the cube its gradient descends to are tried (one batch; at most ``probes``
    times): a log-scaled gain far below its useful range has a gradient too small for a step
    to notice (a plateau), however much raising it helps; the polish goes on from the best
    such point when it is better."""
    res = _polish(start, evaluate, encode, space, metric, max_steps)
    for _ in range(probes):
        if res.reason not in ("no descent", "stationary"):
            break
        pol = _Polisher(evaluate, encode, space, metric)
        fx = _value(res.best)
        g = pol.gradient(res.best, res.end, fx)
        found = None if g is None else _face_probes(evaluate, res.end, fx, g)
        if found is None:
            break
        res = _polish(found[0], evaluate, encode, space, metric, max_steps - res.steps)
    return res


def _polish(start: Any, evaluate: EvalFn, encode: Callable[[Any], np.ndarray], space: Any,
            metric: str, max_steps: int) -> PolishResult:
    """The quasi-Newton steps of :func:`polish`."""
    pol = _Polisher(evaluate, encode, space, metric)
    best, x, fx = start, encode(start.params), _value(start)
    if not math.isfinite(fx):
        return PolishResult(start, x, 0, "not feasible")
    g = pol.gradient(best, x, fx)
    if g is None:
        return PolishResult(best, x, 0, "budget")
    n = x.size
    H = np.eye(n)
    fresh = True
    for step in range(max_steps):
        free = _free(x, g)
        if not np.any(free) or not np.any(g[free]):
            return PolishResult(best, x, step, "stationary")
        d = np.zeros(n)
        d[free] = -H[np.ix_(free, free)] @ g[free]
        if fresh:  # a scaled identity: the first step moves FIRST_STEP at most, and as far
            # as a first-order decrease of log J by FIRST_DECREASE
            d *= min(FIRST_STEP / max(np.max(np.abs(d)), 1e-300),
                     FIRST_DECREASE / max(float(g[free] @ g[free]), 1e-300))
        if g @ d >= 0:  # not a descent direction: back to the gradient
            d = np.where(free, -g, 0.0) * FIRST_STEP / max(np.max(np.abs(g[free])), 1e-300)
        found = pol.line_search(x, fx, g, d, extend=fresh)
        if found is None:
            return PolishResult(best, x, step, "budget")
        if isinstance(found, str):  # "failed", the one string line_search returns
            if fresh:
                return PolishResult(best, x, step, "no descent")
            H, fresh = np.eye(n), True
            continue
        rec, xn, fn = found
        gn = pol.gradient(rec, xn, fn)
        if gn is None:
            return PolishResult(rec, xn, step + 1, "budget")
        s, yv = xn - x, gn - g
        if fresh and float(s @ yv) > 1e-12:  # scale the identity by the observed curvature
            H = np.eye(n) * float(s @ yv) / float(yv @ yv)
        if float(s @ yv) > 1e-12:
            rho = 1.0 / float(s @ yv)
            V = np.eye(n) - rho * np.outer(s, yv)
            H = V @ H @ V.T + rho * np.outer(s, s)
        fresh = False
        best, x, fx, g = rec, xn, fn, gn
    return PolishResult(best, x, max_steps, "steps")


def distinct_starts(records: Sequence[Any], encode: Callable[[Any], np.ndarray],
                    avoid: Sequence[np.ndarray], radius: float, count: int) -> list[Any]:
    """Up to ``count`` feasible records, best first, each at least ``radius`` (Euclidean, in
    the unit cube divided by sqrt(dim)) from the others and from the points of ``avoid``."""
    pool = sorted((r for r in records if r.status == "feasible"), key=lambda r: r.cost)
    chosen: list[Any] = []
    taken = [np.asarray(a, dtype=float) for a in avoid]
    for rec in pool:
        if len(chosen) >= count:
            break
        u = encode(rec.params)
        scale = math.sqrt(u.size)
        if all(np.linalg.norm(u - a) / scale >= radius for a in taken):
            chosen.append(rec)
            taken.append(u)
    return chosen
