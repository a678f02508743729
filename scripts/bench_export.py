"""Benchmark ``fracctl export``: end-to-end time and the exported step's speed.

Rows: ``fracctl export paper-sim2 --rate 5000`` end to end (a fresh process; wall and CPU
time), against ``fracctl simulate paper-sim2 --no-figures`` in the same run (the baseline: one
run of the design); the exported C step compiled with ``-O2`` (the time per step from 1e6 calls
of the test driver) and the same step in the generated ``controller.py``, with the real-time
factor at 5 kHz ``(1 / 5000 s) / t_step``. Targets: export under 5 s end to end; the C step at
least 100x faster than real time. ``ops_per_step`` and ``memory_bytes`` come from export.json.

Usage: ``python scripts/bench_export.py [--json] [--rate HZ] [--reps N]``
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # run from a checkout

from fracctl.export._c import find_compiler, self_check  # noqa: E402
from fracctl.export._python import load_python  # noqa: E402


def _timed(argv: list[str], cwd: Path) -> tuple[float, float, int]:
    """Wall and CPU seconds of ``python -m fracctl argv`` and its exit code."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "fracctl", *argv], cwd=cwd, env=env,
                          capture_output=True, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if proc.returncode not in (0, 1):
        raise SystemExit(f"fracctl {' '.join(argv)} failed: {proc.stderr.strip()}")
    return wall, cpu, proc.returncode


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print the results as JSON")
    parser.add_argument("--rate", type=float, default=5000.0, help="export rate [Hz]")
    parser.add_argument("--reps", type=int, default=1_000_000, help="C steps timed")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        out = work / "exp"
        _timed(["simulate", "paper-sim2", "--no-figures", "--out", str(work / "warm")], work)
        base_wall, base_cpu, _ = _timed(["simulate", "paper-sim2", "--no-figures", "--out",
                                         str(work / "sim")], work)
        wall, cpu, code = _timed(["export", "paper-sim2", "--rate", f"{args.rate:g}",
                                  "--out", str(out)], work)
        rep = json.loads((out / "export.json").read_text())
        cc = find_compiler()
        step_c = None
        if cc:
            res = self_check(out, len(rep["outputs"]), cc=cc, reps=args.reps)
            step_c = res["seconds"] / args.reps
        mod = load_python((out / "controller.py").read_text())
        vec = np.loadtxt(out / "test_vectors.csv", delimiter=",", skiprows=1)
        ctl = mod.Controller()
        n_in = len(rep["inputs"])
        t0 = time.perf_counter()
        for row in vec:
            ctl.step(row[:n_in])
        step_py = (time.perf_counter() - t0) / len(vec)
    period = 1.0 / args.rate
    result = {
        "rate_hz": args.rate, "ops_per_step": rep["ops_per_step"],
        "memory_bytes": rep["memory_bytes"], "states": rep["states"],
        "export_wall_s": wall, "export_cpu_s": cpu, "simulate_wall_s": base_wall,
        "simulate_cpu_s": base_cpu, "export_over_simulate_wall": wall / base_wall,
        "step_c_s": step_c, "step_python_s": step_py,
        "realtime_factor_c": period / step_c if step_c else None,
        "realtime_factor_python": period / step_py,
        "c_over_python_speed": step_py / step_c if step_c else None,
        "load_average": os.getloadavg()[0], "cores": os.cpu_count(),
    }
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    print(f"paper-sim2 at {args.rate:g} Hz: {rep['states']} states, memory_bytes = "
          f"{rep['memory_bytes']}, ops_per_step = {rep['ops_per_step']} "
          f"(load average {result['load_average']:.1f} on {result['cores']} cores)")
    print(f"{'row':<44}{'wall [s]':>10}{'cpu [s]':>10}{'ratio':>8}")
    print(f"{'fracctl simulate paper-sim2 (baseline)':<44}{base_wall:>10.2f}{base_cpu:>10.2f}"
          f"{1.0:>8.2f}")
    print(f"{'fracctl export paper-sim2 --rate ' + format(args.rate, 'g'):<44}{wall:>10.2f}"
          f"{cpu:>10.2f}{wall / base_wall:>8.2f}   target < 5 s: "
          f"{'met' if wall < 5 else 'NOT met'}")
    print(f"{'step':<44}{'time [us]':>10}{'x real time':>14}")
    if step_c:
        print(f"{'C (-O2), test driver':<44}{step_c * 1e6:>10.3f}{period / step_c:>14.0f}"
              f"   target >= 100x: {'met' if period / step_c >= 100 else 'NOT met'}")
    print(f"{'controller.py':<44}{step_py * 1e6:>10.1f}{period / step_py:>14.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
