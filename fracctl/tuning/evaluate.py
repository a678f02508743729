"""Batch evaluation of tuning candidates on the execution layer (:mod:`fracctl.execution`).

:class:`BatchEvaluator` turns a generation of candidates into metrics: the plant's evaluator
spec prepares them in this process (validation, and the compile of a binary first needed, so
that workers only load it from the disk cache), the candidates are cut into one contiguous
batch per worker slot, and the batches run on a :class:`~fracctl.execution.SerialExecutor`
(``workers=1``) or a :class:`~fracctl.execution.LocalExecutor` of forked processes (they
start with the binaries already loaded and need no ``__main__`` guard). A candidate's result
does not depend on the batch it ran in nor on the number of workers, so the tuner's history is
the same whatever ``workers`` is.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from typing import Any

from ..errors import ExecutorError, SimulationDiverged
from ..execution import Batch, EvaluatorSpec, Executor, LocalExecutor, SerialExecutor, check_workers
from ..problem._registry import as_plant

__all__ = ["BatchEvaluator", "chunks"]


def chunks(items: list[Any], k: int) -> list[list[Any]]:
    """``items`` cut into ``k`` contiguous chunks of nearly equal size (none empty)."""
    k = max(1, min(k, len(items)))
    size, extra = divmod(len(items), k)
    out, start = [], 0
    for j in range(k):
        stop = start + size + (1 if j < extra else 0)
        out.append(items[start:stop])
        start = stop
    return out


def _as_spec(target: Any) -> Any:
    """The evaluator spec of a plant (or what :func:`~fracctl.problem.as_plant` makes one
    of: a scenario, a name) or a spec itself."""
    if isinstance(target, EvaluatorSpec):
        return target
    return as_plant(target).evaluator()


def _result(record: Mapping[str, Any]) -> Any:
    """A worker's record as the tuner's result: the metrics, or an exception for a failure."""
    if record["status"] == "failed":
        return ExecutorError(record.get("error") or "the evaluation failed")
    metrics = dict(record["metrics"])
    if record["status"] == "diverged" and not metrics:
        return SimulationDiverged(record.get("error") or "diverged")
    return metrics


class BatchEvaluator:
    """``evaluator(candidates) -> [metrics dict | FracctlError]`` for one plant.

    Parameters
    ----------
    target : Plant, Scenario or evaluator spec
        What the candidates are applied to (:mod:`fracctl.plants`).
    workers : int, optional
        Worker processes (default: the usable cores); 1 runs everything in this process.

    Attributes
    ----------
    n_runs : int
        Evaluations run so far.
    compile_s, run_s : float
        Time spent preparing candidates (building/compiling/loading binaries) and running them.

    Call :meth:`close` (or use it as a context manager) to stop the worker processes.
    """

    def __init__(self, target: Any, *, workers: int | None = None) -> None:
        self.spec = _as_spec(target)
        self.workers = check_workers(workers)
        self.n_runs = 0
        self.compile_s = 0.0
        self.run_s = 0.0
        self._executor: Executor | None = None

    def _get_executor(self) -> Executor:
        if self._executor is None:
            ex: Executor = (SerialExecutor() if self.workers == 1
                            else LocalExecutor(self.workers, start_method="fork"))
            self._executor = ex.open(self.spec)
        return self._executor

    def close(self) -> None:
        """Stop the worker processes (queued work is cancelled)."""
        if self._executor is not None:
            self._executor.close()
            self._executor = None

    def __enter__(self) -> BatchEvaluator:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __call__(self, candidates: Sequence[Mapping[str, float]]) -> list[Any]:
        out: list[Any] = [None] * len(candidates)
        t0 = time.perf_counter()
        prepare = getattr(self.spec, "prepare", None)
        errors = prepare(candidates) if prepare is not None else [None] * len(candidates)
        self.compile_s += time.perf_counter() - t0
        todo = []
        for i, (cand, err) in enumerate(zip(candidates, errors, strict=True)):
            if err is None:
                todo.append((i, dict(cand)))
            else:
                out[i] = err
        if not todo:
            return out
        t0 = time.perf_counter()
        slots = 1 if len(todo) == 1 else self.workers
        batches = [Batch(j, tuple(i for i, _ in part), tuple(c for _, c in part))
                   for j, part in enumerate(chunks(todo, slots))]
        executor = self._get_executor() if slots > 1 else SerialExecutor().open(self.spec)
        for records in executor.run(batches):
            for rec in records:
                out[rec["index"]] = _result(rec)
        self.n_runs += len(todo)
        self.run_s += time.perf_counter() - t0
        return out
