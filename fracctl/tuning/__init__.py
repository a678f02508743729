"""Parameter tuning under stability gates: the engine behind :func:`fracctl.tune`.

Modules, each with one job::

    space.py      Parameter, SearchSpace: names, bounds, log/linear/grid scales, validation
    objective.py  Objective, Constraint: the metric to minimise, the constraints, tiered cost
    history.py    History: JSON lines written as the search goes; resume; torn-line recovery
    search.py     Problem, run_search: seeded Sobol' design + CMA-ES, gates before evaluation
    evaluate.py   BatchEvaluator: candidates -> the plant's evaluator on fracctl.execution
    result.py     TuningResult and the paper-vs-tuned table
    core.py       tune(): the whole run, its evidence and its files

Data flow of one candidate (the plant is any :class:`fracctl.plants.Plant`)::

    u in [0,1]^n --space--> rounded values --plant.gates()--> margins >= delta ?
        no  -> rejected (cost 1e5 + shortfall), never evaluated
        yes -> BatchEvaluator (plant.evaluator(), metrics only) -> Objective.score -> cost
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
