"""Benchmark FO-PID tuning of FO transfer functions (``fracctl.tune(plant=...)``).

FOMCON's test plants G1 = 1/(14994 s^1.31 + 6009.5 s^0.97 + 1.69), G2 = 1/(0.8 s^2.2 + 0.5 s^0.9
+ 1), G3 = (-2 s^0.63 + 4)/(2 s^3.501 + 3.8 s^2.42 + 2.6 s^1.798 + 2.5 s^1.31 + 1.5), an
integer-order plant 1/(s + 1)^3 and a delayed one exp(-0.5 s)/(2 s + 1); each tuned for ITAE
with phase margin >= 45 deg (fopid form, seed 0). Per row: tuned parameters, ITAE and overshoot
of the exact closed-loop step response, phase and gain margins, wall time. Reference row:
Podlubny's published controller for G2, C(s) = 20.5 + 3.7343 s^1.15, scored on the same horizon
by the same code. Ratios: tuned ITAE / Podlubny's ITAE (G2), and each wall time against one
evaluation (gate + metrics) of Podlubny's controller measured in the same run. Target: G2 under
20 s on 2 cores, ITAE no worse than Podlubny's, every constraint met.

Usage: ``python scripts/bench_fopid.py [--json] [--budget N] [--workers N] [--only NAME]``
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout

import fracctl  # noqa: E402
from fracctl.lti._plant import LTIPlant  # noqa: E402
from fracctl.problem._objective import Constraint, Objective  # noqa: E402

#: name, plant, horizon [s], gain bounds (log), budget
PLANTS = [
    ("G1", "1/(14994s^1.31 + 6009.5s^0.97 + 1.69)", 1000.0, (0.1, 1e4), 200),
    ("G2", "1/(0.8s^2.2 + 0.5s^0.9 + 1)", 20.0, (0.01, 100.0), 200),
    ("G3", "(-2s^0.63 + 4)/(2s^3.501 + 3.8s^2.42 + 2.6s^1.798 + 2.5s^1.31 + 1.5)", 40.0,
     (0.01, 100.0), 200),
    ("integer", "1/(s + 1)^3", 30.0, (0.01, 100.0), 200),
    ("delay", "exp(-0.5s)/(2s + 1)", 30.0, (0.01, 100.0), 100),
]
PODLUBNY = {"kp": 20.5, "kd": 3.7343, "mu": 1.15}


def _space(plant: LTIPlant, bounds: tuple[float, float]) -> dict:
    out = {}
    for name, p in plant.search_parameters().items():
        out[name] = {"lo": bounds[0], "hi": bounds[1]} if p.scale == "log" else \
            {"lo": p.lo, "hi": p.hi}
    return out


#: what every tuned controller must meet (and the ``met`` column reports)
OBJECTIVE = Objective("itae", (Constraint("pm", ">=", 45.0), Constraint("diverged", "==", False)))


def _row(name: str, plant: LTIPlant, params: dict, wall: float, budget: int,
         warnings: list | None = None) -> dict:
    m = plant.with_parameters(params).metrics()
    return {"plant": name, "transfer_function": str(plant.G), "params": params,
            "itae": m["itae"], "overshoot_pct": m["overshoot"], "pm_deg": m["pm"],
            "gm_db": m["gm"], "ss_error": m["ss_error"], "horizon_s": plant.horizon,
            "budget": budget, "wall_s": wall,
            "constraints_met": not any(v > 0 for v in OBJECTIVE.violations(m).values()),
            "bound_warnings": list(warnings or [])}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print the results as JSON")
    parser.add_argument("--budget", type=int, default=None, help="candidates per plant")
    parser.add_argument("--workers", type=int, default=None, help="worker processes")
    parser.add_argument("--only", default=None, help="comma-separated plant names")
    args = parser.parse_args(argv)
    obj = OBJECTIVE
    g2 = LTIPlant(PLANTS[1][1], "pd-mu", horizon=PLANTS[1][2])
    ref = _row("G2 Podlubny C = 20.5 + 3.7343 s^1.15", g2, PODLUBNY, 0.0, 0)  # warm-up
    times = []
    for _ in range(5):
        t0 = time.perf_counter()
        g2.gates()(PODLUBNY)
        g2.with_parameters(PODLUBNY).metrics()
        times.append(time.perf_counter() - t0)
    one_eval = sorted(times)[2]
    rows = [ref]  # Podlubny's controller: the reference, not judged by the constraints
    only = None if args.only is None else set(args.only.split(","))
    for name, tf, horizon, bounds, budget in PLANTS:
        if only and name not in only:
            continue
        plant = LTIPlant(tf, "fopid", horizon=horizon, name=name)
        budget = args.budget or budget
        t0 = time.perf_counter()
        res = fracctl.tune(plant=plant, space=_space(plant, bounds), objective=obj,
                           budget=budget, progress=False, workers=args.workers)
        wall = time.perf_counter() - t0
        rows.append(_row(name, plant, res.params, wall, budget, res.warnings))
    for r in rows:
        r["wall_ratio_to_one_evaluation"] = r["wall_s"] / one_eval
    g2row = next((r for r in rows if r["plant"] == "G2"), None)
    itae_ratio = g2row["itae"] / ref["itae"] if g2row else math.nan
    code = 0 if all(r["constraints_met"] for r in rows[1:]) else 1
    if args.json:
        print(json.dumps({"rows": rows, "g2_itae_ratio_to_podlubny": itae_ratio,
                          "one_evaluation_s": one_eval}, indent=2, default=str))
        return code
    print(f"FO-PID tuning, ITAE with pm >= 45 deg (one evaluation of Podlubny's controller: "
          f"{1e3 * one_eval:.1f} ms)")
    head = (f"{'plant':<38} {'ITAE':>10} {'OS %':>7} {'PM':>7} {'GM dB':>7} {'e_ss':>8} "
            f"{'met':>4} {'wall':>7}  params")
    print(head)
    for r in rows:
        params = ", ".join(f"{k}={v:.4g}" for k, v in r["params"].items())
        print(f"{r['plant']:<38} {r['itae']:10.4g} {r['overshoot_pct']:7.3g} {r['pm_deg']:7.3g} "
              f"{r['gm_db']:7.3g} {r['ss_error']:8.2g} {'yes' if r['constraints_met'] else 'NO':>4}"
              f" {r['wall_s']:6.1f}s  {params}")
        for w in r["bound_warnings"]:
            print(f"{'':<40}WARNING {w}")
    print("met: pm >= 45 deg and not diverged; e_ss: steady-state error of the unit step at "
          "the horizon (Podlubny's controller has no integral action)")
    if g2row:
        print(f"G2: tuned ITAE / Podlubny's = {itae_ratio:.3g}; wall {g2row['wall_s']:.1f} s "
              f"(target < 20 s) = {g2row['wall_ratio_to_one_evaluation']:.0f} evaluations; "
              f"every constraint met: {'yes' if g2row['constraints_met'] else 'NO'}")
    return code


if __name__ == "__main__":
    raise SystemExit(main())
