"""The executor interface, the worker count and the records of batches that were lost."""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import Any

from .._support import validate as v
from .._support.lifetime import usable_cores
from .tasks import Batch, EvaluatorSpec, outcome_failed

__all__ = ["Executor", "default_workers", "check_workers", "lost_records"]


def default_workers() -> int:
    """Usable cores of this process (:func:`fracctl.lifetime.usable_cores`), at least 1."""
    return max(1, usable_cores())


def check_workers(workers: object) -> int:
    """``workers`` as an integer >= 1; ``None`` gives :func:`default_workers`."""
    if workers is None:
        return default_workers()
    from .._support.limits import MAX_WORKERS

    return v.integer("workers", workers, 1, MAX_WORKERS)


def lost_records(batch: Batch, attempts: int, why: str, *,
                 retried: bool = True) -> list[dict[str, Any]]:
    """"failed" records for every sample of a batch that could not be run."""
    if retried:
        msg = f"worker lost beyond retries ({attempts} attempts): {why}"
    else:
        msg = f"not simulated: {why} (--resume re-runs it)"
    return [{"index": int(i), **outcome_failed(msg)} for i in batch.indices]


class Executor:
    """Base class: ``with executor.open(spec): for records in executor.run(batches): ...``."""

    name = "executor"
    #: number of batches that can run at the same time
    slots: int = 1

    def connect(self) -> Executor:
        """Reach the workers' infrastructure (a scheduler) before anything is built; no-op here."""
        return self

    def open(self, spec: EvaluatorSpec) -> Executor:  # pragma: no cover - interface
        """Build the evaluator described by ``spec`` where the work runs; return self."""
        raise NotImplementedError

    def run(self, batches: Sequence[Batch]) -> Iterator[list[dict[str, Any]]]:
        """Evaluate ``batches``; yield each batch's outcomes as it finishes."""
        raise NotImplementedError  # pragma: no cover - interface

    def close(self) -> None:
        """Release workers; safe to call twice."""

    def describe(self) -> dict[str, Any]:
        """JSON-ready description for reports: name, slots (and what the executor adds)."""
        return {"name": self.name, "slots": self.slots}

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


