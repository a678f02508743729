"""The robot as a Monte-Carlo model: :class:`ScenarioModel` (defined with the plant in
:mod:`fracctl.fjedr._plant`), and the names of its uncertain parameters.

Kept as the home of the study's names that ``fracctl.robustness.scenario_model`` had
(deprecated, ``CHANGELOG.md``).
"""

from __future__ import annotations

from ..problem._uncertainty import DEFAULT_PLANT_PARAMETERS
from ..robustness.models import PlantModel
from ._plant import KNOWN_PARAMETERS, ScenarioModel, apply_parameters

__all__ = ["KNOWN_PARAMETERS", "DEFAULT_PARAMETERS", "PlantModel", "ScenarioModel",
           "apply_parameters"]

#: The default uncertain parameters of a study of the robot (:mod:`fracctl.problem`).
DEFAULT_PARAMETERS: tuple[str, ...] = DEFAULT_PLANT_PARAMETERS
