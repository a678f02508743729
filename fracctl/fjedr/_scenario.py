"""Scenarios: plant + controller + reference + disturbance + simulation settings + uncertainty.

A :class:`Scenario` is a frozen description; :func:`load_scenario` reads a built-in one
(``"paper-sim1"``, ``"paper-sim2"``) or a TOML file; :meth:`Scenario.with_overrides` applies
dotted ``key=value`` overrides (the CLI's ``--set``).  Every default is documented on its field.

Details: ``docs/reference-scenario.md``.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .._support.io import read_text
from .._support.limits import MAX_STEPS, check_memory, check_steps
from .._support.validate import choice, in_range, integer, positive, real
from ..errors import ConfigError, DimensionError
from ..problem._uncertainty import PLANT_PARAMETERS, Uncertainty, plant_uncertainty
from ._controllers import ControllerConfig
from ._model import LinkParams, MotorParams, RobotParams, _tuple, two_link_params
from ._trajectories import Circle
from ._urdf import URDFArm
from ._urdf_scenarios import (
    URDF_PLANT_PARAMETERS,
    arm_from_dict,
    check_arm,
    check_per_joint,
    default_uncertainty,
    resolve_urdf_path,
    ur5_scenario,
)

__all__ = [
    "Disturbance",
    "SimSettings",
    "Scenario",
    "load_scenario",
    "as_scenario",
    "builtin_scenarios",
    "paper_sim1",
    "paper_sim2",
]

INITIAL_MODES = ("auto", "true", "estimated")


@dataclass(frozen=True)
class Disturbance:
    """Voltage disturbance phi(t) of eq (8): ``phi_i = bias_i + a_i sin(2 pi f_i t + p_i)`` [V].

    The paper gives none; the default is zero.  Fields are per joint.

    Parameters
    ----------
    amplitude : tuple of float
        a_i [V].
    frequency : tuple of float
        f_i [Hz] (>= 0).
    phase : tuple of float
        p_i [rad].
    bias : tuple of float
        Constant part [V].
    """

    amplitude: tuple[float, ...] = (0.0, 0.0)
    frequency: tuple[float, ...] = (1.0, 1.0)
    phase: tuple[float, ...] = (0.0, 0.0)
    bias: tuple[float, ...] = (0.0, 0.0)

    def __post_init__(self) -> None:
        n = len(_tuple("disturbance.amplitude", self.amplitude, pos=False))
        for name in ("amplitude", "frequency", "phase", "bias"):
            vals = _tuple(f"disturbance.{name}", getattr(self, name), n, pos=False)
            object.__setattr__(self, name, vals)
        if any(f < 0 for f in self.frequency):
            raise ConfigError(f"disturbance.frequency must be >= 0; got {list(self.frequency)}")

    @property
    def n(self) -> int:
        """Number of joints the disturbance is given for."""
        return len(self.amplitude)


@dataclass(frozen=True)
class SimSettings:
    """Simulation settings (docs/paper-notes.md §3 defaults).

    Parameters
    ----------
    h : float
        Step [s] of the controller sample (zero-order hold), the fractional operator and the
        plant integrator (default 2e-4; 4e-4 starts to excite the 92 Hz mode).
    duration : float
        Simulated time [s] (default 20: two laps of the circle).
    t_ss : float
        Start of the steady state [s] for the ``*_ss`` metrics (default 5).
    chunk : int
        Steps per inner loop of the compiled simulator (default 100; structural).
    substeps : int
        Classical RK4 sub-steps per sample, with the voltage held (default 1; structural).
    initial : {"auto", "true", "estimated"}
        Link lengths for the inverse kinematics of the initial state (on the path X_d(0) with
        matched velocity X_d_dot(0)).  ``"auto"`` (default) makes the controller's tracking
        error zero at t = 0 ("initial tracking errors are considered zero"): the estimated
        lengths for the joint-space loop (its q_d), the true ones for the task-space loop.
        ``"true"`` in joint space starts with E(0) = q_d(0) - q(0) of about 0.1 rad, whose
        D^gamma spike (h^-gamma E(0)) winds the integrators up: the loop then sits at v_max
        with about 1 rad of error (tests/test_paper_claims.py).
    chatter_threshold : float
        Hysteresis [V] of the voltage-reversal counter behind the ``chatter`` metric (default 1).
    q_bound, qdot_bound, current_bound : float
        Runaway bounds on |q| [rad], |q_dot| [rad/s] (and the motor-side r*theta, r*theta_dot)
        and |I| [A]; crossing one (or a non-finite state) is divergence (defaults 50, 500, 1000).
    """

    h: float = 2e-4
    duration: float = 20.0
    t_ss: float = 5.0
    chunk: int = 100
    substeps: int = 1
    initial: str = "auto"
    chatter_threshold: float = 1.0
    q_bound: float = 50.0
    qdot_bound: float = 500.0
    current_bound: float = 1000.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "h", in_range("sim.h", self.h, 0.0, 0.1))
        object.__setattr__(self, "duration", positive("sim.duration", self.duration))
        t_ss = real("sim.t_ss", self.t_ss)
        if not 0 <= t_ss < self.duration:
            raise ConfigError(
                f"sim.t_ss must be in [0, duration={self.duration:g}); got {t_ss!r} (when "
                f"shortening sim.duration, set sim.t_ss too)"
            )
        object.__setattr__(self, "t_ss", t_ss)
        for name, hi in (("chunk", 10**6), ("substeps", MAX_STEPS)):
            object.__setattr__(self, name, integer(f"sim.{name}", getattr(self, name), 1, hi))
        choice("sim.initial", self.initial, INITIAL_MODES)
        for name in ("chatter_threshold", "q_bound", "qdot_bound", "current_bound"):
            object.__setattr__(self, name, positive(f"sim.{name}", getattr(self, name)))
        n = check_steps(self.duration, self.h, self.substeps)
        if n < 2:
            raise ConfigError(f"sim.duration / sim.h must give at least 2 steps; got {n}")

    @property
    def n_steps(self) -> int:
        """Number of steps N = round(duration / h)."""
        return int(round(self.duration / self.h))


@dataclass(frozen=True)
class Scenario:
    """A complete simulation description (frozen; change with :meth:`with_overrides` or
    ``dataclasses.replace``).

    Parameters
    ----------
    name : str
    robot : RobotParams
        The *true* plant.
    controller : ControllerConfig
        Gains and the controller's estimates.
    trajectory : Circle
    disturbance : Disturbance
    sim : SimSettings
    uncertainty : Uncertainty
        Plant-parameter uncertainty for Monte-Carlo studies over
        :data:`fracctl.uncertainty.PLANT_PARAMETERS` (default
        :func:`fracctl.uncertainty.plant_uncertainty`: the default parameters uniform +-10 %).
    description : str
    """

    name: str
    robot: RobotParams
    controller: ControllerConfig
    trajectory: Circle = field(default_factory=Circle)
    disturbance: Disturbance = field(default_factory=Disturbance)
    sim: SimSettings = field(default_factory=SimSettings)
    uncertainty: Uncertainty = field(default_factory=plant_uncertainty)
    description: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.uncertainty, Uncertainty):
            raise ConfigError(
                "scenario uncertainty must be a fracctl.uncertainty.Uncertainty; got "
                f"{type(self.uncertainty).__name__} (read a table with plant_uncertainty)"
            )
        urdf_arm = isinstance(self.robot.links, URDFArm)
        self.uncertainty.check_names(URDF_PLANT_PARAMETERS if urdf_arm else PLANT_PARAMETERS)
        n = self.robot.n
        if self.controller.n != n:
            raise DimensionError(
                f"controller estimates are for {self.controller.n} joints; the robot has {n}"
            )
        if self.disturbance.n != n:
            raise DimensionError(f"disturbance is for {self.disturbance.n} joints; robot has {n}")
        check_memory(self.sim.duration, self.sim.h, self.controller.operator_tol)
        check_arm(self)

    def __repr__(self) -> str:
        from .._support.display import scenario_repr

        return scenario_repr(self)

    def _repr_html_(self) -> str:
        from .._support.display import scenario_html

        return scenario_html(self)

    # -- dict / TOML -----------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """Nested plain-Python dict (lists for tuples), round-trips with :meth:`from_dict`."""

        def conv(obj):
            if dataclasses.is_dataclass(obj):
                return {f.name: conv(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
            if isinstance(obj, tuple):
                return [conv(v) for v in obj]
            return obj

        d = conv(self)
        d["uncertainty"] = self.uncertainty.to_dict()  # the explicit per-parameter tables
        if isinstance(self.robot.links, URDFArm):
            d["robot"] = {"urdf": self.robot.links.to_dict(), "motors": d["robot"]["motors"]}
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Scenario:
        """Build from a nested dict; unknown keys raise ConfigError naming them."""
        if not isinstance(d, Mapping):
            raise ConfigError(f"a scenario must be a table/dict; got {type(d).__name__}")
        d = dict(d)
        base = d.pop("base", None)
        inherited: dict[str, str] = {}
        if base is not None:
            base_dict = load_scenario(str(base)).to_dict()
            robot_new = d.get("robot", {})
            base_kind = "urdf" in base_dict["robot"]
            if isinstance(robot_new, Mapping) and ("urdf" in robot_new or "links" in robot_new):
                base_dict["robot"].pop("links", None)  # the file's arm replaces the base's
                base_dict["robot"].pop("urdf", None)
            merged = _merge(base_dict, d, "")
            merged["name"] = d.get("name", merged["name"])
            if base_kind != ("urdf" in merged["robot"]) and "uncertainty" not in d:
                merged["uncertainty"] = None  # another kind of arm: its default uncertainty
            inherited = {key: f"base {str(base)!r}" for key in _leaves(base_dict)
                         if key not in _leaves(d)}
            d = merged
        top = {f.name for f in dataclasses.fields(cls)}
        _unknown(d, top, "")
        for req in ("name", "robot", "controller"):
            if req not in d:
                raise ConfigError(f"scenario key {req!r} is missing (or give base = 'paper-sim1')")
        robot = d["robot"]
        _unknown(robot, {"links", "motors", "urdf"}, "robot.")
        try:
            arm = arm_from_dict(robot, _build, LinkParams)
            check_per_joint(d, inherited, arm)
            rp = RobotParams(
                links=arm, motors=_build(MotorParams, robot.get("motors", {}), "robot.motors.")
            )
            return cls(
                name=str(d["name"]),
                description=str(d.get("description", "")),
                robot=rp,
                controller=_build(ControllerConfig, d["controller"], "controller."),
                trajectory=_build(Circle, d.get("trajectory", {}), "trajectory."),
                disturbance=_build(Disturbance, d.get("disturbance", {}), "disturbance."),
                sim=_build(SimSettings, d.get("sim", {}), "sim."),
                uncertainty=default_uncertainty(robot, d.get("uncertainty")),
            )
        except TypeError as exc:  # a missing required field of a section
            raise ConfigError(f"incomplete scenario: {exc}") from exc
        except DimensionError as exc:  # wrong number of per-joint values: a configuration error
            raise ConfigError(str(exc)) from exc

    def to_toml(self, path: str | os.PathLike) -> Path:
        """Write the scenario as TOML, atomically; returns the path."""
        import tomli_w

        from .._support.io import write_text

        return write_text(path, tomli_w.dumps(self.to_dict()))

    def to_json(self) -> str:
        """The dict as a JSON string."""
        return json.dumps(self.to_dict())

    # -- overrides ---------------------------------------------------------------------------
    def with_overrides(self, overrides: Mapping[str, Any] | None = None, **kw: Any) -> Scenario:
        """Return a copy with dotted-key overrides applied.

        Parameters
        ----------
        overrides : mapping of str to value
            ``{"controller.kd": "90", "robot.motors.R": [1.6, 1.6], "sim.duration": 2}``.
            String values are parsed according to the field's type (numbers, lists, a single
            number for a per-joint field, strings).

        Raises
        ------
        ConfigError
            For an unknown key (naming it and the valid keys of its section) or a bad value
            (naming the key and the rule).
        """
        if overrides is not None and not isinstance(overrides, Mapping):
            hint = (f" (as a mapping: {{{overrides.partition('=')[0]!r}: "
                    f"{overrides.partition('=')[2]!r}}})" if isinstance(overrides, str) else "")
            raise ConfigError(f"overrides must be a mapping of dotted keys to values; got "
                              f"{type(overrides).__name__} {overrides!r:.60}{hint}")
        items = dict(overrides or {})
        items.update(kw)
        d = self.to_dict()
        for key, value in items.items():
            if not isinstance(key, str):
                raise ConfigError(f"override keys must be dotted names (text); got {key!r}")
            _set_dotted(d, key, value, self.robot.n)
        return Scenario.from_dict(d)

    def get(self, key: str) -> Any:
        """The value of a dotted scenario key (``"robot.motors.R"``, ``"controller.kd"``): the
        one accessor of the parameter names that overrides, tuning and uncertainty use.  The
        simulator's parameter layout (``ParamLayout.pack``, once per run) walks the same
        names without this check, which it makes once when the layout is built."""
        obj: Any = self
        for part in key.split("."):
            if not dataclasses.is_dataclass(obj) or part not in {
                    f.name for f in dataclasses.fields(obj)}:
                raise ConfigError(f"unknown scenario key {key!r} (at {part!r}); see "
                                  "Scenario.keys()")
            obj = getattr(obj, part)
        return obj

    def keys(self) -> list[str]:
        """Every overridable dotted key."""
        out: list[str] = []

        def walk(node, prefix):
            for k, v in node.items():
                if prefix == "" and k == "uncertainty":
                    out.extend(f"uncertainty.{u}" for u in _UNC_TOP)
                    out.extend(
                        f"uncertainty.{p}.{sub}" for p in PLANT_PARAMETERS for sub in _UNC_SUB
                    )
                elif isinstance(v, dict):
                    walk(v, f"{prefix}{k}.")
                else:
                    out.append(f"{prefix}{k}")

        walk(self.to_dict(), "")
        return out


def _leaves(d: Mapping, prefix: str = "") -> set[str]:
    """Dotted keys of every non-table value of a nested dict."""
    out: set[str] = set()
    for k, v in d.items():
        if isinstance(v, Mapping) and not (prefix == "" and k == "uncertainty"):
            out |= _leaves(v, f"{prefix}{k}.")
        else:
            out.add(f"{prefix}{k}")
    return out


def _unknown(d: Mapping, valid: set[str], prefix: str) -> None:
    for k in d:
        if k not in valid:
            raise ConfigError(
                f"unknown scenario key {prefix}{k!r}; valid keys here: "
                f"{', '.join(prefix + v for v in sorted(valid))}"
            )


def _build(cls, d: Mapping, prefix: str):
    if not isinstance(d, Mapping):
        raise ConfigError(f"scenario section {prefix[:-1]!r} must be a table; got {d!r}")
    names = {f.name for f in dataclasses.fields(cls) if f.init and not f.name.startswith("_")}
    _unknown(d, names, prefix)
    kwargs = {k: tuple(v) if isinstance(v, list) else v for k, v in d.items()}
    return cls(**kwargs)


def _merge(base: dict, new: Mapping, prefix: str) -> dict:
    out = dict(base)
    for k, v in new.items():
        if prefix == "" and k == "uncertainty":  # one description: replaced, never merged
            out[k] = v
        elif isinstance(v, Mapping) and isinstance(out.get(k), dict):
            out[k] = _merge(out[k], v, f"{prefix}{k}.")
        else:
            out[k] = v
    return out


def _parse_value(key: str, text: str, current: Any, n: int) -> Any:
    s = text.strip()
    try:
        if isinstance(current, bool):
            if s.lower() in ("true", "1", "yes"):
                return True
            if s.lower() in ("false", "0", "no"):
                return False
            raise ValueError
        if isinstance(current, int):
            f = float(s)
            if not f.is_integer():
                raise ValueError
            return int(f)
        if isinstance(current, float):
            return float(s)
        if isinstance(current, list):
            body = s[1:-1] if s.startswith("[") and s.endswith("]") else s
            parts = [p for p in body.replace(";", ",").split(",") if p.strip()]
            if current and all(isinstance(v, str) for v in current):  # names (robot.urdf)
                return [p.strip().strip("'\"") for p in parts]
            vals = [float(p) for p in parts]
            if len(vals) == 1 and len(current) > 1:
                vals = vals * len(current)
            return vals
        return s
    except ValueError:
        kind = type(current).__name__
        raise ConfigError(
            f"{key}: cannot read {text!r} as {kind} (current value {current!r})"
        ) from None


_UNC_TOP = ("percent", "distribution", "parameters", "saturation_threshold", "chatter_threshold")
_UNC_SUB = ("distribution", "percent", "low", "high")


def _number(key: str, value: Any) -> float:
    if isinstance(value, str):
        try:
            value = float(value.strip())
        except ValueError:
            raise ConfigError(f"{key}: cannot read {value!r} as a number") from None
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(f"{key} must be a number; got {value!r:.80}")
    try:
        out = float(value)
    except OverflowError:  # an integer beyond the float range
        raise ConfigError(f"{key} must be finite; got an integer of {len(str(value))} digits"
                          ) from None
    if not math.isfinite(out):
        raise ConfigError(f"{key} must be finite; got {value!r}")
    return out


def _set_uncertainty(table: dict, key: str, value: Any) -> None:
    """Apply one ``uncertainty.*`` override to the explicit table of ``Uncertainty.to_dict``;
    the values are validated when the scenario is rebuilt."""
    rest = key[len("uncertainty."):]
    listed = [k for k in table if k in PLANT_PARAMETERS]
    if rest in ("saturation_threshold", "chatter_threshold"):
        table[rest] = _number(key, value)
    elif rest in ("percent", "distribution"):
        if rest == "percent":
            value = _number(key, value)
        elif str(value).strip() == "range":
            raise ConfigError(
                f"{key}=range: a range needs low and high per parameter; set "
                "uncertainty.<parameter>.distribution, .low and .high"
            )
        else:
            value = str(value).strip()
        for name in listed:
            if table[name].get("distribution") != "range":
                table[name][rest] = value
    elif rest == "parameters":
        if isinstance(value, str):
            body = value.strip().removeprefix("[").removesuffix("]")
            value = [p.strip().strip("'\"") for p in body.split(",") if p.strip()]
        if not isinstance(value, list | tuple):
            raise ConfigError(f"{key} must be a list of parameter names; got {value!r}")
        names = [str(n) for n in value]
        table["parameters"] = names
        for name in listed:
            if name not in names:
                del table[name]
    else:
        name, _, sub = rest.rpartition(".")
        if name not in PLANT_PARAMETERS or sub not in _UNC_SUB:
            raise ConfigError(
                f"unknown scenario key {key!r}; uncertainty keys are uncertainty.<key> with "
                f"<key> in {list(_UNC_TOP)} and uncertainty.<parameter>.<key> with <key> in "
                f"{list(_UNC_SUB)} and <parameter> in {list(PLANT_PARAMETERS)}"
            )
        spec = table.setdefault(name, {})
        if name not in table.get("parameters", []):
            table["parameters"] = [*table.get("parameters", []), name]
        if sub == "distribution":
            spec["distribution"] = str(value).strip()
            if spec["distribution"] != "range":
                spec.pop("low", None)
                spec.pop("high", None)
        else:
            spec[sub] = _number(key, value)


def _set_dotted(d: dict, key: str, value: Any, n: int) -> None:
    parts = key.split(".")
    if parts[0] == "uncertainty" and len(parts) > 1:
        _set_uncertainty(d["uncertainty"], key, value)
        return
    node = d
    for i, p in enumerate(parts[:-1]):
        if not isinstance(node, dict) or p not in node or not isinstance(node[p], dict):
            where = ".".join(parts[: i + 1])
            raise ConfigError(f"unknown scenario key {key!r} (no section {where!r})")
        node = node[p]
    last = parts[-1]
    if last not in node:
        prefix = ".".join(parts[:-1])
        valid = ", ".join(sorted(node))
        raise ConfigError(f"unknown scenario key {key!r}; valid keys in {prefix!r}: {valid}")
    current = node[last]
    if isinstance(current, dict):
        raise ConfigError(f"{key!r} is a section, not a value; set one of its keys "
                          f"({', '.join(f'{key}.{k}' for k in sorted(current)[:4])} ...)")
    if isinstance(value, str) and not (isinstance(current, str)):
        value = _parse_value(key, value, current, n)
    elif isinstance(current, list) and isinstance(value, int | float) and not isinstance(
        value, bool
    ):
        value = [float(value)] * len(current)
    elif isinstance(current, float) and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    if isinstance(value, float) and not math.isfinite(value):
        raise ConfigError(f"{key} must be finite; got {value!r}")
    if key.startswith(("robot.links.", "robot.motors.")) and isinstance(current, list) \
            and isinstance(value, list | tuple) and len(current) == n \
            and len(value) != n:  # a per-joint value: the count is the robot's, not this key's
        raise ConfigError(f"{key} must have {n} values (one per joint); got {len(value)}: "
                          f"{list(value)!r:.80}")
    node[last] = value


# ------------------------------------------------------------------------------------------------
# built-in scenarios
# ------------------------------------------------------------------------------------------------


def _estimate(values: tuple[float, ...], factor: float = 0.9) -> tuple[float, ...]:
    """The paper's estimates, ``factor`` times the true values, as the decimals they are.

    ``0.9 * 1.6`` is ``1.4400000000000002`` in binary floating point; the estimate the paper
    means is 1.44, and a written scenario (``tuned.toml``) should say so. 12 significant digits
    keep every digit of the product of two short decimals.
    """
    return tuple(float(f"{factor * v:.12g}") for v in values)


def _paper_controller(space: str, robot: RobotParams, **gains: float) -> ControllerConfig:
    m = robot.motors
    return ControllerConfig(
        space=space,
        R_hat=_estimate(m.R),
        kb_hat=_estimate(m.k_b),
        link_lengths=_estimate(robot.links.length),
        epsilon=0.2,
        rho=2.0,
        v_max=40.0,
        **gains,  # type: ignore[arg-type]  # only the float gains c1, kd, kp, ki, gamma
    )


def paper_sim1() -> Scenario:
    """Simulation 1 of the paper: joint-space controller (21), (23)-(25).

    c1 = 50, K_d = 70, K_p = 1400, gamma = 0.8, K_I = 2000, epsilon = 0.2; R_hat = 0.9 R,
    kb_hat = 0.9 k_b, link lengths estimated at 0.9x; docs/paper-notes.md §3 for the rest.
    """
    robot = two_link_params()
    return Scenario(
        name="paper-sim1",
        description="Paper, Simulation 1: joint-space FO-PID outer loop, 0.9x link lengths",
        robot=robot,
        controller=_paper_controller(
            "joint", robot, c1=50.0, kd=70.0, kp=1400.0, ki=2000.0, gamma=0.8
        ),
    )


def paper_sim2() -> Scenario:
    """Simulation 2 of the paper: task-space controller (50), (23)-(25).

    c1 = 10, K_d = 90, K_p = 1000, K_I = 2000, gamma = 0.6, epsilon = 0.2; same uncertainty.
    """
    robot = two_link_params()
    return Scenario(
        name="paper-sim2",
        description="Paper, Simulation 2: task-space FO-PID outer loop with J_hat (0.9x lengths)",
        robot=robot,
        controller=_paper_controller(
            "task", robot, c1=10.0, kd=90.0, kp=1000.0, ki=2000.0, gamma=0.6
        ),
    )


def _ur5(space: str) -> Scenario:
    """The built-in ``ur5-js`` or ``ur5-ts`` from its parts (``urdf_scenarios.ur5_scenario``)."""
    parts = ur5_scenario(space)
    return Scenario(**{**parts, "disturbance": Disturbance(**parts["disturbance"])})


_BUILTINS = {
    "paper-sim1": paper_sim1,
    "paper-sim2": paper_sim2,
    "ur5-js": lambda: _ur5("joint"),
    "ur5-ts": lambda: _ur5("task"),
}


def builtin_scenarios() -> tuple[str, ...]:
    """Names of the built-in scenarios."""
    return tuple(_BUILTINS)


def load_scenario(name_or_path: str | os.PathLike) -> Scenario:
    """Load a built-in scenario by name or a TOML file.

    Raises
    ------
    ConfigError
        Unknown name, unreadable file, bad TOML, unknown key or bad value.
    """
    if isinstance(name_or_path, bytes) or not isinstance(name_or_path, str | os.PathLike):
        raise ConfigError(
            f"a scenario is a built-in name ({', '.join(_BUILTINS)}) or a .toml path; got "
            f"{type(name_or_path).__name__} {name_or_path!r:.80}"
        )
    key = os.fspath(name_or_path)
    if not isinstance(key, str):
        raise ConfigError(f"a scenario path must be text; got {key!r:.80}")
    if key in _BUILTINS:
        return _BUILTINS[key]()
    path = Path(key)
    if path.suffix.lower() != ".toml" and not path.exists():
        raise ConfigError(
            f"unknown scenario {key!r}: expected a built-in ({', '.join(_BUILTINS)}) or a "
            f".toml file"
        )
    text = read_text(path, "scenario file")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"scenario file {key!r} is not valid TOML: {exc}") from exc
    except RecursionError:
        raise ConfigError(f"scenario file {key!r} nests its values too deeply") from None
    if "name" not in data:
        data["name"] = path.stem
    resolve_urdf_path(data, path.parent)
    ident = _identity(path)
    if ident in _LOADING:
        chain = " -> ".join([*_LOADING.values(), key])
        raise ConfigError(f"scenario file {key!r} is its own base ({chain}); base must name "
                          "another scenario")
    if len(_LOADING) >= _MAX_BASE_DEPTH:
        raise ConfigError(f"scenario {key!r}: more than {_MAX_BASE_DEPTH} levels of base")
    _LOADING[ident] = key
    try:
        return Scenario.from_dict(data)
    finally:
        _LOADING.pop(ident, None)


#: scenario files being loaded (their bases followed), to refuse a base that names itself
_LOADING: dict[tuple[int, int] | str, str] = {}
_MAX_BASE_DEPTH = 16


def _identity(path: Path) -> tuple[int, int] | str:
    try:
        st = path.stat()
        return (st.st_dev, st.st_ino)
    except OSError:
        return str(path.resolve())


def as_scenario(scenario: Scenario | str | os.PathLike) -> Scenario:
    """A scenario from a :class:`Scenario` (returned as is), a built-in name or a TOML path.

    Every entry point (``simulate``, ``tune``, ``robust``, ``check`` and the commands) takes
    its scenario through this function.

    Raises
    ------
    ConfigError
        Anything else, or what :func:`load_scenario` rejects.
    """
    if isinstance(scenario, Scenario):
        return scenario
    if isinstance(scenario, str | os.PathLike):
        return load_scenario(scenario)
    raise ConfigError(
        f"scenario must be a Scenario, a built-in name ({', '.join(_BUILTINS)}) or a .toml "
        f"path; got {type(scenario).__name__}"
    )
