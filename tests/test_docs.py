"""The documentation site (docs/): every public name documented, every link resolved, and the
Sphinx build free of warnings (``-W``), notebooks executed in their quick mode (once per test
run, shared with ``tests/test_notebooks.py``: ``tests/_notebook_runs.py``).

The public names are those of ``docs/_ext/fracctl_docs.py`` (the API reference's source):
``fracctl.__all__`` and the ``__all__`` of every public submodule (``fracctl/<name>`` without a
leading underscore).
"""

from __future__ import annotations

import importlib
import importlib.util
import inspect
import json
import os
import re
import shutil
import subprocess
import sys
import textwrap
import types
from pathlib import Path

import pytest
from _notebook_runs import nbtools

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"

_spec = importlib.util.spec_from_file_location("fracctl_docs", DOCS / "_ext" / "fracctl_docs.py")
docs_ext = importlib.util.module_from_spec(_spec)
sys.modules[_spec.name] = docs_ext
_spec.loader.exec_module(docs_ext)


def _class_doc(cls) -> str:
    doc = (cls.__dict__.get("__doc__") or "").strip()
    return "" if doc.startswith(f"{cls.__name__}(") else doc  # a dataclass' generated doc


def undocumented(module: types.ModuleType) -> list[str]:
    """Public names of ``module`` (and public methods of its classes) without documentation.

    A method may inherit its docstring from the class it overrides (as autodoc shows it); data
    needs a ``#:`` doc comment where it is defined (:func:`docs_ext.data_doc`).
    """
    missing = []
    for name in docs_ext.public_names(module):
        obj = getattr(module, name)
        if inspect.isclass(obj):
            if not _class_doc(obj):
                missing.append(f"{module.__name__}.{name}")
            for attr, value in vars(obj).items():
                if attr.startswith("_"):
                    continue
                func = value.__func__ if isinstance(value, classmethod | staticmethod) else value
                if (inspect.isfunction(func) or isinstance(func, property)) \
                        and not inspect.getdoc(getattr(obj, attr)):
                    missing.append(f"{module.__name__}.{name}.{attr}")
        elif callable(obj):
            if not (obj.__doc__ or "").strip():
                missing.append(f"{module.__name__}.{name}")
        elif not isinstance(obj, types.ModuleType) and docs_ext.data_doc(module, name) is None:
            missing.append(f"{module.__name__}.{name} (data: needs a #: comment)")
    return missing


def test_every_public_name_has_a_docstring():
    missing = []
    for name in docs_ext.public_submodules():
        missing += undocumented(importlib.import_module(f"fracctl.{name}"))
    assert missing == []


def test_every_top_level_name_is_documented_in_a_public_submodule():
    names = docs_ext.canonical_names()
    import fracctl

    assert set(names) == {n for n in fracctl.__all__ if not n.startswith("__")}
    assert names["check_stability"].startswith("fracctl.stability")


def test_docstring_check_finds_what_is_missing():
    mod = types.ModuleType("fake_public")
    exec(textwrap.dedent('''
        class Documented:
            """A class."""
            def method(self):
                pass
            @property
            def value(self):
                """A value."""
        def bare(x):
            return x
        LIMIT = 3
    '''), mod.__dict__)
    mod.__all__ = ["Documented", "bare", "LIMIT"]
    assert undocumented(mod) == [
        "fake_public.Documented.method", "fake_public.bare",
        "fake_public.LIMIT (data: needs a #: comment)",
    ]


#: Folders of docs/ that the Sphinx build writes (absent from a clean checkout).
_BUILT_BY_SPHINX = {"_generated", "api"}

_LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")


def broken_links(path: Path) -> list[str]:
    """Relative Markdown links and images of ``path`` whose file does not exist."""
    text = re.sub(r"```.*?```", "", path.read_text(), flags=re.S)  # not inside code blocks
    broken = []
    for target in _LINK.findall(text):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target) or target.startswith("#"):
            continue
        file = target.split("#", 1)[0]
        if _BUILT_BY_SPHINX & set(Path(file).parts):  # written by the build, checked by -W
            continue
        if not (path.parent / file).exists():
            shown = path.relative_to(ROOT) if path.is_relative_to(ROOT) else path
            broken.append(f"{shown}: {target}")
    return broken


