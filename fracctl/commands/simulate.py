"""``fracctl simulate SCENARIO [--out DIR] [--json] [--set KEY=VALUE ...]``.

Simulates a closed loop (a built-in scenario or a TOML file), then writes its outputs with
:func:`fracctl.report.write_run`: ``result.json``, ``signals.npz``, the figures of the paper
(Figs 2-6 or 7-9) and ``summary.md``.  Nothing is written until the simulation has succeeded,
and the outputs appear complete or not at all.

Exit codes: 0 success; 2 bad input (unknown scenario, unreadable TOML, bad ``--set``, ``--out``
a file); 3 the run diverged (the message names the time and the state).
"""

from __future__ import annotations

import argparse
import importlib
import sys
from pathlib import Path
from typing import Any

from ..errors import ConfigError, SimulationDiverged
from ..figures._worker import FigureWorker, figure_worker
from ..problem import _metrics as mk
from ._common import (
    SIMULATE_RESULT,
    add_json,
    add_out,
    add_scenario,
    add_set,
    default_out_dir,
    fresh_default_dir,
    load_with_overrides,
    out_dir,
    parse_overrides,
    refuse_earlier_run,
    snapshot,
    written_line,
)

#: The file that marks a directory as holding a run of ``fracctl simulate``.
RESULT_NAME = SIMULATE_RESULT  # the file a run writes (commands/_common.py)

#: the finest figure resolution (dots per inch): the paper's figures at 2400 dpi are ~100 MB
MAX_DPI = 2400

HELP = "simulate a closed loop and write result.json, signals.npz, figures and summary.md"

DESCRIPTION = """\
Simulate the flexible-joint electrically driven robot under the paper's controllers, or,
given DIR/tuned.toml of a `tune --plant` run, that run's closed loop (its step response and
metrics again: result.json, signals.npz with t, y, u, the step/effort/Bode/Nyquist figures).

SCENARIO is a built-in name (paper-sim1: joint-space FO-PID, Simulation 1 of the paper;
paper-sim2: task-space controller, Simulation 2) or a TOML file (see fracctl.scenario).
The run's outputs go to DIR (default ./fracctl-out/<scenario name>, or -2, -3 ... when an
earlier run is there; an explicit --out DIR that holds a result.json is refused, as tune and
robust refuse theirs):

  result.json   scenario, metrics, stability, timings, and the paper's claims vs ours
  signals.npz   t and every signal (q, q_d, theta, current, u, v, X, X_d ...)
  *.png         the paper's figures (Figs 2-6 or 7-9) and the start-up voltage demand
  summary.md    one page: claims table, metrics, stability verdict, timings, notes, figures

Exit codes: 0 success, 2 bad input or configuration, 3 the run diverged."""

EPILOG = """examples:
  fracctl simulate paper-sim1
  fracctl simulate paper-sim2 --out runs/sim2 --json
  fracctl simulate paper-sim2 --set controller.kd=80 --set sim.duration=10
  fracctl simulate my-robot.toml --out runs/mine --no-figures
"""

