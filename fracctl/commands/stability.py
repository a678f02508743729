"""``fracctl stability POLY [--json]``: the stability verdict of a characteristic equation.

Prints the paper-style root table (eq (57)) or, with ``--json``, ``report.to_dict()``.
Exit code 0 when stable, 1 when not (unstable, marginal or inconclusive), 2 for bad input.
"""

from __future__ import annotations

import argparse
import json

HELP = "check the stability of a fractional-order characteristic equation"

DESCRIPTION = """Check the BIBO stability of 1/P(s) for a fractional-order pseudo-polynomial
P(s) = sum a_k s^alpha_k: the Riemann-sheet test of eqs (32)-(34) for commensurate orders (zero
tracking otherwise), cross-checked by the argument principle.  The verdict is stable, unstable,
marginal (a zero at s = 0 or on the imaginary axis) or inconclusive (with the reason)."""

EPILOG = """examples:
  fracctl stability "70s^1.8+1400s+2000"          # eq (55): m = 5, stable
  fracctl stability "90s^1.6 + 1000*s + 2000" --json
  fracctl stability "s^(4/3) - s^(2/3) + 1"        # marginal
  fracctl stability -- "-s^2+3"                   # a leading minus needs '--'

exit codes: 0 stable, 1 not stable (unstable, marginal, inconclusive), 2 bad input
"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the options of ``fracctl stability``."""
    from ..stability import DEFAULTS  # here: another command's start-up does not load it

    parser.add_argument(
        "poly",
        metavar="POLY",
        help="the characteristic pseudo-polynomial, e.g. '70s^1.8+1400s+2000'",
    )
    parser.add_argument("--json", action="store_true", help="print report.to_dict() as JSON")
    parser.add_argument(
        "--method",
        choices=("auto", "riemann-sheet", "zero-tracking"),
        default="auto",
        help="method that locates the zeros (default: auto)",
    )
    parser.add_argument(
        "--sheets", type=int, default=None, metavar="M", help="force the commensurate order 1/M"
    )
    for name in ("rational_tol", "boundary_tol", "residual_tol"):
        parser.add_argument(
            f"--{name.replace('_', '-')}",
            dest=name,
            type=float,
            default=DEFAULTS[name],
            metavar="TOL",
            help=f"(default {DEFAULTS[name]:g})",
        )


def run(args: argparse.Namespace) -> int:
    """Print the report; return 0 if stable, else 1 (bad input raises a FracctlError)."""
    from ..stability import check_stability

    report = check_stability(
        args.poly,
        method=args.method,
        sheets=args.sheets,
        rational_tol=args.rational_tol,
        boundary_tol=args.boundary_tol,
        residual_tol=args.residual_tol,
    )
    if args.json:
        print(json.dumps(report.to_dict(), indent=2, allow_nan=False))
    else:
        print(report)
    return 0 if report.stable else 1
