"""The registry of plant kinds: which kind of plant a file, a name or a table describes.

As xarray chooses a backend for a file, :func:`load_plant` asks each registered kind, in
order, whether it can load a source (``can_load(source) -> bool``) and lets the first that
can load it (``load(source, **options) -> Plant``). A source is what a user or a file names a
plant by: a plant object, a path, a built-in name, a transfer function, or a table read back
from a file (a tuning history's header, the ``model`` entry of a study's ``study.json``). The
command line, ``tune(resume=...)`` and ``robust(resume=...)`` all load plants here, so a new
kind of plant is a new package with a ``_kind.py`` plus one line in :data:`KINDS`.
"""

from __future__ import annotations

import importlib
from typing import Any, Protocol

from ..errors import ConfigError
from ._plant import Plant

__all__ = ["PlantKind", "KINDS", "plant_kinds", "find_kind", "load_plant", "as_plant"]


class PlantKind(Protocol):
    """One kind of plant (e.g. :mod:`fracctl.fjedr`, :mod:`fracctl.lti`)."""

    #: The kind's name (``"fjedr"``, ``"lti"``).
    name: str

    def can_load(self, source: object) -> bool:
        """Whether ``source`` describes a plant of this kind (cheap; never raises)."""
        ...

    def load(self, source: object, **options: Any) -> Plant:
        """The plant ``source`` describes (ConfigError naming what is wrong with it)."""
        ...


#: Registered kinds, asked in this order: the module holding each kind's ``KIND`` object. The
#: robot comes last: it reads any scenario name or TOML file the others do not claim.
KINDS: tuple[str, ...] = (
    "fracctl.lti._kind",
    "fracctl.fjedr._kind",
)


def plant_kinds() -> list[PlantKind]:
    """The registered kinds, in the order they are asked (each module imported once)."""
    return [importlib.import_module(name).KIND for name in KINDS]


def find_kind(source: object) -> PlantKind:
    """The first registered kind that can load ``source`` (ConfigError when none can)."""
    for kind in plant_kinds():
        if kind.can_load(source):
            return kind
    names = ", ".join(k.name for k in plant_kinds())
    raise ConfigError(f"no plant kind ({names}) can load {source!r}; expected a plant, a "
                      "scenario name or TOML file, or a transfer function")


def load_plant(source: object, **options: Any) -> Plant:
    """The plant ``source`` describes, loaded by the first kind that can load it."""
    return find_kind(source).load(source, **options)


def as_plant(target: Any, **options: Any) -> Plant:
    """A plant from a :class:`~fracctl.problem.Plant` (returned as is) or whatever a registered
    plant kind loads (:func:`load_plant`); ``options`` go to that kind's loader."""
    if isinstance(target, Plant) and not options:
        return target
    return load_plant(target, **options)
