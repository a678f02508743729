"""Parameter tuning under stability gates: the engine behind :func:`fracctl.tune`.

Modules, each with one job::

    space.py      Parameter, SearchSpace: names, bounds, log/linear/grid scales, validation
    objective.py  Objective, Constraint: the metric to minimise, the constraints, tiered cost
    history.py    History: JSON lines written as the search goes; resume; torn-line recovery
    search.py     Problem, run_search: seeded Sobol' design + CMA-ES, gates before evaluation
    evaluate.py   BatchEvaluator: candidates -> the plant's evaluator on fracctl.execution
    plant_eval.py PlantEvaluator: candidate x plant evaluations (robust design); risk measures
    robust_setup.py  the robust problem (gate + plant set), bound warnings, binding constraint
    certify.py    certify(): a fresh Monte-Carlo of tuned vs starting design (fracctl robust)
    result.py     TuningResult and the paper-vs-tuned table
    core.py       tune(): the whole run, its evidence and its files

Data flow of one candidate (the plant is any :class:`fracctl.plants.Plant`; a plant with a
robust gate, such as the paper's robot, gets the robust design unless ``nominal=True``)::

    u in [0,1]^n --space--> rounded values --plant.gates()--> margins >= delta ?     (nominal)
                                           --plant.robust_gate()--> the design check on the
                                             nominal plant and the box's worst plants ? (robust)
        no  -> rejected (cost 1e5 + shortfall), never evaluated
        yes -> BatchEvaluator (plant.evaluator(), metrics only)                     (nominal)
               PlantEvaluator (nominal + worst + sampled plants; risk of the metric,
               worst of every constraint metric)                                    (robust)
            -> Objective.score -> cost
    every record -> History (JSONL) ; costs -> CMA-ES tell ; best feasible -> TuningResult
    -> certify (fresh samples, another seed) -> tuning.json["certification"]
"""

from __future__ import annotations

from .core import DEFAULT_BUDGET, DEFAULT_DELTA, DEFAULT_ROBUST_BUDGET, DEFAULT_SCENARIO, tune
from .objective import Constraint, Objective, default_objective
from .plant_eval import PLANT_SETS, RISK_MEASURES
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
    "DEFAULT_ROBUST_BUDGET",
    "RISK_MEASURES",
    "PLANT_SETS",
    "DEFAULT_DELTA",
    "DEFAULT_SCENARIO",
]
