"""Scenarios of URDF arms: the ``[robot.urdf]`` table, per-joint checks, the UR5 built-ins.

A scenario's arm is either the paper's planar arm (``[robot.links]``, eq 52) or a URDF arm
(``[robot.urdf]``: ``path``, ``joints``, ``tip``, ``task``, ``gravity``, ``home``, the
arguments of :func:`fracctl.urdf.from_urdf`).  Every per-joint value (motors, the
controller's estimates, the disturbance) must have one entry per joint of the arm; a value of
the wrong length names its key and where it came from (the file or the base scenario).  A
URDF arm's link parameters are those of its URDF: its uncertainty covers the motors, joints
and disturbance (:data:`URDF_PLANT_PARAMETERS`).

Built-ins ``ur5-js`` and ``ur5-ts`` (:func:`ur5_scenario`) drive the UR5's three positioning
joints (shoulder pan, shoulder lift, elbow; the wrist locked straight, tip ``tool0``) around a
horizontal circle; their motors are the paper's with the joint stiffness scaled to the arm.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ConfigError, DimensionError
from ..problem._uncertainty import DEFAULT_PLANT_PARAMETERS, PLANT_PARAMETERS, Uncertainty
from ._urdf import URDFArm, from_urdf

__all__ = [
    "URDF_PLANT_PARAMETERS",
    "URDF_DEFAULT_PARAMETERS",
    "arm_from_dict",
    "check_per_joint",
    "check_arm",
    "default_uncertainty",
    "resolve_urdf_path",
    "ur5_scenario",
    "UR5_JOINTS",
]

#: Uncertain parameters of a URDF arm's scenario (its links are those of the URDF).
URDF_PLANT_PARAMETERS = tuple(p for p in PLANT_PARAMETERS if not p.startswith("links."))
#: Those varied by default (the links.* entries of the planar arm's defaults left out).
URDF_DEFAULT_PARAMETERS = tuple(p for p in DEFAULT_PLANT_PARAMETERS if not p.startswith("links."))
_URDF_KEYS = ("path", "joints", "tip", "task", "gravity", "home")
_PER_JOINT = (
    *(f"robot.motors.{k}" for k in ("K", "r", "J_m", "B_m", "k_m", "L", "R", "k_b")),
    "controller.R_hat", "controller.kb_hat", "controller.link_lengths",
    *(f"disturbance.{k}" for k in ("amplitude", "frequency", "phase", "bias")),
)
#: The UR5's positioning joints used by the built-in scenarios.
UR5_JOINTS = ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint")


def arm_from_dict(robot: Mapping[str, Any], build: Any, planar: type) -> Any:
    """The arm of a scenario's ``robot`` table: ``from_urdf(**robot["urdf"])`` or the planar
    ``build(planar, robot["links"], "robot.links.")``."""
    if "urdf" not in robot:
        return build(planar, robot.get("links", {}), "robot.links.")
    if "links" in robot:
        raise ConfigError(
            "robot: give the planar arm [robot.links] or a URDF arm [robot.urdf], not both"
        )
    table = robot["urdf"]
    if not isinstance(table, Mapping) or "path" not in table:
        raise ConfigError(f"robot.urdf must be a table with a path; got {table!r}")
    unknown = sorted(set(table) - set(_URDF_KEYS))
    if unknown:
        raise ConfigError(
            f"unknown scenario key 'robot.urdf.{unknown[0]}'; valid keys here: "
            f"{', '.join('robot.urdf.' + k for k in _URDF_KEYS)}"
        )
    kwargs = {k: table[k] for k in _URDF_KEYS if k in table and k != "path"}
    return from_urdf(table["path"], **kwargs)


def _get(d: Mapping, key: str) -> Any:
    node: Any = d
    for part in key.split("."):
        if not isinstance(node, Mapping) or part not in node:
            return None
        node = node[part]
    return node


def resolve_urdf_path(data: Any, directory: Path) -> None:
    """Make a relative ``robot.urdf.path`` of a scenario file relative to the file's directory
    (``package:name`` sources and absolute paths stay as they are)."""
    robot = data.get("robot") if isinstance(data, Mapping) else None
    table = robot.get("urdf") if isinstance(robot, Mapping) else None
    path = table.get("path") if isinstance(table, dict) else None
    if (isinstance(table, dict) and isinstance(path, str) and ":" not in path
            and not Path(path).is_absolute()):
        table["path"] = str(directory / path)


def check_per_joint(d: Mapping, inherited: Mapping[str, str], arm: Any) -> None:
    """Every per-joint value of the scenario dict ``d`` has one entry per joint of ``arm``.

    Raises
    ------
    ConfigError
        Naming the key, its length, the joints and where the value came from (``inherited``
        maps the keys taken from a base scenario to that base).
    """
    n = arm.n
    urdf = isinstance(arm, URDFArm)
    kind = "the URDF arm (robot.urdf)" if urdf else "the planar arm (robot.links)"
    for key in _PER_JOINT:
        value = _get(d, key)
        if value is None or isinstance(value, int | float):
            continue
        if isinstance(value, str):
            raise ConfigError(f"{key} must be a number or a list of {n} numbers (one per joint "
                              f"of {kind}); got the text {value!r}")
        m = len(value) if isinstance(value, list | tuple) else 1
        want = 0 if (urdf and key == "controller.link_lengths") else n
        if m != want:
            origin = inherited.get(key, "the scenario file or overrides")
            rule = (
                "must be empty (a URDF arm's controller uses the URDF's kinematics)"
                if want == 0 else f"must have {n} values, one per joint of {kind}"
            )
            raise ConfigError(f"{key} {rule}; got {m} values {list(value)} (from {origin})")


def check_arm(sc: Any) -> None:
    """What the simulator needs of a scenario's arm (called by ``Scenario``)."""
    arm, n, c = sc.robot.links, sc.robot.n, sc.controller
    if not isinstance(arm, URDFArm):
        if n != 2:
            raise DimensionError(
                f"a planar arm (robot.links) must have 2 links (eqs 52-54); got n = {n}: give "
                "any other arm as a URDF ([robot.urdf])"
            )
        if len(c.link_lengths) != n:
            raise DimensionError(f"controller.link_lengths must have {n} values; got none")
        return
    if c.link_lengths:
        raise DimensionError(
            f"controller.link_lengths must be empty for a URDF arm (it uses the URDF's "
            f"kinematics); got {list(c.link_lengths)}"
        )
    m = len(arm.task)
    if m != len(sc.trajectory.center):
        raise DimensionError(
            f"trajectory.center must have {m} values, one per task coordinate "
            f"(robot.urdf.task = {arm.task!r}); got {list(sc.trajectory.center)}"
        )
    if m > n:
        raise DimensionError(
            f"a URDF arm needs at least as many joints as task coordinates (the task-space law "
            f"(50) and the inverse kinematics of q_d): task {arm.task!r} has {m}, the arm {n} "
            "joints; choose fewer coordinates with robot.urdf.task"
        )


