"""Benchmark FO-PID tuning (``fracctl tune --plant``) on FOMCON's own problem, against main.

FOMCON's ``fpid_optimize`` problem: bounds kp, ki, kd in (0, 1000], lambda, mu in [0.01, 2];
ITAE of the unit step on [0, T]; only closed-loop stability required. As fracctl options
(gains log-scaled from 1e-3, a log scale needs a positive bound)::

    fracctl tune --plant "1/(14994s^1.31+6009.5s^0.97+1.69)" --horizon 300 --delta-s 0 \\
        --space "kp=0.001:1000,ki=0.001:1000,lambda=0.01:2,kd=0.001:1000,mu=0.01:2"

(``--delta-s 0``: stability only, no angle margin; the objective is ITAE by default; G2 uses
``--horizon 10``, G3 ``--horizon 100``, 1/(s+1)^3 ``--horizon 20``). Each plant is tuned with
the default budget for seeds 0-3 by this checkout and by the baseline (``--base``, default
:data:`BASE`, main before the multi-start search; ``--base-seeds`` limits its seeds) in the
same run, one after the other; FOMCON's published figures
(:data:`FOMCON`, ITAE and its wall time) are the target: ITAE no worse, time < 1/10 of
FOMCON's (< 20 s).

Second part: the default margins, ``fracctl tune --plant G2 --constraint "pm>=45"``: every
constraint met, ITAE no worse than 0.0221 (main before the multi-start search).

Usage: ``python scripts/bench_fopid.py [--json] [--seeds 0,1,2,3] [--only G1,G3] [--base REV]
[--base-seeds 0] [--no-baseline] [--workers N]``. Exit 1 when a target is missed.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout

from _baseline import checkout, load_average, run_code  # noqa: E402

#: name, plant, horizon T [s], FOMCON's ITAE, FOMCON's wall time [s] (fpid_optimize)
FOMCON = [
    ("G1", "1/(14994s^1.31 + 6009.5s^0.97 + 1.69)", 300.0, 85.05, 206.0),
    ("G2", "1/(0.8s^2.2 + 0.5s^0.9 + 1)", 10.0, 0.00758, 311.0),
    ("G3", "(-2s^0.63 + 4)/(2s^3.501 + 3.8s^2.42 + 2.6s^1.798 + 2.5s^1.31 + 1.5)", 100.0,
     3.767, 311.0),
    ("integer", "1/(s + 1)^3", 20.0, 0.01269, 206.0),
]
#: FOMCON's bounds as a fracctl space (gains log-scaled: lo > 0)
SPACE = {"kp": (1e-3, 1e3), "ki": (1e-3, 1e3), "lambda": (0.01, 2.0), "kd": (1e-3, 1e3),
         "mu": (0.01, 2.0)}
#: the baseline: main before the multi-start search (CMA-ES from one start, budget 200)
BASE = "ee75469"
#: the default-margins case and main's ITAE there before the multi-start search
G2_PM45_MAIN_ITAE = 0.0221
#: what the tuned ITAE must not exceed, and the time limit [s]
TIME_LIMIT = 20.0

#: one run in a fresh interpreter (this checkout or the baseline tree first on the path)
_CODE = """
import json, time
import fracctl
from fracctl.commands.tune_plant import PLANT_BUDGET
try:
    from fracctl.lti import LTIPlant
except ImportError:  # a baseline before the package layout
    from fracctl.plants.lti import LTIPlant
from fracctl.tuning import Constraint, Objective
case = json.loads({case!r})
plant = LTIPlant(case["tf"], "fopid", horizon=case["T"], name=case["name"],
                 **({{"margin": 0.0}} if case["fomcon"] else {{}}))
kw = {{"space": {{k: tuple(v) for k, v in case["space"].items()}}}} if case["fomcon"] else \\
    {{"objective": Objective("itae", (Constraint("pm", ">=", 45.0),
                                      Constraint("diverged", "==", False)))}}
t0 = time.perf_counter()
try:  # tune()'s grouped settings (fracctl 0.2)
    from fracctl.tuning import Certification, Search
    settings = {{"search": Search(budget=PLANT_BUDGET, seed=case["seed"], progress=False,
                                  figures=False, workers=case["workers"]),
                 "certification": Certification(samples=0)}}
except ImportError:  # the baseline tree: flat keywords
    settings = {{"budget": PLANT_BUDGET, "seed": case["seed"], "progress": False, "certify": 0,
                 "figures": False, "workers": case["workers"]}}