def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the options of ``fracctl simulate``."""
    add_scenario(parser)
    add_out(parser, "./fracctl-out/<scenario name>")
    add_json(parser, "result.json")
    add_set(parser)
    parser.add_argument("--no-figures", action="store_true", help="do not draw the figures")
    parser.add_argument("--format", dest="fmt", default="png", choices=("png", "svg", "pdf"),
                        help="figure format (default: png)")
    parser.add_argument("--dpi", type=int, default=110, help="figure resolution (default: 110)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")


def _diverged_message(err: SimulationDiverged) -> str:
    text = str(err)
    if err.time is not None and "t =" not in text:
        text += f" at t = {err.time:.6g} s"
    if err.state and not any(f"{k} =" in text for k in err.state):
        state = ", ".join(f"{k} = {v}" for k, v in err.state.items())
        text += f" (state: {state})"
    return text


def _short_summary(result, out: Path) -> str:
    from ..fjedr import _report as report

    m = result.metrics
    lines = [f"{result.scenario.name}: simulated {result.t[-1]:g} s"]
    keys = [(mk.TS_ERROR_MAX_SS_M, "task-space error max (ss)", 1000.0, "mm"),
            (mk.JS_ERROR_MAX_SS_RAD, "joint-space error max (ss)", 1.0, "rad"),
            (mk.U_PEAK_V, "peak |u|", 1.0, "V"),
            (mk.V_DEMAND_PEAK_V, "peak unclipped demand |v|", 1.0, "V"),
            (mk.SATURATED_FRACTION_SS, "saturated fraction (ss)", 1.0, "")]
    for key, label, scale, unit in keys:
        if key in m:
            lines.append(f"  {label}: {scale * float(m[key]):.4g} {unit}".rstrip())
    if mk.CHATTER in m:
        flag = "chattering" if report.chatter_detected(m[mk.CHATTER]) else "smooth"
        lines.append(f"  chatter: {report._fmt(m['chatter'])} reversals/s ({flag})")
    for claim in report.paper_claims(result):
        verdict = {True: "pass", False: "FAIL", None: "n/a"}[claim.passed]
        lines.append(f"  [{verdict}] {claim.claim}: {claim.ours}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Run ``fracctl simulate``; return the exit code."""
    from .simulate_plant import is_plant_file, plant_summary, simulate_plant

    if is_plant_file(args.scenario):  # DIR/tuned.toml of a tune --plant run: its closed loop
        out, run_, before = simulate_plant(args)
        if args.json:
            sys.stdout.write((out / RESULT_NAME).read_text(encoding="utf-8"))
        else:
            print(plant_summary(run_))
            print(written_line(out, before))
        return 0
    # forked first: it loads matplotlib while this process loads the scenario and simulates
    with figure_worker(enabled=not args.no_figures) as worker:
        out, result, before = _simulate_and_write(args, worker)
    if args.json:
        sys.stdout.write((out / "result.json").read_text(encoding="utf-8"))
    else:
        print(_short_summary(result, out))
        print(written_line(out, before))
    return 0


def _simulate_and_write(args: argparse.Namespace,
                        worker: FigureWorker | None) -> tuple[Path, Any, Any]:
    """Check the request, simulate, write the outputs (the figures by ``worker`` if not None);
    return the output directory, the result and the directory's snapshot before writing."""
    from ..fjedr import _report as report

    overrides = parse_overrides(args.overrides)
    scenario = load_with_overrides(args.scenario, args.overrides)
    if args.dpi <= 0:
        raise ConfigError(f"--dpi must be > 0; got {args.dpi}")
    if args.dpi > MAX_DPI:
        raise ConfigError(f"--dpi must be <= {MAX_DPI} (a figure of 100000 dpi needs "
                          f"gigabytes); got {args.dpi}")
    if args.out is None:  # the default directory is numbered, an explicit one never overwritten
        out = out_dir(None, fresh_default_dir(default_out_dir(scenario.name), RESULT_NAME))
    else:
        out = out_dir(args.out, Path(args.out))
        refuse_earlier_run(out, RESULT_NAME, "simulate", resumable=False)
    progress = False if args.no_progress else None  # None: a bar when stderr is a TTY
    before = snapshot(out)
    simulate_module = importlib.import_module("fracctl.fjedr.simulation")  # valid requests only
    try:
        result = simulate_module.simulate(scenario, progress=progress)
    except SimulationDiverged as err:
        raise SimulationDiverged(_diverged_message(err), err.time, err.state) from err
    if report.flag_set(result.metrics, mk.DIVERGED):
        raise SimulationDiverged(
            f"scenario {scenario.name!r} diverged (metrics['diverged'] is set); nothing written"
        )
    report.write_run(result, out, figures=not args.no_figures, overrides=overrides,
                     fmt=args.fmt, dpi=args.dpi, figure_worker=worker)
    return out, result, before
