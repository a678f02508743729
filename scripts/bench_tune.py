"""Benchmark of ``fracctl tune``: the robust default against ``--nominal``, side by side.

Both runs are the command itself (``fracctl tune [--nominal] --seed S --json``, each in its own
process, so imports, compilation and worker start-up are timed as a user meets them), tune
paper-sim2 with their default budgets and the same seed, and are certified on the same fresh
Monte-Carlo (200 samples of the scenario's +-10 % uncertainty, a seed the searches never saw)
through the machinery of ``fracctl robust``.  Each command runs under
``scripts/_stage_timer.py``, which times its stages (the gate's stability tests and design check,
the simulations of the plant set or the nominal plant, the certification, the figures): printed
per stage, per candidate and per plant, where the time goes.  Reported per run: wall time
(``--fresh-cache``: each run from its own empty compile cache, as on a first install) and its
search / certification parts, candidates, candidates rejected before simulation, simulations in the
search (the robust run simulates every accepted candidate on its plant set) and in the
certification, the certified fractions diverged / chattering / saturated of the tuned and the
paper gains, their q95 ITAE and the ratios tuned/paper (the search's own objective, and the
certified q95 ITAE); then the robust run against the nominal one.  Acceptance of the robust
default: wall < 180 s, no diverged, chattering or saturated certification plant, certified
q95 ITAE <= 0.5 x the paper gains'.

    python scripts/bench_tune.py [--json] [--seed S] [--budget N] [--certify N] [--fresh-cache]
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
TARGETS = {"wall_s": 180.0, "itae_q95_ratio": 0.5}


def _run(mode: str, args: argparse.Namespace, root: Path) -> dict:
    """One ``fracctl tune`` process; its tuning.json summarised."""
    out = root / mode
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH")]))
    if args.fresh_cache:
        env["FRACCTL_CACHE"] = str(root / f"cache-{mode}")
    stages = root / f"stages-{mode}.json"
    # the command under scripts/_stage_timer.py: wall time per stage (gate, simulation,
    # certification, figures), printed by _print_stages
    cmd = [sys.executable, str(Path(__file__).with_name("_stage_timer.py")), str(stages), "-m",
           "fracctl", "tune", "--seed", str(args.seed), "--out", str(out),
           "--certify", str(args.certify), "--no-progress", "--no-figures", "--json"]
    cmd += ["--nominal"] if mode == "nominal" else []
    cmd += ["--budget", str(args.budget)] if args.budget is not None else []
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} exited {proc.returncode}: {proc.stderr.strip()}")
    res = json.loads(proc.stdout)
    cert, c, t = res["certification"], res["counts"], res["timings"]
    return {
        "wall_s": wall,
        "search_s": t.get("search_s"),
        "certify_s": t.get("certify_s"),
        "budget": c["evaluated"],
        "rejected_before_simulation": c["rejected"],
        "simulations": c.get("plant_simulations", c["simulated"]),
        "certification_simulations": c.get("certification_simulations", 0),
        "params": res["params"],
        "objective_ratio": res["ratio"],
        "certified": cert["certified"],
        "fractions": {d: cert[d]["fractions"] for d in ("paper", "tuned")},
        "itae_q95": {d: cert[d]["metrics"]["itae"]["q95"] for d in ("paper", "tuned")},
        "itae_q95_ratio": cert["ratios"]["itae_q95"],
        "binding": (res.get("binding") or {}).get("name"),
        "warnings": res.get("warnings", []),
        "stages": json.loads(stages.read_text()) if stages.exists() else {},
    }


def _print_stages(report: dict) -> None:
    """Where the time goes: seconds per stage, per candidate and per plant simulation."""
    runs = report["runs"]
    print("where the time goes (wall s; per candidate: of the candidates evaluated; per plant: "
          "of the simulations):")
    print(f"{'stage':<40}{'robust':>12}{'--nominal':>12}")
    names = list(next(iter(runs.values()))["stages"])
    for name in names:
        cells = []
        for r in runs.values():
            st = r["stages"].get(name, {})
            cells.append(f"{st.get('s', 0.0):.2f} ({int(st.get('calls', 0))})")
        print(f"{name:<40}{cells[0]:>12}{cells[1]:>12}")
    for label, stage_keys, count in (
        ("gate per candidate [ms]", ("gate: stability tests", "gate: design check on the box"),
         "budget"),
        ("simulation per plant [ms]", ("simulation: plant set", "simulation: nominal"),
         "simulations"),
        ("certification per plant [ms]", ("certification",), "certification_simulations"),
    ):
        cells = []
        for r in runs.values():
            t = sum(r["stages"].get(k, {}).get("s", 0.0) for k in stage_keys)
            n = r[count] or 0
            cells.append(f"{1e3 * t / n:.2f}" if n else "-")
        print(f"{label:<40}{cells[0]:>12}{cells[1]:>12}")


def _print(report: dict) -> None:
    rob, nom = report["runs"]["robust"], report["runs"]["nominal"]
    load = report["load_average_at_start"]
    print(f"fracctl tune paper-sim2, seed {report['seed']}, {report['cores']} cores, "
          f"{'empty compile caches' if report['fresh_cache'] else 'warm compile cache'}, load "
          f"{load[0]:.1f} at start, {report['load_average_at_end'][0]:.1f} at end")
    rows = [
        ("wall time of the command [s]", lambda r: f"{r['wall_s']:.1f}"),
        ("  search [s]", lambda r: f"{r['search_s']:.1f}"),
        ("  certification [s]", lambda r: f"{r['certify_s']:.1f}"),
        ("candidates", lambda r: str(r["budget"])),
        ("rejected before simulation", lambda r: str(r["rejected_before_simulation"])),
        ("simulations in the search", lambda r: str(r["simulations"])),
        ("certification simulations", lambda r: str(r["certification_simulations"])),
        ("search objective tuned/paper (*)", lambda r: f"{r['objective_ratio']:.3g}"),
        ("certified q95 ITAE, paper gains", lambda r: f"{r['itae_q95']['paper']:.4g}"),
        ("certified q95 ITAE, tuned gains", lambda r: f"{r['itae_q95']['tuned']:.4g}"),
        ("certified q95 ITAE tuned/paper", lambda r: f"{r['itae_q95_ratio']:.3g}"),
    ]
    for k in ("diverged", "chattering", "saturated"):
        for d in ("paper", "tuned"):
            rows.append((f"certified fraction {k} ({d})",
                         lambda r, k=k, d=d: f"{r['fractions'][d][k]:.3f}"))
    print(f"{'':<40}{'robust':>12}{'--nominal':>12}")
    for label, cell in rows:
        print(f"{label:<40}{cell(rob):>12}{cell(nom):>12}")
    print("(*) robust: q95 ITAE over each candidate's plant set; --nominal: ITAE on the "
          "nominal plant")
    for name, r in (("robust", rob), ("--nominal", nom)):
        p = ", ".join(f"{k} {v:.4g}" for k, v in r["params"].items())
        print(f"{name}: {p}; binding: {r['binding']}")
        for w in r["warnings"]:
            print(f"  WARNING {w}")
    ratio = report["robust_over_nominal"]
    print(f"robust / nominal: wall time {ratio['wall_s']:.2f}x, simulations "
          f"{ratio['simulations']:.2f}x")
    _print_stages(report)
    print("targets met (robust):", ", ".join(f"{k}={v}" for k, v in report["met"].items()))


def main(argv: list[str] | None = None) -> int:
    sys.path.insert(0, str(ROOT))
    from fracctl._support.io import to_jsonable
    from fracctl.execution import default_workers

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--budget", type=int, default=None, help="both runs (default: each one's)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--certify", type=int, default=200)
    ap.add_argument("--fresh-cache", action="store_true",
                    help="each run from its own empty compile cache (FRACCTL_CACHE)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    if args.certify < 1:
        ap.error("--certify must be >= 1 (the comparison is the certification)")

    root = Path(tempfile.mkdtemp(prefix="bench_tune_"))
    load = os.getloadavg()
    try:
        runs = {mode: _run(mode, args, root) for mode in ("robust", "nominal")}
    finally:
        shutil.rmtree(root, ignore_errors=True)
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
        _print(report)
    return 0 if all(report["met"].values()) else 1


if __name__ == "__main__":
    sys.exit(main())
