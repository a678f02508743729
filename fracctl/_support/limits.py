"""Resource limits: work too large is refused before it starts, with the estimate and the limit.

Each check raises :class:`~fracctl.errors.ResourceLimitError` (exit 2) whose message gives
what was asked for, what it would cost and the limit (a module constant, named in the
message, that a user who really means it can raise).  The stability test's degree limit is
:data:`fracctl.stability.MAX_ROOT_DEGREE`; input files are capped by
:data:`fracctl.io.MAX_INPUT_BYTES`.
"""

from __future__ import annotations

import math

from ..errors import ResourceLimitError

__all__ = ["MAX_WORKERS", "MAX_STEPS", "MAX_SIGNAL_BYTES", "MAX_TABLE_BYTES", "MAX_SAMPLES",
           "MAX_BUDGET",
           "MAX_WEIGHTS", "MAX_BATCH_BYTES", "BATCH_BYTES_PER_PLANT", "check_batch",
           "STEPS_PER_SECOND", "MEMORY_ERROR_PER_STEP", "check_steps",
           "check_memory", "check_signals", "check_samples", "check_budget", "check_length"]

#: integration steps of one simulation, ``duration / h * substeps`` (about a minute compiled)
MAX_STEPS = 100_000_000
#: bytes of the signals of one simulation held in memory (t, q, u, v, X ... per step)
MAX_SIGNAL_BYTES = 2**30
#: bytes of a Monte-Carlo sample table (one row of parameters per sample)
MAX_TABLE_BYTES = 2**30
#: sampled plants of one Monte-Carlo study
MAX_SAMPLES = 10_000_000
#: candidates of one tuning run
MAX_BUDGET = 1_000_000
#: worker processes of one run (each holds a simulator: about 150 MB)
MAX_WORKERS = 256
#: length of a weight or frequency array computed at once (8 bytes each: 0.8 GB)
MAX_WEIGHTS = 100_000_000
#: bytes of one batch of closed loops held at once (inputs, outputs, scenarios, metrics)
MAX_BATCH_BYTES = 2**30
#: bytes per plant of a batch besides its input and output vectors: the scenario object and
#: the metric dict built for it (measured: about 12 kB for paper-sim2; rounded up)
BATCH_BYTES_PER_PLANT = 16_384
#: compiled closed-loop steps per second on one core (paper-sim2), for the time estimates
STEPS_PER_SECOND = 2e6
#: least growth per step of the horizon of the relative weight error of the fractional
#: operator's sum-of-exponentials memory (:class:`fracctl.operators.SOEFamily`, 16 recent
#: taps): measured for orders 0.02-0.99 over 1e7-3e7 steps, the error was never below this
#: times the number of steps (and up to 20 times more: at tol = 1e-10 every order is
#: verified up to about 2e6 steps, some up to 2e7, none at 3e7)
MEMORY_ERROR_PER_STEP = 2.5e-18


def _g(x: float) -> str:
    return f"{x:.3g}"


def _duration(seconds: float) -> str:
    if seconds < 120:
        return f"{seconds:.2g} s"
    if seconds < 2 * 86400:
        return f"{seconds / 3600:.2g} h"
    return f"{seconds / 86400:.2g} days" if seconds < 1e12 else "more than 30000 years"


def check_steps(duration: float, h: float, substeps: int = 1) -> int:
    """Integration steps ``round(duration / h)`` of one simulation, or ResourceLimitError when
    ``duration / h * substeps`` exceeds :data:`MAX_STEPS`."""
    with_sub = duration / h * substeps if h > 0 else math.inf
    if not math.isfinite(with_sub) or with_sub > MAX_STEPS:
        shown = _g(with_sub) if math.isfinite(with_sub) else "more than 1e308"
        raise ResourceLimitError(
            f"sim.duration / sim.h x sim.substeps = {_g(duration)} / {_g(h)} x {substeps} = "
            f"{shown} steps (about {_duration(with_sub / STEPS_PER_SECOND)} per simulation); "
            f"the limit is {_g(MAX_STEPS)} steps (fracctl.limits.MAX_STEPS): shorten "
            "sim.duration, raise sim.h or lower sim.substeps"
        )
    return int(round(duration / h))


