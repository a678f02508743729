#!/usr/bin/env python
"""Benchmark of ``fracctl robust``: Monte-Carlo throughput and executor start-up, against a
baseline commit in the same run.

paper-sim2 (20 s at h = 2e-4: 1e5 steps per simulation), the same sampled plants on every
executor.  The same measuring code runs in a fresh process on this checkout and on
``--baseline`` (a commit extracted with ``git archive``; default: the last commit before the
speed work), alternately, so both see the same load:

* start-up: from an executor object to workers ready with the simulator loaded
  (``connect()`` + ``open(spec)``: the Dask LocalCluster's start included, the import of
  ``distributed`` not), target < 0.5 s;
* throughput: simulations per second of the study's run phase, best of ``--rounds``;
  target >= 60 on 2 cores, local processes and Dask alike;
* the serial executor (one process, one simulation at a time) as the single-core reference;
* where the time goes: each stage of the study (``robust.json`` timings: sampling, evaluator
  build, executor start, simulation, statistics, report) and the CPU time per plant;
* the design check of 64 plants of the box: ``check_joint`` plant by plant against the
  vectorised ``check_joints`` (CPU time, verdicts identical), target >= 10x;
* ``fracctl robust paper-sim2 --samples 1000`` from the command line, wall time with a warm
  compile cache (figures and files included), target < 8 s.

The records of every executor must be identical (same seed, same results), and identical to the
baseline's.  Compare against the current main with ``--baseline main``.

Usage::

    python scripts/bench_robust.py [--samples 96] [--baseline REV] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _baseline import (  # noqa: E402
    DEFAULT_REV,
    ROOT,
    checkout,
    env_for,
    load_average,
    run_code,
)

THROUGHPUT_TARGET = 60.0
STARTUP_TARGET = 0.5

#: Runs in a fresh process on either tree (the executor and study API of both).
MEASURE = r"""
import hashlib, json, os, time
import distributed  # imported before the timing: a constant of the library, not a start-up
from fracctl.robustness import DaskExecutor, LocalExecutor, SerialExecutor, robust
try:
    from fracctl.fjedr._robust_model import ScenarioModel
except ImportError:  # the layout before fracctl.fjedr
    from fracctl.robustness.scenario_model import ScenarioModel

SAMPLES, SERIAL, WORKERS, PERCENT = {samples}, {serial}, {workers}, {percent}
if __name__ == "__main__":
    model = ScenarioModel.from_scenario("paper-sim2")
    t0 = time.perf_counter(); spec = model.evaluator_spec(); prep = time.perf_counter() - t0
    makers = {{"serial": SerialExecutor, "local": lambda: LocalExecutor(WORKERS),
               "dask": lambda: DaskExecutor("local", workers=WORKERS)}}
    out = {{"prepare_s": prep}}
    for name, make in makers.items():
        ex = make()
        t0 = time.perf_counter(); ex.connect(); ex.open(spec); startup = time.perf_counter() - t0
        ex.close()
        n = SERIAL if name == "serial" else SAMPLES
        res = robust(model, PERCENT, samples=n, seed=1, executor=make(), progress=False,
                     figures=False)
        digest = hashlib.sha256(json.dumps([r["metrics"] for r in res.records[:SERIAL]],
                                           sort_keys=True).encode()).hexdigest()
        out[name] = {{"startup_s": startup, "sims_per_s": res.timings["sims_per_s"],
                      "samples": n, "failed": res.summary["counts"]["failed"],
                      "digest": digest, "timings": res.timings}}
    print(json.dumps(out))
