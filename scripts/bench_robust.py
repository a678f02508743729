"""Benchmark of ``fracctl robust`` (issue 6): Monte-Carlo throughput of the paper-sim2 closed loop.

Measured in one run, on the same sampled plants (paper-sim2, 20 s at h = 2e-4: 1e5 steps each):

* baseline: the serial executor (one process, one simulation at a time);
* the local executor: ``--workers`` processes (default: the usable cores);
* Dask: a LocalCluster of the same size (``--workers`` single-threaded worker processes);
* optionally (``--threads-layout``) Dask with one worker running CasADi's GIL-free
  ``map(B, "thread", workers)`` inside each task.

Throughput is simulations per second of the study's run phase (workers already started and the
simulator loaded; start-up is reported separately), best of ``--repeat`` alternating runs.
Targets: local >= 20 sims/s; Dask >= 90 % of local.  The records of the executors are
compared: the same seed must give the same results.

Usage::

    python scripts/bench_robust.py [--samples 96] [--baseline-samples 16] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

# one BLAS/OpenMP thread per process for every executor (the local pool and Dask's nanny set
# the same in their workers), so that the serial baseline is measured the same way
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from fracctl.execution import default_workers  # noqa: E402
from fracctl.robustness import (  # noqa: E402
    DaskExecutor,
    LocalExecutor,
    SerialExecutor,
    robust,
)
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
    ap.add_argument("--repeat", type=int, default=2,
                    help="measurements per executor, alternating (best is reported)")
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
    runs: dict[str, list] = {"local": [], "dask": [], "dask_threads": []}
    makers = {
        "local": (model, lambda: LocalExecutor(args.workers)),
        "dask": (model, lambda: DaskExecutor("local", workers=args.workers)),
    }
    if args.threads_layout:
        makers["dask_threads"] = (ScenarioModel(sc, threads=args.workers),
                                  lambda: DaskExecutor("local", workers=1))
    # alternate the executors, best of --repeat (the machine is shared and noisy)
    for _ in range(args.repeat):
        for key, (mdl, make) in makers.items():
            runs[key].append(_measure(mdl, make(), args.samples, args.seed, args.percent,
                                      args.batch_size))
    same = base_res.records == runs["local"][0][0].records[: args.baseline_samples]
    for key in makers:
        same = same and all(r.records == runs["local"][0][0].records for r, _ in runs[key])
        best = max(runs[key], key=lambda rm: rm[1]["sims_per_s"])[1]
        best["all_sims_per_s"] = [m["sims_per_s"] for _, m in runs[key]]
        out[key] = best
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
            allv = ", ".join(f"{x:.2f}" for x in r.get("all_sims_per_s", []))
            print(f"  {label:<42} {r['sims_per_s']:7.2f} sims/s  ({r['samples']} sims in "
                  f"{r['run_s']:.2f} s; start-up {r['startup_s']:.2f} s) {allv}")
        print(f"  local / serial = {out['ratios']['local_vs_serial']:.2f}x; "
              f"Dask / local = {out['ratios']['dask_vs_local']:.3f}")
        for name, ok in out["targets"].items():
            print(f"  target {name}: {'met' if ok else 'NOT met'}")
        print(f"  identical results on every executor: {same}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
