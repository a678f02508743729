"""What the tuner and the Monte-Carlo need from a plant: one small protocol, :class:`Plant`.

Data flow (each arrow one call on a plant; a plant is an immutable description)::

    plant.parameters()          tunable values by name  ->  SearchSpace (search_parameters,
                                                             space_presets), default_objective()
    candidate -> plant.gates()(candidate)   stability tests before anything is simulated
    plant.evaluator()           picklable spec, built once per worker: [values] -> [metrics]
                                (fracctl.execution runs it for ``tune`` and ``robust``)
    plant.with_parameters(v)    the plant with tuned or sampled values (dotted keys, or the
                                names of parameters() and nominal())
    plant.nominal(), .uncertainty   the uncertain parameters and their spread (robust)
    plant.robust()              the robust design (a RobustPlant) or None: nominal only
    plant.study_model()         the plant as the model of a Monte-Carlo study (robust)
    plant.simulate(), plant.write(path), plant.write_figures(runs, dir)   final evidence
    plant.summary_markdown(result, figures), .tuning_entries(result)   the tuner's report

Implementations: :class:`fracctl.fjedr.FJEDRPlant` (the paper's robot, from a
:class:`~fracctl.fjedr.Scenario`) and :class:`fracctl.lti.LTIPlant` (an FO transfer function
under an FO-PID); :func:`~fracctl.problem.as_plant` makes a plant of whatever a registered
plant kind loads (:mod:`fracctl.problem._registry`: a scenario, a built-in name, a TOML path,
a transfer function, a history header's table).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol, TypeAlias, runtime_checkable

import numpy as np

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from ..execution.tasks import EvaluatorSpec
    from ._objective import Objective
    from ._space import Parameter, SearchSpace
    from ._study import Model
    from ._uncertainty import Uncertainty

__all__ = ["Plant", "RobustPlant", "RobustGate", "PlantRun", "Gate", "GATE_OPTIONS",
           "check_gate_options"]

#: The settings ``tune`` passes to ``plant.gates(**options)``; a plant uses those it needs.
GATE_OPTIONS: frozenset[str] = frozenset(
    {"margin", "delta", "delta_s", "full", "inner", "delta_full", "searched"})


def check_gate_options(options: Mapping[str, Any], extra: frozenset[str] = frozenset()) -> None:
    """Raise :class:`~fracctl.errors.UnknownOptionError` (a TypeError) for a keyword of
    ``plant.gates()`` that is neither in :data:`GATE_OPTIONS` nor in ``extra``."""
    from ..errors import UnknownOptionError

    unknown = sorted(set(options) - GATE_OPTIONS - extra)
    if unknown:
        raise UnknownOptionError(f"gates() got unknown keyword(s) {unknown}; it takes "
                                 f"{sorted(GATE_OPTIONS | extra)}")


#: The stability tests of a candidate: ``{test: {"verdict", "margin", "threshold",
#: "criteria", ...}}``; a candidate that fails one is never evaluated.
Gate: TypeAlias = Callable[[Mapping[str, float]], dict[str, dict[str, Any]]]


class PlantRun(Protocol):
    """One full run of a plant (:meth:`Plant.simulate`): its metrics, signals where it has
    them (``t``, ``u``, ...)."""

    @property
    def metrics(self) -> Mapping[str, Any]:
        """The run's metrics by name."""
        ...


class RobustGate(Protocol):
    """The robust gate of a design over a plant set (e.g. the robot's
    :class:`~fracctl.fjedr.LinearGate`): ``gate(key, candidate)`` -> reports as :data:`Gate`;
    ``worst[key]`` the worst plants found for a candidate (plant values by name)."""

    worst: dict[str, list[dict[str, Any]]]

    def __call__(self, key: str, candidate: Mapping[str, float]) -> dict[str, dict[str, Any]]:
        """The gate's reports of one candidate (``key``: :func:`candidate_key`)."""
        ...

    def nominal_plant(self) -> dict[str, Any]:
        """The nominal plant's values (the first plant of every plant set)."""
        ...

    def settings(self) -> dict[str, Any]:
        """The gate's settings (in tuning.json and the history's header)."""
        ...


@runtime_checkable
class RobustPlant(Protocol):
    """What the robust design needs beyond :class:`Plant` (:meth:`Plant.robust`)."""

    def robust_space(self) -> SearchSpace:
        """The robust design's default search space."""
        ...

    def robust_gate(self, reference: Mapping[str, float],
                    limits: Mapping[str, float] | None = None) -> RobustGate:
        """The gate over the plant set for candidates completed by ``reference``, with the
        lower ``limits`` of its named constraints (:meth:`Plant.gate_constraints`)."""
        ...

    def check_uncertainty(self, space: SearchSpace, reference: Mapping[str, float],
                          limits: Mapping[str, float] | None = None) -> dict[str, Any]:
        """Refuse (TuningError) an uncertainty no design in ``space`` can hold."""
        ...


