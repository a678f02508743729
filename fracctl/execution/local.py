"""Executors on this machine: :class:`SerialExecutor` (this process) and
:class:`LocalExecutor` (a pool of worker processes with retries).

The pool's processes ignore SIGINT (Ctrl-C reaches the driver, which stops, keeps what it
wrote and shuts the pool down), exit when the driver is gone (even after a SIGKILL), run one
BLAS/OpenMP thread each, and get the evaluator spec
once from the pool initializer, which builds it. A worker that dies breaks the pool: the pool
is restarted and unfinished batches are resubmitted up to ``max_attempts`` times, then
reported as failed, never dropped. ``start_method="auto"`` (default) forks when the caller runs
no other Python thread (the workers start in milliseconds with the simulator already loaded)
and spawns otherwise; ``"spawn"`` starts clean processes (a script must guard its top level
with ``if __name__ == "__main__":``); ``"fork"`` needs no guard, but only where the caller runs
no threads.
"""

from __future__ import annotations

import os
import signal
import threading
import time
from collections.abc import Iterator, Sequence
from typing import Any, cast

from .._support import validate as v
from .._support.lifetime import die_with
from ..errors import ExecutorError
from .base import Executor, check_workers, lost_records
from .tasks import Batch, EvaluatorSpec, build_cached, describe_error, outcome_failed, run_batch

__all__ = ["SerialExecutor", "LocalExecutor", "START_METHODS"]

#: thread-count variables set to 1 for the local worker processes
_SINGLE_THREAD_ENV = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
#: how worker processes may be started
START_METHODS = ("auto", "spawn", "fork")


class SerialExecutor(Executor):
    """Run every batch in this process, in order."""

    name = "serial"

    def __init__(self) -> None:
        self.slots = 1
        self._spec: EvaluatorSpec | None = None

    def open(self, spec: EvaluatorSpec) -> SerialExecutor:
        """Keep ``spec``; batches are built and run in this process."""
        self._spec = spec
        return self

    def run(self, batches: Sequence[Batch]) -> Iterator[list[dict[str, Any]]]:
        """Evaluate the batches one after the other; yield each one's outcomes."""
        if self._spec is None:
            raise RuntimeError("open() the executor first")
        for b in batches:
            yield run_batch(self._spec, b)


# ----------------------------------------------------------------- local process pool
_WORKER_SPEC: EvaluatorSpec | None = None


def _init_worker(spec: EvaluatorSpec, driver: int) -> None:  # pragma: no cover - in workers
    """Pool initializer: ignore Ctrl-C (the driver handles it), die with the driver, keep the
    spec and build it once (the compile or the load of the binary happens here)."""
    global _WORKER_SPEC
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    die_with(driver)
    _WORKER_SPEC = spec
    try:
        build_cached(spec)
    except Exception:  # noqa: BLE001 - run_batch reports the failure per sample
        pass


def _warm(delay: float) -> int:
    """A no-op task that holds its process briefly (so the pool starts every process)."""
    time.sleep(delay)
    return os.getpid()


def _pool_task(batch: Batch) -> list[dict[str, Any]]:
    if _WORKER_SPEC is None:  # pragma: no cover - initializer always runs first
        raise RuntimeError("worker has no evaluator spec")
    return run_batch(_WORKER_SPEC, batch)


