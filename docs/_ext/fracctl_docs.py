"""Sphinx extension of the fracctl docs: the generated parts of the site.

At ``config-inited`` (before Sphinx looks for source files) it

* copies the design notebooks of ``notebooks/`` to ``docs/_generated/notebooks/`` (myst-nb
  executes them there, in quick mode), or, with ``FRACCTL_DOCS_EXECUTED_NOTEBOOKS=DIR``, their
  executed copies in DIR (each checked to have the cells of its source);
* writes the API reference index ``docs/api/index.rst`` from ``fracctl.__all__`` and the public
  submodules (every module attribute of the package whose name has no leading underscore), so
  that a new public name or module appears without editing the docs;
* runs the commands shown in the user guide (:data:`EXAMPLES`) in
  ``docs/_generated/examples/`` and keeps their standard output, so that the pages show what
  the commands print and draw today.
"""

from __future__ import annotations

import importlib
import inspect
import json
import os
import pkgutil
import re
import shutil
import subprocess
import sys
import time
import types
from dataclasses import dataclass
from pathlib import Path

from sphinx.util import logging

LOGGER = logging.getLogger(__name__)
DOCS = Path(__file__).resolve().parents[1]
ROOT = DOCS.parent
GENERATED = DOCS / "_generated"
API_DIR = DOCS / "api"


@dataclass(frozen=True)
class Example:
    """One command of the user guide: ``fracctl ARGS`` run in ``_generated/examples``.

    Attributes
    ----------
    name : str
        Its standard output is kept in ``_generated/examples/<name>.txt``.
    args : tuple of str
        Arguments after ``fracctl``.
    exit_codes : tuple of int
        Exit codes that are the documented outcome (e.g. 1 for ``check``'s warnings).
    """

    name: str
    args: tuple[str, ...]
    exit_codes: tuple[int, ...] = (0,)


#: The commands whose outputs and figures the pages show (default output directories).
EXAMPLES: tuple[Example, ...] = (
    Example("stability", ("stability", "70s^1.8+1400s+2000")),
    Example("check", ("check", "paper-sim1"), (0, 1)),
    Example("simulate-sim1", ("simulate", "paper-sim1", "--no-progress")),
    Example("simulate-sim2", ("simulate", "paper-sim2", "--no-progress")),
    Example("tune", ("tune",)),
    Example("robust", ("robust", "paper-sim2", "--samples", "16", "--seed", "1")),
    Example("export", ("export", "paper-sim2", "--rate", "5000")),
    *(Example(f"{cmd}-help", (cmd, "--help"))
      for cmd in ("stability", "check", "simulate", "tune", "robust", "export")),
)


def public_submodules() -> list[str]:
    """Names of fracctl's public submodules: every ``fracctl/<name>`` without a leading ``_``."""
    import fracctl

    return sorted(m.name for m in pkgutil.iter_modules(fracctl.__path__)
                  if not m.name.startswith("_"))


def public_names(module: types.ModuleType) -> list[str]:
    """A module's public names: its ``__all__``, else the names it defines without ``_``."""
    if hasattr(module, "__all__"):
        return [n for n in module.__all__ if not n.startswith("__")]
    return sorted(
        n for n, v in vars(module).items()
        if not n.startswith("_") and getattr(v, "__module__", None) == module.__name__
        and (inspect.isfunction(v) or inspect.isclass(v))
    )


def canonical_names() -> dict[str, str]:
    """``fracctl.__all__`` name -> the documented full name in a public submodule."""
    import fracctl

    modules = [importlib.import_module(f"fracctl.{m}") for m in public_submodules()]
    out = {}
    for name in fracctl.__all__:
        if name.startswith("__"):
            continue
        obj = getattr(fracctl, name)
        if isinstance(obj, types.ModuleType) and callable(obj):  # fracctl.export: a callable
            obj = getattr(obj, name)                             # package; its function
        home = next(
            (m.__name__ for m in modules
             if name in public_names(m) and getattr(m, name, None) is obj),
            None,
        )
        if home is None:
            raise RuntimeError(
                f"fracctl.{name} is in fracctl.__all__ but in no public submodule's __all__; "
                "the API reference documents names where a public submodule exports them"
            )
        out[name] = f"{home}.{name}"
    return out


def data_doc(module: types.ModuleType, name: str) -> list[str] | None:
    """The ``#:`` doc comment of ``module.name``, from whichever fracctl module assigns it."""
    from sphinx.pycode import ModuleAnalyzer

    obj = getattr(module, name)
    homes = [module] + [m for n, m in sorted(sys.modules.items())
                        if n.startswith("fracctl.") and m is not module
                        and vars(m).get(name, _MISSING) is obj]
    for home in homes:
        try:
            docs = ModuleAnalyzer.for_module(home.__name__).find_attr_docs()
        except Exception:  # a module built at run time has no source
            continue
        if ("", name) in docs:
            return [line for line in docs[("", name)] if line.strip()]
    return None


