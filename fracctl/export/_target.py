"""What ``fracctl export TARGET`` names: a scenario, a robot tuning, or an FO-PID result."""

from __future__ import annotations

import os
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import ConfigError

__all__ = ["Target", "load_target"]


@dataclass(frozen=True, eq=False)
class Target:
    """``kind`` ``"robot"`` (``scenario``) or ``"fopid"`` (``plant``, an LTIPlant, whose
    ``controller`` is the FOPID); ``name`` for messages."""

    kind: str
    name: str
    scenario: Any = None
    plant: Any = None


def _no_controller(text: str) -> ConfigError:
    return ConfigError(f"export needs a controller; {text!r} is a bare transfer function: tune "
                       f"one first (fracctl tune --plant {text!r}) and export its tuned.toml")


def load_target(target: Any) -> Target:
    """A :class:`Target` from a Scenario, an LTIPlant, a built-in name, a ``.toml`` file or a
    directory holding ``tuned.toml`` (ConfigError for anything without a controller)."""
    from ..fjedr import Scenario, builtin_scenarios, load_scenario
    from ..lti import LTIPlant, load_lti

    if isinstance(target, Scenario):
        return Target("robot", target.name, scenario=target)
    if isinstance(target, LTIPlant):
        return Target("fopid", target.name, plant=target)
    if not isinstance(target, str | os.PathLike):
        raise ConfigError(f"export target must be a scenario, a .toml file or a directory; "
                          f"got {target!r}")
    text = os.fspath(target)
    path = Path(text)
    if path.is_dir():
        path = path / "tuned.toml"
        if not path.is_file():
            raise ConfigError(f"{text!r} has no tuned.toml (export reads the tuned.toml of "
                              f"fracctl tune or fracctl tune --plant)")
    if path.is_file():
        try:
            data = tomllib.loads(path.read_text())
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
            raise ConfigError(f"cannot read export target {str(path)!r}: {exc}") from None
        if "plant" in data and isinstance(data["plant"], dict) and \
                "transfer_function" in data["plant"]:
            if "controller" not in data:
                raise _no_controller(str(data["plant"]["transfer_function"]))
            plant = load_lti(path)
            return Target("fopid", plant.name, plant=plant)
        sc = load_scenario(path)
        return Target("robot", sc.name, scenario=sc)
    if text in builtin_scenarios():
        return Target("robot", text, scenario=load_scenario(text))
    from ..fotf import parse_tf

    try:
        parse_tf(text)
    except Exception:  # noqa: BLE001 - not a transfer function: say what a target is
        raise ConfigError(f"unknown export target {text!r}: expected a built-in scenario "
                          f"({', '.join(builtin_scenarios())}), a .toml file or a directory "
                          f"with tuned.toml") from None
    raise _no_controller(text)
