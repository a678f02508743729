"""Benchmark of ``fracctl tune``: this tree's robust default against a baseline commit (main).

Each run is the command itself (``fracctl tune --seed S --json``, in its own process, so
imports, compilation and worker start-up are timed as a user meets them) on paper-sim2 with
the default budget, certified on 200 fresh plants of the scenario's uncertainty (a seed the
search never saw) through ``fracctl robust``.  The baseline is the same command on the tree of
``--baseline`` (default ``main``, exported with ``git archive`` into a temporary directory; once
this work is on main, give the commit before it, e.g. ``--baseline ee75469``, the tuner before
issue 22), in the same run, on the same seeds: the ratios printed are measured under the same
load.
``--percent 20`` runs both at +-20 % (``--set uncertainty.percent=20``).  ``--nominal`` adds
``fracctl tune --nominal`` of this tree for comparison.

Reported per seed and tree: wall time (``--fresh-cache``: each run from its own empty compile
cache, as on a first install), its search part and the wall time of its stages (the gate, the
plant-set simulations, the certification: ``scripts/_stage_timer.py``), candidates and
rejections, the certified fractions diverged / chattering / saturated, the q95 ITAE of the
tuned and the paper gains on the same plants and their ratio, the robustness radius of both
designs (``tuning.json["certification"]["radius_percent"]``, this tree only) and the binding
constraint; then the spread of the certified q95 over the seeds.  Targets of the robust
default (issue 22): no diverged, chattering or saturated certification plant on every seed;
certified q95 ITAE <= 0.015 x the paper gains' (<= 0.1 x at +-20 %) on every seed; the seeds
within 1.3 x of each other; wall < 120 s per run on 2 cores from an empty compile cache.

    python scripts/bench_tune.py [--seeds 0,1,2,3] [--percent P] [--baseline REF] [--budget N]
        [--certify N] [--fresh-cache] [--nominal] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TARGETS = {"wall_s": 120.0, "itae_q95_ratio": 0.015, "itae_q95_ratio_20": 0.1,
           "seed_spread": 1.3}


def _export(ref: str, root: Path) -> Path:
    """The tree of ``ref`` in ``root/baseline`` (``git archive``)."""
    dest = root / "baseline"
    dest.mkdir()
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", ref], capture_output=True,
                             check=True).stdout
    subprocess.run(["tar", "-x", "-C", str(dest)], input=archive, check=True)
    return dest


def _run(tree: Path, label: str, seed: int, args: argparse.Namespace, root: Path,
         nominal: bool = False) -> dict:
    """One ``fracctl tune`` process of ``tree``; its tuning.json summarised."""
    out = root / f"{label}-{seed}"
    env = dict(os.environ)
    env["PYTHONPATH"] = str(tree)
    if args.fresh_cache:
        env["FRACCTL_CACHE"] = str(root / f"cache-{label}-{seed}")
    stages = root / f"stages-{label}-{seed}.json"
    # under scripts/_stage_timer.py: wall time per stage (gate, simulation, certification)
    cmd = [sys.executable, str(Path(__file__).with_name("_stage_timer.py")), str(stages), "-m",
           "fracctl", "tune", "--seed", str(seed), "--out", str(out),
           "--certify", str(args.certify), "--no-progress", "--no-figures", "--json"]
    cmd += ["--nominal"] if nominal else []
    cmd += ["--budget", str(args.budget)] if args.budget is not None else []
    cmd += ["--set", f"uncertainty.percent={args.percent:g}"] if args.percent else []
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, cwd=str(root))
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        return {"wall_s": wall, "error": proc.stderr.strip().splitlines()[-1:]}
    res = json.loads(proc.stdout)
    cert, c, t = res["certification"], res["counts"], res["timings"]
    return {
        "wall_s": wall, "search_s": t.get("search_s"), "certify_s": t.get("certify_s"),
        "candidates": c["evaluated"], "rejected": c["rejected"],
        "simulations": c.get("plant_simulations", c["simulated"]),
        "params": res["params"], "certified": cert["certified"],
        "fractions": {d: cert[d]["fractions"] for d in ("paper", "tuned")},
        "itae_q95": {d: cert[d]["metrics"]["itae"]["q95"] for d in ("paper", "tuned")},
        "itae_q95_ratio": cert["ratios"]["itae_q95"],
        "radius_percent": cert.get("radius_percent"),
        "binding": (res.get("binding") or {}).get("name"),
        "stages": json.loads(stages.read_text()) if stages.exists() else {},
    }


#: table columns summing stages of scripts/_stage_timer.py [wall s]
_STAGE_COLUMNS = {"gate_s": ("gate: stability tests", "gate: design check on the box"),
                  "sims_s": ("simulation: plant set", "simulation: nominal"),
                  "cert_s": ("certification",)}


def _cell(r: dict, key: str) -> str:
    if "error" in r:
        return "error"
    if key == "failures":
        f = r["fractions"]["tuned"]
        return "/".join(f"{f[k]:.3f}" for k in ("chattering", "saturated", "diverged"))
    if key in _STAGE_COLUMNS:
        return f"{sum(r['stages'].get(k, {}).get('s', 0.0) for k in _STAGE_COLUMNS[key]):.1f}"
    if key == "radius":
        rad = r.get("radius_percent") or {}
        return f"{rad['tuned']:.3g}/{rad['paper']:.3g}" if rad else "-"
    val = r[key]
    return f"{val:.4g}" if isinstance(val, float) else str(val)


def _print(report: dict) -> None:
    load = report["load_average"]
    print(f"fracctl tune paper-sim2 (+-{report['percent'] or 'table'} %), seeds "
          f"{report['seeds']}, {report['cores']} cores, "
          f"{'empty compile caches' if report['fresh_cache'] else 'warm compile cache'}, load "
          f"{load[0]:.1f} at start, {report['load_average_end'][0]:.1f} at end; baseline "
          f"{report['baseline']}")
    keys = [("wall_s", "wall [s]"), ("search_s", "search [s]"), ("gate_s", "gate [s]"),
            ("sims_s", "plant-set sims [s]"), ("cert_s", "certification [s]"),
            ("candidates", "candidates"),
            ("rejected", "rejected"), ("simulations", "simulations"),
            ("failures", "tuned chatter/sat/div"), ("itae_q95_ratio", "q95 tuned/paper"),
            ("radius", "radius tuned/paper [%]")]
    runs = report["runs"]
    head = f"{'seed':<6}{'tree':<10}" + "".join(f"{lab:>24}" for _, lab in keys)
    print(head)
    for seed in report["seeds"]:
        for tree in runs:
            r = runs[tree][str(seed)]
            print(f"{seed:<6}{tree:<10}" + "".join(f"{_cell(r, k):>24}" for k, _ in keys))
    for tree, by_seed in runs.items():
        for seed, r in by_seed.items():
            if "error" not in r:
                p = ", ".join(f"{k} {v:.4g}" for k, v in r["params"].items())
                print(f"{tree} seed {seed}: {p}; binding: {r['binding']}")
    for tree, s in report["spread"].items():
        print(f"{tree}: certified q95 over the seeds max/min = {s:.3g}")
    print("targets met (this tree):", ", ".join(f"{k}={v}" for k, v in report["met"].items()))


def _spread(by_seed: dict) -> float:
    vals = [r["itae_q95"]["tuned"] for r in by_seed.values() if "error" not in r]
    return max(vals) / min(vals) if len(vals) > 1 else 1.0


def main(argv: list[str] | None = None) -> int:
    sys.path.insert(0, str(ROOT))
    from fracctl._support.io import to_jsonable
    from fracctl.execution import default_workers

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", default="0,1,2,3")
    ap.add_argument("--percent", type=float, default=None)
    ap.add_argument("--baseline", default="main", help="git ref of the baseline (or 'none')")
    ap.add_argument("--budget", type=int, default=None, help="every run (default: defaults)")
    ap.add_argument("--certify", type=int, default=200)
    ap.add_argument("--fresh-cache", action="store_true")
    ap.add_argument("--nominal", action="store_true", help="also run --nominal (this tree)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    seeds = [int(s) for s in args.seeds.split(",") if s.strip()]
    if args.certify < 1:
        ap.error("--certify must be >= 1 (the comparison is the certification)")
    root = Path(tempfile.mkdtemp(prefix="bench_tune_"))
    load = os.getloadavg()
    trees = {"this": ROOT}
    runs: dict[str, dict] = {}
    try:
        if args.baseline != "none":
            trees[args.baseline] = _export(args.baseline, root)
        for seed in seeds:  # interleaved: both trees see the same load
            for label, tree in trees.items():
                runs.setdefault(label, {})[str(seed)] = _run(tree, label, seed, args, root)
            if args.nominal:
                runs.setdefault("nominal", {})[str(seed)] = _run(ROOT, "nominal", seed, args,
                                                                 root, nominal=True)
    finally:
        shutil.rmtree(root, ignore_errors=True)
    mine = [r for r in runs["this"].values()]
    ok = [r for r in mine if "error" not in r]
    limit = TARGETS["itae_q95_ratio_20"] if args.percent else TARGETS["itae_q95_ratio"]
    report = {
        "seeds": seeds, "percent": args.percent, "baseline": args.baseline,
        "cores": default_workers(), "fresh_cache": args.fresh_cache,
        "load_average": load, "load_average_end": os.getloadavg(), "runs": runs,
        "spread": {t: _spread(r) for t, r in runs.items()}, "targets": TARGETS,
        "met": {
            "all_ran": len(ok) == len(mine),
            "no_failing_plant": all(r["certified"] for r in ok),
            "itae_q95_ratio": all(r["itae_q95_ratio"] <= limit for r in ok),
            "seed_spread": _spread(runs["this"]) <= TARGETS["seed_spread"],
            "wall_s": all(r["wall_s"] < TARGETS["wall_s"] for r in ok),
        },
    }
    if args.json:
        print(json.dumps(to_jsonable(report), indent=2))
    else:
        _print(report)
    return 0 if all(report["met"].values()) else 1


if __name__ == "__main__":
    sys.exit(main())
