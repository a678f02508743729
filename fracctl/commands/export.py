"""``fracctl export TARGET --rate HZ [--method M] [--max-states N] [--out DIR] [--force]``.

Writes the design's controller as C99 (``fracctl_controller.h/.c``), plain Python
(``controller.py``), ``test_vectors.csv`` and ``export.json`` (:func:`fracctl.export.export`),
after running the exported controller in the closed loop against the continuous plant.

Exit codes: 0 exported; 1 exported, but the closed loop at this rate is degraded (ITAE more
than 5 % worse or unstable: the lowest safe rate is printed); 2 bad input.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ._common import add_json, default_out_dir, integer_arg

HELP = "write the tuned controller as C99 and Python, verified in the closed loop"

DESCRIPTION = """\
Export a design's controller for a microcontroller or a real-time loop.

TARGET is a scenario (built-in name, .toml file, or the directory of `fracctl tune` with its
tuned.toml) or an FO-PID result (the directory of `fracctl tune --plant`).  The controller is
sampled at --rate HZ (zero-order hold) with a bounded fractional memory (--method: soe, the
sum-of-exponentials memory; oustaloup, Oustaloup filters held by the zero-order hold; gl-short,
the short-memory Grunwald-Letnikov series), run in the closed loop against the continuous
plant and compared with the design.  DIR (default ./fracctl-out/export-<target>) receives:

  fracctl_controller.h/.c  C99, no dynamic allocation, only <math.h>
  controller.py            the same controller as a plain NumPy class (reset, step)
  test_vectors.csv         inputs and outputs of the closed-loop run (in0.., out0..)
  export.json              rate, method, signals, states, memory, ops per step, closed-loop
                           metrics beside the design's, operator error, C and Python checks

Exit codes: 0 exported, 1 exported but degraded at this rate, 2 bad input."""

EPILOG = """examples:
  fracctl export paper-sim2 --rate 5000
  fracctl export fracctl-out/tune-paper-sim2 --rate 1000 --out ctl-1k
  fracctl export fracctl-out/plant-tuned --rate 100 --method oustaloup
  fracctl export paper-sim2 --rate auto --json
"""


def _rate(text: str) -> str | float:
    if text == "auto":
        return text
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a rate in Hz or 'auto'; got {text!r}") from None


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the options of ``fracctl export``."""
    parser.add_argument("target", metavar="TARGET",
                        help="scenario name, .toml file, or a tuning directory (tuned.toml)")
    parser.add_argument("--rate", type=_rate, required=True, metavar="HZ",
                        help="sample rate in Hz (at most 1e6), or 'auto' (lowest safe rate)")
    parser.add_argument("--method", choices=("soe", "oustaloup", "gl-short"), default=None,
                        help="fractional memory (default: soe)")
    parser.add_argument("--max-states", type=integer_arg, default=None, metavar="N",
                        help="state budget: the most accurate method that fits")
    parser.add_argument("--filter", type=float, default=None, metavar="W",
                        help="derivative filter omega_f [rad/s] of an FO-PID")
    parser.add_argument("--out", default=None, metavar="DIR",
                        help="output directory (default ./fracctl-out/export-<target>)")
    parser.add_argument("--force", action="store_true",
                        help="replace the export files of a non-empty --out")
    add_json(parser, "export.json")


def _summary(rep: dict) -> str:
    lines = [f"exported {rep['target']} at {rep['rate_hz']:g} Hz, method {rep['method']}: "
             f"{rep['states']} states, memory_bytes = {rep['memory_bytes']}, "
             f"ops_per_step = {rep['ops_per_step']}, operator error {rep['operator_error']:.2g}"]
    lines.append(f"{'metric':<22}{'design':>14}{'exported':>14}{'rel diff':>11}")
    for k, v in rep["closed_loop"].items():
        lines.append(f"{k:<22}{v['continuous']:>14.6g}{v['discrete']:>14.6g}"
                     f"{v['rel_diff'] * 100:>10.3f}%")
    c = rep["c_check"]
    lines.append("C check: " + (c["skipped"] if "skipped" in c else
                                f"{c['flags']}, max rel error vs test vectors "
                                f"{c['max_rel_error']:.2g}"))
    if "step_check" in rep:
        s = rep["step_check"]
        lines.append(f"step response vs exact C(s) after {s['first']} samples: max rel error "
                     f"{s['max_rel_error']:.2g}")
    lines += [f"note: {n}" for n in rep["notes"]]
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Export; exit 1 when the loop is degraded at the rate."""
    from ..export import export

    name = Path(args.target).name if Path(args.target).exists() else args.target
    out = Path(args.out) if args.out else default_out_dir(f"export-{name}")
    res = export(args.target, args.rate, method=args.method, max_states=args.max_states,
                 out=out, force=args.force, omega_f=args.filter)
    rep = res.report
    if args.json:
        print(json.dumps(json.loads(res.files["export.json"]), indent=2))
    else:
        print(_summary(rep))
        print(f"wrote {out}/: " + ", ".join(sorted(res.files)))
    return 1 if rep["degraded"] else 0
