"""The paper's closed loop as a Monte-Carlo model: a scenario simulated by the compiled simulator.

Uncertain parameters are those of the **true plant** (``scenario.robot``) and the disturbance
amplitude of eq (8), named by their scenario keys without the ``robot.`` prefix:
:data:`fracctl.uncertainty.PLANT_PARAMETERS` (the table, distributions and defaults are in
:mod:`fracctl.uncertainty`).  With no ``--percent`` and no ``--uncertainty FILE`` a study
samples the scenario's own ``[uncertainty]`` table (``Scenario.uncertainty``; by default every
parameter of :data:`~fracctl.uncertainty.DEFAULT_PLANT_PARAMETERS` uniform +-10 %, the paper's
"10 % uncertainty in motor and link parameters").  A relative spread of a zero nominal value
(the paper's disturbance is zero) stays zero: give ``distribution = "range"`` with
``low``/``high`` to sample an absolute amplitude.  The controller (gains, R_hat, k_b_hat,
link-length estimates) never changes.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..errors import ConfigError
from ..uncertainty import DEFAULT_PLANT_PARAMETERS, PLANT_PARAMETERS, Uncertainty

__all__ = ["KNOWN_PARAMETERS", "DEFAULT_PARAMETERS", "ScenarioModel"]

#: The plant's uncertain parameters and the default list (:mod:`fracctl.uncertainty`).
KNOWN_PARAMETERS: tuple[str, ...] = PLANT_PARAMETERS
DEFAULT_PARAMETERS: tuple[str, ...] = DEFAULT_PLANT_PARAMETERS


def _get(scenario: Any, name: str) -> np.ndarray:
    section, field = name.split(".")
    if section == "disturbance":
        obj = scenario.disturbance
    else:
        obj = getattr(scenario.robot, section)
    return np.asarray(getattr(obj, field), dtype=float)


def apply_parameters(scenario: Any, parameters: Mapping[str, Any]) -> Any:
    """The scenario with its true plant (and disturbance) set to ``parameters``.

    Only ``scenario.robot`` and ``scenario.disturbance`` change: the controller keeps its
    gains and estimates.  Values are validated by the dataclasses (ConfigError when, e.g., a
    sampled mass is not positive).
    """
    changes: dict[str, dict[str, tuple[float, ...]]] = {"links": {}, "motors": {}, "dist": {}}
    for name, value in parameters.items():
        if name not in KNOWN_PARAMETERS:
            raise ConfigError(
                f"unknown uncertain parameter {name!r}; known parameters: {list(KNOWN_PARAMETERS)}"
            )
        section, field = name.split(".")
        vals = tuple(float(x) for x in np.atleast_1d(np.asarray(value, dtype=float)))
        changes["dist" if section == "disturbance" else section][field] = vals
    robot = scenario.robot
    robot = dataclasses.replace(
        robot,
        links=dataclasses.replace(robot.links, **changes["links"]),
        motors=dataclasses.replace(robot.motors, **changes["motors"]),
    )
    return dataclasses.replace(
        scenario, robot=robot, disturbance=dataclasses.replace(scenario.disturbance,
                                                               **changes["dist"])
    )


@dataclasses.dataclass(frozen=True)
class SimulatorEvaluator:
    """Evaluator spec of the compiled simulator (:class:`fracctl.simulation.CompiledSimulator`).

    Shipped once per worker (pool initializer / Dask scatter with ``broadcast=True``).  It
    carries the compiled shared object's bytes, so a worker whose cache lacks the binary
    installs it (atomically, under ``$FRACCTL_CACHE`` with the same name) instead of compiling;
    a worker with another CasADi version or other sources computes another name and compiles
    its own.  ``threads > 1`` evaluates a batch with CasADi's GIL-free ``map(B, "thread", k)``.
    """

    scenario: Any
    binary: bytes | None = None
    binary_name: str | None = None
    threads: int = 1
    key: str = ""

    def __post_init__(self) -> None:
        if not self.key:
            import hashlib

            from .._compile import SimStructure

            skey = SimStructure.from_scenario(self.scenario).key()
            content = hashlib.sha256(self.scenario.to_json().encode()).hexdigest()[:16]
            object.__setattr__(self, "key", f"simulator:{skey}:{content}:{self.threads}")

    def _install_binary(self) -> None:
        if not self.binary or not self.binary_name:
            return
        from .. import _compile as cp
        from ..io import write_bytes

        target = cp.cache_dir() / self.binary_name
        if not target.exists():
            write_bytes(target, self.binary)

    def build(self):
        from ..simulation import CompiledSimulator
        from .evaluators import outcome_ok

        self._install_binary()
        base = self.scenario
        sim = CompiledSimulator.for_scenario(base)
        threads = self.threads

        def evaluate(parameters):
            scenarios = [apply_parameters(base, p) for p in parameters]
            return [outcome_ok(m) for m in sim.run_batch(scenarios, threads=threads)]

        return evaluate


class ScenarioModel:
    """A scenario's closed loop over sampled true-plant parameters (see the module docstring).

    Parameters
    ----------
    scenario : Scenario
    threads : int
        CasADi map threads per task (1: one simulation at a time per worker process).
    """

    primary_metric = "itae"
    default_parameters = DEFAULT_PARAMETERS

    def __init__(self, scenario: Any, *, threads: int = 1) -> None:
        if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
            raise ConfigError(f"threads must be a positive integer; got {threads!r}")
        self.scenario = scenario
        self.threads = threads
        self.name = scenario.name
        self._spec: SimulatorEvaluator | None = None

    @classmethod
    def from_scenario(
        cls, scenario: Any, *, overrides: Mapping[str, Any] | None = None, threads: int = 1
    ) -> ScenarioModel:
        """From a Scenario, a built-in name or a TOML path, with optional dotted overrides."""
        from ..scenario import Scenario, load_scenario

        if isinstance(scenario, ScenarioModel):
            return scenario
        if isinstance(scenario, str | bytes) or hasattr(scenario, "__fspath__"):
            scenario = load_scenario(scenario)
        if not isinstance(scenario, Scenario):
            raise ConfigError(
                "scenario must be a Scenario, a built-in name (paper-sim1, paper-sim2) or a "
                f".toml path; got {type(scenario).__name__}"
            )
        if overrides:
            scenario = scenario.with_overrides(dict(overrides))
        return cls(scenario, threads=threads)

    @classmethod
    def from_manifest(cls, model: Mapping[str, Any]) -> ScenarioModel:
        """Rebuild from the ``model`` entry of ``study.json`` (for ``--resume``)."""
        from ..scenario import Scenario

        if model.get("kind") != "scenario" or "scenario" not in model:
            raise ConfigError(
                "study.json does not describe a scenario study (kind "
                f"{model.get('kind')!r}); resume it from Python with the same model"
            )
        return cls(Scenario.from_dict(model["scenario"]), threads=int(model.get("threads", 1)))

    # -- the Model protocol ------------------------------------------------------------------
    @property
    def known(self) -> tuple[str, ...]:
        return KNOWN_PARAMETERS

    def nominal(self) -> dict[str, np.ndarray]:
        return {k: _get(self.scenario, k) for k in KNOWN_PARAMETERS}

    def scenario_uncertainty(self) -> Uncertainty:
        """The scenario's own uncertainty (its ``[uncertainty]`` table), the default of a study."""
        return self.scenario.uncertainty

    def uniform_uncertainty(self, percent: float) -> Uncertainty:
        """Every default parameter (the table above) uniform +-``percent`` %."""
        return Uncertainty.uniform(percent, DEFAULT_PARAMETERS)

    def evaluator_spec(self) -> SimulatorEvaluator:
        """Compile (or load) the simulator here, once, and ship its binary with the spec."""
        if self._spec is None:
            from pathlib import Path

            from ..simulation import CompiledSimulator

            sim = CompiledSimulator.for_scenario(self.scenario)
            path = sim.info.get("path") if sim.compiled else None
            binary = Path(path).read_bytes() if path and Path(path).exists() else None
            self._spec = SimulatorEvaluator(
                self.scenario,
                binary=binary,
                binary_name=Path(path).name if binary else None,
                threads=self.threads,
            )
        return self._spec

    def apply(self, parameters: Mapping[str, Any]) -> Any:
        """The scenario of one sample."""
        return apply_parameters(self.scenario, parameters)

    def resimulate(self, parameters: Mapping[str, Any]) -> Any:
        """Full run with signals of one sample (never raises on divergence)."""
        from ..simulation import simulate

        return simulate(self.apply(parameters), progress=False, on_divergence="return")

    def to_dict(self) -> dict[str, Any]:
        return {"kind": "scenario", "name": self.name, "scenario": self.scenario.to_dict()}
