"""The package's layout: the engines see plants only through :mod:`fracctl.problem`, and no
import cycle, counting every import (function-level ones and a package's own submodules)."""

from __future__ import annotations

import ast
import importlib.util
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "fracctl"
#: The engines and the plant packages they must not import.
ENGINES = ("tuning", "robustness")
PLANTS = ("fracctl.fjedr", "fracctl.lti")

_spec = importlib.util.spec_from_file_location("import_graph", ROOT / "scripts" / "import_graph.py")
import_graph = importlib.util.module_from_spec(_spec)
sys.modules[_spec.name] = import_graph
_spec.loader.exec_module(import_graph)


def imported_modules(source: str, module: str, is_pkg: bool) -> set[str]:
    """Every module path ``source`` imports (at any depth, relative ones resolved) or names
    in a string (``importlib.import_module("fracctl.x")``)."""
    out: set[str] = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            names = import_graph.resolve(module, is_pkg, node)
            out.update(names)
            out.update(n.rpartition(".")[0] for n in names)
        elif isinstance(node, ast.Constant) and isinstance(node.value, str) \
                and re.fullmatch(r"fracctl(\.\w+)+", node.value):
            out.add(node.value)
    return out


def _plant_imports(module: str, is_pkg: bool, source: str) -> list[str]:
    return sorted(m for m in imported_modules(source, module, is_pkg)
                  if any(m == p or m.startswith(p + ".") for p in PLANTS))


def test_the_walk_sees_relative_function_level_and_string_imports():
    source = ("def f():\n    from ..fjedr import _plant\n"
              "def g():\n    import importlib\n    importlib.import_module('fracctl.lti._plant')\n")
    assert _plant_imports("fracctl.tuning.core", False, source) == [
        "fracctl.fjedr", "fracctl.fjedr._plant", "fracctl.lti._plant"]
    assert _plant_imports("fracctl.tuning.core", False, "from ..problem import as_plant") == []


def test_engines_import_no_plant_package():
    offenders = []
    for engine in ENGINES:
        for path in sorted((PACKAGE / engine).rglob("*.py")):
            module = import_graph.module_name(PACKAGE, path)
            found = _plant_imports(module, path.name == "__init__.py", path.read_text())
            offenders += [f"{module} imports {m}" for m in found]
    assert offenders == []


def test_no_import_cycle_counting_every_import():
    modules = import_graph.scan(PACKAGE)
    assert import_graph.cycles(modules, ("top", "late")) == []


def test_the_cycle_check_counts_a_package_importing_its_submodule(tmp_path):
    pkg = tmp_path / "fracctl"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "sub" / "__init__.py").write_text("from .a import x\n")
    (pkg / "sub" / "a.py").write_text("def f():\n    from fracctl.sub import y\n")
    (pkg / "sub" / "b.py").write_text("from . import a\n")  # a submodule only: no cycle
    modules = import_graph.scan(pkg)
    assert import_graph.cycles(modules, ("top",)) == []
    assert import_graph.cycles(modules, ("top", "late")) == [["fracctl.sub", "fracctl.sub.a"]]
