"""What a resumed tuning run takes from its history's header: the plant and the settings.

:func:`resumed_plant` rebuilds the tuned plant from the header's ``scenario`` table (through
the registry of plant kinds, :mod:`fracctl.problem._registry`); :func:`restore_settings`
fills every setting a caller left unset (``None``) from the header, as
``fracctl tune --resume DIR`` and ``fracctl.tune(resume=DIR)`` both do.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from typing import Any

from ..errors import ConfigError
from ..problem._plant import Plant
from ..problem._registry import load_plant
from .history import HISTORY_NAME, read_header

__all__ = ["resume_header", "resumed_plant", "restore_settings"]

#: Settings taken from the header by name when the caller leaves them unset.
_PLAIN = ("seed", "delta", "delta_s", "delta_full", "margin", "popsize", "sigma0", "initial")
#: Settings of the robust design (the header's ``robust`` table) restored by name.
_ROBUST = ("risk", "plant_set", "plant_samples", "worst_plants")


def resume_header(directory: str | os.PathLike) -> dict:
    """The header of ``directory``'s history, with a ``scenario`` table (ConfigError if not)."""
    header = read_header(directory)
    if not isinstance(header.get("scenario"), dict):
        raise ConfigError(f"cannot resume: the header of {os.fspath(directory)}/{HISTORY_NAME} "
                          "has no scenario table; the history is damaged")
    return header


def _damaged(directory: str | os.PathLike, exc: Exception) -> ConfigError:
    return ConfigError(f"cannot resume from {os.fspath(directory)}: the header of its history "
                       f"is damaged ({type(exc).__name__}: {exc})")


def resumed_plant(header: Mapping[str, Any], directory: str | os.PathLike = "") -> Plant:
    """The plant of a history's header: whatever registered plant kind loads its ``scenario``
    table (:func:`fracctl.problem.load_plant`; the robot's scenario, an FO transfer
    function's plant)."""
    try:
        return load_plant(header["scenario"])
    except ConfigError:
        raise
    except (TypeError, KeyError, AttributeError, ValueError) as exc:
        raise _damaged(directory, exc) from None


def restore_settings(header: Mapping[str, Any], given: Mapping[str, Any],
                     directory: str | os.PathLike = "") -> dict[str, Any]:
    """``given`` (setting name -> value, ``None`` = not given) with the unset settings taken
    from the header: seed, deltas, margin, population, sigma0, initial design, space,
    objective, nominal or robust design, risk, plant set and plant counts.

    The space comes back as a mapping of bounds, the objective as an
    :class:`~fracctl.tuning.objective.Objective`; a header without a ``robust`` table marks a
    nominal run; the robust design's risk, plant set and plant counts come from that table.
    """
    from ..problem._objective import Objective

    out = dict(given)
    try:
        for key in _PLAIN:
            if out.get(key) is None and header.get(key) is not None:
                out[key] = header[key]
        if out.get("space") is None and "space" in header:
            out["space"] = {p["name"]: {k: v for k, v in p.items() if k != "name"}
                            for p in header["space"]["parameters"]}
        if out.get("objective") is None and "objective" in header:
            out["objective"] = Objective.from_dict(header["objective"])
        robust = header.get("robust")
        if robust is None:
            out["nominal"] = True if out.get("nominal") is None else out["nominal"]
        else:
            for key in _ROBUST:
                if out.get(key) is None and robust.get(key) is not None:
                    out[key] = robust[key]
    except ConfigError:
        raise
    except (TypeError, KeyError, AttributeError, ValueError) as exc:
        raise _damaged(directory, exc) from None
    return out
