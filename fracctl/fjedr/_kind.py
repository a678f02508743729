"""The robot's plant kind of the registry (:mod:`fracctl.problem._registry`).

It loads a :class:`~fracctl.fjedr.FJEDRPlant`, a :class:`~fracctl.fjedr.Scenario`, a built-in
scenario name or a scenario TOML file, a scenario table (:meth:`Scenario.to_dict`, a tuning
history's header) and the ``model`` entry of a scenario study (``{"kind": "scenario",
"scenario": table, "threads": n}``). It is asked last: any name or path the other kinds do not
claim is read as a scenario (whose loader says what is wrong with it).
"""

from __future__ import annotations

import os
from collections.abc import Mapping

from ..errors import ConfigError
from ._plant import FJEDRPlant
from ._scenario import Scenario

__all__ = ["KIND", "FJEDRKind"]


class FJEDRKind:
    """Loads the paper's robot (module docstring)."""

    name = "fjedr"

    def can_load(self, source: object) -> bool:
        """A plant, a scenario, a name or path, a scenario table or a scenario study's model."""
        if isinstance(source, FJEDRPlant | Scenario | str | os.PathLike):
            return True
        if isinstance(source, Mapping):
            if "kind" in source:
                return source["kind"] == "scenario" and isinstance(source.get("scenario"),
                                                                   Mapping)
            return "plant" not in source
        return False

    def load(self, source: object, *, threads: int | None = None) -> FJEDRPlant:
        """The plant (``threads``: CasADi map threads per batch; default the source's or 1)."""
        if isinstance(source, FJEDRPlant):
            return source if threads is None else FJEDRPlant(source.scenario, threads=threads)
        if isinstance(source, Mapping):
            if "kind" in source:
                n = threads if threads is not None else int(source.get("threads", 1))
                return FJEDRPlant(Scenario.from_dict(source["scenario"]), threads=n)
            return FJEDRPlant(Scenario.from_dict(source), threads=threads or 1)
        if isinstance(source, Scenario | str | os.PathLike):
            return FJEDRPlant(source, threads=threads or 1)
        raise ConfigError(f"expected a scenario, a built-in name or a TOML path; got {source!r}")


#: The kind the registry uses.
KIND = FJEDRKind()