res = fracctl.tune(plant, **settings, **kw)
wall = time.perf_counter() - t0
row = res.comparison["tuned"]
print(json.dumps({{"itae": row["metrics"]["itae"], "pm": row["metrics"]["pm"],
                  "feasible": row["feasible"], "params": res.params, "wall_s": wall,
                  "evaluated": res.counts["evaluated"]}}))
"""


def _run(tree: Path, case: dict) -> dict:
    try:
        return run_code(tree, _CODE.format(case=json.dumps(case)), timeout=1800)
    except RuntimeError as exc:  # an infeasible run of the baseline, say
        return {"error": str(exc).strip().splitlines()[-1]}


def _cases(args: argparse.Namespace) -> list[dict]:
    seeds = [int(s) for s in args.seeds.split(",")]
    only = None if args.only is None else set(args.only.split(","))
    out = []
    for name, tf, horizon, itae, secs in FOMCON:
        if only and name not in only:
            continue
        for seed in seeds:
            out.append({"name": name, "tf": tf, "T": horizon, "seed": seed, "fomcon": True,
                        "space": SPACE, "workers": args.workers, "target_itae": itae,
                        "fomcon_s": secs})
    if not only or "G2-pm45" in only:
        out.append({"name": "G2-pm45", "tf": FOMCON[1][1], "T": 20.0, "seed": 0,
                    "fomcon": False, "space": {}, "workers": args.workers,
                    "target_itae": G2_PM45_MAIN_ITAE, "fomcon_s": None})
    return out


def _met(row: dict, case: dict) -> bool:
    if "error" in row:
        return False
    ok = row["itae"] <= case["target_itae"] and row["feasible"]
    return ok and (not case["fomcon"] or row["wall_s"] < TIME_LIMIT)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print the results as JSON")
    parser.add_argument("--seeds", default="0,1,2,3", help="comma-separated seeds")
    parser.add_argument("--only", default=None,
                        help="comma-separated names (G1, G2, G3, integer, G2-pm45)")
    parser.add_argument("--base", default=BASE,
                        help=f"baseline revision (default {BASE}: main before the multi-start "
                             "search)")
    parser.add_argument("--base-seeds", default=None,
                        help="seeds the baseline runs (default: those of --seeds)")
    parser.add_argument("--no-baseline", action="store_true", help="skip the baseline")
    parser.add_argument("--workers", type=int, default=1, help="worker processes")
    args = parser.parse_args(argv)
    here = Path(__file__).resolve().parents[1]
    base = None if args.no_baseline else checkout(args.base)
    rows = []
    load0 = load_average()
    base_seeds = None if args.base_seeds is None else \
        {int(x) for x in args.base_seeds.split(",")}
    for case in _cases(args):
        new = _run(here, case)
        old = _run(base, case) if base is not None and (
            base_seeds is None or case["seed"] in base_seeds) else None
        rows.append({"case": case, "new": new, "base": old, "met": _met(new, case)})
    code = 0 if all(r["met"] for r in rows) else 1
    if args.json:
        print(json.dumps({"rows": rows, "load_average": [load0, load_average()]}, indent=2,
                         default=str))
        return code
    _print(rows, args.base if base is not None else None, load0)
    return code


def _fmt(row: dict | None, key: str, spec: str) -> str:
    if row is None:
        return "-"
    if "error" in row:
        return "error"
    return format(row[key], spec)


def _print(rows: list[dict], base: str | None, load0: list[float]) -> None:
    print(f"FO-PID on FOMCON's problem (ITAE, stability only, FOMCON's bounds), default "
          f"budget; load average {load0} -> {load_average()}")
    print(f"{'plant':<9} {'seed':>4} {'FOMCON':>9} {'this':>10} {base or 'base':>10} "
          f"{'this s':>7} {base or 'base':>6} s {'FOMCON s':>8}  met  params")
    for r in rows:
        c, new, old = r["case"], r["new"], r["base"]
        params = ", ".join(f"{k}={v:.4g}" for k, v in new.get("params", {}).items())
        print(f"{c['name']:<9} {c['seed']:>4} {c['target_itae']:>9.4g} "
              f"{_fmt(new, 'itae', '10.4g'):>10} {_fmt(old, 'itae', '10.4g'):>10} "
              f"{_fmt(new, 'wall_s', '7.1f'):>7} {_fmt(old, 'wall_s', '8.1f'):>8} "
              f"{c['fomcon_s'] or '-':>8}  {'yes' if r['met'] else 'NO':>3}  {params}")
    print(f"met: ITAE <= FOMCON's (G2-pm45: <= {G2_PM45_MAIN_ITAE}, pm >= 45 deg) and, on "
          f"FOMCON's problem, wall < {TIME_LIMIT:g} s (1/10 of FOMCON's time)")


if __name__ == "__main__":
    raise SystemExit(main())
