"""Models a study samples and simulates (the protocol: :class:`fracctl.problem.Model`).

:class:`FunctionModel` evaluates a plain picklable function of the sampled parameters; it
makes the Monte-Carlo machinery usable for any model and is how the executors are tested.
:class:`PlantModel` is any :class:`~fracctl.problem.Plant` as a model (what
``plant.study_model()`` returns unless the plant has its own, as the paper's robot has:
:class:`fracctl.fjedr.ScenarioModel`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import ConfigError
from ..execution import CallableEvaluator, EvaluatorSpec
from ..problem._metrics import ITAE
from ..problem._plant import Plant
from ..problem._study import Model
from ..problem._uncertainty import Uncertainty

__all__ = ["Model", "FunctionModel", "PlantModel"]


@dataclass(frozen=True)
class FunctionModel:
    """A model given by nominal parameters and ``func(parameters) -> metrics``.

    Parameters
    ----------
    name : str
        Shown in reports and stored in ``study.json``.
    nominal_values : mapping
        Parameter name -> nominal value (scalar or array).
    func : callable
        Picklable (module-level) function of a dict name -> ndarray returning a metrics dict.
    """

    name: str
    nominal_values: Mapping[str, Any]
    func: Callable[[Mapping[str, np.ndarray]], Mapping[str, Any]]
    _nominal: dict[str, np.ndarray] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not self.nominal_values:
            raise ConfigError("a model needs at least one nominal parameter; got none")
        nom = {}
        for k, val in self.nominal_values.items():
            arr = np.atleast_1d(np.asarray(val, dtype=float))
            if not np.all(np.isfinite(arr)):
                raise ConfigError(f"nominal parameter {k!r} must be finite; got {val!r}")
            nom[str(k)] = arr
        object.__setattr__(self, "_nominal", nom)

    @property
    def known(self) -> tuple[str, ...]:
        """Names of the nominal parameters given."""
        return tuple(self._nominal)

    def nominal(self) -> dict[str, np.ndarray]:
        """Copies of the nominal parameter arrays."""
        return {k: v.copy() for k, v in self._nominal.items()}

    def evaluator_spec(self) -> EvaluatorSpec:
        """A CallableEvaluator of the model's function."""
        return CallableEvaluator(self.func)

    def resimulate(self, parameters: Mapping[str, Any]) -> Any:
        """None: a plain function has no signals to re-simulate."""
        return None

    def case_figures(self, result: Any, metric: str) -> dict[str, Any]:
        """None: a plain function has no signals to draw."""
        return {}

    def to_dict(self) -> dict[str, Any]:
        """Kind, name and nominal values (JSON-ready)."""
        return {
            "kind": "function",
            "name": self.name,
            "function": f"{self.func.__module__}.{self.func.__qualname__}",
            "nominal": {k: v.tolist() for k, v in self._nominal.items()},
        }


class PlantModel:
    """Any :class:`~fracctl.problem.Plant` as the model of a study (its uncertain parameters,
    its evaluator, full runs of single samples)."""

    primary_metric = ITAE
    default_parameters: tuple[str, ...] | None = None

    def __init__(self, plant: Plant) -> None:
        self.plant = plant
        self.name = plant.name

    @property
    def known(self) -> tuple[str, ...]:
        """The names of the plant's uncertain parameters."""
        return tuple(self.plant.nominal())

    def nominal(self) -> dict[str, np.ndarray]:
        """The plant's nominal values of its uncertain parameters."""
        return self.plant.nominal()

    def scenario_uncertainty(self) -> Uncertainty | None:
        """The plant's own uncertainty, the default of a study."""
        return self.plant.uncertainty

    def uniform_uncertainty(self, percent: float) -> Uncertainty:
        """Every default parameter uniform +-``percent`` %."""
        return Uncertainty.uniform(percent, self.default_parameters or self.known)

    def evaluator_spec(self) -> EvaluatorSpec:
        """The plant's evaluator (compiled here once, shipped to every worker)."""
        return self.plant.evaluator()

    def apply(self, parameters: Mapping[str, Any]) -> Any:
        """The plant of one sample."""
        return self.plant.with_parameters(parameters)

    def resimulate(self, parameters: Mapping[str, Any]) -> Any:
        """Full run (signals where the plant has them) of one sample; never raises on
        divergence."""
        return self.apply(parameters).simulate()

    def case_figures(self, result: Any, metric: str) -> dict[str, Any]:
        """None here: a plant without its own model has no worst-case figures."""
        return {}

    def to_dict(self) -> dict[str, Any]:
        """Kind, name and the plant's table (JSON-ready; how a study is resumed)."""
        return {"kind": "plant", "name": self.name, "plant": self.plant.to_dict()}
