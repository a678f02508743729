"""Keep the design notebooks in ``notebooks/`` clean, and run them headless.

The notebooks are committed *stripped*: no outputs, no execution counts, no cell metadata, a
fixed notebook metadata block.  This script strips them, checks them, and executes them (in
quick or full mode) with the figure check the test suite applies::

    python scripts/notebooks.py strip [NOTEBOOK ...]      # strip in place (default: all)
    python scripts/notebooks.py check [NOTEBOOK ...]      # exit 1 on outputs or static problems
    python scripts/notebooks.py run [--quick] [--out DIR] [--timeout S] [NOTEBOOK ...]

``run`` executes each notebook in a fresh ``python3`` kernel whose working directory is a
temporary directory (so anything a notebook writes lands there), with the repository root on
``PYTHONPATH``, ``MPLBACKEND=Agg`` and, with ``--quick``, ``FRACCTL_NOTEBOOK_QUICK=1`` (shorter
horizons, smaller budgets and sample counts; each notebook's first cell says what changes).
With ``--out DIR`` the executed copies (with outputs, figures inline) are written to ``DIR``,
never over the stripped sources.  It prints the wall time of each notebook and exits 1 when a
cell fails or a figure lacks a title or labelled axes with units.

Checks (shared with ``tests/test_notebooks.py``):

* static: code cells define no functions, classes or lambdas (library code belongs in the
  package), use no private names (``fracctl._x``, ``obj._x``), and the first cell documents the
  ``FRACCTL_NOTEBOOK_QUICK`` switch;
* figures: a hidden first cell (added in memory only) records every matplotlib ``Figure`` the
  notebook creates, with :mod:`matplotlib.pyplot` or without it; a hidden last cell renders
  each one not drawn yet to PNG (so broken mathtext fails) and requires a title on every axes (or a
  suptitle) and x and y labels with a unit in square brackets (``"time [s]"``, ``"u [V]"``,
  ``"ratio [-]"``) on every visible axes or on an axes sharing that axis; a colorbar needs a
  labelled long axis.
"""

from __future__ import annotations

import argparse
import ast
import copy
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import nbformat

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run from a checkout without installing fracctl
    sys.path.insert(0, str(ROOT))
NOTEBOOK_DIR = ROOT / "notebooks"
#: The design notebooks, in reading order.
NOTEBOOKS = (
    "01_stability.ipynb",
    "02_fractional_operators.ipynb",
    "03_joint_space_sim1.ipynb",
    "04_task_space_sim2.ipynb",
    "05_tuning.ipynb",
    "06_robustness.ipynb",
    "07_fopid_design.ipynb",
    "08_your_robot.ipynb",
    "09_identification.ipynb",
    "10_export.ipynb",
)
QUICK_ENV = "FRACCTL_NOTEBOOK_QUICK"
NOTEBOOK_METADATA = {
    "kernelspec": {"display_name": "Python 3", "language": "python", "name": "python3"},
    "language_info": {"name": "python"},
}
_MARKER = "FRACCTL_FIGURE_REPORT "

# Hidden first cell: record every Figure created (pyplot or not).
FIGURE_HOOK = """\
import matplotlib.figure as _fracctl_check_mfig
_fracctl_check_figures = []
_fracctl_check_init = _fracctl_check_mfig.Figure.__init__
def _fracctl_check_record(self, *args, **kwargs):
    _fracctl_check_init(self, *args, **kwargs)
    _fracctl_check_figures.append(self)
_fracctl_check_mfig.Figure.__init__ = _fracctl_check_record
"""

# Hidden last cell: render every recorded figure and check titles and labelled axes.
FIGURE_CHECK = """\
def _fracctl_check_run():
    import json
    from fracctl.figures import figure_problems
    problems = []
    for n, fig in enumerate(_fracctl_check_figures, start=1):
        problems += [f"figure {n}: {p}" for p in figure_problems(fig)]
    report = {"figures": len(_fracctl_check_figures), "problems": problems}
    print("@MARKER@" + json.dumps(report))
    if problems:
        raise AssertionError("figure check failed:\\n" + "\\n".join(problems))
_fracctl_check_run()
""".replace("@MARKER@", _MARKER)