def default_uncertainty(robot: Mapping[str, Any], table: Any) -> Uncertainty:
    """The scenario's uncertainty over the parameters its kind of arm has."""
    if "urdf" in robot:
        return Uncertainty.from_dict(table, URDF_PLANT_PARAMETERS, URDF_DEFAULT_PARAMETERS)
    return Uncertainty.from_dict(table, PLANT_PARAMETERS, DEFAULT_PLANT_PARAMETERS)


#: The paper's joint 2 at its circle's centre: link inertia d_22 = m2 lc2^2 + I2 [kg m^2] and
#: stiffness K [N m/rad]; the UR5 joints get the same flexible-joint frequency sqrt(K / d).
_PAPER_D22, _PAPER_K = 3.5, 500.0
_UR5_CENTER = (0.45, 0.15, 0.2)
_UR5_HOME = (0.0, -1.2, 1.8)


def ur5_scenario(space: str) -> dict[str, Any]:
    """The parts of the built-in ``ur5-js`` (``space="joint"``, law 21) or ``ur5-ts``
    (``"task"``, law 50): the keyword arguments of :class:`fracctl.scenario.Scenario`, with the
    disturbance as a dict of its fields (``load_scenario`` assembles them).

    The UR5 (bundled URDF ``fracctl:ur5``) on its three positioning joints, the wrist locked
    straight, tip ``tool0``; home (0, -1.2, 1.8) rad (elbow up).  Reference: a horizontal
    circle of radius 0.1 m about (0.45, 0.15, 0.2) m, 10 s per lap, 20 s at h = 2e-4.
    Motors and gears are the paper's (R = 1.6 Ohm, k_m = k_b = 0.26, L = 1 mH, J_m = 2e-4,
    B_m = 1e-3, r = 0.02); the joint stiffness is scaled to the arm, K_i = 500 d_i / 3.5
    rounded to 10 N m/rad, with d_i the link inertia (diagonal of D(q)) at the circle's
    centre, so that every joint's flexible mode sqrt(K_i / d_i) is that of the paper's joint
    2 (about 12 rad/s).  Controller: the paper's gains of Simulation 1 (joint) or 2 (task),
    kb_hat = 0.9 k_b, the URDF's kinematics and R_hat = 0.8 R: with the paper's 0.9 R the
    joint-space loop chatters between +-v_max (about 156 reversals/s), the inner loop's
    requirement of docs/paper-notes.md §5.
    """
    from ._controllers import ControllerConfig
    from ._model import MotorParams, RobotParams
    from ._redundancy import solve_ik
    from ._trajectories import Circle

    arm = from_urdf("fracctl:ur5", joints=UR5_JOINTS, tip="tool0", home=_UR5_HOME)
    num = arm.numeric()
    q_c = solve_ik(num.fk, num.jacobian, np.array([_UR5_CENTER]), np.array(arm.home))[0]
    d = np.diag(num.rigid_terms(q_c, np.zeros(arm.n))[0])
    K = tuple(float(round(_PAPER_K * v / _PAPER_D22, -1)) for v in d)
    n = arm.n
    motors = MotorParams(K=K, r=(0.02,) * n, J_m=(2e-4,) * n, B_m=(1e-3,) * n,
                         k_m=(0.26,) * n, L=(1e-3,) * n, R=(1.6,) * n, k_b=(0.26,) * n)
    gains = (dict(c1=50.0, kd=70.0, kp=1400.0, ki=2000.0, gamma=0.8) if space == "joint"
             else dict(c1=10.0, kd=90.0, kp=1000.0, ki=2000.0, gamma=0.6))
    # gains holds only the float fields c1, kd, kp, ki, gamma (mypy sees any str key)
    ctrl = ControllerConfig(space=space, R_hat=(0.8 * 1.6,) * n, kb_hat=(0.9 * 0.26,) * n,
                            link_lengths=(), **gains)  # type: ignore[arg-type]
    law = "joint-space law (21)" if space == "joint" else "task-space law (50)"
    return {
        "name": "ur5-js" if space == "joint" else "ur5-ts",
        "description": f"UR5 (3 positioning joints) on a horizontal circle, {law}",
        # RobotParams.links is annotated LinkParams but takes a URDFArm (its docstring)
        "robot": RobotParams(arm, motors),  # type: ignore[arg-type]
        "controller": ctrl,
        "trajectory": Circle(center=_UR5_CENTER, radius=0.1, period=10.0, plane="xy"),
        "disturbance": {"amplitude": (0.0,) * n, "frequency": (1.0,) * n,
                        "phase": (0.0,) * n, "bias": (0.0,) * n},
        "uncertainty": Uncertainty.from_dict({}, URDF_PLANT_PARAMETERS,
                                             URDF_DEFAULT_PARAMETERS),
    }