def _pages() -> list[Path]:
    skip = ("_build", "_generated", "api")
    pages = [p for p in DOCS.rglob("*.md") if not set(p.relative_to(DOCS).parts) & set(skip)]
    return sorted(pages) + [ROOT / "README.md"]


def test_pages_link_only_to_files_that_exist():
    assert len(_pages()) >= 9
    assert [b for p in _pages() for b in broken_links(p)] == []


def test_link_check_finds_a_missing_file(tmp_path):
    (tmp_path / "there.md").write_text("x")
    page = tmp_path / "page.md"
    page.write_text("[ok](there.md) [web](https://example.org) [anchor](#top)\n"
                    "![figure](figs/gone.png) and [gone](missing.md#section)\n"
                    "```\n[in code](not-a-link.md)\n```\n")
    assert broken_links(page) == [f"{page}: figs/gone.png", f"{page}: missing.md#section"]


def test_docs_render_only_executed_copies_of_the_current_notebooks(tmp_path):
    first = sorted((ROOT / "notebooks").glob("*.ipynb"))[0]
    nb = json.loads(first.read_text())
    nb["cells"][-1]["source"] = ["print('an older version of the last cell')"]
    (tmp_path / first.name).write_text(json.dumps(nb))
    with pytest.raises(RuntimeError, match="not an executed copy of the current"):
        docs_ext.copy_notebooks(tmp_path)
    (tmp_path / first.name).unlink()
    with pytest.raises(RuntimeError, match="is missing"):
        docs_ext.copy_notebooks(tmp_path)


def _sphinx(srcdir: Path, outdir: Path, env: dict[str, str], confdir: Path = DOCS):
    cmd = [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-b", "html", "-q",
           "-c", str(confdir), "-d", str(outdir / "doctrees"), str(srcdir), str(outdir / "html")]
    return subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, env=env, timeout=3600)


def test_build_fails_on_a_broken_link_and_an_undocumented_name(tmp_path):
    src = tmp_path / "src"
    src.mkdir()
    (tmp_path / "undocumented_mod.py").write_text('def bare(x):\n    return x\n')
    (src / "index.md").write_text(
        "# Test\n\nA [link](missing-page.md).\n\n```{eval-rst}\n"
        ".. autofunction:: undocumented_mod.bare\n```\n"
    )
    env = dict(os.environ, FRACCTL_DOCS_GENERATE="off", FRACCTL_DOCS_NOTEBOOKS="off",
               PYTHONPATH=os.pathsep.join([str(tmp_path), os.environ.get("PYTHONPATH", "")]))
    proc = _sphinx(src, tmp_path / "out", env)
    assert proc.returncode != 0
    assert "missing-page.md" in proc.stderr
    assert "GL08" in proc.stderr and "undocumented_mod.bare" in proc.stderr


@pytest.mark.slow
def test_docs_build_with_warnings_as_errors(tmp_path, notebook_runs):
    executed = tmp_path / "executed-notebooks"  # executed once per run, with test_notebooks
    executed.mkdir()
    for name in nbtools.NOTEBOOKS:
        shutil.copyfile(notebook_runs.get(name)[0], executed / name)
    proc = _sphinx(DOCS, tmp_path, dict(os.environ, FRACCTL_DOCS_EXECUTED_NOTEBOOKS=str(executed)))
    warnings = [line for line in proc.stderr.splitlines()
                if ("WARNING" in line or "ERROR" in line) and "IPKernelApp" not in line]
    assert proc.returncode == 0, "\n".join(warnings) or proc.stderr[-3000:]
    html = tmp_path / "html"
    for page in ("index", "getting-started", "paper-notes", "methods", "guide/tune",
                 "api/index", "_generated/notebooks/01_stability"):
        assert (html / f"{page}.html").exists(), page
    notebook = (html / "_generated/notebooks/05_tuning.html").read_text()
    assert "<img" in notebook  # rendered with its (quick-mode) figures