"""

#: The CLI study of the target (figures and files included), in a fresh process per tree.
CLI = ["robust", "paper-sim2", "--samples", "{n}", "--seed", "1", "--no-progress", "--out",
       "{out}"]
CLI_TARGET = 8.0
#: stages of robust.json's timings, in the order they happen
STAGES = ("executor_open_s", "sampling_s", "prepare_s", "executor_start_s", "run_s",
          "summary_s", "report_s", "total_s")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--samples", type=int, default=96)
    ap.add_argument("--serial-samples", type=int, default=16)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--percent", type=float, default=10.0)
    ap.add_argument("--rounds", type=int, default=2, help="alternating rounds per tree (best)")
    ap.add_argument("--baseline", default=DEFAULT_REV, help="baseline commit (default %(default)s)")
    ap.add_argument("--cli-samples", type=int, default=1000,
                    help="samples of the timed `fracctl robust paper-sim2` (0: skip)")
    ap.add_argument("--check-plants", type=int, default=64,
                    help="plants of the design-check comparison (0: skip)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    say = (lambda *a: None) if args.json else (lambda *a: print(*a, flush=True))
    code = MEASURE.format(samples=args.samples, serial=args.serial_samples,
                          workers=args.workers, percent=args.percent)
    trees = {"now": ROOT, "baseline": checkout(args.baseline)}
    res: dict = {"baseline_rev": args.baseline, "load_average_start": load_average(),
                 "workers": args.workers, "samples": args.samples}
    say(f"paper-sim2, 1e5 steps per simulation, {args.samples} samples, {args.workers} workers;"
        f" baseline {args.baseline}; load average {res['load_average_start']}")
    runs: dict[str, list[dict]] = {k: [] for k in trees}
    for _ in range(args.rounds):
        for key, tree in trees.items():
            runs[key].append(run_code(tree, code))
    for key, rs in runs.items():
        res[key] = {ex: {"sims_per_s": max(r[ex]["sims_per_s"] for r in rs),
                         "startup_s": min(r[ex]["startup_s"] for r in rs),
                         "failed": max(r[ex]["failed"] for r in rs),
                         "digests": sorted({r[ex]["digest"] for r in rs})}
                    for ex in ("serial", "local", "dask")}
    say(f"{'':30s}{'baseline':>10s}{'now':>10s}{'ratio':>8s}  target")
    for ex in ("serial", "local", "dask"):
        b, n = res["baseline"][ex], res["now"][ex]
        met = "met" if n["sims_per_s"] >= THROUGHPUT_TARGET else "NOT met"
        tgt = "" if ex == "serial" else f">= {THROUGHPUT_TARGET:g}/s {met}"
        say(f"  {ex + ' throughput [sims/s]':28s}{b['sims_per_s']:10.1f}{n['sims_per_s']:10.1f}"
            f"{n['sims_per_s'] / b['sims_per_s']:7.2f}x  {tgt}")
    for ex in ("local", "dask"):
        b, n = res["baseline"][ex], res["now"][ex]
        ok = "met" if n["startup_s"] < STARTUP_TARGET else "NOT met"
        say(f"  {ex + ' start-up [s]':28s}{b['startup_s']:10.2f}{n['startup_s']:10.2f}"
            f"{b['startup_s'] / n['startup_s']:7.1f}x  < {STARTUP_TARGET:g} s {ok}")
    _stages(runs, res, say)
    if args.check_plants:
        _design_check(args.check_plants, res, say)
    if args.cli_samples:
        _cli(trees, args.cli_samples, res, say)
    same = {key: len({d for ex in ("serial", "local", "dask") for d in res[key][ex]["digests"]})
            == 1 for key in trees}
    same_trees = res["now"]["serial"]["digests"] == res["baseline"]["serial"]["digests"]
    res["identical_to_baseline"] = same_trees
    say(f"  records identical to the baseline's (serial samples): {same_trees}")
    res["identical_results"] = same
    say(f"  identical records on every executor: now {same['now']}, baseline {same['baseline']}")
    res["load_average_end"] = load_average()
    say(f"load average at the end {res['load_average_end']}")
    if args.json:
        print(json.dumps(res, indent=2))
    return 0 if same["now"] else 1


def _stages(runs: dict, res: dict, say) -> None:
    """Where a study's time goes, per stage (local executor, best round), per plant."""
    say("  where the time goes (local executor, s; per plant: CPU ms = run_s x workers / n):")
    say(f"  {'stage':28s}{'baseline':>10s}{'now':>10s}")
    best = {key: min(rs, key=lambda r: r["local"]["timings"]["run_s"])["local"]
            for key, rs in runs.items()}
    res["stages"] = {key: b["timings"] for key, b in best.items()}
    for stage in STAGES:
        vals = [best[key]["timings"].get(stage) for key in ("baseline", "now")]
        cells = "".join(f"{v:10.3f}" if v is not None else f"{'-':>10s}" for v in vals)
        say(f"  {stage:28s}{cells}")
    per = [1e3 * best[key]["timings"]["run_s"] * res["workers"] / best[key]["samples"]
           for key in ("baseline", "now")]
    say(f"  {'per plant [CPU ms]':28s}{per[0]:10.2f}{per[1]:10.2f}{per[0] / per[1]:7.2f}x")