@runtime_checkable
class Plant(Protocol):
    """The protocol every plant implements (module docstring).

    Attributes
    ----------
    name : str
        Shown in reports and used in default output directory names.
    record_metrics : tuple of str or None
        Metrics kept in each tuning-history record (None: all of them).
    metric_units : mapping
        Units of the plant's metrics where they differ from the registry's
        (:data:`fracctl.problem.METRICS`; e.g. ITAE in s^2 of a unit step).
    default_budget : int or None
        The tuner's budget when none is given (None: the tuner's default).
    search_strategy : str
        ``"cmaes"`` (the tuner's), or ``"multistart"`` (:mod:`fracctl.tuning.polish`).
    search_initial : int or None
        Size of the initial design when none is given (None: the tuner's default).
    remedy : str or None
        What to change when no candidate passes the gates (the tuner's exit-1 message;
        None: the tuner's own advice).
    """

    name: str
    record_metrics: tuple[str, ...] | None
    metric_units: Mapping[str, str]
    search_strategy: str

    @property
    def default_budget(self) -> int | None:
        """The tuner's budget for this kind of plant (None: the tuner's default)."""
        ...

    @property
    def search_initial(self) -> int | None:
        """The size of the tuner's initial design for this plant (None: the tuner's)."""
        ...

    @property
    def remedy(self) -> str | None:
        """What to change when no candidate passes the gates (None: the tuner's advice)."""
        ...

    @property
    def uncertainty(self) -> Uncertainty | None:
        """The plant-parameter uncertainty that ``robust`` samples by default."""
        ...

    def parameters(self) -> dict[str, float]:
        """Tunable parameters and their current values, by the names a search space uses."""
        ...

    def search_parameters(self) -> Mapping[str, Parameter]:
        """Default :class:`~fracctl.problem.Parameter` (bounds, scale, grid) per name."""
        ...

    def space_presets(self) -> dict[str, tuple[str, ...]]:
        """Named search spaces (names of :meth:`parameters`); ``"default"`` is always there."""
        ...

    def default_objective(self) -> Objective:
        """The :class:`~fracctl.problem.Objective` tuned when none is given."""
        ...

    def check_objective(self, objective: Objective) -> None:
        """ConfigError when the objective or a constraint names no metric of this plant."""
        ...

    def check_horizon(self) -> None:
        """ConfigError, before anything runs, when the plant cannot be simulated as given."""
        ...

    def gate_threshold(self, delta: float) -> float:
        """The threshold the gates' messages quote, given the tuner's ``delta``."""
        ...

    def with_parameters(self, values: Mapping[str, Any], *, name: str | None = None) -> Plant:
        """A copy with ``values`` set (tunable or uncertain names, or full dotted keys)."""
        ...

    def gates(self, **options: Any) -> Gate:
        """The stability tests of a candidate (:data:`Gate`; options: :data:`GATE_OPTIONS`)."""
        ...

    def evaluator(self) -> EvaluatorSpec:
        """A picklable :class:`~fracctl.execution.EvaluatorSpec`: ``build()`` returns
        ``evaluate([values, ...]) -> [outcome, ...]`` (values as for :meth:`with_parameters`)."""
        ...

    def gate_constraints(self) -> dict[str, float]:
        """The robust gate's named constraints and their default lower limits (``{}``: the
        plant's gate has none); they are constraints of the objective too."""
        ...

    def gate_protects(self) -> dict[str, str]:
        """What each named gate constraint protects (the constraint table's wording)."""
        ...

    def nearest_stable(self, space: SearchSpace) -> str | None:
        """When every candidate failed the gates: where a stable design is (None: unknown)."""
        ...

    def binding_constraints(self, record: Any, objective: Objective, space: SearchSpace,
                            warnings: Sequence[str] = ()) -> dict[str, Any] | None:
        """What binds at the tuned design (None: the tuner's own account)."""
        ...

    def certify_design(self, tuned: Plant, objective: Objective, *, samples: int,
                       seed: int) -> dict[str, Any] | None:
        """The plant's own certification of ``tuned`` against this design (None: the
        tuner's Monte-Carlo, :func:`fracctl.tuning.certify.certify`)."""
        ...

    def certification_figure(self, entry: Mapping[str, Any]) -> Figure | None:
        """The plant's own figure of a certification entry (None: the tuner's)."""
        ...

    def robust(self) -> RobustPlant | None:
        """The robust design of this plant (a :class:`RobustPlant`), or None when it has
        none (no uncertainty model for a robust gate): the tuner then stays nominal."""
        ...

    def nominal(self) -> dict[str, np.ndarray]:
        """Nominal values of the parameters that may be uncertain."""
        ...

    def study_model(self) -> Model:
        """The plant as the model of a Monte-Carlo study (:func:`fracctl.robust`)."""
        ...

    def simulate(self) -> PlantRun:
        """One full run of this plant (its metrics; signals where it has them)."""
        ...

    def write(self, path: str | os.PathLike) -> Plant:
        """Write the plant to a file fracctl loads back; return the plant read back from it."""
        ...

    def write_figures(self, runs: Mapping[str, Any], directory: Path) -> dict[str, str]:
        """Figures comparing labelled runs of :meth:`simulate`; ``{figure: file name}``."""
        ...

    def tuning_figure(self, kind: str, runs: Mapping[str, Any]) -> Figure:
        """``TuningResult.plot(kind)`` of labelled runs: ``"error"`` or ``"voltage"``."""
        ...

    def starting_label(self) -> str:
        """What the starting point of a tuning of this plant is called ("paper gains" for a
        paper scenario with the paper's gains, else "starting gains")."""
        ...

    def tuning_table(self, result: Any) -> str | None:
        """The plant's own table of a tuning (None: the tuner's, ``TuningResult.table``)."""
        ...

    def summary_markdown(self, result: Any, figures: Mapping[str, str]) -> str:
        """``summary.md`` of a tuning of this plant (``result``: a TuningResult)."""
        ...

    def tuning_entries(self, result: Any) -> dict[str, Any]:
        """Entries this plant adds to ``tuning.json`` (none: ``{}``)."""
        ...

    def description(self) -> Any:
        """What a TuningResult shows as its ``scenario``: the frozen description of this plant
        (the robot's Scenario; the plant itself where it has no other)."""
        ...

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description (enough to rebuild the plant)."""
        ...
