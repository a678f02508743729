"""The FO transfer-function plant kind of the registry (:mod:`fracctl.problem._registry`).

It loads an :class:`~fracctl.lti.LTIPlant`, a transfer function (text such as
``"1/(0.8s^2.2+1)"``, an :class:`~fracctl.fotf.FOTransferFunction` or a python-control
system), a plant TOML file (its first table ``[plant]``, what :meth:`LTIPlant.write` writes),
the table of :meth:`LTIPlant.to_dict` (a tuning history's header) and the ``model`` entry of
a study of such a plant (``{"kind": "plant", "plant": table}``).
"""

from __future__ import annotations

import os
import sys
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..errors import FracctlError
from ._plant import LTIPlant, load_lti

__all__ = ["KIND", "LTIKind"]


def _is_lti_file(path: Path) -> bool:
    """A TOML file whose first table is ``[plant]`` (what LTIPlant.write writes)."""
    if path.suffix != ".toml" or not path.is_file():
        return False
    from .._support.io import read_text

    try:
        return "plant" in tomllib.loads(read_text(path, "plant file"))
    except (FracctlError, tomllib.TOMLDecodeError, RecursionError):
        return False


def _is_table(source: Mapping[str, Any]) -> bool:
    plant = source.get("plant")
    return isinstance(plant, Mapping) and "transfer_function" in plant


def _is_transfer_function(source: object) -> bool:
    from ..fotf import FOTransferFunction

    if isinstance(source, FOTransferFunction):
        return True
    control = sys.modules.get("control")  # a python-control system (only if control is loaded)
    return control is not None and isinstance(source, control.LTI)


class LTIKind:
    """Loads FO transfer-function plants (module docstring)."""

    name = "lti"

    def can_load(self, source: object) -> bool:
        """An LTIPlant, a transfer function, a plant TOML file or a plant table."""
        if isinstance(source, LTIPlant) or _is_transfer_function(source):
            return True
        if isinstance(source, Mapping):
            if source.get("kind") == "plant" and isinstance(source.get("plant"), Mapping):
                return _is_table(source["plant"])
            return _is_table(source)
        if isinstance(source, os.PathLike) or isinstance(source, str) and source.endswith(".toml"):
            return _is_lti_file(Path(source))
        if isinstance(source, str):
            from ..fotf.parse import parse_tf

            try:
                parse_tf(source)
            except (FracctlError, ValueError, TypeError):
                return False
            return True
        return False

    def load(self, source: object, **options: Any) -> LTIPlant:
        """The plant; ``options`` (``controller``, ``horizon``, ``samples``, ``margin``,
        ``name``, ``uncertainty``) apply to a transfer function given as such."""
        if isinstance(source, LTIPlant):
            return source  # it has its own controller and settings
        if isinstance(source, Mapping):
            return _from_table(source["plant"] if source.get("kind") == "plant" else source)
        if isinstance(source, os.PathLike) or isinstance(source, str) and source.endswith(".toml"):
            return load_lti(source, uncertainty=options.get("uncertainty"))
        return LTIPlant(source, **options)


def _from_table(d: Mapping[str, Any]) -> LTIPlant:
    """The plant of :meth:`LTIPlant.to_dict` (KeyError/TypeError when the table is damaged)."""
    from ._uncertainty import LTIUncertainty

    unc = d.get("uncertainty")
    return LTIPlant(d["plant"]["transfer_function"], d["controller"],
                    name=d["plant"].get("name", "plant"), **d.get("evaluation", {}),
                    uncertainty=None if unc is None else LTIUncertainty(
                        unc["coefficients"], unc["orders"],
                        None if unc.get("delay") is None else tuple(unc["delay"])))


#: The kind the registry uses.
KIND = LTIKind()
