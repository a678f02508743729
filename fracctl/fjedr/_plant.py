"""The paper's flexible-joint electrically driven robot as a :class:`~fracctl.plants.Plant`.

:class:`FJEDRPlant` wraps a :class:`~fracctl.scenario.Scenario` (robot, two-loop controller,
reference, simulation settings, uncertainty): its tunable parameters are the controller's gains
(:mod:`fracctl.plants.fjedr_params`), its gates the stability tests of
:class:`~fracctl.plants.fjedr_gates.StabilityTests`, its evaluator the compiled closed loop
(:class:`FJEDREvaluator`, metrics only, one binary per structure) and its file a scenario TOML.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, cast

import numpy as np

from ..errors import ConfigError
from ..execution import outcome_ok
from ..problem import _metrics as mk
from ..problem._objective import Objective, default_objective
from ..problem._space import DEFAULT_PARAMETERS, INNER, PRESETS, Parameter, SearchSpace
from ..problem._uncertainty import DEFAULT_PLANT_PARAMETERS, Uncertainty
from ..robustness.models import PlantModel
from ._gates import StabilityTests
from ._params import UNCERTAIN, tunable_values, uncertain_values, with_values
from ._plantset import LinearGate
from ._scenario import Scenario, as_scenario, builtin_scenarios, load_scenario
from ._urdf import URDFArm
from ._urdf_scenarios import URDF_DEFAULT_PARAMETERS

__all__ = ["FJEDRPlant", "FJEDREvaluator", "RECORD_METRICS", "ScenarioModel",
           "apply_parameters", "KNOWN_PARAMETERS"]

#: The plant's uncertain parameters and the default list of a study (:mod:`fracctl.problem`).
KNOWN_PARAMETERS: tuple[str, ...] = UNCERTAIN
DEFAULT_STUDY_PARAMETERS: tuple[str, ...] = DEFAULT_PLANT_PARAMETERS
#: The gains whose values name a paper scenario's design ("paper gains").
_GAIN_NAMES = ("kd", "kp", "ki", "gamma", "c1", "rho", "epsilon")

#: Metrics kept in every tuning-history record.
RECORD_METRICS: tuple[str, ...] = (
    mk.ITAE, mk.TS_ERROR_MAX_SS_M, mk.TS_ERROR_RMS_SS_M, mk.JS_ERROR_MAX_SS_RAD,
    mk.JS_ERROR_RMS_SS_RAD, mk.U_PEAK_V, mk.U_PEAK_SS_V, mk.V_DEMAND_PEAK_V, mk.SATURATED_FRACTION,
    mk.SATURATED_FRACTION_SS, mk.CHATTER, mk.DIVERGED,
)


@dataclasses.dataclass(frozen=True)
class FJEDREvaluator:
    """Evaluator spec of the compiled closed loop (:class:`fracctl.simulation.CompiledSimulator`).

    ``build()`` returns ``evaluate([values, ...])``: each entry (tunable or uncertain names,
    :func:`~fracctl.plants.fjedr_params.with_values`) is applied to ``scenario`` and simulated,
    metrics only, entries of one structure in one batch call. Shipped once per worker; it
    carries the compiled shared object's bytes, so a worker whose cache lacks the binary installs
    it (atomically, same name) instead of compiling; a worker with another CasADi version or
    other sources computes another name and compiles its own. ``threads > 1`` evaluates a batch
    with CasADi's GIL-free ``map(B, "thread", k)``.
    """

    scenario: Any
    binary: bytes | None = None
    binary_name: str | None = None
    threads: int = 1
    key: str = ""
    # the batch's SIMD lane kernels (simulation._lanes), shipped like binary
    lanes_binary: bytes | None = None
    lanes_binary_name: str | None = None

    def __post_init__(self) -> None:
        if not self.key:
            from .simulation import cache_key

            skey = cache_key(self.scenario)
            content = hashlib.sha256(self.scenario.to_json().encode()).hexdigest()[:16]
            object.__setattr__(self, "key", f"simulator:{skey}:{content}:{self.threads}")

    def _install_binary(self) -> None:
        from .simulation._cache import install

        for name, data in ((self.binary_name, self.binary),
                           (self.lanes_binary_name, self.lanes_binary)):
            if name and data:
                install(name, data)

    def prepare(self, entries: Sequence[Mapping[str, Any]]) -> list[Exception | None]:
        """In the driver, before dispatch: validate each entry (the exception, or None) and
        compile the binary of every structure first needed, so workers only load it."""
        from ..errors import FracctlError
        from .simulation import CompiledSimulator

        out: list[Exception | None] = []
        for values in entries:
            try:
                CompiledSimulator.for_scenario(with_values(self.scenario, values))
                out.append(None)
            except FracctlError as exc:
                out.append(exc)
        return out

    def build(self) -> Any:
        """``evaluate(entries) -> [outcome, ...]`` (the simulator is loaded here, once)."""
        from .simulation import CompiledSimulator, cache_key

        self._install_binary()
        base = self.scenario
        CompiledSimulator.for_scenario(base)
        threads = self.threads

        def evaluate(entries: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
            scenarios = [with_values(base, values) for values in entries]
            groups: dict[str, list[int]] = {}
            for i, sc in enumerate(scenarios):
                groups.setdefault(cache_key(sc), []).append(i)
            out: list[Any] = [None] * len(scenarios)
            for members in groups.values():
                sim = CompiledSimulator.for_scenario(scenarios[members[0]])
                metrics = sim.run_batch([scenarios[i] for i in members], threads=threads)
                for i, m in zip(members, metrics, strict=True):
                    out[i] = outcome_ok(m)
            return out

        return evaluate


class FJEDRPlant:
    """The paper's robot under its two-loop controller, described by a scenario.

    Parameters
    ----------
    scenario : Scenario, str or path
        A scenario, a built-in name or a TOML path (:func:`fracctl.scenario.as_scenario`).
    threads : int
        CasADi map threads per evaluation batch (1: one simulation at a time per worker).
    """

    def __init__(self, scenario: Scenario | str | os.PathLike, *, threads: int = 1) -> None:
        from .._support.validate import integer

        self.scenario = as_scenario(scenario)
        self.threads = integer("threads", threads, 1)
        self.name = self.scenario.name
        self.record_metrics: tuple[str, ...] | None = RECORD_METRICS
        self._spec: FJEDREvaluator | None = None

    #: Units of the metrics: the registry's (:data:`fracctl.problem.METRICS`).
    metric_units: Mapping[str, str] = {}
    #: The tuner's search strategy for the robot (its default, CMA-ES).
    search_strategy: str = "cmaes"

    @property
    def remedy(self) -> str | None:
        """What to change when nothing passes the gates: None, the tuner's advice is the
        robot's."""
        return None

    @property
    def default_budget(self) -> int | None:
        """None: the tuner's own default budget (a robust or a nominal one)."""
        return None

    @property
    def search_initial(self) -> int | None:
        """None: the tuner's own initial design."""
        return None

    def __repr__(self) -> str:
        return f"FJEDRPlant({self.name!r})"

    @property
    def uncertainty(self) -> Uncertainty | None:
        """The scenario's ``[uncertainty]`` table."""
        return self.scenario.uncertainty

    # -- tuning ----------------------------------------------------------------------------
    def parameters(self) -> dict[str, float]:
        """``kd, kp, ki, gamma, c1, rho, epsilon`` of the controller."""
        return tunable_values(self.scenario)

    def search_parameters(self) -> Mapping[str, Parameter]:
        """Default bounds and scales (:data:`fracctl.tuning.space.DEFAULT_PARAMETERS`)."""
        return DEFAULT_PARAMETERS

    def space_presets(self) -> dict[str, tuple[str, ...]]:
        """``default``/``outer``: the outer gains; ``all``: outer and inner."""
        return dict(PRESETS)

    def default_objective(self) -> Objective:
        """ITAE under the voltage, saturation, chatter and divergence constraints."""
        return default_objective(self.scenario.controller.v_max)

    def with_parameters(self, values: Mapping[str, Any], *,
                        name: str | None = None) -> FJEDRPlant:
        """The plant with tunable and/or uncertain values set."""
        return FJEDRPlant(with_values(self.scenario, values, name=name), threads=self.threads)

    def check_horizon(self) -> None:
        """Refuse, before any simulation, a horizon over which the fractional operator's memory
        cannot reach ``controller.operator_tol`` at the scenario's order: the operator's own
        ConfigError, raised once here instead of in every worker (forked workers inherit the
        verified modes)."""
        from .simulation._structure import SimStructure

        sc = self.scenario
        SimStructure.from_scenario(sc).family().modes(sc.controller.gamma)

    def gate_threshold(self, delta: float) -> float:
        """The tuner's ``delta`` (the margin the gates require)."""
        return delta

    def check_objective(self, objective: Objective) -> None:
        """ConfigError when the objective or a constraint names no simulation metric (the
        registry :data:`fracctl.metrics.METRICS`), before any candidate is simulated."""
        from ..errors import ConfigError
        from ..problem._metrics import METRICS
        from ._plantset import GATE_CONSTRAINTS

        if objective.metric not in METRICS:
            raise ConfigError(f"unknown objective metric {objective.metric!r}; known: "
                              f"{', '.join(sorted(METRICS))}")
        known = set(METRICS) | set(GATE_CONSTRAINTS)
        unknown = [c.metric for c in objective.constraints if c.metric not in known]
        if unknown:
            raise ConfigError(f"unknown constraint {unknown[0]!r}; known constraints: design "
                              f"check {', '.join(GATE_CONSTRAINTS)}; simulation "
                              f"{', '.join(sorted(METRICS))}")

    def gates(self, *, searched: Sequence[str] = (), **options: Any) -> StabilityTests:
        """The stability tests of a candidate (:class:`StabilityTests`; ``options`` go to it).

        ``searched`` names the parameters of the search: the inner-loop test is on when it
        holds c1, rho or epsilon (unless ``inner`` is given).
        """
        options.setdefault("inner", any(n in INNER for n in searched))
        return StabilityTests(self.scenario, **options)

    def evaluator(self) -> FJEDREvaluator:
        """Compile (or load) the simulator here, once, and ship its binary with the spec."""
        if self._spec is None:
            from .simulation import CompiledSimulator

            sim = CompiledSimulator.for_scenario(self.scenario)
            path = sim.info.get("path") if sim.compiled else None
            binary = Path(path).read_bytes() if path and Path(path).exists() else None
            lanes = sim.lane_library()  # built here once, not in every worker
            lanes_binary = Path(lanes).read_bytes() if lanes and Path(lanes).exists() else None
            self._spec = FJEDREvaluator(self.scenario, binary=binary,
                                        binary_name=Path(cast(str, path)).name if binary else None,
                                        threads=self.threads, lanes_binary=lanes_binary,
                                        lanes_binary_name=Path(cast(str, lanes)).name
                                        if lanes_binary else None)
        return self._spec

    # -- robust design (fracctl.tuning.robust_setup) ----------------------------------------
    def robust(self) -> FJEDRPlant:
        """The robot always has a robust design (the design check over its uncertainty box)."""
        return self

    def robust_space(self) -> SearchSpace:
        """The robust tuner's default space (:data:`fracctl.problem.ROBUST_PARAMETERS`)."""
        from ..problem._space import ROBUST_PARAMETERS

        return SearchSpace(ROBUST_PARAMETERS, known=tuple(self.parameters()))

    def runnable(self, values: Mapping[str, Any]) -> bool:
        """Whether the scenario with ``values`` (tunable and uncertain) can run at all: every
        reference point reachable with the true and the estimated link lengths (a plant of a
        wide uncertainty whose links are too short is infeasible, not a failure)."""
        from ..errors import ConfigError
        from .simulation._simulator import initial_conditions

        try:
            initial_conditions(with_values(self.scenario, values))
        except ConfigError:
            return False
        return True

    def gate_constraints(self) -> dict[str, float]:
        """The robust gate's named constraints and their default lower limits
        (:data:`~fracctl.fjedr._plantset.DEFAULT_GATE_LIMITS`)."""
        from ._plantset import DEFAULT_GATE_LIMITS

        return dict(DEFAULT_GATE_LIMITS)

    def gate_protects(self) -> dict[str, str]:
        """What each gate constraint protects (:data:`~fracctl.fjedr.GATE_PROTECTS`)."""
        from ._plantset import GATE_PROTECTS

        return dict(GATE_PROTECTS)

    def nearest_stable(self, space: SearchSpace) -> str | None:
        """None: the tuner's advice (the robot's gates say which test failed)."""
        return None

    def binding_constraints(self, record: Any, objective: Objective, space: SearchSpace,
                            warnings: Sequence[str] = ()) -> dict[str, Any] | None:
        """None: the tuner's account of what binds."""
        return None

    def certify_design(self, tuned: Any, objective: Objective, *, samples: int,
                       seed: int) -> dict[str, Any] | None:
        """None: the tuner's Monte-Carlo certification."""
        return None

    def certification_figure(self, entry: Mapping[str, Any]) -> Any:
        """None: the tuner's certification figure."""
        return None

    def robust_gate(self, reference: Mapping[str, float],
                    limits: Mapping[str, float] | None = None) -> LinearGate:
        """The design check over the uncertainty box for candidates completed by ``reference``
        (:class:`~fracctl.fjedr.LinearGate`), with the gate constraints' ``limits`` (default
        :meth:`gate_constraints`)."""
        from ._plantset import UncertaintyBox

        base, ref = self.scenario, dict(reference)
        lim = {**self.gate_constraints(), **dict(limits or {})}
        return LinearGate(base, UncertaintyBox(base),
                          lambda cand: with_values(base, {**ref, **cand}),
                          min_damping=lim["damping"], inner_min_damping=lim["inner_damping"])

    def check_uncertainty(self, space: SearchSpace, reference: Mapping[str, float],
                          limits: Mapping[str, float] | None = None) -> dict:
        """Refuse (TuningError) an uncertainty no estimate of ``space`` can hold at the
        ``inner_damping`` limit (:func:`~fracctl.fjedr._plantset.check_possible`)."""
        from ._plantset import check_possible

        lim = {**self.gate_constraints(), **dict(limits or {})}
        return check_possible(self.scenario, space, reference,
                              inner_min_damping=lim["inner_damping"])

    # -- Monte-Carlo -------------------------------------------------------------------------
    def nominal(self) -> dict[str, np.ndarray]:
        """Nominal values of :data:`~fracctl.plants.fjedr_params.UNCERTAIN`."""
        return uncertain_values(self.scenario)

    def study_model(self) -> ScenarioModel:
        """The scenario's closed loop as the model of a Monte-Carlo study."""
        return ScenarioModel(self.scenario, threads=self.threads)

    # -- evidence ----------------------------------------------------------------------------
    def simulate(self) -> Any:
        """The full closed-loop run with signals (returned also when it diverges)."""
        from .simulation import simulate

        return simulate(self.scenario, progress=False, on_divergence="return")

    def write(self, path: str | os.PathLike) -> FJEDRPlant:
        """Write the scenario as TOML; return the plant read back from the file."""
        self.scenario.to_toml(path)
        return FJEDRPlant(load_scenario(path), threads=self.threads)

    def write_figures(self, runs: Mapping[str, Any], directory: Path) -> dict[str, str]:
        """``error_norm.png`` and ``voltages.png`` of labelled :class:`SimResult` runs."""
        from . import _plotting as plotting

        space = "task" if self.scenario.controller.space == "task" else "joint"
        names = list(runs)
        labels = " vs ".join(names)
        if all(n.endswith(" gains") for n in names):  # "paper vs tuned gains"
            labels = " vs ".join(n[: -len(" gains")] for n in names) + " gains"
        fig = plotting.plot_error_norms(dict(runs), space=space, logy=True,
                                        title=f"{space}-space error norm: {labels}")
        # the error starts at zero (matched initial state): show the decades that matter
        t_ss = self.scenario.sim.t_ss
        floor = min(float(np.min(plotting.error_norm(r, space)[np.asarray(r.t) >= t_ss]))
                    for r in runs.values())
        if floor > 0 and math.isfinite(floor):
            fig.axes[0].set_ylim(bottom=0.2 * floor)
        plotting.save_figure(fig, Path(directory) / "error_norm.png")
        from ._comparison import plot_voltage_comparison

        fig = plot_voltage_comparison(dict(runs), title=f"motor voltages: {labels}")
        plotting.save_figure(fig, Path(directory) / "voltages.png")
        return {"error_norm": "error_norm.png", "voltages": "voltages.png"}

    def tuning_figure(self, kind: str, runs: Mapping[str, Any]) -> Any:
        """``"error"``: the error norms of the runs (log scale); ``"voltage"``: their
        voltages, whole run, start-up and difference
        (:func:`~fracctl.fjedr.plot_voltage_comparison`)."""
        if kind == "error":
            from . import _plotting as plotting

            space = "task" if self.scenario.controller.space == "task" else "joint"
            return plotting.plot_error_norms(dict(runs), space=space, logy=True)
        from ._comparison import plot_voltage_comparison

        return plot_voltage_comparison(dict(runs))

    def starting_label(self) -> str:
        """``"paper gains"`` for a built-in paper scenario (``paper-sim1``, ``paper-sim2``)
        with the paper's gains; ``"starting gains"`` for anything else (a user's scenario, or
        a paper scenario whose gains were changed)."""
        name, controller = self.scenario.name, self.scenario.controller
        if name not in builtin_scenarios():
            return "starting gains"
        paper = load_scenario(name).controller
        same = all(getattr(paper, g) == getattr(controller, g) for g in _GAIN_NAMES)
        return "paper gains" if same else "starting gains"

    def tuning_table(self, result: Any) -> str | None:
        """None: the tuner's table."""
        return None

    def summary_markdown(self, result: Any, figures: Mapping[str, str]) -> str:
        """``summary.md`` of a tuning of the robot (:mod:`fracctl.fjedr._tuning_summary`)."""
        from ._tuning_summary import summary_markdown

        return summary_markdown(result, figures)

    def tuning_entries(self, result: Any) -> dict[str, Any]:
        """None: the robot's tuning.json has the tuner's entries only."""
        return {}

    def description(self) -> Scenario:
        """The scenario (what a TuningResult shows as its ``scenario``)."""
        return self.scenario

    def to_dict(self) -> dict[str, Any]:
        """The scenario as a dict (:meth:`Scenario.to_dict`)."""
        return self.scenario.to_dict()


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


