"""Benchmark of ``fracctl robust`` (issue 6): Monte-Carlo throughput of the paper-sim2 closed loop.

Measured in one run, on the same sampled plants (paper-sim2, 20 s at h = 2e-4: 1e5 steps each):

* baseline: the serial executor (one process, one simulation at a time);
* the local executor: ``--workers`` processes (default: the usable cores);
* Dask: a LocalCluster of the same size (``--workers`` single-threaded worker processes);
* optionally (``--threads-layout``) Dask with one worker running CasADi's GIL-free
  ``map(B, "thread", workers)`` inside each task.

Throughput is simulations per second of the study's run phase (workers already started and the
simulator loaded; start-up is reported separately).  Targets: local >= 20 sims/s; Dask >= 90 %
of local.  The records of the executors are compared: the same seed must give the same results.

Usage::

    python scripts/bench_robust.py [--samples 96] [--baseline-samples 16] [--json]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from fracctl.robustness import (  # noqa: E402
    DaskExecutor,
    LocalExecutor,
    SerialExecutor,
    robust,
)
from fracctl.robustness.executors import default_workers  # noqa: E402
from fracctl.robustness.scenario_model import ScenarioModel  # noqa: E402

LOCAL_TARGET = 20.0
DASK_RATIO_TARGET = 0.9


def _measure(model, executor, samples, seed, percent, batch_size):
    t0 = time.perf_counter()
    res = robust(model, percent, samples=samples, seed=seed, executor=executor,
                 batch_size=batch_size, progress=False, figures=False)
    wall = time.perf_counter() - t0
    t = res.timings
    return res, {
        "executor": res.executor,
        "samples": samples,
        "sims_per_s": t["sims_per_s"],
        "run_s": t["run_s"],
        "startup_s": t["executor_start_s"],
        "wall_s": wall,
        "failed": res.summary["counts"]["failed"],
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--samples", type=int, default=96)
    ap.add_argument("--baseline-samples", type=int, default=16)
    ap.add_argument("--workers", type=int, default=default_workers())
    ap.add_argument("--batch-size", type=int, default=None)
    ap.add_argument("--percent", type=float, default=10.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--duration", type=float, default=None,
                    help="override sim.duration (default: the scenario's 20 s)")
    ap.add_argument("--threads-layout", action="store_true",
                    help="also measure Dask with 1 worker x --workers CasADi threads")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)

    overrides = {}
    if args.duration is not None:
        overrides = {"sim.duration": str(args.duration), "sim.t_ss": str(args.duration / 4)}
    model = ScenarioModel.from_scenario("paper-sim2", overrides=overrides)
    sc = model.scenario
    t0 = time.perf_counter()
    model.evaluator_spec()  # compile (or load) once, outside every measurement
    compile_s = time.perf_counter() - t0

    out: dict = {
        "scenario": sc.name,
        "duration_s": sc.sim.duration,
        "steps": sc.sim.n_steps,
        "workers": args.workers,
        "compile_or_load_s": compile_s,
    }
    base_res, out["serial"] = _measure(model, SerialExecutor(), args.baseline_samples,
                                       args.seed, args.percent, args.batch_size)
    local_res, out["local"] = _measure(model, LocalExecutor(args.workers), args.samples,
                                       args.seed, args.percent, args.batch_size)
    dask_res, out["dask"] = _measure(model, DaskExecutor("local", workers=args.workers),
                                     args.samples, args.seed, args.percent, args.batch_size)
    same = (local_res.records == dask_res.records
            and local_res.records[: args.baseline_samples] == base_res.records)
    if args.threads_layout:
        tmodel = ScenarioModel(sc, threads=args.workers)
        thr_res, out["dask_threads"] = _measure(tmodel, DaskExecutor("local", workers=1),
                                                args.samples, args.seed, args.percent,
                                                args.batch_size)
        same = same and thr_res.records == local_res.records
    serial, local, dask = (out[k]["sims_per_s"] for k in ("serial", "local", "dask"))
    out["ratios"] = {
        "local_vs_serial": local / serial,
        "dask_vs_local": dask / local,
    }
    if args.threads_layout:
        out["ratios"]["dask_threads_vs_local"] = out["dask_threads"]["sims_per_s"] / local
    out["targets"] = {
        "local_sims_per_s >= 20": local >= LOCAL_TARGET,
        "dask_vs_local >= 0.9": dask / local >= DASK_RATIO_TARGET,
    }
    out["identical_results"] = same

    if args.json:
        print(json.dumps(out, indent=2))
    else:
        print(f"paper-sim2 closed loop: {sc.sim.duration:g} s, {sc.sim.n_steps} steps per "
              f"simulation; {args.workers} workers; simulator compiled/loaded in {compile_s:.2f} s")
        rows = [("serial (baseline)", "serial"), (f"local ({args.workers} processes)", "local"),
                (f"Dask LocalCluster ({args.workers} x 1 thread)", "dask")]
        if args.threads_layout:
            rows.append((f"Dask (1 worker x {args.workers} CasADi threads)", "dask_threads"))
        for label, key in rows:
            r = out[key]
            print(f"  {label:<42} {r['sims_per_s']:7.2f} sims/s  ({r['samples']} sims in "
                  f"{r['run_s']:.2f} s; start-up {r['startup_s']:.2f} s)")
        print(f"  local / serial = {out['ratios']['local_vs_serial']:.2f}x; "
              f"Dask / local = {out['ratios']['dask_vs_local']:.3f}")
        for name, ok in out["targets"].items():
            print(f"  target {name}: {'met' if ok else 'NOT met'}")
        print(f"  identical results on every executor: {same}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
