"""Monte-Carlo robustness studies over plant-parameter uncertainty (issue 6).

Modules, one job each::

    uncertainty.py    Uncertainty / ParameterUncertainty: which parameters vary and how (TOML)
    sampling.py       sample i's parameters from (seed, i) alone: executor-independent
    evaluators.py     Batch, run_batch: the task every executor runs; per-process build cache
    models.py         Model protocol; FunctionModel (any picklable function of the parameters)
    scenario_model.py ScenarioModel: the paper's closed loop on the compiled simulator
    executors.py      SerialExecutor, LocalExecutor (processes), DaskExecutor (Dask distributed)
    aggregate.py      statistics: mean, quantiles, worst case and its parameters, fractions
    study.py          robust() -> RobustResult, streaming to DIR, resume
    report.py         histograms, box plots, sensitivity, worst-case trajectories, summary.md

Data flow::

    (scenario, uncertainty, seed) -> sample_parameters(i) for i in todo -> batches
        -> executor.run (run_batch on workers, spec built once per worker)
        -> samples.jsonl (as results arrive) -> summarize -> robust.json, figures, summary.md
"""

from __future__ import annotations

from .aggregate import summarize
from .evaluators import Batch, CallableEvaluator, run_batch
from .executors import DaskExecutor, Executor, LocalExecutor, SerialExecutor, make_executor
from .models import FunctionModel
from .sampling import sample_parameters
from .study import RobustResult, robust
from .uncertainty import ParameterUncertainty, Uncertainty

__all__ = [
    "robust",
    "RobustResult",
    "Uncertainty",
    "ParameterUncertainty",
    "sample_parameters",
    "summarize",
    "Batch",
    "CallableEvaluator",
    "run_batch",
    "FunctionModel",
    "Executor",
    "SerialExecutor",
    "LocalExecutor",
    "DaskExecutor",
    "make_executor",
]
