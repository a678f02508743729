"""What a Monte-Carlo study samples and simulates: the :class:`Model` protocol.

A model has

* ``name`` and ``to_dict()`` (written to ``study.json`` so a study can be resumed and audited);
* ``known``: the names of the parameters that may be uncertain, and ``nominal()``: their
  nominal values (arrays, one entry per joint);
* ``evaluator_spec()``: the picklable spec every worker builds once
  (:mod:`fracctl.execution`);
* ``resimulate(parameters)``: a full run with signals for one sample (the worst-case
  trajectories of the report), or ``None`` where the model has no signals;
* ``case_figures(result, metric)``: the figures of the study's worst cases (none: ``{}``).

A plant's model is :meth:`fracctl.problem.Plant.study_model`;
:class:`fracctl.robustness.FunctionModel` evaluates a plain function of the parameters.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from ..execution.tasks import EvaluatorSpec

__all__ = ["Model"]


@runtime_checkable
class Model(Protocol):
    """The model of a Monte-Carlo study (module docstring)."""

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

    def case_figures(self, result: Any, metric: str) -> dict[str, Figure]:
        """Figures of the worst cases of a study (``result``: a RobustResult) judged by
        ``metric``; ``{}`` when the model has no signals to draw."""
        ...

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description of the model (stored in study.json)."""
        ...
