"""Monte-Carlo robustness studies over plant-parameter uncertainty: :func:`fracctl.robust`.

Usage::

    import fracctl
    res = fracctl.robust("paper-sim2", uncertainty=10, samples=200, seed=1)
    res.fractions            # {"diverged": ..., "saturated": ..., "chattering": ..., "failed": ...}
    res.metrics["itae"]      # mean, quantiles, worst case and the parameters that produced it

What a study of the paper's design shows (tests/test_robust_sim.py): the chatter of
paper-notes section 5 appears for every plant whose armature resistance falls below the
controller's fixed estimate R_hat = 0.9 R_nominal; in the sampled loop (zero-order hold,
h = 2e-4 s) the boundary sits slightly above the continuous-time one, near R = 1.04 R_hat, and a
joint that chatters drags the other one with it.  With the paper's "10 %" spread (R uniform in
[0.9, 1.1] R_nominal per joint) about a third of the plants fall below it: 45 of 120 sampled
paper-sim2 plants chattered (seed 5, 1 s horizon), the same with R alone or every parameter
uncertain, against 1 - (1 - 0.18)^2 = 0.33 expected from the boundary.

Which parameters vary and how is :class:`fracctl.uncertainty.Uncertainty` (also what a
scenario's ``[uncertainty]`` table holds).  Modules, one job each::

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

from ..uncertainty import ParameterUncertainty, Uncertainty
from .aggregate import summarize
from .evaluators import Batch, CallableEvaluator, run_batch
from .executors import DaskExecutor, Executor, LocalExecutor, SerialExecutor, make_executor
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
