"""Gain tuning under the stability constraint: the engine behind :func:`fracctl.tune`.

Modules, each with one job::

    space.py      Parameter, SearchSpace: names, bounds, log/linear/grid scales, validation
    objective.py  Objective, Constraint: the metric to minimise, the constraints, tiered cost
    history.py    History: JSON lines written as the search goes; resume; torn-line recovery
    search.py     Problem, run_search: seeded CMA-ES with the stability gate before simulation
    problem.py    the scenario's problem: tunable gains, StabilityTests (paper eq (33) and the
                  true per-joint loop of notes section 4)
    evaluate.py   BatchEvaluator: candidates -> compiled simulator, in worker processes
    result.py     TuningResult and the paper-vs-tuned table
    core.py       tune(): the whole run, its evidence and its files

Data flow of one candidate::

    u in [0,1]^n --space--> rounded gains --StabilityTests--> margins >= delta ?
        no  -> rejected (cost 1e5 + shortfall), never simulated
        yes -> BatchEvaluator (compiled loop, metrics only) -> Objective.score -> cost
    every record -> History (JSONL) ; costs -> CMA-ES tell ; best feasible -> TuningResult
"""

from __future__ import annotations

from .core import DEFAULT_BUDGET, DEFAULT_DELTA, DEFAULT_SCENARIO, tune
from .objective import Constraint, Objective, default_objective
from .result import TuningResult
from .space import DEFAULT_PARAMETERS, Parameter, SearchSpace, as_space, default_space

__all__ = [
    "tune",
    "TuningResult",
    "SearchSpace",
    "Parameter",
    "Objective",
    "Constraint",
    "as_space",
    "default_space",
    "default_objective",
    "DEFAULT_PARAMETERS",
    "DEFAULT_BUDGET",
    "DEFAULT_DELTA",
    "DEFAULT_SCENARIO",
]
