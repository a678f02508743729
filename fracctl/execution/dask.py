"""Dask distributed: :class:`DaskExecutor` on a LocalCluster or an existing scheduler.

``address="local"`` starts a LocalCluster in this process: one worker with ``workers`` threads
(ready in milliseconds; the compiled simulator releases the GIL, so the threads fill the
cores), ``"tcp://HOST:PORT"`` connects to an existing scheduler (failing within ``connect_timeout``
seconds with a ConfigError when it cannot). The spec is scattered to every worker once
(``broadcast=True``); tasks carry ``retries`` for errors raised inside a task, and tasks lost
with a worker (``KilledWorker``, cancelled) are resubmitted. Dask is imported only when this
executor connects.
"""

from __future__ import annotations

import logging
import re
import time
import uuid
from collections.abc import Iterator, Sequence
from typing import Any

from .._support import validate as v
from ..errors import ConfigError, ExecutorError
from ._handshake import probe_scheduler
from .base import Executor, check_workers, lost_records
from .tasks import Batch, EvaluatorSpec, build_cached, run_batch

__all__ = ["DaskExecutor", "check_address"]

_ADDRESS = re.compile(r"^(tcp|tls)://[^\s:/]+:\d{1,5}$")


def _warm_worker(spec: EvaluatorSpec) -> str:
    """Build the evaluator on a Dask worker before the study (``client.run``)."""
    build_cached(spec)
    return spec.key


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
    if address.startswith("tls://"):
        raise ConfigError(
            f"scheduler {address!r}: tls:// needs certificates (a Dask security "
            "configuration), which fracctl robust does not take; use tcp://HOST:PORT (for "
            "example through an SSH tunnel)"
        )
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
        Threads of the LocalCluster's worker (default: the usable cores); ignored for an
        existing cluster.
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
        self._workers = check_workers(workers)
        self.connect_timeout = v.positive("connect_timeout", connect_timeout)
        self.retries = v.integer("retries", retries, 0)
        self.max_attempts = v.integer("max_attempts", max_attempts, 1)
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
                    n_workers=1,
                    threads_per_worker=self._workers,
                    processes=False,
                    dashboard_address=None,
                    silence_logs=logging.ERROR,
                )
                self.client = distributed.Client(self._cluster, set_as_default=False)
            else:
                probe_scheduler(self.address, self.connect_timeout)
                self.client = distributed.Client(
                    self.address, timeout=self.connect_timeout, set_as_default=False
                )
        except ConfigError:
            self.close()
            raise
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
        """Submit the batches to the Dask workers; yield outcomes as batches finish."""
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
                        yield lost_records(b, attempts[b.batch_id], why)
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
                        yield lost_records(b, attempts[b.batch_id], why, retried=False)
                    for b in held:
                        yield lost_records(b, attempts[b.batch_id], why, retried=False)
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
            lost = fut.exception(timeout=1)
            why = f"{type(lost).__name__}: {lost}" if lost is not None else f"task {fut.status}"
        except Exception as err:  # noqa: BLE001 - cancelled futures raise here
            why = f"{type(err).__name__}: {err}" if str(err) else f"task {fut.status}"
        fut.release()
        return None, why

    def close(self) -> None:
        """Close the client (and a LocalCluster this executor started); safe to call twice."""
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
        """Name, scheduler address, worker slots and what the cluster reported."""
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


