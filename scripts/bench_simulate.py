#!/usr/bin/env python
"""Benchmark of the compiled closed-loop simulator, against a baseline commit in the same run.

paper-sim2 (20 s at h = 2e-4: 1e5 steps, one core).  The same measuring code runs in a fresh
process on this checkout and on ``--baseline`` (a commit extracted with ``git archive``;
default: the last commit before the speed work), alternately, so both see the same load;
each time is the fastest of ``--repeat`` runs (the least disturbed on a shared machine):

==============================  ==========================================================
compile                         code generation + C compiler, empty cache (< 2 s)
cached load                     a fresh process: the first ``CompiledSimulator`` from the
                                disk cache and the inputs of one scenario (< 0.1 s)
metrics run                     1e5 steps, metrics only (<= 30 ms)
signals run                     1e5 steps with every signal, as numpy arrays (<= 1.5x the
                                metrics run)
a new gamma                     from a scenario with another gamma to its metrics (no
                                compile: one binary for every order)
batch                           ``run_batch`` of 64 plants of the +-10 % box (masses,
                                lengths, resistances), 1 and 2 threads: SIMD lanes now
                                (>= 3x the baseline's simulations per second), one plant
                                after the other before; CPU time per simulation
==============================  ==========================================================

This checkout only: the batch's metrics identical to single runs; the physical floor of one
lane (flops per step counted in the generated C, libm calls, the machine's peak and the gap
to it); the sum-of-exponentials operator against full memory (every reported
metric within 1e-6 relative, at the scenario's gamma and at gamma = 0.37), the plain NumPy
loop with full-memory GL (>= 50x slower than the metrics run; ``--no-numpy`` skips it), and
the URDF arm ur5-ts beside paper-sim2 (compile < 60 s and cached; ``simulate`` with every
signal, once compiled, < 1 s; ``--no-ur5`` skips it).

Usage::

    python scripts/bench_simulate.py [--quick] [--baseline REV] [--no-numpy] [--json]
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _baseline import DEFAULT_REV, ROOT, checkout, load_average, run_code  # noqa: E402

#: Runs in a fresh process on either tree (both APIs: fracctl.simulation package or _compile),
#: with FRACCTL_CACHE set to an empty directory of this benchmark.
MEASURE = r"""
import json, os, time
import numpy as np
try:
    from fracctl.fjedr._scenario import load_scenario
    from fracctl.fjedr.simulation import CompiledSimulator, SimStructure
except ImportError:  # the layouts before fracctl.fjedr
    try:
        from fracctl.simulation import SimStructure
    except ImportError:
        from fracctl._compile import SimStructure
    from fracctl.simulation import CompiledSimulator
    from fracctl.scenario import load_scenario

OVER, REPEAT, BATCH = {over!r}, {repeat}, {batch}

def best(fn, r, clock=time.perf_counter):
    # fastest of r runs (the least disturbed by the other users of the machine)
    ts = []
    for _ in range(r):
        t0 = clock(); fn(); ts.append(clock() - t0)
    return min(ts)

