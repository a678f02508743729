"""The parameters of the paper's robot and controller, read and set by name.

Tunable parameters are the controller fields :data:`TUNABLE` (``kd, kp, ki, gamma, c1, rho,
epsilon``; the names a search space and ``tuning.json`` use, keys ``controller.<name>`` of the
scenario) and the motor-model estimates :data:`ESTIMATES` as fractions of the nominal motor
(``R_hat_frac``: ``controller.R_hat = R_hat_frac * robot.motors.R`` on every joint;
``kb_hat_frac`` likewise with ``k_b``). Uncertain parameters are the true plant's
:data:`UNCERTAIN` (``links.mass``, ``motors.R``, ..., ``disturbance.amplitude``: the scenario
keys without ``robot.``, :mod:`fracctl.uncertainty`). :func:`full_key` maps every accepted
name to its dotted scenario key; :func:`with_values` sets any mix of them.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..errors import ConfigError
from ..problem._space import ESTIMATES, INNER, OUTER
from ..problem._uncertainty import PLANT_PARAMETERS

__all__ = ["TUNABLE", "ESTIMATES", "UNCERTAIN", "full_key", "tunable_values", "uncertain_values",
           "with_values"]

#: Controller fields the tuner may change (names of :class:`fracctl.controllers.ControllerConfig`).
TUNABLE: tuple[str, ...] = OUTER + INNER
#: True-plant parameters a Monte-Carlo study may vary (:mod:`fracctl.uncertainty`).
UNCERTAIN: tuple[str, ...] = PLANT_PARAMETERS


def full_key(name: str) -> str:
    """The dotted scenario key of a tunable or uncertain name (full keys pass through)."""
    if name in TUNABLE:
        return f"controller.{name}"
    if name in UNCERTAIN:
        return name if name.startswith("disturbance.") else f"robot.{name}"
    if name.startswith("controller.") and name.split(".", 1)[1] in TUNABLE:
        return name
    if name.startswith("robot.") and name.split(".", 1)[1] in UNCERTAIN:
        return name
    raise ConfigError(
        f"unknown parameter {name!r}; tunable: {list(TUNABLE)}; uncertain: {list(UNCERTAIN)} "
        "(or their dotted scenario keys controller.<name>, robot.<name>)"
    )


#: Estimate name -> (controller field, motor field) of the fraction.
_ESTIMATE_FIELDS = {"R_hat_frac": ("R_hat", "R"), "kb_hat_frac": ("kb_hat", "k_b")}


def tunable_values(scenario: Any) -> dict[str, float]:
    """The tunable parameters of a scenario's controller, ``{name: value}``: the fields of
    :data:`TUNABLE`, and each estimate of :data:`ESTIMATES` whose fraction of the nominal motor
    is the same on every joint (a searchable fraction must reproduce the scenario)."""
    c = scenario.controller
    out = {name: float(scenario.get(full_key(name))) for name in TUNABLE}
    for name, (ctrl, motor) in _ESTIMATE_FIELDS.items():
        ratios = [a / b for a, b in zip(getattr(c, ctrl), getattr(scenario.robot.motors, motor),
                                        strict=True)]
        if max(ratios) - min(ratios) <= 1e-12 * max(abs(r) for r in ratios):
            out[name] = float(ratios[0])
    return out


def _estimate(scenario: Any, name: str, value: Any) -> tuple[str, tuple[float, ...]]:
    """(controller field, per-joint values) of an estimate fraction; the scenario's own values
    where they already have that fraction (no rounding drift)."""
    ctrl, motor = _ESTIMATE_FIELDS[name]
    frac = float(value)
    old = getattr(scenario.controller, ctrl)
    new = []
    for cur, nom in zip(old, getattr(scenario.robot.motors, motor), strict=True):
        target = frac * nom
        new.append(cur if abs(cur - target) <= 1e-12 * abs(target) else target)
    return ctrl, tuple(new)


def uncertain_values(scenario: Any) -> dict[str, np.ndarray]:
    """The nominal values of the uncertain parameters (arrays, one entry per joint)."""
    from ._urdf import URDFArm
    from ._urdf_scenarios import URDF_PLANT_PARAMETERS

    urdf = isinstance(scenario.robot.links, URDFArm)  # its links are the URDF's
    names = URDF_PLANT_PARAMETERS if urdf else UNCERTAIN
    return {name: np.asarray(scenario.get(full_key(name)), dtype=float) for name in names}


def with_values(scenario: Any, values: Mapping[str, Any], *, name: str | None = None) -> Any:
    """A copy of ``scenario`` with ``values`` set (validated by the dataclasses).

    Tunable names change the controller; uncertain names the true plant or the disturbance
    (the controller keeps its gains and estimates).
    """
    groups: dict[str, dict[str, Any]] = {"controller": {}, "links": {}, "motors": {},
                                         "disturbance": {}}
    for key, value in values.items():
        if key in _ESTIMATE_FIELDS:  # fractions of the incoming scenario's (nominal) motor
            field, vals = _estimate(scenario, key, value)
            groups["controller"][field] = vals
            continue
        full = full_key(key)
        section, field = full.split(".")[-2:]
        if section == "controller":
            groups["controller"][field] = float(value)
        else:
            arr = np.atleast_1d(np.asarray(value, dtype=float))
            groups[section][field] = tuple(float(x) for x in arr)
    changes: dict[str, Any] = {}
    if groups["controller"]:
        changes["controller"] = dataclasses.replace(scenario.controller, **groups["controller"])
    if groups["links"] or groups["motors"]:
        robot = scenario.robot
        changes["robot"] = dataclasses.replace(
            robot, links=dataclasses.replace(robot.links, **groups["links"]),
            motors=dataclasses.replace(robot.motors, **groups["motors"]))
    if groups["disturbance"]:
        changes["disturbance"] = dataclasses.replace(scenario.disturbance,
                                                     **groups["disturbance"])
    if name is not None:
        changes["name"] = name
    return dataclasses.replace(scenario, **changes) if changes else scenario
