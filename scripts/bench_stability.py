"""Benchmark ``check_stability``: time per call, as a ratio to a baseline measured in the same run.

The baseline is the bare root finding every Riemann-sheet test needs: ``numpy.roots`` of the
same w-polynomial (eq (56)), with no classification, cross-check or report.  For orders with
no usable commensurate form the baseline is the same polynomial with the orders rounded to the
nearest multiple of 1/100 (what a grid-snapping tool would root).

Usage: ``python scripts/bench_stability.py [--json] [--repeat N]``
"""

from __future__ import annotations

import argparse
import json
import sys
import timeit
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout

from fracctl.stability import check_stability  # noqa: E402

CASES = [
    ("eq (55), m = 5", "70s^1.8+1400s+2000", 5),
    ("Simulation 2, m = 5", "90s^1.6+1000s+2000", 5),
    ("gamma = 0.8137 (no commensurate form)", "70s^1.8137+1400s+2000", 100),
    ("s^1.3324 - s^0.6662 + 1 (no commensurate form)", "s^1.3324 - s^0.6662 + 1", 100),
    ("orders 1.37 and 0.43, m = 100", "s^1.37 + s^0.43 + 1", 100),
]


def _w_coefficients(text: str, m: int) -> np.ndarray:
    from fracctl.polynomial import FOPolynomial

    p = FOPolynomial.parse(text)
    expo = [round(a * m) for a in p.orders]
    c = np.zeros(max(expo) + 1)
    for coef, e in zip(p.coefficients, expo, strict=True):
        c[max(expo) - e] += coef
    return c


def _best(func, repeat: int) -> float:
    number = max(1, int(0.05 / max(1e-7, min(timeit.repeat(func, number=1, repeat=3)))))
    return min(timeit.repeat(func, number=number, repeat=repeat)) / number


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print the results as JSON")
    parser.add_argument("--repeat", type=int, default=5, help="repeats (best is reported)")
    args = parser.parse_args(argv)
    rows = []
    for label, text, m in CASES:
        report = check_stability(text)
        coefficients = _w_coefficients(text, m)
        t_check = _best(lambda text=text: check_stability(text), args.repeat)
        t_base = _best(lambda c=coefficients: np.roots(c), args.repeat)
        rows.append(
            {
                "case": label,
                "polynomial": text,
                "verdict": report.verdict,
                "method": report.method,
                "sheets": report.sheets,
                "check_stability_s": t_check,
                "baseline_numpy_roots_s": t_base,
                "ratio": t_check / t_base,
            }
        )
    if args.json:
        print(json.dumps(rows, indent=2))
    else:
        print(f"{'case':<48}{'verdict':<10}{'check [us]':>12}{'roots [us]':>12}{'ratio':>8}")
        for r in rows:
            print(
                f"{r['case']:<48}{r['verdict']:<10}{r['check_stability_s'] * 1e6:12.0f}"
                f"{r['baseline_numpy_roots_s'] * 1e6:12.0f}{r['ratio']:8.2f}"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