class LocalExecutor(Executor):
    """A pool of worker processes on this machine (the default executor).

    Parameters
    ----------
    workers : int, optional
        Number of processes (default: the usable cores).
    max_attempts : int
        Times a batch is tried when its worker process dies before it is reported failed.
    start_method : {"auto", "spawn", "fork"}
        How the processes start (module docstring); ``"fork"`` falls back to ``"spawn"`` where
        the platform has no fork.
    """

    name = "local"

    def __init__(self, workers: int | None = None, *, max_attempts: int = 3,
                 start_method: str = "auto") -> None:
        self.slots = check_workers(workers)
        self.start_method = v.choice("start_method", start_method, START_METHODS)
        self.max_attempts = v.integer("max_attempts", max_attempts, 1)
        self._spec: EvaluatorSpec | None = None
        self._pool: Any = None
        self._env_set: list[str] = []
        self.restarts = 0

    def _start_pool(self) -> None:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        # one BLAS/OpenMP thread per worker process, as Dask's nanny does (unless the user
        # chose): the processes already fill the cores, so threaded BLAS calls would only
        # oversubscribe them.  The processes are spawned lazily, so the variables stay set
        # for the pool's lifetime (and are removed again by close()).
        for var in _SINGLE_THREAD_ENV:
            if var not in os.environ:
                os.environ[var] = "1"
                self._env_set.append(var)

        method = self.start_method
        if method == "auto":  # fork is safe (and about 20x faster to start) without threads
            method = "fork" if threading.active_count() == 1 else "spawn"
        if method not in mp.get_all_start_methods():  # pragma: no cover - no fork on Windows
            method = "spawn"
        self._pool = ProcessPoolExecutor(
            max_workers=self.slots,
            mp_context=mp.get_context(method),
            initializer=_init_worker,
            # open() sets the spec before it (and run()'s restart) start the pool
            initargs=(cast(EvaluatorSpec, self._spec), os.getpid()),
        )

    def open(self, spec: EvaluatorSpec) -> LocalExecutor:
        """Start every worker process and build the evaluator in each (the pool initializer)."""
        self._spec = spec
        self._start_pool()
        pids: set[int] = set()
        t_end = time.monotonic() + 120.0
        from concurrent.futures.process import BrokenProcessPool

        try:
            while len(pids) < self.slots and time.monotonic() < t_end:
                futs = [self._pool.submit(_warm, 0.05) for _ in range(self.slots)]
                pids.update(f.result() for f in futs)
        except BrokenProcessPool as exc:
            self.close()
            raise ExecutorError(f"local worker processes died at start-up: {exc}") from exc
        return self

    def run(self, batches: Sequence[Batch]) -> Iterator[list[dict[str, Any]]]:
        """Evaluate the batches on the worker processes; yield outcomes as batches finish."""
        from concurrent.futures import FIRST_COMPLETED, wait
        from concurrent.futures.process import BrokenProcessPool

        if self._pool is None:
            raise RuntimeError("open() the executor first")
        attempts = {b.batch_id: 0 for b in batches}
        todo = list(batches)
        while todo:
            futures = {}
            broken = False
            unsubmitted: list[Batch] = []
            for k, b in enumerate(todo):
                try:
                    fut = self._pool.submit(_pool_task, b)
                except BrokenProcessPool:  # a worker died while we were still submitting
                    broken = True
                    unsubmitted = todo[k:]
                    break
                attempts[b.batch_id] += 1
                futures[fut] = b
            todo = unsubmitted
            pending = set(futures)
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for fut in done:
                    b = futures[fut]
                    try:
                        records = fut.result()
                    except BrokenProcessPool as exc:
                        broken = True
                        if attempts[b.batch_id] >= self.max_attempts:
                            yield lost_records(b, attempts[b.batch_id], str(exc) or "process died")
                        else:
                            todo.append(b)
                        continue
                    except Exception as exc:  # noqa: BLE001 - pickling errors and the like
                        yield [
                            {"index": int(i), **outcome_failed(describe_error(exc))}
                            for i in b.indices
                        ]
                        continue
                    yield records
            if broken:
                self._pool.shutdown(wait=True, cancel_futures=True)
                self.restarts += 1
                self._start_pool()

    def close(self) -> None:
        """Shut the worker processes down (waiting for them); safe to call twice."""
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None
        for var in self._env_set:
            os.environ.pop(var, None)
        self._env_set = []

    def describe(self) -> dict[str, Any]:
        """Name, worker slots and the number of pool restarts after lost workers."""
        return {"name": self.name, "slots": self.slots, "restarts": self.restarts}


