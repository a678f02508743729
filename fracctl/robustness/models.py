"""What a study samples and simulates: a *model* couples nominal parameters and an evaluator.

A model has

* ``name`` and ``to_dict()`` (written to ``study.json`` so a study can be resumed and audited);
* ``known``: the names of the parameters that may be uncertain, and ``nominal()``: their
  nominal values (arrays, one entry per joint);
* ``evaluator_spec()``: the picklable spec every worker builds once
  (:mod:`fracctl.execution`);
* ``resimulate(parameters)``: a full run with signals for one sample (the worst-case
  trajectories of the report), or ``None`` where the model has no signals.

:class:`FunctionModel` evaluates a plain picklable function of the sampled parameters; it
makes the Monte-Carlo machinery usable for any model and is how the executors are tested.
The closed loop of the paper is :class:`fracctl.robustness.scenario_model.ScenarioModel`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from ..errors import ConfigError
from ..execution import CallableEvaluator, EvaluatorSpec

__all__ = ["Model", "FunctionModel"]


class Model(Protocol):
    name: str

    @property
    def known(self) -> tuple[str, ...]:
        """Names of the parameters that may be uncertain."""
        ...

    def nominal(self) -> dict[str, np.ndarray]:
        """Nominal value of every known parameter."""
        ...

    def evaluator_spec(self) -> EvaluatorSpec:
        """The picklable evaluator of sampled parameter sets (see fracctl.execution)."""
        ...

    def resimulate(self, parameters: Mapping[str, Any]) -> Any:
        """A full run with signals for one parameter set (worst cases), or None."""
        ...

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description of the model (stored in study.json)."""
        ...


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

    def to_dict(self) -> dict[str, Any]:
        """Kind, name and nominal values (JSON-ready)."""
        return {
            "kind": "function",
            "name": self.name,
            "function": f"{self.func.__module__}.{self.func.__qualname__}",
            "nominal": {k: v.tolist() for k, v in self._nominal.items()},
        }
