"""``fracctl.robust``: Monte-Carlo robustness of a design under plant uncertainty (issue 6).

The implementation lives in :mod:`fracctl.robustness` (one module per job); this module is the
public entry point::

    import fracctl
    res = fracctl.robust("paper-sim2", uncertainty=10, samples=200, seed=1)
    res.fractions            # {"diverged": ..., "saturated": ..., "chattering": ..., "failed": ...}
    res.metrics["itae"]      # mean, quantiles, worst case and the parameters that produced it

What a study of the paper's design shows (tests/test_robust_sim.py): the chatter of
paper-notes section 5 appears for every plant whose armature resistance falls below the
controller's fixed estimate R_hat = 0.9 R_nominal; in the sampled loop (zero-order hold,
h = 2e-4 s) the boundary sits slightly above the continuous-time one, near R = 1.04 R_hat, and a
joint that chatters drags the other one with it.  With the paper's "10 %" spread (R uniform in
[0.9, 1.1] R_nominal per joint) about a third of the plants fall below it: 45 of 120 sampled
paper-sim2 plants chattered (seed 5, 1 s horizon), the same with R alone or every parameter
uncertain, against 1 - (1 - 0.18)^2 = 0.33 expected from the boundary.

The module itself is callable (``fracctl.robust(...)`` is :func:`robust` whether
``fracctl.robust`` resolved to this module or to the function), because ``fracctl`` exports
the function ``robust`` under the same name as this module.
"""

from __future__ import annotations

import sys
import types

from .robustness import (
    DaskExecutor,
    FunctionModel,
    LocalExecutor,
    ParameterUncertainty,
    RobustResult,
    SerialExecutor,
    Uncertainty,
    robust,
)

__all__ = [
    "robust",
    "RobustResult",
    "Uncertainty",
    "ParameterUncertainty",
    "FunctionModel",
    "SerialExecutor",
    "LocalExecutor",
    "DaskExecutor",
]


class _CallableModule(types.ModuleType):
    """Let ``fracctl.robust(...)`` work when the attribute is bound to this module."""

    def __call__(self, *args, **kwargs) -> RobustResult:
        return robust(*args, **kwargs)


sys.modules[__name__].__class__ = _CallableModule
