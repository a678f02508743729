"""Executors: where batches of simulations run.

Every executor runs the same task, :func:`~fracctl.robustness.evaluators.run_batch`, on
batches of many samples, ships the evaluator spec (and with it the compiled simulator) once per
worker, yields each batch's records as soon as it finishes, and accounts for every sample: a
batch whose worker is lost is resubmitted up to ``max_attempts`` times and then reported as
failed, never dropped.

``SerialExecutor``
    In this process (no parallelism): the reference, and the cheapest for tiny studies.
``LocalExecutor`` (the default)
    A pool of ``workers`` processes (default: the usable cores), started with the ``spawn``
    method (clean processes, safe when the caller has threads) with one BLAS/OpenMP thread
    each; the spec is handed to each process once by the pool initializer, which builds it.
    A worker that dies breaks the pool: the pool is restarted and unfinished batches are
    resubmitted.  As with Dask's LocalCluster and any ``spawn`` pool, a *script* that starts a
    study must guard its top level with ``if __name__ == "__main__":``.
``DaskExecutor``
    Dask distributed: ``address="local"`` starts a LocalCluster of ``workers`` single-threaded
    worker processes, ``"tcp://HOST:PORT"`` connects to an existing scheduler (failing within
    ``connect_timeout`` seconds with a ConfigError when it cannot).  The spec is scattered to
    every worker once (``broadcast=True``); tasks carry ``retries`` for errors raised inside a
    task, and tasks lost with a worker (``KilledWorker``, cancelled) are resubmitted.
    Dask is imported only here, only when this executor is opened.
"""

from __future__ import annotations

import logging
import os
import re
import time
import uuid
from collections.abc import Iterator, Sequence
from typing import Any

from .. import _validate as v
from ..errors import ConfigError, ExecutorError
from .evaluators import Batch, EvaluatorSpec, build_cached, outcome_failed, run_batch

__all__ = [
    "Executor",
    "SerialExecutor",
    "LocalExecutor",
    "DaskExecutor",
    "make_executor",
    "default_workers",
]

#: thread-count variables set to 1 for the local worker processes
_SINGLE_THREAD_ENV = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
_ADDRESS = re.compile(r"^(tcp|tls)://[^\s:/]+:\d{1,5}$")


