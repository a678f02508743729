#!/usr/bin/env python
"""Benchmark of the compiled closed-loop simulator (issue 4 targets), baseline in the same run.

Targets (paper-sim2: 20 s at h = 2e-4, 1e5 steps, one core):

* compile (code generation + C compiler) under 2 s, then cached;
* a metrics run under 100 ms, and at least 50x faster than a plain NumPy loop of the same model
  with full-memory GL (:func:`fracctl.simulation.reference.simulate_reference`), measured here;
* the sum-of-exponentials operator changes every reported metric by < 1e-6 (relative) against
  full memory;
* batch throughput (``run_batch``, GIL-free threads) for Monte-Carlo: >= 20 simulations/s on
  2 cores.

Usage::

    python scripts/bench_simulate.py            # full (the NumPy baseline takes a minute)
    python scripts/bench_simulate.py --quick    # 2 s horizon for a smoke run
    python scripts/bench_simulate.py --json

BLAS is pinned to one thread before NumPy loads (one core; OpenBLAS's threaded dot products of
the full-memory baseline thrash on a loaded machine).
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from fracctl.io import to_jsonable  # noqa: E402
from fracctl.scenario import load_scenario  # noqa: E402
from fracctl.simulation import CompiledSimulator, SimStructure  # noqa: E402
from fracctl.simulation.reference import simulate_reference  # noqa: E402


def _median_time(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def _perturbed(sc, k: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(k):
        ov = {}
        for key in ("robot.motors.R", "robot.motors.k_m", "robot.motors.k_b", "robot.motors.J_m",
                    "robot.links.mass"):
            section, field = key.rsplit(".", 1)
            obj = sc
            for part in section.split("."):
                obj = getattr(obj, part)
            nominal = np.array(getattr(obj, field))
            ov[key] = (nominal * (1 + rng.uniform(-0.1, 0.1, nominal.size))).tolist()
        out.append(sc.with_overrides(ov))
    return out


def _ur5(res: dict, over: dict, repeat: int, say) -> None:
    """ur5-ts (a URDF arm, 3 joints, 3-D tip) beside paper-sim2: compile, cached load, run.

    Targets: compile under 60 s and cached; a 20 s run (1e5 steps) under 1 s once compiled.
    """
    sc = load_scenario("ur5-ts").with_overrides(over)
    st = SimStructure.from_scenario(sc)
    t0 = time.perf_counter()
    sim = CompiledSimulator(st)
    res["ur5_setup_fresh_s"] = time.perf_counter() - t0
    res["ur5_build_s"], res["ur5_compile_s"] = sim.info["build_s"], sim.info["compile_s"]
    t0 = time.perf_counter()
    CompiledSimulator(st)
    res["ur5_setup_cached_s"] = time.perf_counter() - t0
    x0, p = sim.inputs(sc)
    sim.run_metrics(x0, p)
    res["ur5_run_metrics_s"] = _median_time(lambda: sim.run_metrics(x0, p), repeat)
    res["ur5_vs_paper_sim2_run"] = res["ur5_run_metrics_s"] / res["run_metrics_s"]
    say(f"ur5-ts (URDF, 3 joints), {sc.sim.n_steps} steps: CasADi graph {res['ur5_build_s']:.2f}"
        f" s, C compile {res['ur5_compile_s']:.2f} s (target < 60 s), cached load "
        f"{res['ur5_setup_cached_s'] * 1e3:.0f} ms; metrics run "
        f"{res['ur5_run_metrics_s'] * 1e3:.1f} ms (target < 1 s), "
        f"{res['ur5_vs_paper_sim2_run']:.1f}x paper-sim2's")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="2 s horizon instead of 20 s")
    ap.add_argument("--json", action="store_true", help="print the results as JSON")
    ap.add_argument("--repeat", type=int, default=7, help="timed repetitions (median)")
    ap.add_argument("--batch", type=int, default=32, help="scenarios per batch call")
    args = ap.parse_args(argv)
    say = (lambda *a: None) if args.json else (lambda *a: print(*a, flush=True))

    over = {"sim.duration": 2.0, "sim.t_ss": 1.0} if args.quick else {}
    sc2 = load_scenario("paper-sim2").with_overrides(over)
    sc1 = load_scenario("paper-sim1").with_overrides(over)
    res: dict = {"steps": sc2.sim.n_steps, "h": sc2.sim.h}

    # -- compile from an empty cache, then load from the cache
    with tempfile.TemporaryDirectory() as tmp:
        os.environ["FRACCTL_CACHE"] = tmp
        st = SimStructure.from_scenario(sc2)
        st.family()  # import the operator module outside the timing
        t0 = time.perf_counter()
        sim = CompiledSimulator(st)
        res["setup_fresh_s"] = time.perf_counter() - t0
        res["build_s"] = sim.info["build_s"]
        res["compile_s"] = sim.info["compile_s"]
        t0 = time.perf_counter()
        CompiledSimulator(st)
        res["setup_cached_s"] = time.perf_counter() - t0
        say(f"paper-sim2, {res['steps']} steps: CasADi graph {res['build_s']:.2f} s, "
            f"C compile {res['compile_s']:.2f} s (target < 2 s), cached load "
            f"{res['setup_cached_s'] * 1e3:.0f} ms")

        x0, p = sim.inputs(sc2)
        sim.run_metrics(x0, p)
        res["run_metrics_s"] = _median_time(lambda: sim.run_metrics(x0, p), args.repeat)
        res["run_signals_s"] = _median_time(lambda: sim.run_signals(sc2), max(3, args.repeat // 2))
        say(f"metrics run {res['run_metrics_s'] * 1e3:.1f} ms (target < 100 ms), with every "
            f"signal {res['run_signals_s'] * 1e3:.1f} ms")
        m_fast = sim.run_metrics(x0, p)

        sim1 = CompiledSimulator(SimStructure.from_scenario(sc1))
        x1, p1 = sim1.inputs(sc1)
        res["run_metrics_sim1_s"] = _median_time(lambda: sim1.run_metrics(x1, p1), args.repeat)
        m1 = sim1.run_metrics(x1, p1)
        say(f"paper-sim1 metrics run {res['run_metrics_sim1_s'] * 1e3:.1f} ms")

        _ur5(res, over, args.repeat, say)

        # -- batch throughput for Monte-Carlo
        batch = _perturbed(sc2, args.batch)
        for threads in (1, 2):
            sim.run_batch(batch[:2], threads=threads)
            t = _median_time(lambda th=threads: sim.run_batch(batch, threads=th), 3)
            res[f"batch_{threads}_threads_sims_per_s"] = args.batch / t
            say(f"batch of {args.batch}, {threads} thread(s): {args.batch / t:.1f} simulations/s")

    # -- the plain NumPy baseline with full-memory GL
    say("NumPy reference loop with full-memory GL (slow) ...")
    t0 = time.perf_counter()
    ref = simulate_reference(sc2, operator="full", progress=not args.json and sys.stderr.isatty())
    res["numpy_full_s"] = time.perf_counter() - t0
    res["speedup_vs_numpy"] = res["numpy_full_s"] / res["run_metrics_s"]
    say(f"NumPy full memory {res['numpy_full_s']:.1f} s: compiled is "
        f"{res['speedup_vs_numpy']:.0f}x faster (target >= 50x)")

    dev = {}
    for key, val in ref.metrics.items():
        if isinstance(val, float) and isinstance(m_fast.get(key), float):
            scale = max(abs(val), 1e-12)
            dev[key] = abs(m_fast[key] - val) / scale
    res["soe_vs_full_rel_dev"] = dev
    worst = max(dev, key=dev.get)
    res["soe_vs_full_max_rel_dev"] = dev[worst]
    say(f"sum of exponentials vs full memory: largest relative metric deviation "
        f"{dev[worst]:.2e} ({worst}) (target < 1e-6)")

    keys = ("ts_error_max_ss_m", "js_error_max_ss_rad", "saturated_fraction_ss", "chatter",
            "u_peak_ss_V")
    res["paper_sim1"] = {k: m1[k] for k in keys}
    res["paper_sim2"] = {k: m_fast[k] for k in keys}
    say("paper-sim1:", {k: round(v, 6) for k, v in res["paper_sim1"].items()})
    say("paper-sim2:", {k: round(v, 6) for k, v in res["paper_sim2"].items()})
    if args.json:
        print(json.dumps(to_jsonable(res), indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
