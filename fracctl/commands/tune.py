"""``fracctl tune [SCENARIO] [--out DIR] [--budget N] [--seed S] [--resume DIR] [--json]``.

Searches the controller gains of a scenario (default ``paper-sim2``) with the stability test in
front of every simulation, and writes DIR/history.jsonl (as it goes), DIR/tuning.json,
DIR/tuned.toml, the comparison figures and DIR/summary.md (:mod:`fracctl.tuning.core`).

Exit codes: 0 tuned gains found; 1 nothing feasible (the reason is printed); 2 bad input;
3 a failed run; 130 interrupted (the history and a partial tuning.json are kept).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ._common import (
    add_json,
    add_out,
    add_scenario,
    add_set,
    check_scheduler,
    default_out_dir,
    fresh_default_dir,
    integer_arg,
    interrupted_hint,
    out_dir,
    parse_overrides,
    parse_space,
    refuse_earlier_run,
    robust_tuning_options,
    search_options,
    snapshot,
    written_line,
)
from ._options import TUNE_RULES, check_options

HISTORY_NAME = "history.jsonl"  # fracctl.tuning.history.HISTORY_NAME (not imported: startup)

HELP = "tune the gains under the stability constraint (starting gains vs tuned gains)"

DESCRIPTION = """\
Tune the controller of SCENARIO (default paper-sim2) for every plant of its [uncertainty]
table: a seeded Sobol' design, then CMA-ES from its best point, over kd, kp, ki, gamma
(continuous) and the estimates R_hat, kb_hat (R_hat_frac, kb_hat_frac: fractions of the nominal
motor).

Robust design (the default): the objective is the q95 ITAE over each candidate's plant set;
every constraint is named and listed in tuning.json and summary.md with its value, and any
can be set with --constraint.  Two are decided by the design check of `fracctl check` (the
same linearised loops with the sampled hold) on the nominal plant and on the worst plants of
the uncertainty box, found without simulation (sensitivities, the predicted worst vertex, a
local search): damping >= 0.02 (slow roots; every loop stable there) and inner_damping >= 0.1
(the inner loop's chatter mode); a candidate that violates one is rejected before any
simulation.  The others are simulated on the
nominal plant, two worst plants and four sampled plants (--plant-set, --plant-samples); the
objective is the q95 ITAE over them (--risk), every constraint must hold on every one.  At
the end a fresh Monte-Carlo (--certify 200 samples, another seed) compares the tuned gains
with the paper's through the machinery of `fracctl robust` (tuning.json "certification",
certification.png), with each design's robustness radius (the largest uniform +-% with no
failing plant, `fracctl robust --radius`; tuning.json "certification" "radius_percent").
An uncertainty no design can hold exits 1 naming the range.

With --nominal (the nominal design, for comparison) every candidate is checked first with
the commensurate-order test |arg w| > pi/(2m) + delta (and an s-plane margin >= --delta-s)
on the paper's polynomial (eq 33) and on the true per-joint closed loop
(docs/paper-notes.md §4), and on the whole linearised joint loop with the inner SMC loop
(s-plane margin >= --delta-full: the ~92 Hz mode of docs/paper-notes.md §5 that makes the
voltage chatter); a candidate that fails is rejected without simulation.  The
others are simulated and scored by the ITAE of the tracking error subject to |u| <= v_max
and no saturation in steady state, no chatter and no divergence.  At the end a table
compares the paper's gains with the tuned ones (ITAE, errors, voltage, saturation, chatter,
the stability margins).

Files in DIR (default ./fracctl-out/tune-<scenario name>, or -2, -3 ... when an earlier run
is there; an explicit --out DIR holding a history is never overwritten: use --resume DIR):

  history.jsonl  every evaluated candidate and its cost, written as the search goes
  tuning.json    paper vs tuned gains, metrics, margins, counts, settings, timings
  tuned.toml     the tuned scenario: `fracctl simulate DIR/tuned.toml` reproduces its metrics
  error_norm.png, voltages.png   paper vs tuned
  certification.png, certification/   the certification's distributions and studies
  summary.md     the one-page summary

