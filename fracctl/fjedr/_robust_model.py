"""A plant as a Monte-Carlo model: :class:`PlantModel`, and :class:`ScenarioModel` for the paper's
closed loop (a scenario simulated by the compiled simulator).

Uncertain parameters of the paper's robot are those of the **true plant** (``scenario.robot``)
and the disturbance amplitude of eq (8), named by their scenario keys without the ``robot.``
prefix (:data:`fracctl.uncertainty.PLANT_PARAMETERS`). With no ``--percent`` and no
``--uncertainty FILE`` a study samples the plant's own uncertainty (a scenario's
``[uncertainty]`` table). The controller (gains, R_hat, kb_hat, link-length estimates) never
changes: a study asks how one fixed design copes with many plants.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from ..errors import ConfigError
from ..problem._metrics import ITAE
from ..problem._plant import Plant, as_plant
from ..problem._uncertainty import DEFAULT_PLANT_PARAMETERS, Uncertainty
from ._params import UNCERTAIN, with_values
from ._plant import FJEDRPlant
from ._urdf import URDFArm
from ._urdf_scenarios import URDF_DEFAULT_PARAMETERS

__all__ = ["KNOWN_PARAMETERS", "DEFAULT_PARAMETERS", "PlantModel", "ScenarioModel",
           "apply_parameters"]

#: The plant's uncertain parameters and the default list (:mod:`fracctl.uncertainty`).
KNOWN_PARAMETERS: tuple[str, ...] = UNCERTAIN
DEFAULT_PARAMETERS: tuple[str, ...] = DEFAULT_PLANT_PARAMETERS


def apply_parameters(scenario: Any, parameters: Mapping[str, Any]) -> Any:
    """The scenario with its true plant (and disturbance) set to ``parameters``.

    Only ``scenario.robot`` and ``scenario.disturbance`` change: the controller keeps its gains
    and estimates. Values are validated by the dataclasses (ConfigError when, e.g., a sampled
    mass is not positive).
    """
    for name in parameters:
        if name not in KNOWN_PARAMETERS:
            raise ConfigError(
                f"unknown uncertain parameter {name!r}; known parameters: {list(KNOWN_PARAMETERS)}"
            )
    return with_values(scenario, parameters)


class PlantModel:
    """Any :class:`~fracctl.plants.Plant` as the model of a study (its uncertain parameters,
    its evaluator, full runs of single samples)."""

    primary_metric = ITAE
    default_parameters: tuple[str, ...] | None = None

    def __init__(self, plant: Plant) -> None:
        self.plant = plant
        self.name = plant.name

    @property
    def known(self) -> tuple[str, ...]:
        return tuple(self.plant.nominal())

    def nominal(self) -> dict[str, np.ndarray]:
        return self.plant.nominal()

    def scenario_uncertainty(self) -> Uncertainty:
        """The plant's own uncertainty, the default of a study."""
        return self.plant.uncertainty

    def uniform_uncertainty(self, percent: float) -> Uncertainty:
        """Every default parameter uniform +-``percent`` %."""
        return Uncertainty.uniform(percent, self.default_parameters or self.known)

    def evaluator_spec(self) -> Any:
        """The plant's evaluator (compiled here once, shipped to every worker)."""
        return self.plant.evaluator()

    def apply(self, parameters: Mapping[str, Any]) -> Any:
        """The plant of one sample."""
        return self.plant.with_parameters(parameters)

    def resimulate(self, parameters: Mapping[str, Any]) -> Any:
        """Full run (signals where the plant has them) of one sample; never raises on
        divergence."""
        return self.apply(parameters).simulate()

    def to_dict(self) -> dict[str, Any]:
        return {"kind": "plant", "name": self.name, "plant": self.plant.to_dict()}


class ScenarioModel(PlantModel):
    """A scenario's closed loop over sampled true-plant parameters (module docstring).

    Parameters
    ----------
    scenario : Scenario
    threads : int
        CasADi map threads per task (1: one simulation at a time per worker process).
    """

    default_parameters = DEFAULT_PARAMETERS

    def __init__(self, scenario: Any, *, threads: int = 1) -> None:
        super().__init__(FJEDRPlant(scenario, threads=threads))
        self.scenario = self.plant.scenario
        if isinstance(self.scenario.robot.links, URDFArm):  # its links are the URDF's
            self.default_parameters = URDF_DEFAULT_PARAMETERS
        self.threads = self.plant.threads

    @classmethod
    def from_scenario(
        cls, scenario: Any, *, overrides: Mapping[str, Any] | None = None, threads: int = 1
    ) -> ScenarioModel:
        """From a Scenario, a built-in name or a TOML path, with optional dotted overrides."""
        if isinstance(scenario, ScenarioModel):
            return scenario
        plant = as_plant(scenario)
        if not isinstance(plant, FJEDRPlant):
            raise ConfigError(f"a scenario study needs a scenario; got {type(scenario).__name__}")
        sc = plant.scenario
        if overrides:
            sc = sc.with_overrides(dict(overrides))
        return cls(sc, threads=threads)

    @classmethod
    def from_manifest(cls, model: Mapping[str, Any]) -> ScenarioModel:
        """Rebuild from the ``model`` entry of ``study.json`` (for ``--resume``)."""
        from ._scenario import Scenario

        if model.get("kind") != "scenario" or "scenario" not in model:
            raise ConfigError(
                "study.json does not describe a scenario study (kind "
                f"{model.get('kind')!r}); resume it from Python with the same model"
            )
        return cls(Scenario.from_dict(model["scenario"]), threads=int(model.get("threads", 1)))

    def apply(self, parameters: Mapping[str, Any]) -> Any:
        """The scenario of one sample."""
        return apply_parameters(self.scenario, parameters)

    def resimulate(self, parameters: Mapping[str, Any]) -> Any:
        """Full run with signals of one sample (never raises on divergence)."""
        from .simulation import simulate

        return simulate(self.apply(parameters), progress=False, on_divergence="return")

    def to_dict(self) -> dict[str, Any]:
        return {"kind": "scenario", "name": self.name, "scenario": self.scenario.to_dict()}
