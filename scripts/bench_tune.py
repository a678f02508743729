"""Benchmark of ``fracctl tune`` (issue 5): the default run, its acceptance targets, and the
batched evaluator against a one-by-one baseline measured in the same run.

1. ``fracctl.tune("paper-sim2")`` with the default budget, seed and delta, into ``--out``
   (optionally with an empty compile cache, ``--fresh-cache``, so that every gamma's binary is
   compiled inside the timed run as on a first install).  Wall time includes the evaluation of
   the paper's gains and the two full simulations for the figures.
2. The acceptance targets: wall time < 300 s, tuned ITAE <= 0.5 x the paper's ITAE measured in
   the same run, every constraint met, both stability margins >= delta, and
   ``simulate(DIR/tuned.toml)`` reproducing the reported metrics bit for bit.
3. Throughput: the first ``--sample`` simulated candidates of the history evaluated again, once
   one by one with ``simulate(scenario, signals=False)`` (the baseline) and once as one batch of
   the tuner's :class:`~fracctl.tuning.evaluate.BatchEvaluator` (threads = cores); ratio =
   baseline time / batched time.

    python scripts/bench_tune.py [--json] [--budget N] [--seed S] [--out DIR] [--fresh-cache]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

try:
    import fracctl  # noqa: F401
except ImportError:  # run from a checkout without installing
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

TARGETS = {"wall_s": 300.0, "itae_ratio": 0.5}


def main(argv: list[str] | None = None) -> int:
    from fracctl.io import read_jsonl, to_jsonable, write_json
    from fracctl.tuning.core import DEFAULT_BUDGET, DEFAULT_DELTA

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--budget", type=int, default=DEFAULT_BUDGET)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=None, help="tuning directory (default: a temporary one)")
    ap.add_argument("--fresh-cache", action="store_true",
                    help="compile every binary inside the timed run (empty FRACCTL_CACHE)")
    ap.add_argument("--sample", type=int, default=32, help="candidates for the throughput test")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)

    tmp = Path(tempfile.mkdtemp(prefix="bench_tune_"))
    if args.fresh_cache:
        os.environ["FRACCTL_CACHE"] = str(tmp / "cache")
    out = Path(args.out) if args.out else tmp / "tune"
    if out.exists():
        shutil.rmtree(out)

    from fracctl.execution import default_workers as available_cores
    from fracctl.plants.fjedr_params import with_values as apply_params
    from fracctl.scenario import load_scenario
    from fracctl.simulation import simulate
    from fracctl.tuning.core import tune
    from fracctl.tuning.evaluate import BatchEvaluator

    t0 = time.perf_counter()
    res = tune("paper-sim2", budget=args.budget, seed=args.seed, out=out, progress=False)
    wall = time.perf_counter() - t0

    tuned, paper = res.comparison["tuned"], res.comparison["paper"]
    again = simulate(load_scenario(out / "tuned.toml"))
    reproduced = all(again.metrics[k] == v for k, v in tuned["metrics"].items()
                     if isinstance(v, float))

    # throughput: the same candidates one by one (baseline) and as one batch
    scen = load_scenario("paper-sim2")
    recs = [r for r in read_jsonl(out / "history.jsonl")[1:] if r.get("metrics") is not None]
    sample = [r["params"] for r in recs[: args.sample]]
    scenarios = [apply_params(scen, p) for p in sample]
    ev = BatchEvaluator(scen)
    ev(sample)  # every binary loaded (compiled by the run above)
    for sc in scenarios:
        simulate(sc, signals=False, on_divergence="return")
    t1 = time.perf_counter()
    for sc in scenarios:
        simulate(sc, signals=False, on_divergence="return")
    t_serial = time.perf_counter() - t1
    t2 = time.perf_counter()
    ev(sample)
    t_batch = time.perf_counter() - t2

    # the two margins of the issue (paper's eq (33), true loop) >= delta, and every test's
    # margin >= its own threshold (full loop: s-plane, delta_full)
    margins_ok = (all(tuned["margins"][k] >= DEFAULT_DELTA for k in ("paper", "true"))
                  and all(tuned["margins"][k] >= tuned["thresholds"][k] for k in tuned["margins"])
                  and bool(tuned["stable_with_margin"]))
    report = {
        "budget": args.budget,
        "seed": args.seed,
        "cores": available_cores(),
        "fresh_cache": args.fresh_cache,
        "wall_s": wall,
        "timings": res.timings,
        "counts": res.counts,
        "paper": {"gains": paper["gains"], "itae": paper["metrics"]["itae"],
                  "margins": paper["margins"], "feasible": paper["feasible"]},
        "tuned": {"gains": tuned["gains"], "itae": tuned["metrics"]["itae"],
                  "margins": tuned["margins"], "feasible": tuned["feasible"],
                  "ts_error_max_ss_m": tuned["metrics"]["ts_error_max_ss_m"],
                  "u_peak_ss_V": tuned["metrics"]["u_peak_ss_V"],
                  "saturated_fraction_ss": tuned["metrics"]["saturated_fraction_ss"],
                  "chatter": tuned["metrics"]["chatter"]},
        "itae_ratio": res.ratio,
        "reproduced_exactly": reproduced,
        "throughput": {"candidates": len(sample), "serial_s": t_serial, "batched_s": t_batch,
                       "ratio_serial_over_batched": t_serial / t_batch if t_batch else None},
        "targets": TARGETS,
        "met": {
            "wall_s": wall < TARGETS["wall_s"],
            "itae_ratio": res.ratio <= TARGETS["itae_ratio"],
            "feasible": bool(tuned["feasible"]),
            "margins_ge_delta": margins_ok,
            "reproduced_exactly": reproduced,
        },
    }
    if args.json:
        print(json.dumps(to_jsonable(report), indent=2))
    else:
        print(res.table())
        print()
        print(f"wall time {wall:.1f} s (target < {TARGETS['wall_s']:.0f} s) on "
              f"{report['cores']} cores; {res.counts['evaluated']} candidates, "
              f"{res.counts['rejected']} rejected before simulation")
        print(f"ITAE tuned / paper = {res.ratio:.4f} (target <= {TARGETS['itae_ratio']})")
        print(f"simulate(tuned.toml) reproduces the metrics exactly: {reproduced}")
        tp = report["throughput"]
        print(f"{tp['candidates']} candidates: one by one {tp['serial_s']:.2f} s, batched "
              f"{tp['batched_s']:.2f} s, ratio {tp['ratio_serial_over_batched']:.2f}")
        print("targets met:", ", ".join(f"{k}={v}" for k, v in report["met"].items()))
    write_json(tmp / "bench_tune.json", report)
    if not args.out:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0 if all(report["met"].values()) else 1


if __name__ == "__main__":
    sys.exit(main())
