"""Parameter tuning under stability gates: the engine behind :func:`fracctl.tune`.

The modules and what each does: ``docs/methods-tuning.md``.
Settings: ``tune(plant, space, objective, search=Search(...), gates=Gates(...),
robust=RobustSet(...), certification=Certification(...), executor=..., out=..., resume=...)``
(:mod:`fracctl.tuning.settings`). Data flow of one candidate (the plant is any
:class:`fracctl.problem.Plant`; a plant with a robust design, ``plant.robust()``, such as the
paper's robot, gets it unless ``RobustSet(nominal=True)``)::

    u in [0,1]^n --space--> rounded values --plant.gates()--> margins >= delta ?     (nominal)
                                           --plant.robust().robust_gate()--> the design
                                             check on the nominal plant and the box's
                                             worst plants ?                          (robust)
        no  -> rejected (cost 1e5 + shortfall), never evaluated
        yes -> BatchEvaluator (plant.evaluator(), metrics only)                     (nominal)
               PlantEvaluator (nominal + worst + sampled plants; risk of the metric,
               worst of every constraint metric)                                    (robust)
            -> Objective.score -> cost
    every record -> History (JSONL) ; costs -> CMA-ES tell ; best feasible -> TuningResult
    -> certify (fresh samples, another seed) -> tuning.json["certification"]
"""

from __future__ import annotations

from ..problem._objective import Constraint, Objective, default_objective
from ..problem._space import DEFAULT_PARAMETERS, Parameter, SearchSpace, as_space, default_space
from .core import DEFAULT_BUDGET, DEFAULT_DELTA, DEFAULT_ROBUST_BUDGET, DEFAULT_SCENARIO, tune
from .plant_eval import PLANT_SETS, RISK_MEASURES
from .result import TuningResult
from .settings import Certification, Gates, RobustSet, Search

__all__ = [
    "tune",
    "TuningResult",
    "Search",
    "Gates",
    "RobustSet",
    "Certification",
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
