"""Batch evaluation of candidates with the compiled simulator (metrics only, in parallel).

Candidates are grouped by the simulator structure they need (for the tuner: by ``gamma``, the
only tunable that is baked into the binary; :mod:`fracctl.simulate`).  Each group runs as one
``CompiledSimulator.run_batch`` call, which maps the compiled closed loop over the group with
``workers`` GIL-free threads (``casadi.Function.map(B, "thread", workers)``).  A binary is
compiled once per structure and then reused from the in-process and on-disk caches.

The result of a candidate does not depend on the batch it ran in nor on the number of threads
(each column of the map is an independent run of the same binary), so the tuner's history is
the same whatever ``workers`` is.
"""

from __future__ import annotations

import os
import time
from collections.abc import Mapping, Sequence
from typing import Any

from ..errors import FracctlError
from .problem import apply_params

__all__ = ["BatchEvaluator", "available_cores"]


def available_cores() -> int:
    """Cores this process may use (``os.sched_getaffinity`` where available)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not on Linux
        return max(1, os.cpu_count() or 1)


class BatchEvaluator:
    """``evaluator(candidates) -> [metrics dict | FracctlError]`` for one scenario.

    Parameters
    ----------
    scenario : Scenario
        Everything but the candidate's parameters.
    workers : int, optional
        Threads per batch (default: :func:`available_cores`).

    Attributes
    ----------
    n_runs : int
        Simulations run so far.
    compile_s, run_s : float
        Time spent getting binaries (build/compile/load) and running batches.
    """

    def __init__(self, scenario: Any, *, workers: int | None = None) -> None:
        self.scenario = scenario
        if workers is None:
            workers = available_cores()
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            from ..errors import ConfigError

            raise ConfigError(f"workers must be an integer >= 1; got {workers!r}")
        self.workers = workers
        self.n_runs = 0
        self.compile_s = 0.0
        self.run_s = 0.0

    def __call__(self, candidates: Sequence[Mapping[str, float]]) -> list[Any]:
        from ..simulate import CompiledSimulator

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
            sim = CompiledSimulator.for_scenario(sc)
            self.compile_s += time.perf_counter() - t0
            key = sim.structure.key()
            sims[key] = sim
            groups.setdefault(key, []).append((i, sc))
        for key, members in groups.items():
            t0 = time.perf_counter()
            threads = min(self.workers, len(members))
            results = sims[key].run_batch([sc for _, sc in members], threads=threads)
            self.run_s += time.perf_counter() - t0
            self.n_runs += len(members)
            for (i, _), m in zip(members, results, strict=True):
                out[i] = m
        return out
