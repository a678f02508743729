"""FO system identification: from a measured record (or a frequency response) to an FO model,
with the uncertainty the fit leaves.

Modules, each with one job::

    _data.py         read CSV / NPZ, check the record, subtract the operating point
    _templates.py    fopdt, fo1, fo2 and transfer-function text with named free parameters
    _simulate.py     the model's exact response (convolution quadrature) to the held input
    _starts.py       data-driven starting values (gain, delay, time constant)
    _fit.py          multi-start bounded least squares (scipy, trust region reflective)
    _uncertainty.py  standard errors, 95 % intervals, AIC/BIC, NRMSE fit, bootstrap, the box
                     of plants for ``tune --plant-uncertainty``
    _frequency.py    the fit of a frequency response on log magnitude and phase
    _result.py       IdentificationResult, identification.json, model.toml, summary.md
    _figures.py      data and fit, residuals with their autocorrelation, Bode with its band
    _api.py          identify(t, u, y, model=...)

``fracctl.identify(t, u, y)`` fits the three templates and keeps the one AIC prefers;
``fracctl identify DATA --time COL --input COL --output COL`` is the command.
"""

from __future__ import annotations

import sys
import types
from typing import Any

from ._api import DEFAULT_TEMPLATES, ConvergenceWarning, identify
from ._data import IdentificationData, prepare, read_table
from ._frequency import identify_frequency
from ._result import IdentificationResult, fitted_uncertainty
from ._templates import Template, template

__all__ = [
    "identify",
    "identify_frequency",

    "IdentificationResult",
    "fitted_uncertainty",
    "IdentificationData",
    "ConvergenceWarning",
    "DEFAULT_TEMPLATES",
    "Template",
    "template",
    "prepare",
    "read_table",
]


class _CallableModule(types.ModuleType):
    """This package, callable as :func:`identify` (``fracctl.identify(t, u, y)``): the
    function and the package share the name ``fracctl.identify``."""

    def __call__(self, *args: Any, **kwargs: Any) -> IdentificationResult:
        return identify(*args, **kwargs)


sys.modules[__name__].__class__ = _CallableModule
