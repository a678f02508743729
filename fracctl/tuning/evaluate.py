"""Batch evaluation of candidates with the compiled simulator (metrics only, in parallel).

Candidates are grouped by the simulator structure they need (for the tuner: by ``gamma``, the
only tunable that is baked into the binary; :mod:`fracctl.simulation`).  The main process
builds (or loads from the disk cache) the binary of every group first, then each group is cut
into ``workers`` contiguous chunks that run in a pool of worker *processes* (forked, so they
start with the binaries already loaded; a binary first needed later is loaded once per worker
from the disk cache and kept for the rest of the run).

Processes, not threads: ``CompiledSimulator.run_batch(..., threads=2)``
(``casadi.Function.map(B, "thread", 2)``) used one core on this machine -- process CPU time
equal to wall time, and no faster than one run after another -- while two worker processes
ran twice the simulations in the same wall time.  (Reported to the simulator's owner.)

The result of a candidate does not depend on the chunk it ran in nor on the number of
workers (each run is an independent evaluation of the same binary), so the tuner's history is
the same whatever ``workers`` is.  Workers ignore SIGINT: Ctrl-C reaches the main process,
which stops the search, keeps the history and shuts the pool down.
"""

from __future__ import annotations

import os
import signal
import time
from collections.abc import Mapping, Sequence
from typing import Any

from ..errors import ConfigError, FracctlError
from .problem import apply_params

__all__ = ["BatchEvaluator", "available_cores"]


def available_cores() -> int:
    """Cores this process may use (``os.sched_getaffinity`` where available)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not on Linux
        return max(1, os.cpu_count() or 1)


def _ignore_sigint() -> None:  # pragma: no cover - runs in the worker processes
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _run_chunk(scenarios: list[Any]) -> list[dict]:  # pragma: no cover - worker processes
    """Metrics of scenarios of one structure (in a worker; the binary is cached per process)."""
    from ..simulation import CompiledSimulator

    sim = CompiledSimulator.for_scenario(scenarios[0])
    return sim.run_batch(scenarios, threads=1)


def _chunks(items: list[Any], k: int) -> list[list[Any]]:
    """``items`` cut into ``k`` contiguous chunks of nearly equal size (none empty)."""
    k = max(1, min(k, len(items)))
    size, extra = divmod(len(items), k)
    out, start = [], 0
    for j in range(k):
        stop = start + size + (1 if j < extra else 0)
        out.append(items[start:stop])
        start = stop
    return out


class BatchEvaluator:
    """``evaluator(candidates) -> [metrics dict | FracctlError]`` for one scenario.

    Parameters
    ----------
    scenario : Scenario
        Everything but the candidate's parameters.
    workers : int, optional
        Worker processes (default: :func:`available_cores`); 1 runs everything in this
        process.

    Attributes
    ----------
    n_runs : int
        Simulations run so far.
    compile_s, run_s : float
        Time spent getting binaries (build/compile/load) and running batches.

    Call :meth:`close` (or use it as a context manager) to stop the worker processes.
    """

    def __init__(self, scenario: Any, *, workers: int | None = None) -> None:
        self.scenario = scenario
        if workers is None:
            workers = available_cores()
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise ConfigError(f"workers must be an integer >= 1; got {workers!r}")
        self.workers = workers
        self.n_runs = 0
        self.compile_s = 0.0
        self.run_s = 0.0
        self._pool = None

    # -- the pool ------------------------------------------------------------------------
    def _get_pool(self):
        if self._pool is None:
            import multiprocessing as mp
            from concurrent.futures import ProcessPoolExecutor

            # fork (where there is one): the workers inherit the loaded binaries and, unlike
            # spawn or forkserver, never re-run the caller's main script (a plain script
            # calling fracctl.tune without an `if __name__ == "__main__"` guard works)
            method = "fork" if "fork" in mp.get_all_start_methods() else "spawn"
            self._pool = ProcessPoolExecutor(max_workers=self.workers,
                                             mp_context=mp.get_context(method),
                                             initializer=_ignore_sigint)
        return self._pool

    def close(self) -> None:
        """Stop the worker processes (queued work is cancelled)."""
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def __enter__(self) -> BatchEvaluator:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:  # pragma: no cover - best effort at interpreter exit
        try:
            if self._pool is not None:
                self._pool.shutdown(wait=False, cancel_futures=True)
        except Exception:
            pass

    # -- evaluation ----------------------------------------------------------------------
    def __call__(self, candidates: Sequence[Mapping[str, float]]) -> list[Any]:
        from ..simulation import CompiledSimulator

        out: list[Any] = [None] * len(candidates)
        groups: dict[str, list[tuple[int, Any]]] = {}
        sims: dict[str, Any] = {}
        for i, cand in enumerate(candidates):
            try:
                sc = apply_params(self.scenario, cand)
            except FracctlError as exc:
                out[i] = exc
                continue
            t0 = time.perf_counter()
            sim = CompiledSimulator.for_scenario(sc)  # compiled here once, then disk-cached
            self.compile_s += time.perf_counter() - t0
            key = sim.structure.key()
            sims[key] = sim
            groups.setdefault(key, []).append((i, sc))
        t0 = time.perf_counter()
        jobs = []
        for key, members in groups.items():
            scs = [sc for _, sc in members]
            if self.workers > 1 and len(scs) > 1:
                pool = self._get_pool()
                futures = [pool.submit(_run_chunk, ch) for ch in _chunks(scs, self.workers)]
                jobs.append((members, futures, None))
            else:
                jobs.append((members, None, sims[key].run_batch(scs, threads=1)))
        try:
            for members, futures, results in jobs:
                if futures is not None:
                    results = [m for f in futures for m in f.result()]
                self.n_runs += len(members)
                for (i, _), m in zip(members, results, strict=True):
                    out[i] = m
        except BaseException:
            for _, futures, _ in jobs:
                for f in futures or ():
                    f.cancel()
            raise
        self.run_s += time.perf_counter() - t0
        return out
