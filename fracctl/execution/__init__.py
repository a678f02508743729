"""Where batches of evaluations run: one execution layer for ``tune`` and ``robust``.

Every executor runs the same task, :func:`run_batch` (:mod:`fracctl.execution.tasks`), on
batches of many evaluations, ships the evaluator spec (and with it the compiled simulator) once
per worker, yields each batch's records as soon as it finishes, and accounts for every
evaluation: a batch whose worker is lost is resubmitted up to ``max_attempts`` times and then
reported as failed, never dropped::

    tasks.py   Batch, EvaluatorSpec, run_batch, outcomes; the per-process build cache
    base.py    Executor (open(spec) / run(batches) / close()), default_workers
    local.py   SerialExecutor (this process), LocalExecutor (processes, retries, SIGINT-safe)
    dask.py    DaskExecutor (LocalCluster or tcp://HOST:PORT)
"""

from __future__ import annotations

from ..errors import ConfigError
from .base import Executor, check_workers, default_workers
from .dask import DaskExecutor, check_address
from .local import START_METHODS, LocalExecutor, SerialExecutor
from .tasks import (
    Batch,
    CallableEvaluator,
    EvaluatorSpec,
    build_cached,
    outcome_failed,
    outcome_ok,
    run_batch,
)

__all__ = [
    "Executor",
    "SerialExecutor",
    "LocalExecutor",
    "DaskExecutor",
    "make_executor",
    "default_workers",
    "check_workers",
    "check_address",
    "START_METHODS",
    "Batch",
    "EvaluatorSpec",
    "CallableEvaluator",
    "run_batch",
    "build_cached",
    "outcome_ok",
    "outcome_failed",
]


def make_executor(executor: object = None, *, workers: int | None = None) -> Executor:
    """An executor from a name: ``None``/``"local"`` (process pool), ``"serial"``,
    ``"dask"`` or ``"dask:local"`` (Dask LocalCluster), ``"tcp://HOST:PORT"`` (existing Dask
    scheduler), or an :class:`Executor` instance (returned as is)."""
    if isinstance(executor, Executor):
        return executor
    if executor is None or executor == "local":
        return LocalExecutor(workers)
    if executor == "serial":
        return SerialExecutor()
    if executor in ("dask", "dask:local"):
        return DaskExecutor("local", workers=workers)
    if isinstance(executor, str) and executor.startswith(("tcp://", "tls://")):
        return DaskExecutor(executor, workers=workers)
    raise ConfigError(
        "executor must be 'local', 'serial', 'dask', 'tcp://HOST:PORT' or an Executor; "
        f"got {executor!r}"
    )
