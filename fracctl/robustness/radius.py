"""The robustness radius of a design: the largest uniform +-% uncertainty it survives.

:func:`robustness_radius` answers "how far does this design's robustness reach?" for the
parameters of the scenario's own ``[uncertainty]`` table, every one made uniform +-p %
(:meth:`fracctl.uncertainty.Uncertainty.uniform`, the table's saturation and chatter
thresholds kept).  A level p *passes* when ``samples`` fresh plants drawn at p (a seed of its
own per level, never the search's or the certification's plants) give no chattering,
saturated or diverged plant (the flags of :func:`fracctl.robust`).  A plant the scenario
cannot run at all (``failed``: e.g. a path that leaves the workspace of shortened links) is
*infeasible*: it is counted, reported and excluded, as ``fracctl robust`` does, and a level
with no feasible plant is neither passed nor failed (``status: "infeasible"``).

The search (a bracket, then bisection):

1. start at ``start`` (default the scenario's own percent); while the level passes, multiply
   it by 2 (up to ``hi``); while it fails, divide it by 2 (down to ``lo``);
2. bisect between the largest passing and the smallest failing level until they are
   ``tol`` percentage points apart.

``radius`` is the largest passing level.  Confidence: 0 failures among n feasible plants
bound the failure rate at that level, with confidence 1 - alpha, by
``1 - alpha**(1/n)`` (the exact binomial bound; 100 plants: 2.95 % at 95 %).  Monte-Carlo
levels need not be monotone (a fresh draw at a lower level may find a failure a higher level
missed); the search reports every level it ran, so the reader sees it.  Details:
``docs/methods-robust-tuning.md`` ("Robustness radius").
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._support import validate as v
from ..errors import ConfigError

__all__ = ["RadiusResult", "robustness_radius", "failure_bound", "uniform_like",
           "DEFAULT_RADIUS_SAMPLES", "DEFAULT_RADIUS_TOL", "DEFAULT_RADIUS_MAX", "CONFIDENCE"]

#: Fresh plants per level.
DEFAULT_RADIUS_SAMPLES = 100
#: Bisection stops when the passing and failing levels are this close [percentage points].
DEFAULT_RADIUS_TOL = 1.0
#: Largest level tried [%].
DEFAULT_RADIUS_MAX = 64.0
#: Confidence of the failure-rate bound.
CONFIDENCE = 0.95
_LO = 0.25  # smallest level tried [%]
_SEED_BASE = 2_000_029  # level seeds: never the search's (seed) or certification's (+1000003)


def failure_bound(n: int, confidence: float = CONFIDENCE) -> float:
    """Upper bound on the failure rate after 0 failures in ``n`` samples: ``1 - (1 -
    confidence)**(1/n)`` (nan for n = 0)."""
    if n <= 0:
        return math.nan
    return 1.0 - (1.0 - confidence) ** (1.0 / n)


def uniform_like(uncertainty: Any, percent: float) -> Any:
    """The parameters of ``uncertainty``, every one uniform +-``percent`` %, its flag
    thresholds kept."""
    from ..problem._uncertainty import Uncertainty

    return Uncertainty.uniform(percent, uncertainty.names,
                               saturation_threshold=uncertainty.saturation_threshold,
                               chatter_threshold=uncertainty.chatter_threshold)


@dataclass(frozen=True)
class RadiusResult:
    """What :func:`robustness_radius` found.

    Attributes
    ----------
    percent : float
        The radius: the largest level that passed (0.0 when none did down to the smallest
        level tried; nan when no level had a feasible plant).
    failing : float or None
        The smallest level that failed (None: none failed up to ``hi``).
    samples, seed, confidence : the search's settings
    failure_bound : float
        Upper bound on the failure rate at ``percent`` (:func:`failure_bound` of its feasible
        plants; nan when the radius is 0).
    levels : list of dict
        Every level run, in order: ``percent``, ``status`` (pass / fail / infeasible),
        ``feasible``, ``infeasible``, ``chattering``, ``saturated``, ``diverged``, ``seed``.
    """

    percent: float
    failing: float | None
    samples: int
    seed: int
    confidence: float
    failure_bound: float
    levels: list = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form (``robust --radius --json``: key ``radius``)."""
        return {"percent": self.percent, "failing": self.failing, "samples": self.samples,
                "seed": self.seed, "confidence": self.confidence,
                "failure_bound": self.failure_bound, "levels": list(self.levels),
                "method": "bracket x2 / /2 from the start level, then bisection; a level "
                          "passes with no chattering, saturated or diverged plant among its "
                          "feasible fresh samples"}

    def table(self) -> str:
        """The levels run and the radius, as plain text."""
        lines = [f"{'level [%]':>9}  {'result':>10}  {'feasible':>8}  {'infeasible':>10}  "
                 f"{'chatter':>7}  {'saturated':>9}  {'diverged':>8}"]
        for lv in sorted(self.levels, key=lambda d: d["percent"]):
            lines.append(f"{lv['percent']:>9.3g}  {lv['status']:>10}  {lv['feasible']:>8}  "
                         f"{lv['infeasible']:>10}  {lv['chattering']:>7}  "
                         f"{lv['saturated']:>9}  {lv['diverged']:>8}")
        bound = (f"; failure rate < {self.failure_bound:.3g} at {self.confidence:.0%} "
                 "confidence there" if math.isfinite(self.failure_bound) else "")
        fail = f", smallest failing level {self.failing:.3g} %" if self.failing else ""
        lines.append(f"robustness radius: +-{self.percent:.3g} % uniform on every parameter of "
                     f"the table ({self.samples} fresh plants per level{fail}){bound}")
        return "\n".join(lines)


