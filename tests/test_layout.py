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
#: The declared public modules (names under ``fracctl.``): everything else is private (a leading
#: underscore in its path). A new public module goes here, or gets a leading underscore and is
#: re-exported by its package. ``identify`` and ``export`` are being written: their public
#: submodules are theirs to declare (:data:`OPEN`).
PUBLIC_MODULES = frozenset((
    "commands.simulate_plant", "robustness.radius", "tuning.pareto", "tuning.polish",
    "approx", "cli", "commands", "commands.check", "commands.export", "commands.identify",
    "commands.robust", "commands.simulate", "commands.stability", "commands.tune",
    "commands.tune_plant", "errors", "execution", "execution.base", "execution.dask",
    "execution.local", "execution.tasks", "export", "figures", "fjedr", "fjedr.design",
    "fjedr.simulation", "fotf", "fotf.approximations", "fotf.cq", "fotf.figures",
    "fotf.frequency", "fotf.interop", "fotf.loop", "fotf.parse", "fotf.tf", "fotf.timeresp",
    "identify", "lti", "operators", "operators.family", "operators.streaming",
    "operators.weights", "operators.whole", "polynomial", "problem", "robustness",
    "robustness.aggregate", "robustness.models", "robustness.report", "robustness.sampling",
    "robustness.study", "stability", "stability.argument", "stability.check",
    "stability.report", "stability.sheets", "stability.tracking", "stability.zeros", "tuning",
    "tuning.certify", "tuning.core", "tuning.evaluate", "tuning.figures", "tuning.history",
    "tuning.plant_eval", "tuning.result", "tuning.resume", "tuning.robust_setup",
    "tuning.search", "tuning.settings",
))
OPEN = ("identify.", "export.")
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


def _public_modules() -> set[str]:
    out = set()
    for path in PACKAGE.rglob("*.py"):
        parts = list(path.relative_to(PACKAGE).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        if parts and not any(p.startswith("_") for p in parts):
            out.add(".".join(parts))
    return out


def test_every_public_module_is_declared():
    new = sorted(m for m in _public_modules() - PUBLIC_MODULES if not m.startswith(OPEN))
    assert new == [], (f"public modules not in PUBLIC_MODULES: {new}; declare them or give "
                       "them a leading underscore (re-exported by their package)")


def test_the_declaration_names_only_modules_there_are():
    gone = sorted(PUBLIC_MODULES - _public_modules() - {"identify", "export", "commands.identify",
                                                        "commands.export"})
    assert gone == []


def _layout_block() -> str:
    text = (ROOT / "README.md").read_text()
    section = text[text.index("## Layout"):]
    return section[:section.index("\n## ", 3)]


def test_readme_layout_names_every_package_and_root_module():
    block = _layout_block()
    names = [f"{p.name}/" for p in sorted(PACKAGE.iterdir())
             if p.is_dir() and (p / "__init__.py").exists()]
    names += [p.name for p in sorted(PACKAGE.glob("*.py"))]
    missing = [n for n in names if not re.search(rf"(^|\s){re.escape(n)}(\s|$)", block, re.M)]
    assert missing == [], f"README.md's layout section does not name {missing}"
