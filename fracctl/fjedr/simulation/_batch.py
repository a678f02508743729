"""Many closed loops at once: :func:`simulate_batch`, the batch API of robust design.

One call runs any number of scenarios (plants, gains, estimates and orders gamma may all
differ) and returns their metric dicts in order.  Scenarios of one structure
(:func:`~fracctl.fjedr.simulation.cache_key`) share one compiled binary and run in its lane
pool (:mod:`fracctl.fjedr.simulation._lanes`): B closed loops in lockstep, one per SIMD lane,
each with its own divergence test and metric accumulators, a diverged loop replaced by the next
at once.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from ..._support.limits import check_batch
from ._simulator import CompiledSimulator
from ._structure import cache_key

__all__ = ["simulate_batch"]


def simulate_batch(scenarios: Iterable[Any], *, threads: int = 1,
                   lanes: bool = True) -> list[dict[str, Any]]:
    """Metrics of many scenarios in one call (no signals): robust design's inner loop.

    Parameters
    ----------
    scenarios : iterable of Scenario
        Any mix of structures; each structure's binary is built (or loaded from the cache)
        once.  Typical use: one design on many plants (``fracctl.fjedr.with_values(base,
        plant_values)`` for each sampled plant), or many designs on one plant
        (``base.with_overrides({"controller.kd": ..., ...})`` for each candidate).
    threads : int
        GIL-free threads sharing each structure's batch (1 in a worker process that already
        owns a core).
    lanes : bool
        The SIMD lane pool (default); False runs the plants one after the other (the same
        numbers, slower: for comparisons).

    Returns
    -------
    list of dict
        One metric dict per scenario, in order, with the keys of
        :meth:`CompiledSimulator.metrics` (``docs/methods-simulation.md``): identical to
        ``CompiledSimulator.for_scenario(sc).metrics(sc)`` of each scenario to the last bit,
        whatever the batch size, the lane width or ``threads``.  A diverged (or NaN) loop
        has ``diverged`` True and ``diverged_at_s``; its metrics cover the samples up to the
        divergence, where its run stops.  Never raises on divergence.

    Raises
    ------
    ConfigError
        A scenario the simulator cannot run (unreachable path, bad values): raised before
        anything runs.
    ResourceLimitError
        A batch above :data:`fracctl._support.limits.MAX_BATCH_BYTES` (with the estimate), before it
        starts.
    """
    scenarios = list(scenarios)
    groups: dict[str, list[int]] = {}
    for i, sc in enumerate(scenarios):
        groups.setdefault(cache_key(sc), []).append(i)
    sims = {key: CompiledSimulator.for_scenario(scenarios[idx[0]])
            for key, idx in groups.items()}
    for key, idx in groups.items():
        check_batch(len(idx), sims[key].batch_values)
    out: list[Any] = [None] * len(scenarios)
    for key, idx in groups.items():
        metrics = sims[key].run_batch([scenarios[i] for i in idx], threads=threads,
                                      lanes=lanes)
        for i, m in zip(idx, metrics, strict=True):
            out[i] = m
    return out
