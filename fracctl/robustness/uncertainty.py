"""The uncertainty description of :mod:`fracctl.uncertainty`, re-exported for the Monte-Carlo
package (``from fracctl.robustness.uncertainty import Uncertainty`` keeps working).

There is one class: :class:`fracctl.uncertainty.Uncertainty` is what a scenario's
``[uncertainty]`` table holds and what :func:`fracctl.robust` samples.  It lives outside
:mod:`fracctl.robustness` so that :mod:`fracctl.scenario` can hold one without importing the
Monte-Carlo machinery (the import graph stays acyclic).
"""

from __future__ import annotations

from ..uncertainty import (
    DEFAULT_PLANT_PARAMETERS,
    DISTRIBUTIONS,
    PLANT_PARAMETERS,
    ParameterUncertainty,
    Uncertainty,
    as_uncertainty,
    plant_uncertainty,
)

__all__ = [
    "DISTRIBUTIONS",
    "PLANT_PARAMETERS",
    "DEFAULT_PLANT_PARAMETERS",
    "ParameterUncertainty",
    "Uncertainty",
    "as_uncertainty",
    "plant_uncertainty",
]
