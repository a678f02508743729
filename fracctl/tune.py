"""Gain tuning under the stability constraint: ``fracctl.tune(scenario, ...) -> TuningResult``.

The engine lives in :mod:`fracctl.tuning` (space, objective, history, search, problem,
result); this module is its public face.  In short::

    candidate (kd, kp, ki, gamma [, c1, rho, epsilon])
        -> stability test, |arg w| > pi/(2m) + delta, on the paper's eq (33) AND the true
           per-joint loop (notes section 4)   -- fails: rejected, never simulated
        -> compiled simulation (metrics only)  -- ITAE subject to |u| <= v_max, no
           saturation in steady state, no chatter, no divergence
        -> CMA-ES (seeded) asks the next population; the history is written as it goes

See :func:`fracctl.tuning.core.tune` for the parameters.

``fracctl.tune`` is both this module and the function: the module is callable, so
``fracctl.tune(scenario)`` works whichever was imported first.
"""

from __future__ import annotations

import sys
import types

from .tuning.core import DEFAULT_BUDGET, DEFAULT_DELTA, DEFAULT_SCENARIO, tune
from .tuning.objective import Constraint, Objective, default_objective
from .tuning.result import TuningResult
from .tuning.space import DEFAULT_PARAMETERS, Parameter, SearchSpace, default_space

__all__ = [
    "tune",
    "TuningResult",
    "SearchSpace",
    "Parameter",
    "Objective",
    "Constraint",
    "default_space",
    "default_objective",
    "DEFAULT_PARAMETERS",
    "DEFAULT_BUDGET",
    "DEFAULT_DELTA",
    "DEFAULT_SCENARIO",
]


class _CallableModule(types.ModuleType):
    """``import fracctl.tune`` binds this module to ``fracctl.tune``; calling it tunes."""

    def __call__(self, *args, **kwargs) -> TuningResult:
        return tune(*args, **kwargs)


sys.modules[__name__].__class__ = _CallableModule
