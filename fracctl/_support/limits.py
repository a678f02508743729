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
           "MAX_WEIGHTS", "MAX_JSONL_BYTES", "MAX_URDF_JOINTS", "MAX_PLANT_DEGREE",
           "MAX_PLANT_TERMS", "MAX_PLANT_COEFFICIENT", "check_plant_size", "MAX_RESPONSE_BYTES",
           "check_response_samples", "MAX_BATCH_BYTES", "BATCH_BYTES_PER_PLANT", "check_batch",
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
#: bytes of a JSON-lines log read back (a tuning history, Monte-Carlo results; about 1 kB per
#: record: a million records); the file is held in memory once while its lines are parsed
MAX_JSONL_BYTES = 2**30
#: joints of one URDF (the UR5 has 8, a humanoid about 40; a 2000-joint chain overflowed
#: CasADi's thread-local stack)
MAX_URDF_JOINTS = 200
#: largest degree (highest order of s) of a plant tuned by ``fracctl tune --plant``
MAX_PLANT_DEGREE = 20
#: most terms (numerator and denominator) of such a plant
MAX_PLANT_TERMS = 64
#: largest magnitude (and inverse of the smallest) of such a plant's coefficients
MAX_PLANT_COEFFICIENT = 1e100
#: bytes of one convolution-quadrature time response (:mod:`fracctl.fotf.cq`)
MAX_RESPONSE_BYTES = 2 * 2**30
#: its bytes per point of the FFT circle (m = the power of two >= 2 n for n samples):
#: measured 462 MB for n = 2e6 (m = 4.2e6) and 908 MB for 4e6, a step response of
#: 1/(s^0.5+1); a delayed loop 513 MB for 2e6
RESPONSE_BYTES_PER_POINT = 128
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


def check_plant_size(G: object) -> None:
    """Refuse a plant (an FO transfer function) of degree above :data:`MAX_PLANT_DEGREE` or
    with more than :data:`MAX_PLANT_TERMS` terms, before a tuning search starts.

    The stability gate of every candidate tests a pseudo-polynomial of the plant's degree plus
    the controller's, in w = s^q with q the orders' common step: ``1/(s+1)^1000`` cost 2.5 s
    per candidate and no candidate was ever decided.
    """
    num, den = G.num, G.den  # type: ignore[attr-defined]
    coefs = [abs(c) for c, _ in (*num.terms, *den.terms) if c]
    if coefs and (max(coefs) > MAX_PLANT_COEFFICIENT or min(coefs) < 1 / MAX_PLANT_COEFFICIENT):
        worst = max(coefs) if max(coefs) > MAX_PLANT_COEFFICIENT else min(coefs)
        raise ResourceLimitError(
            f"the plant has a coefficient of magnitude {worst:.3g}, outside [1/"
            f"{MAX_PLANT_COEFFICIENT:g}, {MAX_PLANT_COEFFICIENT:g}] (fracctl.limits."
            "MAX_PLANT_COEFFICIENT): its products with the controller and its responses "
            "overflow double precision; scale the plant's time or gain units"
        )
    degree = max(float(num.degree), float(den.degree))
    terms = len(num.terms) + len(den.terms)
    if degree > MAX_PLANT_DEGREE or terms > MAX_PLANT_TERMS:
        raise ResourceLimitError(
            f"the plant has degree {degree:g} and {terms} terms; every candidate's stability "
            f"test grows with both (1/(s+1)^1000: 2.5 s per candidate, none decided); the "
            f"limits are degree {MAX_PLANT_DEGREE} and {MAX_PLANT_TERMS} terms "
            "(fracctl.limits.MAX_PLANT_DEGREE, MAX_PLANT_TERMS)"
        )


def check_response_samples(n: int, what: str = "timepts") -> int:
    """Refuse a convolution-quadrature response of ``n`` samples whose memory estimate
    (:data:`RESPONSE_BYTES_PER_POINT` per point of its FFT circle of m >= 2 n points) exceeds
    :data:`MAX_RESPONSE_BYTES`; return ``n``."""
    m = 1 << max(int(math.ceil(math.log2(2 * max(n, 1)))), 4)
    need = RESPONSE_BYTES_PER_POINT * m
    if need > MAX_RESPONSE_BYTES:
        raise ResourceLimitError(
            f"{what}: a time response of {n} samples needs about {need / 2**30:.3g} GiB "
            f"(an FFT circle of {m} points, {RESPONSE_BYTES_PER_POINT} bytes each); the limit "
            f"is {MAX_RESPONSE_BYTES / 2**30:g} GiB (fracctl.limits.MAX_RESPONSE_BYTES): use "
            "fewer samples or a shorter horizon"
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
