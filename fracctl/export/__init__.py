"""From design to hardware: the tuned controller as dependency-free C99 and plain Python.

:func:`export` takes a design (a scenario, a robot tuning, or an FO-PID of a transfer-function
plant), samples it at a rate with a bounded fractional memory (:mod:`._memory`: ``soe``,
``oustaloup``, ``gl-short``), writes ``fracctl_controller.h/.c``, ``controller.py``,
``test_vectors.csv`` and ``export.json`` from one expression graph of the step (:mod:`._graph`,
so C and Python agree to the bit), and verifies the exported controller in the closed loop
against the project's continuous plant (:mod:`._fopid`, :mod:`._robot`, :mod:`._verify`).

``docs/guide/export.md`` is the user's guide.
"""

from __future__ import annotations

import sys
import types
from typing import Any

from ._export import FILES, MAX_RATE_HZ, ExportResult, export
from ._memory import METHODS

__all__ = ["export", "ExportResult", "FILES", "METHODS", "MAX_RATE_HZ"]


class _CallableModule(types.ModuleType):
    """``fracctl.export`` is this package once imported (Python binds a subpackage to its
    parent's attribute); calling it calls :func:`export`, so ``fracctl.export(...)`` works
    whichever object the attribute holds."""

    def __call__(self, *args: Any, **kwargs: Any) -> ExportResult:
        return export(*args, **kwargs)


sys.modules[__name__].__class__ = _CallableModule
