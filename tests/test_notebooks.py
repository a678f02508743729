"""The design notebooks (issue 8): committed stripped, no library code, executed top to bottom.

Each notebook runs in a fresh ``python3`` kernel (nbclient) with ``FRACCTL_NOTEBOOK_QUICK=1``
(shorter horizons and budgets), the repository root on ``PYTHONPATH``, figures inline and a
temporary working directory. A hidden first cell records every matplotlib figure and a hidden
last cell renders each one and fails unless every axes has a title (or the figure a suptitle)
and x/y labels with a ``[unit]``; see ``scripts/notebooks.py``, which holds the checks.  Each
notebook is executed once per test run (``tests/_notebook_runs.py``): the docs build of
``tests/test_docs.py`` renders the same executed copies.
"""

from __future__ import annotations

import nbformat
import pytest
from _notebook_runs import nbtools

pytestmark = pytest.mark.slow  # seconds per test (pytest -m 'not slow': the quick loop)


def _read(name: str) -> nbformat.NotebookNode:
    path = nbtools.NOTEBOOK_DIR / name
    assert path.exists(), f"missing notebook {path}"
    return nbformat.read(path, as_version=4)


@pytest.mark.parametrize("name", nbtools.NOTEBOOKS)
def test_notebook_is_stripped_and_has_no_library_code(name):
    nb = _read(name)
    nbformat.validate(nb)
    assert nbtools.stripped_problems(nb) == []
    assert nbtools.static_problems(nb) == []


def test_static_check_catches_library_code_and_private_names():
    cells = [
        nbformat.v4.new_markdown_cell(f"set {nbtools.QUICK_ENV}=1 for quick mode"),
        nbformat.v4.new_code_cell("def helper(x):\n    return x"),
        nbformat.v4.new_code_cell("class A:\n    pass"),
        nbformat.v4.new_code_cell("f = lambda x: x"),
        nbformat.v4.new_code_cell("from fracctl._compile import x"),
        nbformat.v4.new_code_cell("import fracctl\nfracctl.stability._track"),
        nbformat.v4.new_code_cell("%matplotlib inline\nimport numpy as np\nnp.__version__"),
    ]
    problems = nbtools.static_problems(nbformat.v4.new_notebook(cells=cells))
    assert [p.split(":")[0] for p in problems] == [
        "cell 1, line 1", "cell 2, line 1", "cell 3, line 1", "cell 4, line 1", "cell 5, line 2"
    ]
    undocumented = nbformat.v4.new_notebook(cells=cells[6:])
    assert nbtools.static_problems(undocumented) == [
        f"the first cell must be markdown documenting {nbtools.QUICK_ENV}"
    ]


def test_figure_check_rejects_untitled_and_unitless_figures(tmp_path):
    cells = [
        nbformat.v4.new_markdown_cell(f"{nbtools.QUICK_ENV}"),
        nbformat.v4.new_code_cell(
            "from matplotlib.figure import Figure\n"
            "good = Figure(); ax = good.subplots(); ax.plot([0, 1]); ax.set_title('t')\n"
            "ax.set_xlabel('time [s]'); ax.set_ylabel('u [V]')\n"
            "bad = Figure(); ax = bad.subplots(); ax.plot([0, 1]); ax.set_xlabel('time')\n"
        ),
    ]
    path = tmp_path / "bad.ipynb"
    nbformat.write(nbformat.v4.new_notebook(cells=cells, metadata=nbtools.NOTEBOOK_METADATA), path)
    from nbclient.exceptions import CellExecutionError

    with pytest.raises(CellExecutionError) as err:
        nbtools.execute(path, tmp_path, quick=True, timeout=60)
    message = str(err.value)
    assert "figure 2: axes 1 (untitled): no title" in message
    assert "figure 2: axes 1 (untitled): x label 'time' missing or has no [unit]" in message
    assert "figure 2: axes 1 (untitled): y label '' missing or has no [unit]" in message
    assert "figure 1" not in message.split("figure check failed")[-1]


def test_figure_check_renders_figures_so_broken_mathtext_fails(tmp_path):
    cells = [
        nbformat.v4.new_markdown_cell(f"{nbtools.QUICK_ENV}"),
        nbformat.v4.new_code_cell(
            "import matplotlib.pyplot as plt\n"
            "fig, ax = plt.subplots(); ax.plot([0, 1]); ax.set_title('t')\n"
            "ax.set_xlabel(r'$\\frac{1}$ [s]'); ax.set_ylabel('u [V]')\n"
        ),
    ]
    path = tmp_path / "mathtext.ipynb"
    nbformat.write(nbformat.v4.new_notebook(cells=cells, metadata=nbtools.NOTEBOOK_METADATA), path)
    from nbclient.exceptions import CellExecutionError

    with pytest.raises(CellExecutionError) as err:
        nbtools.execute(path, tmp_path, quick=True, timeout=60)
    assert "ValueError" in str(err.value)
    assert "frac" in str(err.value)


@pytest.mark.slow
@pytest.mark.parametrize("name", nbtools.NOTEBOOKS)
def test_notebook_executes(name, notebook_runs):
    source = _read(name)
    path, report = notebook_runs.get(name)
    executed = nbformat.read(path, as_version=4)
    assert [c.source for c in executed.cells] == [c.source for c in source.cells]
    assert report["problems"] == []
    assert report["figures"] >= 2, "a design notebook must be illustrated"
    errors = [o for c in executed.cells if c.cell_type == "code" for o in c.get("outputs", [])
              if o.get("output_type") == "error"]
    assert errors == []
