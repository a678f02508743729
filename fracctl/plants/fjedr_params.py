"""The parameters of the paper's robot and controller, read and set by name.

Tunable parameters are the controller fields :data:`TUNABLE` (``kd, kp, ki, gamma, c1, rho,
epsilon``; the names a search space and ``tuning.json`` use, keys ``controller.<name>`` of the
scenario). Uncertain parameters are the true plant's :data:`UNCERTAIN` (``links.mass``,
``motors.R``, ..., ``disturbance.amplitude``: the scenario keys without ``robot.``,
:mod:`fracctl.uncertainty`). :func:`full_key` maps every accepted name to its dotted scenario
key; :func:`with_values` sets any mix of them.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..errors import ConfigError
from ..tuning.space import INNER, OUTER
from ..uncertainty import PLANT_PARAMETERS

__all__ = ["TUNABLE", "UNCERTAIN", "full_key", "tunable_values", "uncertain_values",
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


def tunable_values(scenario: Any) -> dict[str, float]:
    """The tunable parameters of a scenario's controller, ``{name: value}``."""
    c = scenario.controller
    return {name: float(getattr(c, name)) for name in TUNABLE}


def uncertain_values(scenario: Any) -> dict[str, np.ndarray]:
    """The nominal values of the uncertain parameters (arrays, one entry per joint)."""
    out = {}
    for name in UNCERTAIN:
        section, field = name.split(".")
        obj = scenario.disturbance if section == "disturbance" else getattr(scenario.robot,
                                                                             section)
        out[name] = np.asarray(getattr(obj, field), dtype=float)
    return out


def with_values(scenario: Any, values: Mapping[str, Any], *, name: str | None = None) -> Any:
    """A copy of ``scenario`` with ``values`` set (validated by the dataclasses).

    Tunable names change the controller; uncertain names the true plant or the disturbance
    (the controller keeps its gains and estimates).
    """
    groups: dict[str, dict[str, Any]] = {"controller": {}, "links": {}, "motors": {},
                                         "disturbance": {}}
    for key, value in values.items():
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
