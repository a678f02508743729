"""``fracctl check SCENARIO [--json] [--out DIR] [--set KEY=VALUE ...]``.

The design check of :func:`fracctl.design.analyse`: per joint, the linearised inner
sliding-mode loop (modes and damping), the paper's test (eq 33) and the true loops (rigid joint,
flexible joint, full loop with the real inner loop), with warnings where the paper's test passes
but a true loop or the inner loop is unstable or poorly damped.

Details: ``docs/methods-outputs.md``.
"""

from __future__ import annotations

import argparse
import json

from ..errors import ConfigError
from ._common import (
    add_json,
    add_out,
    add_scenario,
    add_set,
    default_out_dir,
    load_with_overrides,
    out_dir,
    snapshot,
    written_line,
)

HELP = "design check: inner-loop modes and the true joint loops the paper's test misses"

DESCRIPTION = """\
Check a scenario's design beyond the paper's stability test.

For every joint: the inner voltage/sliding-mode loop linearised inside the boundary layer
(its modes, among them the electromechanical mode near sqrt(k_m k_b/(L J_m)), and their
damping), the paper's polynomial K_d s^(1+gamma) + K_p s + K_I, and the true loops with the
gear ratio r and the joint flexibility K (ideal inner loop: rigid and flexible joint; full:
with the real inner loop), each checked with check_stability; gain/phase margins from the exact
loop response. The link inertia d_jj and the task-space gain kappa are taken at the centre of
the reference circle (or --q). The inner and full loops include the hold of the controller
sampled at the scenario's sim.h (a half-sample Pade delay); --continuous drops it.

Warnings: the paper's test fails; an inner-loop mode is unstable or has damping below
--inner-min-damping (default 0.1); a true loop is not stable or its least damped root has
damping below --min-damping (default 0.4).

Outputs in DIR (default ./fracctl-out/<scenario name>/check): root_map.png, check.json.
Exit codes: 0 all checks pass, 1 a warning, 2 bad input."""

EPILOG = """examples:
  fracctl check paper-sim1
  fracctl check paper-sim2 --json
  fracctl check paper-sim2 --set controller.R_hat=1.6       # exact motor model: unstable
  fracctl check paper-sim1 --min-damping 0.3 --out runs/check1
"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the options of ``fracctl check``."""
    add_scenario(parser)
    add_json(parser, "check.json (inner_loop, true_loop, ...)")
    add_out(parser, "./fracctl-out/<scenario name>/check")
    add_set(parser, "controller.rho=3")
    parser.add_argument("--min-damping", type=float, default=None, metavar="ZETA",
                        help="least damping of a true-loop root (default 0.4)")
    parser.add_argument("--inner-min-damping", type=float, default=None, metavar="ZETA",
                        help="least damping of an inner-loop mode (default 0.1)")
    parser.add_argument("--q", default=None, metavar="Q1,Q2",
                        help="link angles [rad] of the configuration for d_jj and kappa "
                             "(default: inverse kinematics of the reference centre)")
    parser.add_argument("--continuous", action="store_true",
                        help="analyse a continuous controller (ignore the sample period sim.h)")
    parser.add_argument("--no-plot", action="store_true", help="do not write root_map.png")


def _parse_q(text: str | None) -> list[float] | None:
    if text is None:
        return None
    if not isinstance(text, str):  # argparse turns a lone "--" into []
        raise ConfigError(f"--q must be comma-separated link angles in rad; got {text!r}")
    try:
        return [float(v) for v in text.replace("[", "").replace("]", "").split(",") if v.strip()]
    except ValueError:
        raise ConfigError(f"--q must be comma-separated link angles in rad; got {text!r}") from None


def run(args: argparse.Namespace) -> int:
    """Run ``fracctl check``; return 0 (all pass) or 1 (a warning)."""
    from .._support.io import to_jsonable, write_json
    from ..fjedr import design

    scenario = load_with_overrides(args.scenario, args.overrides)
    out = out_dir(args.out, default_out_dir(scenario.name) / "check")
    kwargs = {}
    if args.min_damping is not None:
        kwargs["min_damping"] = args.min_damping
    if args.inner_min_damping is not None:
        kwargs["inner_min_damping"] = args.inner_min_damping
    if args.continuous:
        kwargs["h"] = 0.0
    result = design.analyse(scenario, q=_parse_q(args.q), **kwargs)
    data = result.to_dict()
    before = snapshot(out)
    write_json(out / "check.json", data)
    if not args.no_plot:
        result.save_root_map(out / "root_map.png")
    if args.json:
        print(json.dumps(to_jsonable(data), indent=2, allow_nan=False))
    else:
        print(result.table())
        print(written_line(out, before))
    return 0 if result.passed else 1