Ctrl-C keeps the history (and a partial tuning.json); --resume DIR continues from it without
re-simulating anything.  Exit codes: 0 tuned, 1 nothing feasible, 2 bad input, 3 failed run,
130 interrupted."""

EPILOG = """examples:
  fracctl tune
  fracctl tune paper-sim2 --budget 100 --seed 1 --out runs/tune1
  fracctl tune --resume runs/tune1 --budget 200
  fracctl tune paper-sim1 --space all --delta 0.03 --json
  fracctl tune paper-sim2 --space kd=20:400,kp=200:5000,ki=200:2e4,gamma=0.3:0.9
  fracctl tune --objective ts_error_rms_ss_m --constraint "u_peak_ss_V<=30"
  fracctl tune --nominal --certify 0
  fracctl tune --scheduler tcp://127.0.0.1:8786 --risk max
  fracctl tune --plant "1/(0.8s^2.2+0.5s^0.9+1)" --constraint "pm>=45"
  fracctl tune --plant "exp(-0.2s)/(s+1)^2" --controller pid --objective iae --saturation 10 \
      --filter 50
"""

def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the options of ``fracctl tune``."""
    from ..tuning.core import DEFAULT_BUDGET, DEFAULT_DELTA, DEFAULT_ROBUST_BUDGET

    add_scenario(parser, optional="default paper-sim2; with --resume: the history's")
    add_out(parser, "./fracctl-out/tune-<scenario name>")
    parser.add_argument("--budget", metavar="N", type=integer_arg, default=None,
                        help=f"candidates to evaluate (default {DEFAULT_ROBUST_BUDGET}; "
                             f"{DEFAULT_BUDGET} with --nominal)")
    parser.add_argument("--seed", metavar="S", type=integer_arg, default=None,
                        help="seed of the search (default 0; with --resume: the history's)")
    parser.add_argument("--resume", metavar="DIR", default=None,
                        help="continue the run in DIR from its history")
    add_json(parser, "tuning.json")
    parser.add_argument("--delta", metavar="RAD", type=float, default=None,
                        help=f"stability margin required on both tests (default "
                             f"{DEFAULT_DELTA})")
    parser.add_argument("--delta-s", metavar="RAD", type=float, default=None,
                        help="s-plane margin also required of those two tests (default 0.2; "
                             "0 switches it off)")
    parser.add_argument("--delta-full", metavar="RAD", type=float, default=None,
                        help="s-plane margin required of the full linearised loop, inner SMC "
                             "loop included (default 0.03)")
    parser.add_argument("--margin", choices=("w", "s"), default=None,
                        help="margin compared with delta: w = the paper's |arg w| - pi/(2m) "
                             "(default), s = the s-plane angle |arg s| - pi/2 (independent of m)")
    parser.add_argument("--space", metavar="SPEC", default=None,
                        help="default: kd,kp,ki,gamma (continuous),R_hat_frac,kb_hat_frac "
                             "(robust) or 'outer' (--nominal); 'all' (+ c1,rho,epsilon), "
                             "'estimates', names 'kd,kp', or bounds 'kd=5:500,gamma=0.3:0.9'")
    parser.add_argument("--objective", metavar="METRIC", default=None,
                        help="simulation metric to minimise (default itae; e.g. "
                             "ts_error_rms_ss_m)")
    from ..fjedr import DEFAULT_GATE_LIMITS

    gate = ", ".join(f"{k}>={v:g}" for k, v in DEFAULT_GATE_LIMITS.items())
    parser.add_argument("--constraint", dest="constraints", action="append", default=[],
                        metavar="EXPR",
                        help="add or replace a constraint, e.g. 'u_peak_ss_V<=30', "
                             "'chatter<=2' or 'damping>=0.4' (repeatable). Robot defaults, "
                             "simulated on every plant of the set: u_peak_ss_V<=v_max, "
                             "saturated_fraction_ss<=0, chatter<=5, diverged==false; design "
                             f"check on the nominal and the worst plants of the box, before "
                             f"any simulation: {gate} (damping: slow loop roots; "
                             "inner_damping: inner-loop and electromechanical roots, the "
                             "chatter mode). Any metric of fracctl simulate can be "
                             "constrained")
    parser.add_argument("--pareto", metavar="LEVELS", default=None,
                        help="one robust design per uncertainty level, e.g. 10,20,30 (every "
                             "parameter of the table +-p %%): certified q95 ITAE against the "
                             "designed level and the measured radius, as pareto.json, "
                             "pareto.md and pareto.png in DIR (each level in DIR/level-<p>)")
    parser.add_argument("--radius-samples", metavar="N", type=integer_arg, default=None,
                        help="fresh plants per level of the robustness radius of the tuned "
                             "and the starting design, reported with the certification "
                             "(default 50; 0: none; see fracctl robust --radius)")
    parser.add_argument("--popsize", metavar="N", type=integer_arg, default=None,
                        help="CMA-ES population (default 4 + 3 ln n)")
    parser.add_argument("--workers", metavar="N", type=integer_arg, default=None,
                        help="parallel simulations (default: available cores)")
    _add_robust_arguments(parser)
    add_set(parser, "sim.duration=10")
    parser.add_argument("--no-figures", action="store_true", help="do not draw the figures")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    from .tune_plant import add_plant_arguments

    add_plant_arguments(parser)