CHECK_TARGET = 10.0


def _design_check(n: int, res: dict, say) -> None:
    """The design check of ``n`` plants of paper-sim2's box (both joints each): ``check_joint``
    plant by plant (the code of ``fracctl check``, unchanged since the baseline) against
    ``check_joints`` on the whole batch, this checkout, verdicts compared."""
    import time

    import numpy as np

    sys.path.insert(0, str(ROOT))
    from fracctl.fjedr import design, with_values
    from fracctl.fjedr._scenario import load_scenario
    from fracctl.problem import Uncertainty
    from fracctl.robustness.sampling import sample_parameters

    sc = load_scenario("paper-sim2")
    names = ("links.mass", "links.inertia", "links.length", "motors.K", "motors.J_m",
             "motors.B_m", "motors.k_m", "motors.L", "motors.R", "motors.k_b")
    unc = Uncertainty.uniform(10.0, names)
    nominal = {k: np.array(getattr(getattr(sc.robot, k.split(".")[0]), k.split(".")[1]))
               for k in names}
    joints = []
    for i in range(n):
        models, _ = design.joint_models(with_values(sc, sample_parameters(unc, nominal, 3, i)))
        joints += list(models)
    h = sc.sim.h
    design.check_joints(joints[:4], h=h)  # imports and first calls outside the timing
    design.check_joint(*joints[0], h=h, margins=False)
    t0 = time.process_time()
    ref = [design.check_joint(p, i, o, h=h, margins=False).passed for p, i, o in joints]
    scalar = time.process_time() - t0
    t0 = time.process_time()
    got = design.check_joints(joints, h=h)
    batch = time.process_time() - t0
    same = [g["passed"] for g in got] == ref
    routes = sum(g["route"] == "batch" for g in got)
    ratio = scalar / batch
    res["design_check"] = {"plants": n, "joints": len(joints), "scalar_cpu_s": scalar,
                           "batch_cpu_s": batch, "ratio": ratio, "identical": same,
                           "batch_route": routes, "passed": sum(ref)}
    met = "met" if ratio >= CHECK_TARGET and same else "NOT met"
    say(f"  design check of {n} plants ({len(joints)} joints, CPU): check_joint "
        f"{1e3 * scalar / n:.1f} ms a plant, check_joints {1e3 * batch / n:.2f} ms a plant, "
        f"{ratio:.1f}x (>= {CHECK_TARGET:g}x {met}); verdicts identical {same}, {routes} of "
        f"{len(joints)} joints on the batch route, {sum(ref)} pass")


def _cli(trees: dict, n: int, res: dict, say) -> None:
    """Wall time of ``fracctl robust paper-sim2 --samples n`` (compile cache warm)."""
    import subprocess
    import tempfile
    import time

    out = {}
    for key, tree in trees.items():
        with tempfile.TemporaryDirectory() as tmp:
            args = [a.format(n=n, out=f"{tmp}/study") for a in CLI]
            warm = [a.format(n=8, out=f"{tmp}/warm") for a in CLI]
            subprocess.run([sys.executable, "-m", "fracctl", *warm], env=env_for(tree),
                           capture_output=True, check=False, cwd=tmp)
            t0 = time.perf_counter()
            proc = subprocess.run([sys.executable, "-m", "fracctl", *args], env=env_for(tree),
                                  capture_output=True, text=True, cwd=tmp)
            out[key] = {"wall_s": time.perf_counter() - t0, "exit": proc.returncode}
    res["cli"] = {"samples": n, **out}
    b, w = out["baseline"]["wall_s"], out["now"]["wall_s"]
    met = "met" if w < CLI_TARGET else "NOT met"
    say(f"  fracctl robust paper-sim2 --samples {n} [s] (warm cache)"
        f"{b:8.2f}{w:8.2f}{b / w:7.2f}x  < {CLI_TARGET:g} s {met} "
        f"(exit {out['baseline']['exit']}, {out['now']['exit']})")


if __name__ == "__main__":
    raise SystemExit(main())
