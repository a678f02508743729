"""``fracctl.robust``: Monte-Carlo robustness of a design under plant uncertainty (issue 6).

The implementation lives in :mod:`fracctl.robustness` (one module per job); this module is the
public entry point::

    import fracctl
    res = fracctl.robust("paper-sim2", uncertainty=10, samples=200, seed=1)
    res.fractions            # {"diverged": ..., "saturated": ..., "chattering": ..., "failed": ...}
    res.metrics["itae"]      # mean, quantiles, worst case and the parameters that produced it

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