_MISSING = object()


def summary(obj) -> str:
    """First sentence of ``obj``'s docstring, as reStructuredText for a table cell."""
    doc = inspect.getdoc(obj) or ""
    para = " ".join(doc.split("\n\n", 1)[0].split())
    for m in re.finditer(r"\.(\s|$)", para):
        head = para[:m.start() + 1]
        if "`" not in _LITERAL_SPAN.sub("", head):  # no backtick span cut open
            para = head
            break
    return _escape_bars(para)


def _table(rows: list[tuple[str, str]]) -> list[str]:
    lines = [".. list-table::", "   :widths: 35 65", ""]
    for ref, text in rows:
        lines += [f"   * - {ref}", f"     - {text or ' '}"]
    return lines + [""]


def _object_page(fullname: str, obj) -> str:
    modname, name = fullname.rsplit(".", 1)
    if inspect.isclass(obj):
        kind = "autoexception" if issubclass(obj, BaseException) else "autoclass"
        directive = [f".. {kind}:: {name}", "   :members:"]
    else:
        directive = [f".. autofunction:: {name}"]
    return "\n".join([f"``{fullname}``", "=" * (len(fullname) + 4), "",
                      f".. currentmodule:: {modname}", "", *directive, ""])


def _module_page(modname: str, homes: dict[int, str]) -> tuple[str, dict[str, str]]:
    """reST of a module's page, and ``{fullname: page}`` of the classes and functions it is
    the home of (:func:`documented_homes`); the others link to their home page."""
    module = importlib.import_module(modname)
    lines = [f"``{modname}``", "=" * (len(modname) + 4), "",
             f".. automodule:: {modname}", "   :no-members:", ""]
    pages, rows, data = {}, [], []
    for name in public_names(module):
        value = getattr(module, name)
        if inspect.isclass(value) or callable(value):
            home = homes.get(id(value), f"{modname}.{name}")
            if home == f"{modname}.{name}":
                pages[home] = _object_page(home, value)
            rows.append((f":py:obj:`{name} <{home}>`", summary(value)))
        else:
            data.append(name)
    if rows:
        lines += _table(rows)
        lines += [".. toctree::", "   :hidden:", "", *(f"   generated/{n}" for n in pages), ""]
    for name in data:
        doc = data_doc(module, name)
        if doc is None:
            LOGGER.warning("%s.%s is public data without a #: doc comment", modname, name)
            doc = []
        lines += [f".. py:data:: {modname}.{name}", "", *(f"   {d}" for d in escape_bars(doc)), ""]
    return "\n".join(lines), pages


def _write(path: Path, text: str) -> None:
    if not path.exists() or path.read_text() != text:
        path.write_text(text)


def _sync(directory: Path, pages: dict[str, str]) -> None:
    """Make ``directory`` hold exactly ``{name}.rst`` for ``pages`` (unchanged files untouched)."""
    directory.mkdir(parents=True, exist_ok=True)
    for name, text in pages.items():
        _write(directory / f"{name}.rst", text)
    for stale in set(directory.glob("*.rst")) - {directory / f"{n}.rst" for n in pages}:
        stale.unlink()


def documented_homes(modules: list[str]) -> dict[int, str]:
    """``id(obj)`` -> the one full name its page has, for objects exported by several modules.

    A class that ``fracctl.robustness`` re-exports from ``fracctl.execution`` is documented
    once, under the public module its ``__module__`` lies in (the deepest such), else under the
    first module that exports it.
    """
    found: dict[int, list[tuple[str, str, str]]] = {}
    for modname in modules:
        module = importlib.import_module(modname)
        for name in public_names(module):
            obj = getattr(module, name)
            if inspect.isclass(obj) or callable(obj):
                own = getattr(obj, "__module__", "") or ""
                found.setdefault(id(obj), []).append((modname, name, own))
    homes = {}
    for key, places in found.items():
        inside = [p for p in places if p[2] == p[0] or p[2].startswith(p[0] + ".")]
        modname, name, _ = max(inside, key=lambda p: len(p[0])) if inside else places[0]
        homes[key] = f"{modname}.{name}"
    return homes


def write_api_index() -> Path:
    """Write ``docs/api/``: the top-level names, a page per public submodule and per object."""
    import fracctl

    modules = [f"fracctl.{m}" for m in public_submodules()]
    homes = documented_homes(modules)
    module_pages, object_pages = {}, {}
    for modname in modules:
        module_pages[modname], pages = _module_page(modname, homes)
        object_pages.update(pages)
    top = canonical_names()
    rows = [(f":py:obj:`fracctl.{n} <{homes.get(id(getattr(fracctl, n)), top[n])}>`",
             summary(getattr(fracctl, n))) for n in sorted(top)]
    module_pages["index"] = "\n".join([
        "API reference",
        "=============",
        "",
        "Generated from the docstrings. The package's top-level names (``fracctl.__all__``;",
        f"``fracctl.__version__ = {fracctl.__version__!r}``) are imported lazily from the",
        "public submodules, where they are documented.",
        "",
        *_table(rows),
        ".. toctree::",
        "   :maxdepth: 1",
        "   :caption: Public submodules",
        "",
        *(f"   {m}" for m in modules),
        "",
    ])
    _sync(API_DIR / "generated", object_pages)
    _sync(API_DIR, module_pages)
    return API_DIR / "index.rst"