# ------------------------------------------------------------------------------------ strip
def strip(nb: nbformat.NotebookNode) -> nbformat.NotebookNode:
    """Return a copy of ``nb`` with no outputs, execution counts or cell metadata."""
    out = copy.deepcopy(nb)
    out.metadata = copy.deepcopy(NOTEBOOK_METADATA)
    for cell in out.cells:
        cell.metadata = {}
        if cell.cell_type == "code":
            cell.outputs = []
            cell.execution_count = None
        cell.pop("attachments", None)
    return out


def stripped_problems(nb: nbformat.NotebookNode) -> list[str]:
    """What differs from the stripped form (empty when the notebook is clean)."""
    problems = []
    if dict(nb.metadata) != NOTEBOOK_METADATA:
        problems.append(f"notebook metadata is {dict(nb.metadata)!r}, not the stripped block")
    for i, cell in enumerate(nb.cells):
        if cell.get("metadata"):
            problems.append(f"cell {i}: has metadata {dict(cell.metadata)!r}")
        if cell.cell_type == "code":
            if cell.get("outputs"):
                problems.append(f"cell {i}: has outputs")
            if cell.get("execution_count") is not None:
                problems.append(f"cell {i}: has execution_count {cell.execution_count}")
    return problems


# ------------------------------------------------------------------------------------ static
def _python_source(source: str) -> str:
    """Cell source as plain Python (IPython magics translated when IPython is available)."""
    try:
        from IPython.core.inputtransformer2 import TransformerManager
    except ImportError:  # pragma: no cover - IPython ships with ipykernel
        return source
    return TransformerManager().transform_cell(source)


def static_problems(nb: nbformat.NotebookNode) -> list[str]:
    """Library code or private names in the code cells; an undocumented quick-mode switch."""
    problems = []
    code = [c for c in nb.cells if c.cell_type == "code"]
    if not code:
        return ["the notebook has no code cells"]
    if nb.cells[0].cell_type != "markdown" or QUICK_ENV not in nb.cells[0].source:
        problems.append(f"the first cell must be markdown documenting {QUICK_ENV}")
    for i, cell in enumerate(nb.cells):
        if cell.cell_type != "code":
            continue
        try:
            tree = ast.parse(_python_source(cell.source))
        except SyntaxError as exc:
            problems.append(f"cell {i}: syntax error: {exc}")
            continue
        for node in ast.walk(tree):
            line = f"cell {i}, line {getattr(node, 'lineno', '?')}"
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
                problems.append(f"{line}: defines {node.name!r} (library code belongs in fracctl)")
            elif isinstance(node, ast.Lambda):
                problems.append(f"{line}: defines a lambda (library code belongs in fracctl)")
            elif isinstance(node, ast.Attribute) and _private(node.attr):
                problems.append(f"{line}: uses the private attribute {node.attr!r}")
            elif isinstance(node, ast.ImportFrom):
                parts = (node.module or "").split(".") + [a.name for a in node.names]
                if any(_private(p) for p in parts):
                    problems.append(f"{line}: imports a private name from {node.module!r}")
            elif isinstance(node, ast.Import):
                for alias in node.names:
                    if any(_private(p) for p in alias.name.split(".")):
                        problems.append(f"{line}: imports the private module {alias.name!r}")
    return problems


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


# ------------------------------------------------------------------------------------ run
INLINE_BACKEND = "module://matplotlib_inline.backend_inline"


