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
    plant.simulate(), plant.write(path), plant.write_figures(runs, dir)   final evidence

Implementations: :class:`~fracctl.plants.fjedr.FJEDRPlant` (the paper's robot, from a
:class:`~fracctl.scenario.Scenario`) and :class:`~fracctl.plants.lti.LTIPlant` (an FO transfer
function under an FO-PID); :func:`as_plant` makes a plant of a scenario, name or TOML path.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np

__all__ = ["Plant", "as_plant", "GATE_OPTIONS", "check_gate_options"]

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


@runtime_checkable
class Plant(Protocol):
    """The protocol every plant implements (module docstring).

    Attributes
    ----------
    name : str
        Shown in reports and used in default output directory names.
    record_metrics : tuple of str or None
        Metrics kept in each tuning-history record (None: all of them).
    uncertainty : fracctl.uncertainty.Uncertainty
        The plant's own uncertainty set (what ``robust`` samples by default).
    """

    name: str
    record_metrics: tuple[str, ...] | None

    @property
    def uncertainty(self) -> Any:
        """The plant-parameter uncertainty that ``robust`` samples by default."""
        ...

    def parameters(self) -> dict[str, float]:
        """Tunable parameters and their current values, by the names a search space uses."""
        ...

    def search_parameters(self) -> Mapping[str, Any]:
        """Default :class:`~fracctl.tuning.space.Parameter` (bounds, scale, grid) per name."""
        ...

    def space_presets(self) -> dict[str, tuple[str, ...]]:
        """Named search spaces (names of :meth:`parameters`); ``"default"`` is always there."""
        ...

    def default_objective(self) -> Any:
        """The :class:`~fracctl.tuning.objective.Objective` tuned when none is given."""
        ...

    def with_parameters(self, values: Mapping[str, Any], *, name: str | None = None) -> Plant:
        """A copy with ``values`` set (tunable or uncertain names, or full dotted keys)."""
        ...

    def gates(self, **options: Any) -> Callable[[Mapping[str, float]], dict[str, dict]]:
        """The stability tests of a candidate: ``{test: {"verdict", "margin", "threshold",
        "criteria", ...}}``; a candidate that fails one is never evaluated."""
        ...

    def evaluator(self) -> Any:
        """A picklable :class:`~fracctl.execution.EvaluatorSpec`: ``build()`` returns
        ``evaluate([values, ...]) -> [outcome, ...]`` (values as for :meth:`with_parameters`)."""
        ...

    def nominal(self) -> dict[str, np.ndarray]:
        """Nominal values of the parameters that may be uncertain."""
        ...

    def simulate(self) -> Any:
        """One full run of this plant (an object with ``metrics``; signals where it has them)."""
        ...

    def write(self, path: str | os.PathLike) -> Plant:
        """Write the plant to a file fracctl loads back; return the plant read back from it."""
        ...

    def write_figures(self, runs: Mapping[str, Any], directory: Path) -> dict[str, str]:
        """Figures comparing labelled runs of :meth:`simulate`; ``{figure: file name}``."""
        ...

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description (enough to rebuild the plant)."""
        ...


def as_plant(target: Any) -> Plant:
    """A plant from a :class:`Plant` (returned as is), a Scenario, a built-in name or a path."""
    if isinstance(target, Plant):
        return target
    from ..fjedr._plant import FJEDRPlant
    from ..fjedr._scenario import as_scenario

    if isinstance(target, str | os.PathLike) and _is_lti_file(Path(target)):
        from ..lti._plant import load_lti

        return load_lti(target)
    return FJEDRPlant(as_scenario(target))


def _is_lti_file(path: Path) -> bool:
    """A TOML file whose first table is ``[plant]`` (what LTIPlant.write writes)."""
    if path.suffix != ".toml" or not path.is_file():
        return False
    import tomllib

    from .._support.io import read_text
    from ..errors import FracctlError

    try:
        return "plant" in tomllib.loads(read_text(path, "plant file"))
    except (FracctlError, tomllib.TOMLDecodeError, RecursionError):
        return False