def _cell_sources(path: Path) -> list[str]:
    cells = json.loads(path.read_text())["cells"]
    return [c["source"] if isinstance(c["source"], str) else "".join(c["source"]) for c in cells]


def copy_notebooks(executed: Path | None = None) -> list[Path]:
    """Copy ``notebooks/*.ipynb`` to ``docs/_generated/notebooks/`` (only when changed).

    With ``executed``, copy the executed notebook of that name from ``executed`` instead; it
    must exist and have exactly its source's cells (else RuntimeError: a stale copy).
    """
    dest = GENERATED / "notebooks"
    dest.mkdir(parents=True, exist_ok=True)
    copied = []
    for src in sorted((ROOT / "notebooks").glob("*.ipynb")):
        target = dest / src.name
        origin = src
        if executed is not None:
            origin = Path(executed) / src.name
            if not origin.exists() or _cell_sources(origin) != _cell_sources(src):
                raise RuntimeError(
                    f"FRACCTL_DOCS_EXECUTED_NOTEBOOKS: {origin} is missing or is not an "
                    f"executed copy of the current {src.relative_to(ROOT)}"
                )
        if not target.exists() or target.read_bytes() != origin.read_bytes():
            shutil.copyfile(origin, target)
        copied.append(target)
    for stale in set(dest.glob("*.ipynb")) - set(copied):
        stale.unlink()
    return copied


def run_examples(reuse: bool = False) -> None:
    """Run :data:`EXAMPLES` in ``_generated/examples`` and keep each standard output."""
    where = GENERATED / "examples"
    if not reuse and where.exists():
        shutil.rmtree(where)
    where.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ, MPLBACKEND="Agg", COLUMNS="100")
    for ex in EXAMPLES:
        out = where / f"{ex.name}.txt"
        if reuse and out.exists():
            continue
        start = time.perf_counter()
        proc = subprocess.run(
            [sys.executable, "-m", "fracctl", *ex.args], cwd=where, env=env,
            capture_output=True, text=True, check=False,
        )
        if proc.returncode not in ex.exit_codes:
            raise RuntimeError(
                f"docs example {ex.name!r}: `fracctl {' '.join(ex.args)}` exited "
                f"{proc.returncode} (expected {ex.exit_codes}):\n{proc.stderr[-2000:]}"
            )
        out.write_text(proc.stdout)
        print(f"[fracctl docs] fracctl {' '.join(ex.args)}: {time.perf_counter() - start:.1f} s")


_LITERAL_SPAN = re.compile(r"(?<!`)(`+)(?!`).*?(?<!`)\1(?!`)")


def _escape_bars(text: str) -> str:
    """Escape ``|`` outside backtick spans: ``|arg w|`` is plain text, not a substitution."""
    out, pos = [], 0
    for m in _LITERAL_SPAN.finditer(text):
        out.append(text[pos:m.start()].replace("|", "\\|"))
        out.append(m.group(0))
        pos = m.end()
    out.append(text[pos:].replace("|", "\\|"))
    return "".join(out)


def escape_bars(lines: list[str]) -> list[str]:
    """Docstring lines with ``|`` escaped in prose (not in literal blocks or doctests).

    The docstrings write absolute values as ``|arg w|``; reStructuredText would read that as a
    substitution reference and fail the build.
    """
    out, literal_indent, doctest = [], None, False
    for line in lines:
        stripped = line.lstrip()
        indent = len(line) - len(stripped)
        if literal_indent is not None:
            if not stripped or indent > literal_indent:
                out.append(line)
                continue
            literal_indent = None
        if stripped.startswith(">>>"):
            doctest = True
        elif not stripped:
            doctest = False
        out.append(line if doctest else _escape_bars(line))
        if stripped.endswith("::") and not doctest:
            literal_indent = indent
    return out


def _process_docstring(app, what, name, obj, options, lines) -> None:
    lines[:] = escape_bars(lines)


def _config_inited(app, config) -> None:
    if os.environ.get("FRACCTL_DOCS_GENERATE") == "off":  # a build of other sources (tests)
        return
    executed = os.environ.get("FRACCTL_DOCS_EXECUTED_NOTEBOOKS")
    copy_notebooks(Path(executed) if executed else None)
    write_api_index()
    run_examples(reuse=os.environ.get("FRACCTL_DOCS_EXAMPLES") == "reuse")


def setup(app):
    """Register the generation step with Sphinx."""
    app.connect("config-inited", _config_inited)
    app.connect("autodoc-process-docstring", _process_docstring, priority=400)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