sc = load_scenario("paper-sim2").with_overrides(OVER)
st = SimStructure.from_scenario(sc)
out = {{}}
t0 = time.perf_counter()
sim = CompiledSimulator(st)
out["compile_s"] = time.perf_counter() - t0
x0, p = sim.inputs(sc)
sim.run_metrics(x0, p)
out["metrics_run_s"] = best(lambda: sim.run_metrics(x0, p), REPEAT)
sim.run_signals(sc)
out["signals_run_s"] = best(lambda: sim.run_signals(sc), max(3, REPEAT // 2))
# CPU time of this thread: what the run costs, whatever else the cores are doing
out["metrics_cpu_s"] = best(lambda: sim.run_metrics(x0, p), REPEAT, time.thread_time)
out["signals_cpu_s"] = best(lambda: sim.run_signals(sc), max(3, REPEAT // 2), time.thread_time)
sc_g = sc.with_overrides({{"controller.gamma": 0.6137}})
t0 = time.perf_counter()
sim_g = CompiledSimulator.for_scenario(sc_g)
sim_g.metrics(sc_g)
out["new_gamma_s"] = time.perf_counter() - t0
out["new_gamma_recompiled"] = sim_g is not CompiledSimulator.for_scenario(sc)
rng = np.random.default_rng(0)
def vary(v):
    return (np.array(v) * (1 + rng.uniform(-0.1, 0.1, len(v)))).tolist()
# plants of the scenario's +-10 % box: masses, lengths and motor resistances all differ
batch = [sc.with_overrides({{"robot.motors.R": vary(sc.robot.motors.R),
                             "robot.links.mass": vary(sc.robot.links.mass),
                             "robot.links.length": vary(sc.robot.links.length)}})
         for _ in range(BATCH)]
for th in (1, 2):
    sim.run_batch(batch[:2], threads=th)
    sim.run_batch(batch[:8], threads=th)  # the lane kernels are built by the first batch
    out[f"batch_{{th}}_threads_sims_per_s"] = BATCH / best(
        lambda: sim.run_batch(batch, threads=th), 3)
    out[f"batch_{{th}}_threads_cpu_per_sim_s"] = best(
        lambda: sim.run_batch(batch, threads=th), 3, time.process_time) / BATCH
single = batch[:BATCH]
out["scalar_cpu_per_sim_s"] = best(lambda: [sim.metrics(b) for b in single], 2,
                                   time.process_time) / len(single)
out["batch_equals_scalar"] = sim.run_batch(batch) == [sim.metrics(b) for b in batch]
print(json.dumps(out))
"""

#: A fresh process loading the binary MEASURE compiled (the same cache): the first
#: CompiledSimulator of a process and the inputs of one scenario, imports excluded.
LOAD = r"""
import json, time
try:
    from fracctl.fjedr._scenario import load_scenario
    from fracctl.fjedr.simulation import CompiledSimulator, SimStructure
except ImportError:  # the layouts before fracctl.fjedr
    try:
        from fracctl.simulation import SimStructure
    except ImportError:
        from fracctl._compile import SimStructure
    from fracctl.simulation import CompiledSimulator
    from fracctl.scenario import load_scenario
sc = load_scenario("paper-sim2").with_overrides({over!r})
t0 = time.perf_counter()
sim = CompiledSimulator(SimStructure.from_scenario(sc))
sim.inputs(sc)
print(json.dumps({{"cached_load_s": time.perf_counter() - t0, "cached": sim.info["cached"]}}))
"""

ROWS = (  # key, label, unit, target text, test on "now"
    ("compile_s", "compile (empty cache)", "s", "< 2 s", lambda v, r: v < 2.0),
    ("cached_load_s", "cached binary load", "s", "< 0.1 s", lambda v, r: v < 0.1),
    ("metrics_run_s", "metrics run", "ms", "<= 30 ms (1e5 steps)", lambda v, r: v <= 0.030),
    ("signals_run_s", "signals run", "ms", "<= 1.5x metrics run",
     lambda v, r: v <= 1.5 * r["metrics_run_s"]),
    ("metrics_cpu_s", "metrics run, CPU time", "ms", "<= 30 ms (1e5 steps)",
     lambda v, r: v <= 0.030),
    ("signals_cpu_s", "signals run, CPU time", "ms", "<= 1.5x metrics run",
     lambda v, r: v <= 1.5 * r["metrics_cpu_s"]),
    ("new_gamma_s", "a new gamma: load + run", "s", "no compile", lambda v, r: not r[
        "new_gamma_recompiled"]),
    ("batch_1_threads_sims_per_s", "batch of 64 plants, 1 thread", "1/s", ">= 3x", None),
    ("batch_2_threads_sims_per_s", "batch of 64 plants, 2 threads", "1/s", ">= 3x", None),
)


def _fmt(value: float, unit: str) -> str:
    return f"{value * 1e3:8.1f} ms" if unit == "ms" else f"{value:8.3f} {unit}"


def _accuracy(over: dict, numpy_loop: bool, say) -> dict:
    """SOE against full memory (this checkout), and the NumPy loop's time."""
    from fracctl.fjedr._scenario import load_scenario
    from fracctl.fjedr.simulation import CompiledSimulator
    from fracctl.fjedr.simulation._reference import simulate_reference

    out: dict = {}
    for gamma in (None, 0.37):
        sc = load_scenario("paper-sim2").with_overrides(over)
        if gamma is not None:
            sc = sc.with_overrides({"controller.gamma": gamma})
        m = CompiledSimulator.for_scenario(sc).metrics(sc)
        t0 = time.perf_counter()
        ref = simulate_reference(sc, operator="full", progress=False).metrics
        numpy_s = time.perf_counter() - t0
        dev = {k: abs(m[k] - v) / max(abs(v), 1e-12) for k, v in ref.items()
               if isinstance(v, float) and isinstance(m.get(k), float)}
        worst = max(dev, key=dev.get)
        label = f"gamma = {sc.controller.gamma:g}"
        out[label] = {"max_rel_dev": dev[worst], "metric": worst, "numpy_full_s": numpy_s}
        say(f"  SOE vs full memory, {label}: largest relative metric deviation {dev[worst]:.2e} "
            f"({worst}) (target < 1e-6: {'met' if dev[worst] < 1e-6 else 'NOT met'}); NumPy "
            f"full-memory loop {numpy_s:.1f} s")
        if not numpy_loop:
            break
    return out


def _cpu_peak() -> dict:
    """Cores, clock and double-precision peak of this machine (from /proc/cpuinfo): 16 flops a
    cycle without FMA (two 512-bit, or four 256-bit, add/multiply pipes), 32 with it."""
    ghz, flags = 0.0, set()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("cpu MHz") and not ghz:
                ghz = float(line.split(":")[1]) / 1e3
            if line.startswith("flags") and not flags:
                flags = set(line.split(":")[1].split())
    except OSError:
        pass
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    per_cycle = 16 if ("avx512f" in flags or "avx2" in flags) else 4
    return {"cores": cores, "ghz": ghz, "flops_per_cycle": per_cycle,
            "peak_gflops_core": ghz * per_cycle, "peak_gflops": cores * ghz * per_cycle}


def _floor(over: dict, now: dict, batch: int, say) -> dict:
    """The physical floor of one lane: floating-point operations per step counted in the
    generated C (the step, and the D^gamma operators' sums and mode updates in the driver),
    libm calls per step, against the machine's peak."""
    import tempfile as _tf

    from fracctl.fjedr._scenario import load_scenario
    from fracctl.fjedr.simulation import CompiledSimulator, SimStructure
    from fracctl.fjedr.simulation._lanes import count_flops
    from fracctl.fjedr.simulation._native import write_source
    from fracctl.fjedr.simulation._step import build_step

    sc = load_scenario("paper-sim2").with_overrides(over)
    st = SimStructure.from_scenario(sc)
    step, pl, sl = build_step(st, native_operator=True)
    fam = st.family()
    op = {"NE": st.n_err, "OP_L": fam.recent, "OP_P": fam.n_modes, "OP_X0": 0, "OP_P0": 0,
          "DIV_X": 0, "NPLANT": 0}
    with _tf.TemporaryDirectory() as tmp:
        path = Path(tmp) / "step.c"
        write_source(step, path, op)
        counts = count_flops(path.read_text())
    ops = st.n_err * (2 * (fam.recent + fam.n_modes) + 2 * fam.n_modes)
    flops = counts["arith"] + ops
    libm = {k: v for k, v in counts.items() if k not in ("arith", "select")}
    peak = _cpu_peak()
    width = CompiledSimulator.for_scenario(sc).lane_width
    lane_s = now["batch_1_threads_cpu_per_sim_s"] / st.n_steps
    achieved = flops / lane_s / 1e9
    say(f"  floor of one lane: {flops} flops a step ({counts['arith']} in the step, {ops} in "
        f"the {st.n_err} D^gamma operators), {counts['select']} compares/selects, libm "
        f"{libm}; {width} lanes a SIMD step")
    say(f"  machine: {peak['cores']} cores at {peak['ghz']:.2f} GHz, peak "
        f"{peak['peak_gflops_core']:.0f} GFLOP/s a core ({peak['flops_per_cycle']} a cycle, no "
        f"FMA), {peak['peak_gflops']:.0f} in all")
    floor_ns = flops / peak["peak_gflops_core"]
    say(f"  measured {lane_s * 1e9:.0f} ns a lane-step = {achieved:.2f} GFLOP/s a core; the "
        f"arithmetic floor is {floor_ns:.0f} ns ({lane_s * 1e9 / floor_ns:.0f}x away): the "
        f"rest is the {sum(libm.values())} libm calls a lane makes each step (scalar, for "
        "bit-identical numbers), spills and the lane bookkeeping")
    return {"flops_per_lane_step": flops, "counts": counts, "operator_flops": ops,
            "machine": peak, "lane_width": width, "lane_step_ns": lane_s * 1e9,
            "achieved_gflops_core": achieved, "floor_ns": floor_ns}


#: ur5-ts in fresh processes on this checkout: compile from an empty cache, then what
#: ``fracctl simulate ur5-ts`` does once compiled (load the binary, the path's inverse
#: kinematics, the run with every signal), then the best of repeated runs.
UR5 = r"""
import json, time
t0 = time.perf_counter()
from fracctl.fjedr._scenario import load_scenario
from fracctl.fjedr.simulation import CompiledSimulator, SimStructure, simulate
sc = load_scenario("ur5-ts").with_overrides({over!r})
st = SimStructure.from_scenario(sc)
out = {{"import_s": time.perf_counter() - t0}}
t0 = time.perf_counter()
sim = CompiledSimulator(st)
out["setup_s"] = time.perf_counter() - t0
out.update(cached=sim.info["cached"], build_s=sim.info["build_s"],
           compile_s=sim.info["compile_s"], steps=st.n_steps)
t0 = time.perf_counter()
simulate(sc, progress=False)
out["first_simulate_s"] = time.perf_counter() - t0
def best(fn, r):
    ts = []
    for _ in range(r):
        t0 = time.perf_counter(); fn(); ts.append(time.perf_counter() - t0)
    return min(ts)
x0, p = sim.inputs(sc)
out["signals_run_s"] = best(lambda: sim.run_signals(sc), {repeat})
out["metrics_run_s"] = best(lambda: sim.run_metrics(x0, p), {repeat})
print(json.dumps(out))
"""


def _ur5(res: dict, over: dict, repeat: int, say) -> None:
    """ur5-ts (a URDF arm, 3 joints, 3-D tip), this checkout only: compile (empty cache) in
    one process, then a fresh process as ``fracctl simulate ur5-ts`` once compiled.

    Targets: compile under 60 s and cached; ``simulate`` (20 s, 1e5 steps, every signal,
    the binary loaded from the cache) under 1 s.
    """
    code = UR5.format(over=over, repeat=max(3, repeat // 3))
    with tempfile.TemporaryDirectory() as cache:
        env = {"FRACCTL_CACHE": cache}
        first = run_code(ROOT, code, env=env)
        again = run_code(ROOT, code, env=env)
    res["ur5"] = {"compile": first, "cached": again}
    ok = "met" if first["build_s"] + first["compile_s"] < 60 and again["cached"] else "NOT met"
    say(f"  ur5-ts (URDF, 3 joints), {first['steps']} steps: CasADi graph "
        f"{first['build_s']:.2f} s + C compile {first['compile_s']:.2f} s (target < 60 s and "
        f"cached: {ok}); fresh process, cached binary load {again['setup_s'] * 1e3:.0f} ms")
    ok = "met" if again["first_simulate_s"] < 1.0 else "NOT met"
    say(f"  ur5-ts simulate() with every signal, first call of a process (path IK included) "
        f"{again['first_simulate_s']:.3f} s (target < 1 s: {ok}); best signals run "
        f"{again['signals_run_s'] * 1e3:.0f} ms, metrics run {again['metrics_run_s'] * 1e3:.0f} ms"
        f" (paper-sim2: {res['now']['signals_run_s'] * 1e3:.0f} / "
        f"{res['now']['metrics_run_s'] * 1e3:.0f} ms)")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="2 s horizon instead of 20 s")
    ap.add_argument("--repeat", type=int, default=9, help="timed repetitions (median)")
    ap.add_argument("--rounds", type=int, default=2, help="alternating rounds per tree")
    ap.add_argument("--batch", type=int, default=64)
    ap.add_argument("--baseline", default=DEFAULT_REV, help="baseline commit (default %(default)s)")
    ap.add_argument("--no-numpy", action="store_true", help="skip the slow NumPy loop")
    ap.add_argument("--no-ur5", action="store_true", help="skip the URDF arm ur5-ts")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    say = (lambda *a: None) if args.json else (lambda *a: print(*a, flush=True))
    over = {"sim.duration": 2.0, "sim.t_ss": 1.0} if args.quick else {}
    code = MEASURE.format(over=over, repeat=args.repeat, batch=args.batch)
    load_code = LOAD.format(over=over)
    trees = {"now": ROOT, "baseline": checkout(args.baseline)}
    res: dict = {"baseline_rev": args.baseline, "load_average_start": load_average()}
    say(f"paper-sim2{' (2 s)' if args.quick else ''}; baseline {args.baseline}; load average "
        f"{res['load_average_start']}")
    runs: dict[str, list[dict]] = {k: [] for k in trees}
    for _ in range(args.rounds):
        for key, tree in trees.items():
            with tempfile.TemporaryDirectory() as cache:  # compile from an empty cache
                env = {"FRACCTL_CACHE": cache}
                r = run_code(tree, code, env=env)
                r.update(run_code(tree, load_code, env=env))
                runs[key].append(r)
    best = {k: {f: (max if "per_s" in f else min)(r[f] for r in v) for f in v[0]}
            for k, v in runs.items()}
    res.update(best)
    say(f"{'':34s}{'baseline':>12s}{'now':>12s}{'ratio':>8s}  target")
    for key, label, unit, target, test in ROWS:
        b, n = best["baseline"][key], best["now"][key]
        ratio = (n / b) if "per_s" in key else (b / n)
        ok = "" if test is None else ("met" if test(n, best["now"]) else "NOT met")
        say(f"  {label:32s}{_fmt(b, unit)}{_fmt(n, unit)}{ratio:7.1f}x  {target} {ok}")
    now, base = best["now"], best["baseline"]
    say(f"  signals / metrics run: now {now['signals_run_s'] / now['metrics_run_s']:.2f}, "
        f"baseline {base['signals_run_s'] / base['metrics_run_s']:.2f}")
    for th in (1, 2):
        b, n = (best[k].get(f"batch_{th}_threads_cpu_per_sim_s") for k in ("baseline", "now"))
        if b and n:
            say(f"  batch, {th} thread(s): CPU per simulation {b * 1e3:.1f} -> {n * 1e3:.1f} ms "
                f"({b / n:.2f}x)")
    say(f"  this checkout: batch metrics identical to single runs: {now['batch_equals_scalar']};"
        f" single runs {now['scalar_cpu_per_sim_s'] * 1e3:.1f} ms CPU each")
    res["floor"] = _floor(over, now, args.batch, say)
    res["accuracy"] = _accuracy(over, not args.no_numpy, say)
    first = next(iter(res["accuracy"].values()))
    res["numpy_speedup"] = first["numpy_full_s"] / best["now"]["metrics_run_s"]
    say(f"  compiled metrics run vs NumPy full memory: {res['numpy_speedup']:.0f}x (target >= 50x)")
    if not args.no_ur5:
        _ur5(res, over, args.repeat, say)
    res["load_average_end"] = load_average()
    say(f"load average at the end {res['load_average_end']}")
    if args.json:
        print(json.dumps(res, indent=2, default=str))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
