"""The tests' shorthand for :func:`fracctl.tune`: the settings as flat keywords, grouped here
into the frozen descriptions tune() takes (:mod:`fracctl.tuning.settings`), so that a test
reads as the one setting it changes (``flat_tune("paper-sim2", budget=8, seed=2)``)."""

from __future__ import annotations

from dataclasses import fields
from typing import Any

import fracctl
from fracctl.tuning import Certification, Gates, RobustSet, Search

#: flat keyword -> (tune() keyword, field of its group or None for the keyword itself)
_FLAT = {
    **{f.name: ("search", f.name) for f in fields(Search)},
    **{f.name: ("gates", f.name) for f in fields(Gates)},
    **{f.name: ("robust", f.name) for f in fields(RobustSet)},
    "certify": ("certification", "samples"),
    "certify_seed": ("certification", "seed"),
    "scheduler": ("executor", None),
    "scenario": ("plant", None),
}
_GROUPS = {"search": Search, "gates": Gates, "robust": RobustSet,
           "certification": Certification}


def grouped(controller: str | None = None, **flat: Any) -> dict[str, Any]:
    """tune()'s keywords of flat ones (``controller`` makes an LTIPlant of ``plant``)."""
    out: dict[str, Any] = {}
    parts: dict[str, dict[str, Any]] = {}
    for key, value in flat.items():
        if key not in _FLAT:
            out[key] = value  # plant, space, objective, out, resume, executor (or a bogus one)
            continue
        name, field = _FLAT[key]
        if field is None:
            out[name] = value
        else:
            parts.setdefault(name, {})[field] = value
    for name, values in parts.items():
        out[name] = _GROUPS[name](**values)
    if controller is not None:
        from fracctl.lti import LTIPlant

        out["plant"] = LTIPlant(out["plant"], controller)
    return out


def flat_tune(*args: Any, **flat: Any) -> Any:
    """:func:`fracctl.tune` with flat settings (:func:`grouped`)."""
    return fracctl.tune(*args, **grouped(**flat))
