"""Shared pytest configuration."""

from __future__ import annotations

import os

# One BLAS thread per process (set before numpy loads): the suite runs on 2 cores with pytest-xdist,
# and a threaded BLAS on a full machine makes small dot products hundreds of times slower.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import matplotlib  # noqa: E402

matplotlib.use("Agg")
os.environ.setdefault("MPLBACKEND", "Agg")

import pytest  # noqa: E402
from _standins import eoc as _eoc  # noqa: E402


@pytest.fixture
def eoc():
    """The experimental order of convergence of errors on refined grids (tests/_standins.py)."""
    return _eoc


@pytest.fixture(scope="session")
def notebook_runs(tmp_path_factory, worker_id):
    """The design notebooks executed once per test run (tests/_notebook_runs.py), shared by
    every xdist worker of the run: the notebook tests and the docs build."""
    from _notebook_runs import NotebookRuns

    base = tmp_path_factory.getbasetemp()
    shared = base if worker_id == "master" else base.parent
    return NotebookRuns(shared / "executed-notebooks")
