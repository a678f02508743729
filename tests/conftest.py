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