def default_workers() -> int:
    """Usable cores of this process (``os.sched_getaffinity`` where available)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def _check_workers(workers: object) -> int:
    if workers is None:
        return default_workers()
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ConfigError(f"workers must be a positive integer; got {workers!r}")
    return int(workers)


def _check_attempts(max_attempts: object) -> int:
    if isinstance(max_attempts, bool) or not isinstance(max_attempts, int) or max_attempts < 1:
        raise ConfigError(f"max_attempts must be a positive integer; got {max_attempts!r}")
    return int(max_attempts)


def _lost(batch: Batch, attempts: int, why: str, *, retried: bool = True) -> list[dict[str, Any]]:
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
        raise NotImplementedError

    def run(self, batches: Sequence[Batch]) -> Iterator[list[dict[str, Any]]]:
        raise NotImplementedError  # pragma: no cover - interface

    def close(self) -> None:
        """Release workers; safe to call twice."""

    def describe(self) -> dict[str, Any]:
        return {"name": self.name, "slots": self.slots}

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class SerialExecutor(Executor):
    """Run every batch in this process, in order."""

    name = "serial"

    def __init__(self) -> None:
        self.slots = 1
        self._spec: EvaluatorSpec | None = None

    def open(self, spec: EvaluatorSpec) -> SerialExecutor:
        self._spec = spec
        return self

    def run(self, batches: Sequence[Batch]) -> Iterator[list[dict[str, Any]]]:
        if self._spec is None:
            raise RuntimeError("open() the executor first")
        for b in batches:
            yield run_batch(self._spec, b)


# ----------------------------------------------------------------- local process pool
_WORKER_SPEC: EvaluatorSpec | None = None


def _init_worker(spec: EvaluatorSpec) -> None:
    """Pool initializer: keep the spec and build it once (the compile happens here)."""
    global _WORKER_SPEC
    _WORKER_SPEC = spec
    try:
        build_cached(spec)
    except Exception:  # noqa: BLE001 - run_batch reports the failure per sample
        pass


def _warm(delay: float) -> int:
    """A no-op task that holds its process briefly (so the pool starts every process)."""
    time.sleep(delay)
    return os.getpid()


def _warm_worker(spec: EvaluatorSpec) -> str:
    """Build the evaluator on a Dask worker before the study (``client.run``)."""
    build_cached(spec)
    return spec.key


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
    """

    name = "local"

    def __init__(self, workers: int | None = None, *, max_attempts: int = 3) -> None:
        self.slots = _check_workers(workers)
        self.max_attempts = _check_attempts(max_attempts)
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

        self._pool = ProcessPoolExecutor(
            max_workers=self.slots,
            mp_context=mp.get_context("spawn"),
            initializer=_init_worker,
            initargs=(self._spec,),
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
                            yield _lost(b, attempts[b.batch_id], str(exc) or "process died")
                        else:
                            todo.append(b)
                        continue
                    except Exception as exc:  # noqa: BLE001 - pickling errors and the like
                        yield [
                            {"index": int(i), **outcome_failed(f"{type(exc).__name__}: {exc}")}
                            for i in b.indices
                        ]
                        continue
                    yield records
            if broken:
                self._pool.shutdown(wait=True, cancel_futures=True)
                self.restarts += 1
                self._start_pool()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None
        for var in self._env_set:
            os.environ.pop(var, None)
        self._env_set = []

    def describe(self) -> dict[str, Any]:
        return {"name": self.name, "slots": self.slots, "restarts": self.restarts}


# ----------------------------------------------------------------------------- Dask
def _import_distributed() -> Any:
    try:
        import distributed
    except ImportError as exc:
        raise ConfigError(
            "the Dask executor (--scheduler) needs dask.distributed, which is not installed: "
            "pip install 'fracctl[dask]'"
        ) from exc
    return distributed


def check_address(address: object) -> str:
    """``"local"`` or ``"tcp://HOST:PORT"``; raise ConfigError naming the value otherwise."""
    if not isinstance(address, str):
        raise ConfigError(f"scheduler must be 'local' or tcp://HOST:PORT; got {address!r}")
    if address == "local" or _ADDRESS.match(address):
        if address != "local":
            port = int(address.rsplit(":", 1)[1])
            if not 0 < port < 65536:
                raise ConfigError(f"scheduler port must be in [1, 65535]; got {address!r}")
        return address
    raise ConfigError(f"scheduler must be 'local' or tcp://HOST:PORT; got {address!r}")


class DaskExecutor(Executor):
    """Run batches on a Dask distributed cluster.

    Parameters
    ----------
    address : str
        ``"local"`` (start a LocalCluster) or ``"tcp://HOST:PORT"`` of a running scheduler.
    workers : int, optional
        Size of the LocalCluster (default: the usable cores); ignored for an existing cluster.
    connect_timeout : float
        Seconds to wait for the scheduler before a ConfigError.
    retries : int
        Dask retries of a task that raised (``client.submit(..., retries=...)``).
    max_attempts : int
        Submissions of a batch whose worker was lost before it is reported failed.
    no_worker_timeout : float
        Seconds without any connected worker after which the unfinished batches are reported
        failed (``--resume`` re-runs them) instead of waiting forever.
    """

    name = "dask"

    def __init__(
        self,
        address: str = "local",
        *,
        workers: int | None = None,
        connect_timeout: float = 5.0,
        retries: int = 2,
        max_attempts: int = 4,
        no_worker_timeout: float = 60.0,
    ) -> None:
        self.address = check_address(address)
        self.no_worker_timeout = v.positive("no_worker_timeout", no_worker_timeout)
        self._workers = _check_workers(workers)
        self.connect_timeout = v.positive("connect_timeout", connect_timeout)
        if isinstance(retries, bool) or not isinstance(retries, int) or retries < 0:
            raise ConfigError(f"retries must be a non-negative integer; got {retries!r}")
        self.retries = retries
        self.max_attempts = _check_attempts(max_attempts)
        self.slots = self._workers
        self.client: Any = None
        self._cluster: Any = None
        self._spec_future: Any = None
        self._spec: EvaluatorSpec | None = None
        self.resubmitted = 0

    def connect(self) -> DaskExecutor:
        """Start the LocalCluster or connect to the scheduler (ConfigError if unreachable)."""
        if self.client is not None:
            return self
        distributed = _import_distributed()
        try:
            if self.address == "local":
                self._cluster = distributed.LocalCluster(
                    n_workers=self._workers,
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=None,
                    silence_logs=logging.ERROR,
                )
                self.client = distributed.Client(self._cluster, set_as_default=False)
            else:
                self.client = distributed.Client(
                    self.address, timeout=self.connect_timeout, set_as_default=False
                )
        except (OSError, TimeoutError) as exc:
            self.close()
            if self.address == "local":
                raise ExecutorError(f"could not start a Dask LocalCluster: {exc}") from exc
            raise ConfigError(
                f"cannot reach Dask scheduler at {self.address}: {exc}"
            ) from exc
        except Exception as exc:  # noqa: BLE001 - e.g. a version mismatch with the scheduler
            self.close()
            raise ExecutorError(f"Dask at {self.address}: {type(exc).__name__}: {exc}") from exc
        if self.address != "local":
            self.slots = max(1, sum(self.client.nthreads().values()))
        return self

    def open(self, spec: EvaluatorSpec) -> DaskExecutor:
        """Connect, ship ``spec`` to every worker once and build it there."""
        self.connect()
        self._spec = spec
        self._spec_future = self.client.scatter(spec, broadcast=True, hash=False)
        try:  # build the evaluator (load the simulator) on every worker now
            self.client.run(_warm_worker, spec)
        except Exception as exc:  # noqa: BLE001 - e.g. fracctl not importable on a worker
            self.close()
            raise ExecutorError(
                f"the Dask workers at {self.address} cannot run fracctl: "
                f"{type(exc).__name__}: {exc}"
            ) from exc
        return self

    def run(self, batches: Sequence[Batch]) -> Iterator[list[dict[str, Any]]]:
        distributed = _import_distributed()
        if self.client is None:
            raise RuntimeError("open() the executor first")
        token = uuid.uuid4().hex[:12]
        attempts: dict[int, int] = {}

        def submit(b: Batch) -> Any:
            attempts[b.batch_id] = attempts.get(b.batch_id, 0) + 1
            return self.client.submit(
                run_batch,
                self._spec_future,
                b,
                key=f"fracctl-robust-{token}-{b.batch_id}-{attempts[b.batch_id]}",
                pure=False,
                retries=self.retries,
            )

        futures: dict[Any, Batch] = {}
        for b in batches:
            futures[submit(b)] = b
        ac = distributed.as_completed(list(futures), loop=self.client.loop)
        held: list[Batch] = []  # lost with their worker; resubmitted once a worker is there
        workers = _WorkerWatch(self.client)
        no_workers_since: float | None = None
        while futures or held:
            if held and workers.count(fresh=True) > 0 and self._ensure_spec():
                for b in held:
                    self.resubmitted += 1
                    new = submit(b)
                    futures[new] = b
                    ac.add(new)
                held = []
            if ac.has_ready():
                for fut in ac.next_batch(block=False):
                    b = futures.pop(fut)
                    records, why = self._outcome(fut)
                    if records is not None:
                        yield records
                    elif attempts[b.batch_id] >= self.max_attempts:
                        yield _lost(b, attempts[b.batch_id], why)
                    else:
                        held.append(b)
                continue
            now = time.monotonic()
            if workers.count() > 0:
                no_workers_since = None
            else:
                no_workers_since = no_workers_since or now
                if now - no_workers_since >= self.no_worker_timeout:
                    why = f"no Dask worker connected for {self.no_worker_timeout:g} s"
                    for fut, b in list(futures.items()):
                        fut.cancel()
                        yield _lost(b, attempts[b.batch_id], why, retried=False)
                    for b in held:
                        yield _lost(b, attempts[b.batch_id], why, retried=False)
                    return
            time.sleep(0.02)

    def _ensure_spec(self) -> bool:
        """Scatter the spec again if every replica was lost with its workers; False if that is
        not possible yet."""
        if self._spec_future is not None and self._spec_future.status == "finished":
            return True
        try:
            self._spec_future = self.client.scatter(
                self._spec, broadcast=True, hash=False, timeout=5
            )
        except Exception:  # noqa: BLE001 - no worker to take it yet: try again later
            return False
        return True

    @staticmethod
    def _outcome(fut: Any) -> tuple[list[dict[str, Any]] | None, str]:
        """``(records, "")`` for a finished future, ``(None, why)`` for a lost or failed one."""
        if fut.status == "finished":
            try:
                records = fut.result()
            except Exception as exc:  # noqa: BLE001 - data lost between done and fetch
                fut.release()
                return None, f"{type(exc).__name__}: {exc}"
            fut.release()
            return records, ""
        try:
            exc = fut.exception(timeout=1)
            why = f"{type(exc).__name__}: {exc}" if exc is not None else f"task {fut.status}"
        except Exception as err:  # noqa: BLE001 - cancelled futures raise here
            why = f"{type(err).__name__}: {err}" if str(err) else f"task {fut.status}"
        fut.release()
        return None, why

    def close(self) -> None:
        if self.client is not None:
            try:
                self.client.close(timeout=10)
            except Exception:  # noqa: BLE001 - closing a broken connection
                pass
            self.client = None
        if self._cluster is not None:
            try:
                self._cluster.close(timeout=10)
            except Exception:  # noqa: BLE001
                pass
            self._cluster = None

    def describe(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "address": self.address,
            "slots": self.slots,
            "resubmitted": self.resubmitted,
        }


class _WorkerWatch:
    """Number of connected Dask workers, asked of the scheduler at most twice a second."""

    def __init__(self, client: Any) -> None:
        self.client = client
        self._n = 1
        self._t = 0.0

    def count(self, *, fresh: bool = False) -> int:
        now = time.monotonic()
        if fresh or now - self._t >= 0.5:
            self._t = now
            try:
                self._n = len(self.client.nthreads())
            except Exception:  # noqa: BLE001 - an unreachable scheduler has no workers for us
                self._n = 0
        return self._n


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
