"""Typed lines of the JSON-lines files runs write as they go (tune history, robust samples).

:class:`JsonRecord` is the base of those records: a frozen dataclass whose ``to_json()`` is
the line written and whose ``from_json(data, where)`` reads one back, refusing an unknown or a
missing key with a :class:`~fracctl.errors.ConfigError` that names the key and the place
(file and line). A record also reads like the mapping of its line (``rec["status"]``).
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Iterator, Mapping
from typing import Any, ClassVar, TypeVar

from ..errors import ConfigError

__all__ = ["JsonRecord"]

R = TypeVar("R", bound="JsonRecord")


class JsonRecord(Mapping):
    """Base of a frozen dataclass written as one JSON line (subclasses are dataclasses)."""

    # value of the "type" key written first (None: no such key), and the optional fields left
    # out of the line when they are None (set by each subclass)
    _TYPE: ClassVar[str | None] = None
    _OMIT_NONE: ClassVar[tuple[str, ...]] = ()

    @classmethod
    def _fields(cls) -> tuple[dataclasses.Field, ...]:
        return dataclasses.fields(cls)  # type: ignore[arg-type]

    def to_json(self) -> dict[str, Any]:
        """The record as the JSON object of its line."""
        out: dict[str, Any] = {} if self._TYPE is None else {"type": self._TYPE}
        for f in self._fields():
            value = getattr(self, f.name)
            if value is None and f.name in self._OMIT_NONE:
                continue
            out[f.name] = value
        return out

    @classmethod
    def from_json(cls: type[R], data: Any, where: str = "") -> R:
        """Read a record from its JSON object; ``where`` names the place (``file:line``)."""
        at = f"{where}: " if where else ""
        kind = cls.__name__
        if not isinstance(data, Mapping):
            raise ConfigError(f"{at}expected a {kind} (a JSON object); got {type(data).__name__}")
        names = [f.name for f in cls._fields()]
        if cls._TYPE is not None and data.get("type") != cls._TYPE:
            raise ConfigError(f"{at}key 'type' must be {cls._TYPE!r} in a {kind}; "
                              f"got {data.get('type')!r}")
        for key in data:
            if key not in names and not (key == "type" and cls._TYPE is not None):
                raise ConfigError(f"{at}unknown key {key!r} in a {kind} (known: "
                                  f"{', '.join(names)})")
        required = [f.name for f in cls._fields()
                    if f.default is dataclasses.MISSING
                    and f.default_factory is dataclasses.MISSING]
        for key in required:
            if key not in data:
                raise ConfigError(f"{at}missing key {key!r} in a {kind}")
        for f in cls._fields():
            if f.name in data and not _matches(data[f.name], f.type):
                raise ConfigError(f"{at}key {f.name!r} of a {kind} must be {f.type}; got "
                                  f"{type(data[f.name]).__name__} {data[f.name]!r:.60}")
        return cls(**{k: data[k] for k in names if k in data})

    # the mapping of the line: rec["status"], rec.get("role"), dict(rec)
    def __getitem__(self, key: str) -> Any:
        if key == "type" and self._TYPE is not None:
            return self._TYPE
        if key in self.__dataclass_fields__:  # type: ignore[attr-defined]
            value = getattr(self, key)
            if value is not None or key not in self._OMIT_NONE:
                return value
        raise KeyError(key)

    def __iter__(self) -> Iterator[str]:
        return iter(self.to_json())

    def __len__(self) -> int:
        return len(self.to_json())


#: JSON types of the annotations a record's fields use (others, such as Any, are not checked)
_JSON_TYPES: dict[str, tuple[type, ...]] = {
    "str": (str,), "int": (int,), "float": (int, float), "bool": (bool,), "dict": (dict,),
    "list": (list,), "None": (type(None),),
}


def _matches(value: Any, annotation: Any) -> bool:
    """True if ``value`` is of the JSON type the field's annotation (a string, or a type)
    names; an annotation with a part outside :data:`_JSON_TYPES` accepts anything."""
    name = annotation.__name__ if isinstance(annotation, type) else str(annotation)
    allowed = _allowed(name)
    if allowed is None:
        return True
    types, bool_ok = allowed
    return isinstance(value, types) and (bool_ok or not isinstance(value, bool))


@functools.cache
def _allowed(annotation: str) -> tuple[tuple[type, ...], bool] | None:
    """The types ``annotation`` (``"int | None"``) allows and whether bool is one of them;
    None when a part is not a JSON type (parsed once per annotation, not once per line)."""
    parts = [p.strip() for p in annotation.split("|")]
    if not all(p in _JSON_TYPES for p in parts):
        return None
    return tuple(t for p in parts for t in _JSON_TYPES[p]), "bool" in parts
