"""``simulate(scenario)``: one closed-loop run with the compiled simulator."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from ..._support.limits import check_signals
from ...errors import ConfigError, FracctlError, SimulationDiverged
from ...problem._metrics import DIVERGED, DIVERGED_AT_S
from .._scenario import Scenario, as_scenario
from ._codegen import loop_sizes
from ._result import SimResult
from ._simulator import _SIMULATORS, CompiledSimulator, get_simulator
from ._structure import SimStructure

__all__ = ["simulate"]


def _stability(sc: Scenario) -> tuple[Any, str]:
    """The paper's stability report of the scenario's gains, or None and the reason."""
    from ...stability import check_stability

    try:
        return check_stability(sc.controller.polynomial_terms()), ""
    except FracctlError as exc:  # e.g. all gains zero: nothing to test
        return None, str(exc)


def _raise_diverged(sc: Scenario, m: dict) -> None:
    t = m[DIVERGED_AT_S]
    state = m.get("diverged_state", {})
    shown = ", ".join(f"{k} = {np.round(v, 4).tolist()}" for k, v in state.items())
    raise SimulationDiverged(
        f"scenario {sc.name!r} diverged at t = {t:.4f} s (state non-finite or beyond the runaway "
        f"bounds sim.q_bound/qdot_bound/current_bound); last good state: {shown}",
        time=t,
        state=state,
    )


def simulate(
    scenario: Scenario | str,
    *,
    signals: bool = True,
    progress: bool | None = None,
    on_divergence: str = "raise",
    simulator: CompiledSimulator | None = None,
) -> SimResult:
    """Simulate a scenario with the compiled closed loop.

    Parameters
    ----------
    scenario : Scenario or str
        A scenario, a built-in name or a TOML path.
    signals : bool
        Return every sample's signals (default); False runs the metrics-only path.
    progress : bool, optional
        Progress bar on stderr; default: only for slow (virtual-machine) runs on a terminal.
    on_divergence : {"raise", "return"}
        Raise :class:`~fracctl.errors.SimulationDiverged`, or return with
        ``metrics["diverged"] = True``.
    simulator : CompiledSimulator, optional
        Reuse this binary (must accept the scenario).

    Returns
    -------
    SimResult
    """
    if on_divergence not in ("raise", "return"):
        raise ConfigError(f"on_divergence must be 'raise' or 'return'; got {on_divergence!r}")
    sc = as_scenario(scenario)
    t0 = time.perf_counter()
    structure = SimStructure.from_scenario(sc)
    if signals:  # the signals of every step, plus t, held in memory at once
        check_signals(structure.n_steps, loop_sizes(structure)[2] + 1)
    fresh = simulator is None and structure.key() not in _SIMULATORS
    sim = simulator or get_simulator(structure)
    t1 = time.perf_counter()
    if signals:
        t, sig, m = sim.run_signals(sc, progress=progress)
    else:
        x0, p = sim.inputs(sc)
        m = sim.run_metrics(x0, p, progress=progress)
        t, sig = np.arange(sim.structure.n_steps + 1) * sim.structure.h, {}
    t2 = time.perf_counter()
    if m[DIVERGED] and on_divergence == "raise":
        _raise_diverged(sc, m)
    timings = {
        # graph construction + C compilation in this call (0 when cached or already loaded)
        "compile_s": sim.info["build_s"] + sim.info["compile_s"] if fresh else 0.0,
        "load_s": t1 - t0,
        "run_s": t2 - t1,
        "total_s": time.perf_counter() - t0,
        "compiled": sim.compiled,
        "cached": bool(sim.info["cached"]) or not fresh,
    }
    report, note = _stability(sc)
    return SimResult(sc, t, sig, m, report, timings, note)

