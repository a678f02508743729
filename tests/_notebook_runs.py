"""Each design notebook executed once per test run, shared by the notebook tests and the docs.

``tests/test_notebooks.py`` checks each executed notebook (no error output, the figure check of
``scripts/notebooks.py``); ``tests/test_docs.py`` renders the same executed copies in its
``sphinx -W`` build (``FRACCTL_DOCS_EXECUTED_NOTEBOOKS``, see ``docs/conf.py``) instead of
executing them a second time.  The copies live in one directory per test run (shared by the
pytest-xdist workers of the run, under pytest's base temporary directory); a lock per notebook
makes whichever test comes first execute it and the other wait for the result.  A notebook that
fails is recorded as failed, so that both tests fail with its error and neither runs it again.
"""

from __future__ import annotations

import fcntl
import importlib.util
import json
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location(
    "fracctl_notebooks", ROOT / "scripts" / "notebooks.py"
)
nbtools = importlib.util.module_from_spec(_spec)
sys.modules[_spec.name] = nbtools
_spec.loader.exec_module(nbtools)

#: Per-cell timeout [s] in quick mode; the notebooks together should take < ~4 min.
CELL_TIMEOUT = 240


class NotebookRuns:
    """The executed copies of the design notebooks under ``root`` (quick mode, figures inline).

    Parameters
    ----------
    root : Path
        One directory per test run: ``root/<notebook>/`` holds the executed notebook, its
        report (``report.json``: figures, figure problems, seconds, or the error) and the
        working directory the notebook ran in.
    """

    def __init__(self, root: Path) -> None:
        self.root = Path(root)

    def get(self, name: str) -> tuple[Path, dict]:
        """The executed copy of notebook ``name`` and its report; executes it when no test of
        this run has yet (waiting while another worker executes it).  Fails the calling test
        when the notebook failed."""
        where = self.root / Path(name).stem
        where.mkdir(parents=True, exist_ok=True)
        with open(where / "lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            done = where / "report.json"
            if not done.exists():
                done.write_text(json.dumps(self._execute(name, where)))
            report = json.loads(done.read_text())
        if "error" in report:
            pytest.fail(f"{name} failed to execute:\n{report['error']}", pytrace=False)
        return where / name, report

    @staticmethod
    def _execute(name: str, where: Path) -> dict:
        work = where / "work"
        work.mkdir(exist_ok=True)
        start = time.perf_counter()
        try:
            executed, report, seconds = nbtools.execute(
                nbtools.NOTEBOOK_DIR / name, work, quick=True, timeout=CELL_TIMEOUT,
                backend=nbtools.INLINE_BACKEND,
            )
        except Exception as exc:  # noqa: BLE001 - recorded, and reported by every caller
            return {"error": f"{type(exc).__name__}: {exc}",
                    "seconds": time.perf_counter() - start}
        import nbformat

        (where / name).write_text(nbformat.writes(executed) + "\n")
        return {**report, "seconds": seconds}