def _level_seed(seed: int, percent: float) -> int:
    return int(np.random.SeedSequence([seed, _SEED_BASE, round(percent * 1000)])
               .generate_state(1)[0])


def _level(run: Callable[[Any, int], Any], uncertainty: Any, percent: float, samples: int,
           seed: int) -> dict[str, Any]:
    """Run one level; its counts and status."""
    s = _level_seed(seed, percent)
    res = run(uniform_like(uncertainty, percent), s)
    c = res.summary["counts"]
    feasible = int(c["completed"])
    bad = int(c["chattering"]) + int(c["saturated"]) + int(c["diverged"])
    status = "infeasible" if feasible == 0 else ("pass" if bad == 0 else "fail")
    return {"percent": float(percent), "status": status, "feasible": feasible,
            "infeasible": int(c["failed"]), "chattering": int(c["chattering"]),
            "saturated": int(c["saturated"]), "diverged": int(c["diverged"]), "seed": s}


def robustness_radius(scenario: Any, *, samples: int = DEFAULT_RADIUS_SAMPLES, seed: int = 0,
                      start: float | None = None, tol: float = DEFAULT_RADIUS_TOL,
                      hi: float = DEFAULT_RADIUS_MAX, executor: Any = None,
                      workers: int | None = None, progress: bool | None = False,
                      confidence: float = CONFIDENCE) -> RadiusResult:
    """The robustness radius of ``scenario``'s design (module docstring).

    Parameters
    ----------
    scenario : Scenario, str or path
        The design (its controller) and the uncertain parameters (its ``[uncertainty]``
        table names them).
    samples : int
        Fresh plants per level (default 100).
    seed : int
        Seed of the levels' samples.
    start : float, optional
        First level [%] (default the table's largest percent, else 10).
    tol : float
        Bisection tolerance [percentage points] (default 1).
    hi : float
        Largest level tried [%] (default 64; < 100).
    executor, workers, progress
        As in :func:`fracctl.robust`.
    confidence : float
        Confidence of the failure-rate bound (default 0.95).
    """
    from ..problem._registry import as_plant
    from .study import robust

    scen = as_plant(scenario)
    samples = v.integer("samples", samples, 1)
    seed = v.seed(seed)
    tol = v.positive("tol", tol)
    hi = v.in_range("hi", hi, _LO, 100.0, lo_closed=True)
    confidence = v.in_range("confidence", confidence, 0.0, 1.0)
    unc = scen.uncertainty
    if unc is None or not unc.names:
        raise ConfigError(f"scenario {scen.name!r} has an empty [uncertainty] table: no "
                          "parameters to widen")
    if start is None:
        pct = [p.percent for p in unc.parameters if p.distribution != "range"]
        start = max(pct) if pct and max(pct) > 0 else 10.0
    start = min(max(v.positive("start", start), _LO), hi)

    def run(u: Any, s: int) -> Any:
        return robust(scen, uncertainty=u, samples=samples, seed=s, executor=executor,
                      workers=workers, progress=progress, figures=False)

    levels: list[dict] = []
    passed, failed = _bracket(lambda p: _record(levels, _level(run, unc, p, samples, seed)),
                              start, hi)
    while passed is not None and failed is not None and failed - passed > tol:
        mid = 0.5 * (passed + failed)
        st = _record(levels, _level(run, unc, mid, samples, seed))
        if st == "pass":
            passed = mid
        elif st == "fail":
            failed = mid
        else:
            break  # no feasible plant between: the radius stays the last passing level
    if passed is None and all(lv["status"] == "infeasible" for lv in levels):
        radius, n = math.nan, 0
    else:
        radius = 0.0 if passed is None else passed
        n = next((lv["feasible"] for lv in levels if lv["percent"] == radius), 0)
    return RadiusResult(percent=radius, failing=failed, samples=samples, seed=seed,
                        confidence=confidence, failure_bound=failure_bound(n, confidence),
                        levels=levels)


def _record(levels: list[dict], level: dict) -> str:
    levels.append(level)
    return level["status"]


def _bracket(test: Callable[[float], str], start: float, hi: float
             ) -> tuple[float | None, float | None]:
    """(largest passing, smallest failing) level of the x2 / /2 walk from ``start``."""
    p = start
    st = test(p)
    if st == "pass":
        passed = p
        while passed < hi:
            p = min(2.0 * passed, hi)
            st = test(p)
            if st != "pass":
                return passed, (p if st == "fail" else None)
            passed = p
        return passed, None
    failed = p if st == "fail" else None
    while p > _LO:
        p = max(0.5 * p, _LO)
        st = test(p)
        if st == "pass":
            return p, failed
        if st == "fail":
            failed = p
    return None, failed
