"""Benchmark FO identification: recovery of known plants, speed, and a thermal step test.

Recovery: data from 2 e^{-0.5 s}/(3 s^0.7 + 1) (template fo1) and FOMCON's
G2 = 1/(0.8 s^2.2 + 0.5 s^0.9 + 1) (template fo2), under a unit step and a PRBS input, with
1,000 and 5,000 samples, made by an independent method (Richardson-extrapolated Grünwald-
Letnikov time stepping, ``tests/_identify_data.py``), plus white noise of 1 % and 0.1 % of the
output range. Each row: whether every true parameter lies in its 95 % interval, the largest
relative error (absolute for L = 0), wall and CPU time. Targets: every true value inside its
interval at 1 % noise, within 2 % at 0.1 %.

Speed: a 1,000-sample fo1 fit (4 parameters) and the default three-template run, in CPU
seconds of this process (one BLAS thread), and as a ratio to the baseline measured in the same
run: one exact forced response of the true plant on the same record
(``fracctl.fotf.forced_response``), i.e. how many model responses a fit costs. Targets: fo1
under 2 s, the default run under 10 s.

Thermal: a heated rod (the heat equation, 0.3 degC quantisation, 1,000 samples; no template
contains it): RMSE of FOPDT against fo1 (a laboratory heater gave 0.35 vs 0.21 degC).

Usage: ``python scripts/bench_identify.py [--json] [--quick]`` (``--quick``: 1,000 samples
only)
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # run from a checkout
sys.path.insert(0, str(ROOT / "tests"))  # the independent data generator of the tests
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402
from _identify_data import gl_response, heat_rod, prbs  # noqa: E402

import fracctl  # noqa: E402
from fracctl.fotf import forced_response  # noqa: E402

PLANTS = {
    "fo1": ([(3.0, 0.7)], 2.0, 0.5, 50.0, {"K": 2.0, "T": 3.0, "alpha": 0.7, "L": 0.5}),
    "fo2": ([(0.8, 2.2), (0.5, 0.9)], 1.0, 0.0, 30.0,
            {"K": 1.0, "a": 0.8, "alpha": 2.2, "b": 0.5, "beta": 0.9, "L": 0.0}),
}


def _timed(func):
    c0, w0 = time.process_time(), time.perf_counter()
    out = func()
    return out, time.process_time() - c0, time.perf_counter() - w0


def recovery(sizes: tuple[int, ...]) -> list[dict]:
    """One row per plant, input, size and noise level (module docstring)."""
    rows = []
    for plant, (terms, K, L, T, truth) in PLANTS.items():
        for inp in ("step", "prbs"):
            for n in sizes:
                t = np.arange(n) * (T / n)  # the delay on the grid of the GL solution
                u = np.ones(n) if inp == "step" else prbs(n, max(n // 40, 2), 1)
                y0 = gl_response(terms, K, L, t, u, r=4 if n <= 2000 else 2)
                for noise in (0.01, 0.001):
                    y = y0 + noise * np.ptp(y0) * np.random.default_rng(0).standard_normal(n)
                    res, cpu, wall = _timed(lambda y=y, u=u, t=t, plant=plant: fracctl.identify(
                        t, u, y, plant, input_baseline=0.0, output_baseline=0.0))
                    inside = all(res.ci95[k][0] <= v <= res.ci95[k][1] for k, v in truth.items())
                    err = max(abs(res.params[k] - v) / (abs(v) or 1.0) for k, v in truth.items())
                    rows.append({"plant": plant, "input": inp, "samples": n, "noise": noise,
                                 "all_inside_ci95": inside, "max_rel_error": err,
                                 "converged": res.converged, "cpu_s": cpu, "wall_s": wall})
    return rows


def speed() -> dict:
    """fo1 and the default run on a 1,000-sample step test, against one forced response."""
    terms, K, L, T, truth = PLANTS["fo1"]
    t = np.arange(1000) * (T / 1000)
    u = np.ones(t.size)
    y = gl_response(terms, K, L, t, u, r=4)
    y = y + 0.01 * np.ptp(y) * np.random.default_rng(0).standard_normal(t.size)
    G = fracctl.fotf.parse_tf("2 exp(-0.5s) / (3s^0.7 + 1)")
    reps = 20
    _, cpu, _ = _timed(lambda: [forced_response(G, t, u) for _ in range(reps)])
    base = cpu / reps
    out = {"baseline_forced_response_cpu_s": base}
    for label, model in (("fo1", "fo1"), ("default (fopdt, fo1, fo2)", None)):
        res, cpu, wall = _timed(lambda model=model: fracctl.identify(
            t, u, y, model, input_baseline=0.0))
        out[label] = {"cpu_s": cpu, "wall_s": wall, "ratio_to_one_response": cpu / base,
                      "chosen": res.template}
    return out


def thermal() -> dict:
    """FOPDT vs fo1 on the heated rod."""
    t, u, y = heat_rod()
    out = {}
    for m in ("fopdt", "fo1"):
        res, cpu, _ = _timed(lambda m=m: fracctl.identify(t, u, y, m))
        out[m] = {"rmse_degC": res.rmse, "aic": res.aic, "model": res.model, "cpu_s": cpu}
    out["rmse_ratio_fopdt_to_fo1"] = out["fopdt"]["rmse_degC"] / out["fo1"]["rmse_degC"]
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print the results as JSON")
    parser.add_argument("--quick", action="store_true", help="1,000 samples only")
    args = parser.parse_args(argv)
    load = os.getloadavg()[0]
    data = {"load_average": load, "speed": speed(), "thermal": thermal(),
            "recovery": recovery((1000,) if args.quick else (1000, 5000))}
    rec = data["recovery"]
    data["targets"] = {
        "ci95_at_1pct": all(r["all_inside_ci95"] for r in rec if r["noise"] == 0.01),
        "within_2pct_at_0.1pct": all(r["max_rel_error"] < 0.02 for r in rec
                                     if r["noise"] == 0.001),
        "fo1_under_2s": data["speed"]["fo1"]["cpu_s"] < 2.0,
        "default_under_10s": data["speed"]["default (fopdt, fo1, fo2)"]["cpu_s"] < 10.0,
    }
    if args.json:
        print(json.dumps(data, indent=2))
        return 0 if all(data["targets"].values()) else 1
    print(f"load average {load:.1f} (CPU times are this process's; wall times under the load)")
    print("\nrecovery (data: GL time stepping, an independent method)")
    print(f"{'plant':<5} {'input':<5} {'N':>5} {'noise':>6} {'in CI95':>8} {'max err':>8} "
          f"{'cpu':>7} {'wall':>7}")
    for r in rec:
        print(f"{r['plant']:<5} {r['input']:<5} {r['samples']:>5} {100 * r['noise']:5.1f}% "
              f"{'yes' if r['all_inside_ci95'] else 'NO':>8} {100 * r['max_rel_error']:7.2f}% "
              f"{r['cpu_s']:6.2f}s {r['wall_s']:6.2f}s")
    sp = data["speed"]
    print(f"\nspeed, 1000-sample step test (baseline: one exact forced response, "
          f"{1e3 * sp['baseline_forced_response_cpu_s']:.2f} ms CPU)")
    for k in ("fo1", "default (fopdt, fo1, fo2)"):
        v = sp[k]
        print(f"  {k:<28} {v['cpu_s']:6.2f} s CPU ({v['wall_s']:.2f} s wall), "
              f"{v['ratio_to_one_response']:6.0f} x one response; chose {v['chosen']}")
    th = data["thermal"]
    print(f"\nthermal step test (heated rod, 0.3 degC quantisation): RMSE FOPDT "
          f"{th['fopdt']['rmse_degC']:.3f} degC, fo1 {th['fo1']['rmse_degC']:.3f} degC "
          f"(ratio {th['rmse_ratio_fopdt_to_fo1']:.2f})")
    print("\ntargets: " + ", ".join(f"{k} {'met' if v else 'NOT met'}"
                                    for k, v in data["targets"].items()))
    return 0 if all(data["targets"].values()) else 1


if __name__ == "__main__":
    raise SystemExit(main())
