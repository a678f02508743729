"""Benchmark of ``fracctl tune``: the robust default against ``--nominal``, side by side.

Both runs tune paper-sim2 with their default budgets and the same seed, and both are certified
on the same fresh Monte-Carlo (200 samples of the scenario's +-10 % uncertainty, a seed the
searches never saw) through the machinery of ``fracctl robust``.  Reported per run: wall time
(optionally from an empty compile cache, ``--fresh-cache``, as on a first install), candidates
and simulations run (the robust run simulates every accepted candidate on its plant set),
the certified fractions diverged / chattering / saturated, q95 ITAE, and the ratios tuned/paper
(nominal ITAE and certified q95 ITAE); then the robust run against the nominal one (wall-time
ratio, simulation ratio).  Acceptance of the robust default: wall < 180 s, no diverged,
chattering or saturated certification plant, q95 ITAE <= 0.5 x the paper's gains'.

    python scripts/bench_tune.py [--json] [--seed S] [--budget N] [--certify N] [--fresh-cache]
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

TARGETS = {"wall_s": 180.0, "itae_q95_ratio": 0.5}


def _run(mode: str, args: argparse.Namespace, root: Path) -> dict:
    from fracctl.tuning.core import tune

    if args.fresh_cache:
        os.environ["FRACCTL_CACHE"] = str(root / f"cache-{mode}")
    out = root / mode
    t0 = time.perf_counter()
    res = tune("paper-sim2", budget=args.budget, seed=args.seed, out=out, progress=False,
               nominal=mode == "nominal", certify=args.certify, figures=False)
    wall = time.perf_counter() - t0
    cert = res.certification
    c = res.counts
    sims = c.get("plant_simulations", c["simulated"])
    return {
        "wall_s": wall,
        "budget": c["evaluated"],
        "rejected_before_simulation": c["rejected"],
        "simulations": sims,
        "certification_simulations": c.get("certification_simulations", 0),
        "params": res.params,
        "itae_ratio_nominal_plant": res.ratio,
        "certified": cert["certified"],
        "fractions": {d: cert[d]["fractions"] for d in ("paper", "tuned")},
        "itae_q95": {d: cert[d]["metrics"]["itae"]["q95"] for d in ("paper", "tuned")},
        "itae_q95_ratio": cert["ratios"]["itae_q95"],
        "binding": res.binding.get("name"),
        "warnings": res.warnings,
        "timings": res.timings,
    }


def main(argv: list[str] | None = None) -> int:
    from fracctl.execution import default_workers
    from fracctl.io import to_jsonable, write_json

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--budget", type=int, default=None, help="both runs (default: each one's)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--certify", type=int, default=200)
    ap.add_argument("--fresh-cache", action="store_true",
                    help="compile every binary inside each timed run (empty FRACCTL_CACHE)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    if args.certify < 1:
        ap.error("--certify must be >= 1 (the comparison is the certification)")

    root = Path(tempfile.mkdtemp(prefix="bench_tune_"))
    load = os.getloadavg()
    runs = {mode: _run(mode, args, root) for mode in ("robust", "nominal")}
    rob, nom = runs["robust"], runs["nominal"]
    fr = rob["fractions"]["tuned"]
    report = {
        "seed": args.seed, "cores": default_workers(), "fresh_cache": args.fresh_cache,
        "load_average_at_start": load, "load_average_at_end": os.getloadavg(),
        "runs": runs,
        "robust_over_nominal": {"wall_s": rob["wall_s"] / nom["wall_s"],
                                "simulations": rob["simulations"] / max(nom["simulations"], 1)},
        "targets": TARGETS,
        "met": {
            "wall_s": rob["wall_s"] < TARGETS["wall_s"],
            "no_diverged_chattering_saturated": all(fr[k] == 0 for k in
                                                    ("diverged", "chattering", "saturated")),
            "itae_q95_ratio": rob["itae_q95_ratio"] <= TARGETS["itae_q95_ratio"],
        },
    }
    if args.json:
        print(json.dumps(to_jsonable(report), indent=2))
    else:
        rows = [
            ("wall time [s]", "wall_s", ".1f"), ("candidates", "budget", "d"),
            ("rejected before simulation", "rejected_before_simulation", "d"),
            ("simulations in the search", "simulations", "d"),
            ("certification simulations", "certification_simulations", "d"),
            ("ITAE tuned/paper, nominal plant", "itae_ratio_nominal_plant", ".3g"),
            ("q95 ITAE tuned/paper, certified", "itae_q95_ratio", ".3g"),
        ]
        print(f"fracctl tune paper-sim2, seed {args.seed}, {report['cores']} cores, load "
              f"{load[0]:.1f} at start, {report['load_average_at_end'][0]:.1f} at end")
        print(f"{'':<36}{'robust':>12}{'--nominal':>12}")
        for label, key, spec in rows:
            print(f"{label:<36}{format(rob[key], spec):>12}{format(nom[key], spec):>12}")
        for k in ("diverged", "chattering", "saturated"):
            print(f"{'certified fraction ' + k + ' (tuned)':<36}"
                  f"{rob['fractions']['tuned'][k]:>12.3f}{nom['fractions']['tuned'][k]:>12.3f}")
        print(f"{'certified fraction chattering (paper)':<36}"
              f"{rob['fractions']['paper']['chattering']:>12.3f}"
              f"{nom['fractions']['paper']['chattering']:>12.3f}")
        print(f"{'binding constraint':<36}{rob['binding']!s:>12.12}{nom['binding']!s:>12.12}")
        r = report["robust_over_nominal"]
        print(f"robust / nominal: wall time {r['wall_s']:.2f}x, simulations "
              f"{r['simulations']:.2f}x")
        print("targets met (robust):", ", ".join(f"{k}={v}" for k, v in report["met"].items()))
    write_json(root / "bench_tune.json", report)
    shutil.rmtree(root, ignore_errors=True)
    return 0 if all(report["met"].values()) else 1


if __name__ == "__main__":
    sys.exit(main())
