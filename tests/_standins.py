"""Stand-ins shared by the tests: picklable closed-form 'closed loops' of sampled parameters.

Module-level functions, so that worker processes (local pools, Dask workers, subprocess
scripts) import them by name. Each maps a sample's parameters to a metrics dict in closed form,
so the statistics of a study can be checked against an independent count.
"""

from __future__ import annotations

import math
import os
import time
from pathlib import Path

import numpy as np

#: Nominal parameters of the executor stand-ins (a two-joint motor).
NOMINAL = {"R": [1.6, 1.6], "k_b": [0.26, 0.26]}
#: Nominal parameters of the study stand-in (with a mass and a one-entry disturbance).
STUDY_NOMINAL = {"R": [1.6, 1.6], "k_b": [0.26, 0.26], "m": [15.0, 6.0], "phi": [0.0]}
#: Environment variable naming a marker file: the first worker to see it absent dies.
KILL_MARKER = "FRACCTL_TEST_KILL_MARKER"


def _ratios(p) -> tuple[np.ndarray, np.ndarray]:
    return np.asarray(p["R"]) / 1.6, np.asarray(p["k_b"]) / 0.26


def metrics_of(p):
    """Closed form of the sampled parameters; with ``$FRACCTL_TEST_KILL_MARKER`` set, the first
    process to evaluate a sample dies in the middle of its batch."""
    r, kb = _ratios(p)
    marker = os.environ.get(KILL_MARKER)
    if marker and not Path(marker).exists():
        Path(marker).write_text(str(os.getpid()))
        os._exit(17)
    return {"err": float(np.sum(np.log(r) ** 2) + np.prod(kb)), "chatter": float(1 - r.min())}


def slow_metrics(p):
    """A closed form that takes 50 ms (to interrupt a study or lose workers in the middle)."""
    time.sleep(0.05)
    r, _ = _ratios(p)
    return {"err": float(np.sum(np.log(r) ** 2)), "chatter": float(1 - r.min())}


def study_closed_form(p):
    """Failures, divergence, chatter and saturation decided by the parameters in closed form."""
    r, kb = _ratios(p)
    if r[0] > 1.08:
        raise ValueError(f"R[0] = {p['R'][0]:.4f} out of the model's range")
    diverged = bool(r[1] < 0.92)
    return {
        "err": math.inf if diverged else float(np.sum((r - 1) ** 2) + np.sum(kb)),
        "chatter": float(np.max(1.0 - r)),  # > 0.05 when a resistance is 5 % low
        "saturated_fraction_ss": float(max(0.0, kb[0] - 1.0)),
        "diverged": diverged,
    }


def eoc(errors, refinement: float = 2.0) -> float:
    """Experimental order of convergence: the least-squares slope of -log(error) against the
    refinement level (grids refined by ``refinement`` each time)."""
    e = np.log(np.asarray(errors, dtype=float)) / np.log(refinement)
    return float(-np.polyfit(np.arange(e.size), e, 1)[0])