class ScenarioModel(PlantModel):
    """A scenario's closed loop over sampled true-plant parameters, the model of a study.

    Uncertain parameters of the paper's robot are those of the **true plant**
    (``scenario.robot``) and the disturbance amplitude of eq (8), named by their scenario keys
    without the ``robot.`` prefix (:data:`fracctl.problem.PLANT_PARAMETERS`). With no
    ``--percent`` and no ``--uncertainty FILE`` a study samples the plant's own uncertainty (a
    scenario's ``[uncertainty]`` table). The controller (gains, R_hat, kb_hat, link-length
    estimates) never changes: a study asks how one fixed design copes with many plants.

    Parameters
    ----------
    scenario : Scenario
    threads : int
        CasADi map threads per task (1: one simulation at a time per worker process).
    """

    default_parameters = DEFAULT_STUDY_PARAMETERS

    def __init__(self, scenario: Any, *, threads: int = 1) -> None:
        plant = FJEDRPlant(scenario, threads=threads)
        super().__init__(plant)
        self.scenario = plant.scenario
        if isinstance(self.scenario.robot.links, URDFArm):  # its links are the URDF's
            self.default_parameters = URDF_DEFAULT_PARAMETERS
        self.threads = plant.threads

    @classmethod
    def from_scenario(
        cls, scenario: Any, *, overrides: Mapping[str, Any] | None = None, threads: int = 1
    ) -> ScenarioModel:
        """From a Scenario, a built-in name or a TOML path, with optional dotted overrides."""
        if isinstance(scenario, ScenarioModel):
            return scenario
        if isinstance(scenario, FJEDRPlant):
            sc = scenario.scenario
        elif isinstance(scenario, Scenario | str | os.PathLike):
            sc = as_scenario(scenario)
        else:
            raise ConfigError(f"a scenario study needs a scenario; got {type(scenario).__name__}")
        if overrides:
            sc = sc.with_overrides(dict(overrides))
        return cls(sc, threads=threads)

    @classmethod
    def from_manifest(cls, model: Mapping[str, Any]) -> ScenarioModel:
        """Rebuild from the ``model`` entry of ``study.json`` (for ``--resume``)."""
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

    def case_figures(self, result: Any, metric: str) -> dict[str, Any]:
        """The worst cases' voltages and tracking (:mod:`fracctl.fjedr._study_figures`)."""
        from ._study_figures import case_figures

        return case_figures(self, result, metric)

    def to_dict(self) -> dict[str, Any]:
        """Kind, name and the scenario's table (JSON-ready; how a study is resumed)."""
        return {"kind": "scenario", "name": self.name, "scenario": self.scenario.to_dict()}

