"""Monte-Carlo robustness studies over plant-parameter uncertainty: :func:`fracctl.robust`.

Usage::

    res = fracctl.robust("paper-sim2", uncertainty=10, samples=200, seed=1)
    res.fractions            # {"diverged": ..., "saturated": ..., "chattering": ..., "failed": ...}
    res.metrics["itae"]      # mean, quantiles, worst case and the parameters that produced it

Which parameters vary and how is :class:`fracctl.uncertainty.Uncertainty`; where the samples
run is :mod:`fracctl.execution`. Modules: ``sampling.py`` (sample i from (seed, i) alone),
``models.py`` (the Model protocol, FunctionModel), ``scenario_model.py`` (the paper's closed
loop), ``aggregate.py`` (statistics), ``study.py`` (robust() -> RobustResult, streaming to DIR,
resume), ``report.py`` (figures and summary.md). What studies of the paper's design show is in
notebook 06 and ``docs/paper-notes.md §5``.
"""

from __future__ import annotations

from ..execution import (
    Batch,
    CallableEvaluator,
    DaskExecutor,
    Executor,
    LocalExecutor,
    SerialExecutor,
    make_executor,
    run_batch,
)
from ..problem._uncertainty import ParameterUncertainty, Uncertainty
from .aggregate import summarize
from .models import FunctionModel
from .sampling import sample_parameters
from .study import RobustResult, robust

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
