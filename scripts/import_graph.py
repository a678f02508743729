"""Structure figures of the fracctl package: modules, sizes, long functions, import cycles.

Usage: ``python scripts/import_graph.py [--json] [--check] [PACKAGE_DIR]``.  Reads the
sources with :mod:`ast` (nothing is imported) and prints the number of modules, the largest
module, the longest function bodies and the import cycles between modules, counting imports
at module level and inside functions separately (a function-level import hides a cycle from
Python but not from the reader). Every import counts, a package's imports of its own
submodules included. ``--check`` exits 1 when there is a cycle, a module over 800 lines or a
function body over 80 lines (what CI runs).
"""

from __future__ import annotations

import argparse
import ast
import json
import sys
from pathlib import Path


def module_name(root: Path, path: Path) -> str:
    parts = list(path.relative_to(root.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def resolve(mod: str, is_pkg: bool, node: ast.ImportFrom) -> list[str]:
    """Absolute names an ``ImportFrom`` node refers to: ``pkg.name`` for each name (a
    submodule, or else an attribute of ``pkg``: :func:`dependency` decides which)."""
    if node.level:
        base = mod.split(".") if is_pkg else mod.split(".")[:-1]
        base = base[: len(base) - (node.level - 1)]
        prefix = ".".join(base + ([node.module] if node.module else []))
    else:
        prefix = node.module or ""
    return [f"{prefix}.{a.name}" for a in node.names]


def dependency(name: str, known: set[str]) -> str | None:
    """The module an imported name depends on: the module itself when ``name`` is one, else
    the module that holds the attribute (``pkg`` of ``pkg.attr``); None outside the package.
    ``from pkg import sub`` thus depends on ``pkg.sub`` alone (``pkg`` is initialised before
    any of its submodules anyway), ``from pkg import attr`` on ``pkg``."""
    while name:
        if name in known:
            return name
        name = name.rpartition(".")[0]
    return None


def body_lines(fn: ast.AST) -> int:
    """Lines of a function body without its docstring."""
    body = list(fn.body)
    if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant) \
            and isinstance(body[0].value.value, str):
        body = body[1:]
    if not body:
        return 0
    return body[-1].end_lineno - body[0].lineno + 1


def _visit(node: ast.AST, depth: int, qual: str, ctx: dict) -> None:
    """Collect function body sizes and fracctl imports (module level or inside a function)."""
    for child in ast.iter_child_nodes(node):
        inner, q = depth, qual
        if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef):
            q = f"{qual}.{child.name}" if qual else child.name
            ctx["funcs"].append((body_lines(child), f"{ctx['name']}:{q}"))
            inner = depth + 1
        elif isinstance(child, ast.ClassDef):
            q = f"{qual}.{child.name}" if qual else child.name
        if isinstance(child, ast.Import):
            targets = [a.name for a in child.names]
        elif isinstance(child, ast.ImportFrom):
            targets = resolve(ctx["name"], ctx["is_pkg"], child)
        else:
            targets = []
        ctx["late" if depth else "top"].update(t for t in targets if t.startswith("fracctl"))
        _visit(child, inner, q, ctx)


def scan(root: Path) -> dict:
    modules: dict[str, dict] = {}
    for path in sorted(root.rglob("*.py")):
        name = module_name(root, path)
        text = path.read_text()
        ctx = {"name": name, "is_pkg": path.name == "__init__.py", "top": set(), "late": set(),
               "funcs": []}
        _visit(ast.parse(text, str(path)), 0, "", ctx)
        modules[name] = {"lines": len(text.splitlines()), "top": ctx["top"],
                         "late": ctx["late"], "funcs": ctx["funcs"]}
    known = set(modules)
    for info in modules.values():
        for kind in ("top", "late"):
            info[kind] = {m for m in (dependency(t, known) for t in info[kind]) if m is not None}
    return modules


def cycles(modules: dict, kinds: tuple[str, ...]) -> list[list[str]]:
    """Strongly connected components (size > 1) of the import graph (Tarjan), every import
    counted: a package importing its own submodules (re-exports) too."""
    graph = {m: set().union(*(modules[m][k] for k in kinds)) - {m} for m in modules}
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    counter = [0]
    sys.setrecursionlimit(10000)

    def strong(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            strong(v)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("package", nargs="?", default=str(Path(__file__).parent.parent / "fracctl"))
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--top", type=int, default=5)
    ap.add_argument("--check", action="store_true",
                    help="exit 1 on a cycle, a module over 800 lines or a body over 80 lines")
    args = ap.parse_args(argv)
    mods = scan(Path(args.package))
    funcs = sorted((f for m in mods.values() for f in m["funcs"]), reverse=True)
    largest = max(mods.items(), key=lambda kv: kv[1]["lines"])
    data = {
        "modules": len(mods),
        "largest_module": {"name": largest[0], "lines": largest[1]["lines"]},
        "modules_over_800": sorted(m for m, i in mods.items() if i["lines"] > 800),
        "longest_functions": [{"name": n, "body_lines": b} for b, n in funcs[: args.top]],
        "functions_over_80": sum(b > 80 for b, _ in funcs),
        "cycles_module_level": cycles(mods, ("top",)),
        "cycles_with_function_level": cycles(mods, ("top", "late")),
    }
    failed = bool(data["modules_over_800"] or data["functions_over_80"]
                  or data["cycles_with_function_level"])
    if args.json:
        print(json.dumps(data, indent=2))
        return 1 if args.check and failed else 0
    print(f"modules: {data['modules']}")
    print(f"largest module: {largest[0]} ({largest[1]['lines']} lines); over 800: "
          f"{data['modules_over_800'] or 'none'}")
    print(f"function bodies over 80 lines: {data['functions_over_80']}")
    for f in data["longest_functions"]:
        print(f"  {f['body_lines']:4d}  {f['name']}")
    print(f"import cycles (module level): {len(data['cycles_module_level'])}")
    for c in data["cycles_module_level"]:
        print("  " + " <-> ".join(c))
    print(f"import cycles (with function-level imports): "
          f"{len(data['cycles_with_function_level'])}")
    for c in data["cycles_with_function_level"]:
        print("  " + " <-> ".join(c))
    return 1 if args.check and failed else 0


if __name__ == "__main__":
    sys.exit(main())