def check_memory(duration: float, h: float, tol: float) -> None:
    """Refuse a horizon over which the fractional operator's memory cannot reach ``tol``.

    The sum-of-exponentials weights are verified against the exact weights over the whole
    horizon before a simulation; their relative error grows with the horizon, at least by
    :data:`MEMORY_ERROR_PER_STEP` per step.  A horizon whose least error exceeds ``tol``
    (``controller.operator_tol``) is refused here, before the verification itself (seconds
    for tens of millions of steps) would fail.
    """
    n_steps = duration / h + 1.0
    least = MEMORY_ERROR_PER_STEP * n_steps
    if least > tol:
        raise ResourceLimitError(
            f"sim.duration / sim.h = {_g(duration)} s / {_g(h)} s = {_g(n_steps)} steps: the "
            f"fractional operator's memory over this horizon has a weight error of at least "
            f"{least:.2g} ({MEMORY_ERROR_PER_STEP:g} per step), above controller.operator_tol = "
            f"{_g(tol)}; the limit at this tolerance is {_g(tol / MEMORY_ERROR_PER_STEP)} steps "
            "(fracctl.limits.MEMORY_ERROR_PER_STEP): shorten sim.duration, raise sim.h or "
            "loosen controller.operator_tol"
        )


def check_signals(n_steps: int, columns: int) -> None:
    """Refuse to hold ``(n_steps + 1) x columns`` float signals above
    :data:`MAX_SIGNAL_BYTES` (counted twice: the simulator's array and the named copies)."""
    need = 2 * 8.0 * (n_steps + 1) * columns
    if need > MAX_SIGNAL_BYTES:
        raise ResourceLimitError(
            f"the signals of {_g(n_steps)} steps x {columns} values need {need / 2**30:.3g} GiB; "
            f"the limit is {MAX_SIGNAL_BYTES / 2**30:g} GiB (fracctl.limits.MAX_SIGNAL_BYTES): "
            "shorten sim.duration or raise sim.h"
        )


def check_samples(samples: int, n_params: int, steps: int | None = None) -> None:
    """Refuse a Monte-Carlo study of more than :data:`MAX_SAMPLES` samples or a sample table
    above :data:`MAX_TABLE_BYTES`."""
    table = 8.0 * samples * max(1, n_params)
    cost = "" if steps is None else (
        f", about {_duration(samples * steps / STEPS_PER_SECOND)} of simulation on one core")
    if samples > MAX_SAMPLES or table > MAX_TABLE_BYTES:
        raise ResourceLimitError(
            f"--samples {samples}: a sample table of {samples} x {n_params} parameters needs "
            f"{table / 2**30:.3g} GiB{cost}; the limit is {MAX_SAMPLES} samples and "
            f"{MAX_TABLE_BYTES / 2**30:g} GiB (fracctl.limits.MAX_SAMPLES, MAX_TABLE_BYTES)"
        )


def check_budget(budget: int, steps: int | None = None) -> None:
    """Refuse a tuning budget above :data:`MAX_BUDGET` candidates."""
    if budget > MAX_BUDGET:
        cost = "" if steps is None else (
            f" (about {_duration(budget * steps / STEPS_PER_SECOND)} of simulation)")
        raise ResourceLimitError(
            f"--budget {budget} candidates{cost}; the limit is {MAX_BUDGET} "
            "(fracctl.limits.MAX_BUDGET)"
        )


def check_length(name: str, n: int, limit: int = MAX_WEIGHTS) -> int:
    """Refuse an array of ``n`` values (8 bytes each) above ``limit``; return ``n``."""
    if n > limit:
        named = " (fracctl.limits.MAX_WEIGHTS)" if limit == MAX_WEIGHTS else ""
        raise ResourceLimitError(
            f"{name} = {n} values need {8.0 * n / 2**30:.3g} GiB; the limit is {limit}{named}"
        )
    return n


def check_batch(plants: int, n_values: int) -> int:
    """Refuse a batch of ``plants`` closed loops of ``n_values`` numbers each (initial state,
    parameters, final state and accumulators, 8 bytes each, plus
    :data:`BATCH_BYTES_PER_PLANT`) above :data:`MAX_BATCH_BYTES`; return the estimate [bytes]."""
    need = float(plants) * (8.0 * n_values + BATCH_BYTES_PER_PLANT)
    if need > MAX_BATCH_BYTES:
        raise ResourceLimitError(
            f"a batch of {plants} closed loops needs about {need / 2**30:.3g} GiB ({n_values} "
            f"numbers and {BATCH_BYTES_PER_PLANT // 1024} kB of objects per plant); the limit is "
            f"{MAX_BATCH_BYTES / 2**30:g} GiB (fracctl.limits.MAX_BATCH_BYTES): split it into "
            f"batches of at most {int(MAX_BATCH_BYTES // (8.0 * n_values + BATCH_BYTES_PER_PLANT))}"
            " plants"
        )
    return int(need)