def kernel_env(quick: bool, backend: str = "Agg") -> dict[str, str]:
    """Environment of the kernel: the repository importable, the backend, the quick switch."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(
        [str(ROOT)] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p]
    )
    env["MPLBACKEND"] = backend
    if quick:
        env[QUICK_ENV] = "1"
    else:
        env.pop(QUICK_ENV, None)
    return env


def execute(
    path: str | os.PathLike,
    workdir: str | os.PathLike,
    *,
    quick: bool = True,
    timeout: int = 600,
    backend: str = "Agg",
) -> tuple[nbformat.NotebookNode, dict, float]:
    """Execute a notebook with the figure check; return (executed notebook, report, seconds).

    ``backend`` is the kernel's ``MPLBACKEND``: ``"Agg"`` (headless, nothing displayed) or
    :data:`INLINE_BACKEND` (figures embedded as PNG outputs, for rendered copies).

    The executed notebook has the hidden check cells removed again.  Raises
    ``nbclient.exceptions.CellExecutionError`` when a cell (or the figure check) fails.
    """
    from nbclient import NotebookClient

    nb = nbformat.read(path, as_version=4)
    run = copy.deepcopy(nb)
    run.cells.insert(0, nbformat.v4.new_code_cell(FIGURE_HOOK))
    run.cells.append(nbformat.v4.new_code_cell(FIGURE_CHECK))
    client = NotebookClient(
        run,
        timeout=timeout,
        kernel_name="python3",
        resources={"metadata": {"path": str(workdir)}},
    )
    start = time.perf_counter()
    client.execute(env=kernel_env(quick, backend))
    elapsed = time.perf_counter() - start
    report = {}
    for output in run.cells[-1].outputs:
        text = output.get("text", "")
        if output.get("output_type") == "stream" and _MARKER in text:
            report = json.loads(text.split(_MARKER, 1)[1].splitlines()[0])
    run.cells = run.cells[1:-1]
    return run, report, elapsed


def _paths(names: list[str]) -> list[Path]:
    if not names:
        return [NOTEBOOK_DIR / n for n in NOTEBOOKS]
    return [Path(n) if Path(n).suffix == ".ipynb" and Path(n).exists() else NOTEBOOK_DIR / n
            for n in names]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    for name in ("strip", "check", "run"):
        p = sub.add_parser(name)
        p.add_argument("notebooks", nargs="*", help="paths or names in notebooks/ (default: all)")
        if name == "run":
            p.add_argument("--quick", action="store_true", help=f"set {QUICK_ENV}=1")
            p.add_argument("--out", help="write executed copies (with outputs) to this directory")
            p.add_argument("--timeout", type=int, default=600, help="per-cell timeout [s]")
    args = parser.parse_args(argv)
    from fracctl._support.io import write_text
    status = 0
    for path in _paths(args.notebooks):
        if not path.exists():
            print(f"{path}: missing")
            status = 1
            continue
        nb = nbformat.read(path, as_version=4)
        if args.command == "strip":
            write_text(path, nbformat.writes(strip(nb)) + "\n")
            print(f"stripped {path.name}")
        elif args.command == "check":
            problems = stripped_problems(nb) + static_problems(nb)
            for p in problems:
                print(f"{path.name}: {p}")
            status |= bool(problems)
        else:
            from nbclient.exceptions import CellExecutionError

            with tempfile.TemporaryDirectory(prefix="fracctl-nb-") as work:
                try:
                    executed, report, seconds = execute(
                        path, work, quick=args.quick, timeout=args.timeout,
                        backend=INLINE_BACKEND if args.out else "Agg",
                    )
                except CellExecutionError as exc:
                    print(f"{path.name}: FAILED\n{exc}")
                    status = 1
                    continue
            print(f"{path.name}: {seconds:.1f} s, {report.get('figures', 0)} figures")
            if args.out:
                out = Path(args.out)
                out.mkdir(parents=True, exist_ok=True)
                write_text(out / path.name, nbformat.writes(executed) + "\n")
    return status


if __name__ == "__main__":
    sys.exit(main())
