"""Lazy re-exports: a package's public names, imported from its private modules on first use.

``__getattr__, __dir__ = attach(__name__, {"Scenario": "_scenario"}, ("simulation",))`` in a
package's ``__init__`` makes ``package.Scenario`` import ``package._scenario`` only when the
name is first read (so that ``import fracctl.fjedr`` does not load CasADi), as scipy's
``lazy_loader.attach`` does.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Iterable, Mapping
from typing import Any

__all__ = ["attach"]


def attach(package: str, exports: Mapping[str, str], submodules: Iterable[str] = ()
           ) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """``(__getattr__, __dir__)`` for ``package``: ``exports`` maps a public name to the
    module (relative to ``package``) that defines it; ``submodules`` are imported by name."""
    subs = frozenset(submodules)

    def __getattr__(name: str) -> Any:
        if name in exports:
            value = getattr(importlib.import_module(f".{exports[name]}", package), name)
            setattr(sys.modules[package], name, value)
            return value
        if name in subs:
            return importlib.import_module(f".{name}", package)
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    def __dir__() -> list[str]:
        return sorted(set(vars(sys.modules[package])) | set(exports) | subs)

    return __getattr__, __dir__
