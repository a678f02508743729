"""A baseline for the benchmarks: the same measurement on an older commit, in the same run.

:func:`checkout` extracts a commit of this repository (``git archive``, nothing registered in
the repository) into a temporary directory, reused between runs; :func:`run_code` and
:func:`time_command` run Python code or a ``fracctl`` command with that tree first on
``PYTHONPATH``, so that old and new code are timed one after the other on the same machine.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: The last commit of main before the speed work (runtime orders, native loop, progress).
DEFAULT_REV = "8f022a5"


def checkout(rev: str = DEFAULT_REV) -> Path:
    """The source tree of ``rev`` in ``$TMPDIR/fracctl-baseline-<rev>`` (extracted once)."""
    full = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short=12", rev],
                          capture_output=True, text=True, check=True).stdout.strip()
    target = Path(tempfile.gettempdir()) / f"fracctl-baseline-{full}"
    if (target / "fracctl" / "__init__.py").exists():
        return target
    tmp = Path(tempfile.mkdtemp(prefix=f".fracctl-baseline-{full}-", dir=target.parent))
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", "--format=tar", full],
                             capture_output=True, check=True).stdout
    tar_path = tmp / "src.tar"
    tar_path.write_bytes(archive)
    with tarfile.open(tar_path) as tar:
        tar.extractall(tmp, filter="data")
    tar_path.unlink()
    try:
        os.replace(tmp, target)
    except OSError:  # a concurrent run got there first
        pass
    return target


def env_for(tree: Path, extra: dict[str, str] | None = None) -> dict[str, str]:
    """The environment with ``tree`` first on PYTHONPATH (one BLAS thread), bytecode cached
    as in an installed package (a PYTHONDONTWRITEBYTECODE=1 shell would otherwise add the
    compile of every fracctl module, ~0.15 s, to each command)."""
    env = dict(os.environ)
    env["PYTHONPATH"] = str(tree)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        env.setdefault(var, "1")
    env.update(extra or {})
    return env


def run_code(tree: Path, code: str, *, timeout: float = 900,
             env: dict[str, str] | None = None) -> dict:
    """Run ``code`` with ``tree`` on PYTHONPATH (and ``env`` set); it must print one JSON
    object last."""
    proc = subprocess.run([sys.executable, "-c", code], env=env_for(tree, env),
                          capture_output=True, text=True, timeout=timeout,
                          cwd=tempfile.gettempdir())
    if proc.returncode != 0:
        raise RuntimeError(f"baseline code failed in {tree}:\n{proc.stderr[-2000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def time_command(tree: Path, args: list[str], *, repeat: int = 3, timeout: float = 900) -> dict:
    """Wall times of ``python -m fracctl ARGS`` with ``tree`` on PYTHONPATH (median, all)."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        proc = subprocess.run([sys.executable, "-m", "fracctl", *args], env=env_for(tree),
                              capture_output=True, text=True, timeout=timeout,
                              cwd=tempfile.gettempdir())
        times.append(time.perf_counter() - t0)
        if proc.returncode not in (0, 1):
            raise RuntimeError(f"fracctl {' '.join(args)} failed in {tree} (exit "
                               f"{proc.returncode}):\n{proc.stderr[-2000:]}")
    return {"median_s": statistics.median(times), "all_s": times}


def load_average() -> list[float]:
    """The 1, 5 and 15 minute load averages (empty where unknown)."""
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:  # pragma: no cover - not Unix
        return []
