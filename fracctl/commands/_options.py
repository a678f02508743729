"""Which options a kind of run takes: one table, so that no option is silently ignored.

Each :class:`OptionRule` names an option, the kind of run that cannot use it (``"plant"``:
``fracctl tune --plant``, or ``--resume`` of such a run; ``"robot"``: ``fracctl tune`` of a
scenario), an optional condition under which it does act after all, and the reason printed
when it is refused (exit 2): "--delta does not apply to tune --plant: <reason>". A new option
adds a row here (and a row in ``tests/test_hardening_options.py``).
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from ..errors import ConfigError

__all__ = ["OptionRule", "TUNE_RULES", "check_options", "plant_is_uncertain"]


def _given(value: Any) -> bool:
    """An option was given: not its default (None, False or an empty list)."""
    return value is not None and value is not False and value != []


@dataclass(frozen=True)
class OptionRule:
    """An option that a kind of run refuses.

    Attributes
    ----------
    dest, flag : str
        The argparse destination and the option as typed (``"scenario"``, ``"SCENARIO"``).
    refused_on : {"plant", "robot"}
        The kind of run that cannot use it.
    reason : str
        Why, and what to use instead.
    unless : callable, optional
        ``unless(args)`` True: the option acts after all (e.g. with ``--plant-uncertainty``).
    given : callable
        ``given(value)`` True when the option was set (default: not None/False/[]).
    """

    dest: str
    flag: str
    refused_on: str
    reason: str
    unless: Callable[[argparse.Namespace], bool] | None = None
    given: Callable[[Any], bool] = _given


def plant_is_uncertain(args: argparse.Namespace) -> bool:
    """True when the plant run has an uncertainty (``--plant-uncertainty``, or the resumed
    history's plant has one)."""
    if getattr(args, "plant_uncertainty", None) is not None:
        return True
    header = getattr(args, "_plant_header", None) or {}
    scenario = header.get("scenario") if isinstance(header, dict) else None
    return isinstance(scenario, dict) and scenario.get("uncertainty") is not None


_ROBOT = "it is the robot tuner's"
_NEEDS_UNC = ("the plant has no uncertainty, so its design is nominal; it acts with "
              "--plant-uncertainty SPEC")

#: The options of ``fracctl tune`` that one kind of run cannot use.
TUNE_RULES: tuple[OptionRule, ...] = (
    OptionRule("scenario", "SCENARIO", "plant",
               "the plant comes from --plant (a transfer function or a plant file)"),
    OptionRule("overrides", "--set", "plant",
               "a plant has no scenario settings; change it with --plant, --controller, "
               "--filter, --horizon, --samples"),
    OptionRule("delta", "--delta", "plant",
               f"{_ROBOT} commensurate-order margin; the plant's stability gate takes --delta-s"),
    OptionRule("delta_full", "--delta-full", "plant",
               f"{_ROBOT} margin of the full linearised joint loop"),
    OptionRule("margin", "--margin", "plant",
               f"{_ROBOT} choice of margin (w or s); the plant's gate is the s-plane margin "
               "--delta-s"),
    OptionRule("nominal", "--nominal", "plant", _NEEDS_UNC, unless=plant_is_uncertain),
    OptionRule("risk", "--risk", "plant", _NEEDS_UNC, unless=plant_is_uncertain),
    OptionRule("plant_set", "--plant-set", "plant", _NEEDS_UNC, unless=plant_is_uncertain),
    OptionRule("plant_samples", "--plant-samples", "plant", _NEEDS_UNC,
               unless=plant_is_uncertain),
    OptionRule("scheduler", "--scheduler", "plant",
               "a nominal plant's candidates run in local processes; --scheduler distributes "
               "the sampled plants of --plant-uncertainty", unless=plant_is_uncertain),
    OptionRule("certify", "--certify", "plant",
               "the certification samples the plant's uncertainty; give --plant-uncertainty",
               unless=plant_is_uncertain, given=lambda v: v is not None and v != 0),
    OptionRule("certify_seed", "--certify-seed", "plant",
               "the certification samples the plant's uncertainty; give --plant-uncertainty",
               unless=plant_is_uncertain),
    OptionRule("controller", "--controller", "robot",
               "it picks the FO-PID form of --plant; a scenario's controller is its "
               "[controller] table (--set controller.KEY=VALUE)"),
    OptionRule("horizon", "--horizon", "robot",
               "it is the step-response horizon of --plant; a scenario's is sim.duration "
               "(--set sim.duration=S)"),
    OptionRule("samples", "--samples", "robot",
               "it is the step-response sampling of --plant (fracctl robust has its own "
               "--samples)"),
    OptionRule("filter", "--filter", "robot", "it band-limits the derivative of --plant's FO-PID"),
    OptionRule("saturation", "--saturation", "robot",
               "it is --plant's actuator limit; a scenario's is controller.v_max (--set "
               "controller.v_max=V, or --constraint 'u_peak_ss_V<=V')"),
    OptionRule("plant_uncertainty", "--plant-uncertainty", "robot",
               "it is --plant's uncertainty; a scenario's is its [uncertainty] table"),
)

_KIND = {"plant": "tune --plant", "robot": "tune of a scenario (without --plant)"}


def check_options(args: argparse.Namespace, rules: tuple[OptionRule, ...], kind: str) -> None:
    """Refuse the first option of ``rules`` that a run of ``kind`` cannot use.

    Raises
    ------
    ConfigError
        "--delta does not apply to tune --plant: <reason>".
    """
    for rule in rules:
        if rule.refused_on != kind or not hasattr(args, rule.dest):
            continue
        if not rule.given(getattr(args, rule.dest)):
            continue
        if rule.unless is not None and rule.unless(args):
            continue
        raise ConfigError(f"{rule.flag} does not apply to {_KIND[kind]}: {rule.reason}")
