"""Benchmark the exact step response of an FO transfer function against its Oustaloup model.

G(s) = 1/(s^0.5 + 1) on [0, 10] s with N = 1e4 samples; the reference is the closed form
1 - E_0.5(-t^0.5) = 1 - erfcx(sqrt t). Rows: ``fracctl.fotf.step_response`` (convolution
quadrature of G, BDF4), and python-control's ``step_response`` of fracctl's own integer-order
model ``G.to_control()`` (Oustaloup, default N = 5 on [1e-3, 1e3] rad/s, and N = 11 on
[1e-3, pi/(2h)]), timed for the simulation alone and with building the model. Errors are max
|y - exact| for t >= 0.1 s; ratios are against the fracctl row of the same run. Target: the CQ
row under 10 ms with error <= 1e-6, faster and more accurate than the python-control rows.

Usage: ``python scripts/bench_fotf.py [--json] [--repeat N] [--samples N]``
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import timeit
import warnings
from pathlib import Path

import numpy as np
from scipy.special import erfcx

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout

import control  # noqa: E402

from fracctl.fotf import s, step_response  # noqa: E402


def _best(func, repeat: int) -> float:
    number = max(1, int(0.05 / max(1e-7, min(timeit.repeat(func, number=1, repeat=3)))))
    return min(timeit.repeat(func, number=number, repeat=repeat)) / number


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print the results as JSON")
    parser.add_argument("--repeat", type=int, default=5, help="repeats (best is reported)")
    parser.add_argument("--samples", type=int, default=10_000, help="time samples N")
    args = parser.parse_args(argv)
    G = 1 / (s**0.5 + 1)
    t = np.linspace(0.0, 10.0, args.samples)
    exact = 1.0 - erfcx(np.sqrt(t))
    late = t >= 0.1

    def err(y) -> float:
        return float(np.max(np.abs(np.squeeze(np.asarray(y)) - exact)[late]))

    rows = [{
        "method": "fracctl.fotf.step_response (CQ-BDF4)",
        "time_s": _best(lambda: step_response(G, t), args.repeat),
        "build_s": 0.0,
        "max_error_t_ge_0.1": err(step_response(G, t).outputs),
    }]
    h = t[1] - t[0]
    for label, kw in (
        ("python-control step of G.to_control() (Oustaloup N=5, [1e-3, 1e3])", {}),
        ("python-control step of G.to_control() (Oustaloup N=11, [1e-3, pi/2h])",
         {"order": 11, "band": (1e-3, math.pi / (2 * h))}),
    ):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            model = G.to_control(**kw)
            build = _best(lambda kw=kw: G.to_control(**kw), 1)
        rows.append({
            "method": label,
            "time_s": _best(lambda m=model: control.step_response(m, t), args.repeat),
            "build_s": build,
            "max_error_t_ge_0.1": err(control.step_response(model, t).outputs),
        })
    base = rows[0]["time_s"]
    for r in rows:
        r["time_ratio_to_fracctl"] = r["time_s"] / base
        r["error_ratio_to_fracctl"] = r["max_error_t_ge_0.1"] / rows[0]["max_error_t_ge_0.1"]
    if args.json:
        print(json.dumps({"samples": args.samples, "rows": rows}, indent=2))
        return 0
    print(f"step response of 1/(s^0.5 + 1) on [0, 10] s, N = {args.samples}")
    print(f"{'method':<72} {'time':>9} {'build':>9} {'max err':>9} {'t/fracctl':>9}")
    for r in rows:
        print(f"{r['method']:<72} {1e3 * r['time_s']:7.2f}ms {1e3 * r['build_s']:7.1f}ms "
              f"{r['max_error_t_ge_0.1']:9.2e} {r['time_ratio_to_fracctl']:9.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