def _add_robust_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of the robust design, where it runs and its certification."""
    parser.add_argument("--nominal", action="store_true",
                        help="design for the nominal plant only (the gates above; the tuner "
                             "before robust design) instead of the scenario's uncertainty")
    parser.add_argument("--risk", metavar="MEASURE", default=None,
                        help="risk measure of the objective over the plant set: q95 "
                             "(default), q90, max, mean")
    parser.add_argument("--plant-set", metavar="KIND", default=None,
                        help="plants simulated per candidate: adversarial (default: nominal + "
                             "the linear analysis' worst plants + sampled), sampled")
    parser.add_argument("--plant-samples", metavar="N", type=integer_arg, default=None,
                        help="sampled plants per candidate (default 4)")
    parser.add_argument("--scheduler", metavar="ADDR", default=None,
                        help="where candidate x plant simulations run, as fracctl robust: "
                             "without it local processes; 'local' a Dask LocalCluster; "
                             "tcp://HOST:PORT a running Dask scheduler")
    parser.add_argument("--certify", metavar="N", type=integer_arg, default=None,
                        help="fresh Monte-Carlo samples certifying tuned vs paper gains at "
                             "the end (default 200; 0: none)")
    parser.add_argument("--certify-seed", metavar="S", type=integer_arg, default=None,
                        help="seed of the certification (default: seed + 1000003)")


def _objective(args: argparse.Namespace, scenario) -> object:
    """The objective of the options (``None``: the plant's default, or the history's)."""
    from ..problem._objective import as_objective, parse_constraint

    extra = tuple(parse_constraint(c) for c in args.constraints)
    if args.objective is None and not extra:
        return None
    if scenario is None:  # resumed: the history's scenario gives v_max
        from ..tuning.resume import resume_header, resumed_plant

        scenario = resumed_plant(resume_header(args.resume), args.resume).description()
    objective = as_objective(args.objective, v_max=scenario.controller.v_max)
    return objective.with_constraints(extra) if extra else objective


def _scenario(args: argparse.Namespace, overrides: dict):
    """The scenario of the options; ``None`` on ``--resume`` without SCENARIO or ``--set``
    (the history's, restored by :func:`fracctl.tune`)."""
    from ..fjedr._scenario import load_scenario
    from ..tuning.core import DEFAULT_SCENARIO

    if args.resume is not None and args.scenario is None:
        if not overrides:
            return None
        from ..tuning.resume import resume_header, resumed_plant

        scenario = resumed_plant(resume_header(args.resume), args.resume).description()
    else:
        scenario = load_scenario(args.scenario or DEFAULT_SCENARIO)
    return scenario.with_overrides(overrides) if overrides else scenario


def run(args: argparse.Namespace) -> int:
    """Run ``fracctl tune``; return the exit code."""
    from .._support.io import to_jsonable
    from ..tuning.core import tune
    from ..tuning.settings import Gates
    from .tune_plant import is_plant_run, run_plant

    if is_plant_run(args):  # FO-PID tuning of a transfer function (commands/tune_plant.py)
        _check_plant_options(args)
        return run_plant(args)
    check_options(args, TUNE_RULES, "robot")
    check_scheduler(args.scheduler)

    overrides = parse_overrides(args.overrides)
    scenario = _scenario(args, overrides)
    objective = _objective(args, scenario)
    out = None
    if args.resume is None:  # a resumed run continues in its directory
        out = args.out or fresh_default_dir(default_out_dir(f"tune-{scenario.name}"))
        out = out_dir(out, out)
        refuse_earlier_run(out, HISTORY_NAME, "tune", resumable=True)
        interrupted_hint(args, out)
    else:
        interrupted_hint(args, args.resume)
    before_dir = args.resume or args.out
    before = snapshot(before_dir)
    kwargs = dict(
        space=parse_space(args.space), objective=objective,
        search=search_options(args, args.budget),
        gates=Gates(delta=args.delta, delta_s=args.delta_s, delta_full=args.delta_full,
                    margin=args.margin),
        **robust_tuning_options(args))
    if args.pareto is not None:
        return _run_pareto(args, scenario, out, kwargs)
    result = tune(scenario, out=out, resume=args.resume, **kwargs)
    if args.json:
        print(json.dumps(to_jsonable(result.to_dict()), indent=2, allow_nan=False))
    else:
        _print_result(result, before_dir, before)
    sys.stdout.flush()
    return 0


def _check_plant_options(args: argparse.Namespace) -> None:
    """Refuse what a plant run cannot use (:data:`~._options.TUNE_RULES`), a ``--plant`` that
    names no readable plant file, and a bad ``--scheduler``."""
    from ..tuning.resume import resume_header

    if args.plant is None:  # --resume of a plant run: its plant decides the rules
        args._plant_header = resume_header(args.resume)
    check_options(args, TUNE_RULES, "plant")
    if args.plant is not None:
        check_plant_arg(args.plant)
    check_scheduler(args.scheduler)
    if args.out is not None and args.resume is None:
        refuse_earlier_run(out_dir(args.out, Path(args.out)), HISTORY_NAME, "tune",
                           resumable=True)


def check_plant_arg(text: str) -> None:
    """``--plant`` that names a file must name a regular ``.toml`` plant file (a directory,
    a FIFO or a missing file is refused naming it, not parsed as a transfer function).

    Raises
    ------
    ConfigError
        The path is a directory, not a regular file, not a .toml file, or missing.
    """
    from ..errors import ConfigError

    hint = ("give a transfer function such as '1/(s+1)' or a plant file written by a run "
            "(DIR/tuned.toml)")
    path = Path(text).expanduser()
    try:
        exists, is_dir, is_file = path.exists(), path.is_dir(), path.is_file()
    except (OSError, ValueError):  # too long a name, a NUL: not a file, the parser says more
        return
    if is_dir:
        raise ConfigError(f"--plant {text!r} is a directory; {hint}")
    if exists and not is_file:
        raise ConfigError(f"--plant {text!r} is not a regular file (a FIFO or a device); {hint}")
    if is_file and path.suffix != ".toml":
        raise ConfigError(f"--plant {text!r} is a file but not a .toml plant file; {hint}")
    if not exists and (text.endswith(".toml") or text.startswith(("/", "./", "../", "~"))):
        raise ConfigError(f"--plant {text!r}: no such plant file; {hint}")


def _print_result(result, before_dir, before) -> None:
    """The comparison table, the counts and the files written."""
    c = result.counts
    print(result.table())
    print()
    print(f"tuned/starting {result.settings['objective']['metric']} = {result.ratio:.3g}; "
          f"{c['evaluated']} candidates ({c['rejected']} rejected by the stability test "
          f"before simulation, {c['from_history']} from the history), "
          f"{result.timings['total_s']:.1f} s")
    if result.out is not None:
        same = before_dir is not None \
            and Path(before_dir).resolve() == Path(result.out).resolve()
        print(written_line(result.out, before if same else None))


def _run_pareto(args: argparse.Namespace, scenario, out, kwargs: dict) -> int:
    """``fracctl tune --pareto LEVELS``: :func:`fracctl.tuning.pareto.pareto`, its table on
    stdout and pareto.json, pareto.md, pareto.png in ``out``."""
    from .._support.io import to_jsonable, write_json, write_text
    from ..errors import ConfigError
    from ..tuning.pareto import pareto, pareto_figure, pareto_table, parse_levels

    levels = parse_levels(args.pareto)
    if args.resume is not None:
        raise ConfigError("--pareto runs one new design per level; it does not take --resume")
    rows = pareto(scenario, levels, out=out, **kwargs)
    table = pareto_table(rows)
    Path(out).mkdir(parents=True, exist_ok=True)
    write_json(Path(out) / "pareto.json", {"scenario": scenario.name, "levels": rows})
    write_text(Path(out) / "pareto.md", f"# fracctl tune --pareto: {scenario.name}\n\n```\n"
               f"{table}\n```\n\n![trade-off](pareto.png)\n")
    if not args.no_figures:
        from ..fjedr._plotting import save_figure

        save_figure(pareto_figure(rows), Path(out) / "pareto.png")
    if args.json:
        print(json.dumps(to_jsonable({"levels": rows}), indent=2, allow_nan=False))
    else:
        print(table)
        print(f"wrote {out}: pareto.json, pareto.md" + ("" if args.no_figures else
                                                          ", pareto.png"))
    return 0 if any(r["status"] == "tuned" for r in rows) else 1
