"""``fracctl robust SCENARIO --samples N [--scheduler ADDRESS] [--out DIR] [--json]``.

Monte-Carlo robustness of one design: sample the true plant's parameters, simulate each closed
loop with the compiled simulator (local processes by default, or Dask), stream the samples to
DIR, and summarise them (:func:`fracctl.robust`).  Bad input (sample count, percentages,
parameter names, an unreachable scheduler) is reported before anything is written.

Exit codes: 0 the study completed (diverging or chattering plants are findings, not errors);
2 bad input or configuration; 3 some samples failed (error or worker lost beyond retries;
they are listed in DIR/summary.md and samples.jsonl, and ``--resume DIR`` re-runs them).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tomllib
from pathlib import Path
from typing import Any

from ..errors import ConfigError
from ..problem import _metrics as mk
from ._common import (
    add_json,
    add_out,
    add_scenario,
    add_set,
    default_out_dir,
    fresh_default_dir,
    integer_arg,
    interrupted_hint,
    out_dir,
    parse_overrides,
    refuse_earlier_run,
    snapshot,
    written_line,
)

HELP = "Monte-Carlo robustness over plant uncertainty (local processes or Dask)"

DESCRIPTION = """\
Sample the true plant's parameters (link masses, inertias, lengths, joint stiffness, motor
R, L, k_m, k_b, J_m, B_m, disturbance amplitude), simulate every closed loop with one compiled
simulator, and report per metric the mean, quantiles and the worst case with the parameters
that produced it, and the fractions of plants that diverge, saturate or chatter.  The
controller (gains, estimates R_hat, kb_hat, link lengths) stays the scenario's.

Uncertainty: the scenario's own [uncertainty] table by default (per-parameter distributions
uniform / normal / range; default: every parameter above uniform +-10 %, where the zero
disturbance amplitude stays zero unless given a range; see fracctl.uncertainty);
--percent X makes every default parameter uniform +-X %; --uncertainty FILE reads an
[uncertainty] table of the same form instead.  Both replace the scenario's table.

Executors: local processes over the cores (default); --scheduler local starts a Dask
LocalCluster; --scheduler tcp://HOST:PORT uses a running Dask scheduler (its workers need
fracctl installed).  The same seed gives the same samples and results on every executor.

Outputs in DIR (default ./fracctl-out/<scenario>-robust): study.json, samples.jsonl (one
line per sample, as they finish), robust.json, metrics_hist.png, metrics_box.png,
sensitivity.png, worst_tracking.png, worst_voltages.png, summary.md.

--radius finds instead the design's robustness radius: the largest uniform +-% uncertainty
(every parameter of the table, or of --uncertainty, made uniform +-p %) at which N fresh
plants per level (--samples, default 100) give no chattering, saturated or diverged plant;
plants the scenario cannot run (a path outside the workspace) are infeasible, counted and
excluded.  The search starts at the table's percent (or --percent), doubles or halves to a
bracket, then bisects to --radius-tol points; 0 failures in N plants bound the failure rate
at the radius by 1 - 0.05^(1/N) at 95 % confidence.  Writes DIR/radius.json (JSON key
"radius", its "percent") and prints every level.

Exit codes: 0 completed, 2 bad input or configuration, 3 some samples failed."""

EPILOG = """examples:
  fracctl robust paper-sim2 --samples 200
  fracctl robust paper-sim2 --samples 2000 --percent 20 --scheduler local --out runs/mc
  fracctl robust paper-sim1 --samples 5000 --scheduler tcp://10.0.0.5:8786 --json
  fracctl robust --resume runs/mc
  fracctl robust fracctl-out/tune-paper-sim2/tuned.toml --radius --samples 100
"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the options of ``fracctl robust``."""
    add_scenario(parser, optional="optional with --resume")
    parser.add_argument("--samples", type=integer_arg, default=None, metavar="N",
                        help="number of sampled plants (default 100; with --resume: the "
                             "study's, or more to extend it)")
    parser.add_argument("--seed", type=integer_arg, default=None, help="study seed (default 0)")
    parser.add_argument("--percent", type=float, default=None, metavar="X",
                        help="every uncertain parameter uniform +-X %% (0 <= X < 100)")
    parser.add_argument("--uncertainty", metavar="FILE", default=None,
                        help="TOML file with an [uncertainty] table (per-parameter spreads)")
    add_set(parser, "sim.duration=10")
    parser.add_argument("--scheduler", metavar="ADDRESS", default=None,
                        help="Dask: 'local' (start a LocalCluster) or tcp://HOST:PORT")
    parser.add_argument("--connect-timeout", type=float, default=5.0, metavar="S",
                        help="seconds to wait for a Dask scheduler (default 5)")
    parser.add_argument("--workers", type=integer_arg, default=None,
                        help="processes of the local executor or LocalCluster (default: cores)")
    parser.add_argument("--batch-size", type=integer_arg, default=None, metavar="B",
                        help="simulations per task (default: about 4 tasks per worker, <= 64)")
    add_out(parser, "./fracctl-out/<scenario>-robust")
    parser.add_argument("--resume", metavar="DIR", default=None,
                        help="continue the study in DIR (runs the missing and failed samples)")
    add_json(parser, "robust.json")
    parser.add_argument("--no-figures", action="store_true",
                        help="write no figures (samples, robust.json and summary.md only)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    parser.add_argument("--radius", action="store_true",
                        help="find the largest uniform +-%% uncertainty with no chattering, "
                             "saturated or diverged plant (--samples fresh plants per level)")
    parser.add_argument("--radius-tol", type=float, default=None, metavar="PTS",
                        help="bisection tolerance of --radius in percentage points "
                             "(default 1)")


def _read_uncertainty_file(path: str) -> dict[str, Any]:
    from .._support.io import read_text

    try:
        data = tomllib.loads(read_text(path, "--uncertainty file"))
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"--uncertainty file {path!r} is not valid TOML: {exc}") from exc
    table = data.get("uncertainty", data)
    if not isinstance(table, dict):
        raise ConfigError(f"--uncertainty file {path!r}: [uncertainty] must be a table")
    return table


def _short_summary(res: Any) -> str:
    s = res.summary
    c, f = s["counts"], s["fractions"]

    def pct(x: float) -> str:
        if x is None or (isinstance(x, float) and math.isnan(x)):
            return "n/a"
        return f"{100 * x:.1f} %"

    lines = [
        f"{res.scenario}: {res.samples} plants, seed {res.seed}, executor "
        f"{res.executor.get('name')} ({res.executor.get('slots')} slots), "
        f"{res.timings.get('sims_per_s', float('nan')):.3g} sims/s",
        f"  diverged {c['diverged']} ({pct(f['diverged'])}), saturated {c['saturated']} "
        f"({pct(f['saturated'])}), chattering {c['chattering']} ({pct(f['chattering'])}), "
        f"failed {c['failed']}",
    ]
    for key in (mk.TS_ERROR_MAX_SS_M, mk.JS_ERROR_MAX_SS_RAD, mk.ITAE, mk.U_PEAK_SS_V):
        m = res.metrics.get(key)
        if m:
            lines.append(
                f"  {key}: mean {m['mean']:.4g}, median {m['q50']:.4g}, q95 {m['q95']:.4g}, "
                f"worst {m['worst']:.4g} (sample {m['worst_index']})"
            )
    return "\n".join(lines)


def _check_args(args: argparse.Namespace) -> None:
    """Refuse bad option values before anything is read or built."""
    from ..execution import check_address

    if args.percent is not None and args.uncertainty is not None:
        raise ConfigError("give either --percent or --uncertainty, not both")
    if args.percent is not None and not (0 <= args.percent < 100) or (
        args.percent is not None and not math.isfinite(args.percent)
    ):
        raise ConfigError(f"--percent must be in [0, 100); got {args.percent:g}")
    if args.samples is not None and args.samples < 1:
        raise ConfigError(f"--samples must be a positive integer; got {args.samples}")
    if args.workers is not None and args.workers < 1:
        raise ConfigError(f"--workers must be a positive integer; got {args.workers}")
    if args.batch_size is not None and args.batch_size < 1:
        raise ConfigError(f"--batch-size must be a positive integer; got {args.batch_size}")
    if args.scheduler is not None:
        check_address(args.scheduler)
    if not (args.connect_timeout > 0 and math.isfinite(args.connect_timeout)):
        raise ConfigError(f"--connect-timeout must be > 0; got {args.connect_timeout:g}")


def _resumed_study(args: argparse.Namespace, overrides: dict) -> tuple:
    """(model, uncertainty, seed, samples, out) of ``--resume DIR``: the study's own, which
    :func:`fracctl.robust` restores from DIR/study.json (None here), and ``--samples``."""
    if args.out is not None and Path(args.out) != Path(args.resume):
        raise ConfigError("--resume DIR continues DIR; do not give a different --out")
    if args.scenario is not None or overrides or args.percent is not None \
            or args.uncertainty is not None or args.seed is not None:
        raise ConfigError(
            "--resume DIR takes the scenario, uncertainty and seed from DIR/study.json; "
            "give only --samples (to extend), --scheduler, --workers, --batch-size"
        )
    return None, None, None, args.samples, Path(args.resume)


def _new_study(args: argparse.Namespace, overrides: dict) -> tuple:
    """(model, uncertainty, seed, samples, out) of a new study from the options."""
    from ..problem import as_plant
    from ..problem._uncertainty import Uncertainty
    from ..robustness import study

    if args.scenario is None:
        raise ConfigError("give a SCENARIO (paper-sim1, paper-sim2 or a .toml file), "
                          "or --resume DIR")
    plant = as_plant(args.scenario)  # whichever plant kind reads it (fracctl.problem)
    if overrides:  # --set: dotted keys of the robot's scenario
        from ..fjedr._robust_model import ScenarioModel

        model = ScenarioModel.from_scenario(plant, overrides=overrides)
    else:
        model = plant.study_model()
    if args.percent is not None:
        unc = model.uniform_uncertainty(args.percent)
    elif args.uncertainty is not None:
        unc = Uncertainty.from_dict(_read_uncertainty_file(args.uncertainty), model.known,
                                    model.default_parameters)
    else:
        unc = None
    seed = args.seed if args.seed is not None else 0
    samples = args.samples if args.samples is not None else 100
    if args.out is None:  # the default directory is numbered, an explicit one never overwritten
        out = out_dir(None, fresh_default_dir(default_out_dir(f"{model.name}-robust"),
                                              study.STUDY_FILE))
    else:
        out = out_dir(args.out, Path(args.out))
        refuse_earlier_run(out, study.STUDY_FILE, "robust", resumable=True)
    return model, unc, seed, samples, out


def run(args: argparse.Namespace) -> int:
    """Run ``fracctl robust``; return the exit code."""
    from ..execution import DaskExecutor, LocalExecutor
    from ..robustness import study

    overrides = parse_overrides(args.overrides)
    _check_args(args)
    if args.radius:
        return _run_radius(args, overrides)
    resumed = args.resume is not None
    model, unc, seed, samples, out = (_resumed_study if resumed else _new_study)(args, overrides)
    interrupted_hint(args, out)

    if args.scheduler is not None:
        executor: Any = DaskExecutor(args.scheduler, workers=args.workers,
                                     connect_timeout=args.connect_timeout)
    else:
        executor = LocalExecutor(args.workers)
    before = snapshot(out)
    res = study.robust(
        model, unc, samples=samples, seed=seed, executor=executor,
        **({"resume": out} if resumed else {"out": out}), batch_size=args.batch_size,
        progress=False if args.no_progress else None, figures=not args.no_figures,
    )
    if args.json:
        sys.stdout.write(json.dumps(res.to_dict(), indent=2) + "\n")
    else:
        print(_short_summary(res))
        if res.out is not None:
            print(written_line(res.out, before))
    failed = res.summary["counts"]["failed"]
    if failed:
        print(
            f"fracctl robust: {failed} of {res.samples} samples failed (see {out}/summary.md); "
            f"fracctl robust --resume {out} re-runs them",
            file=sys.stderr,
        )
        return 3
    return 0


def _run_radius(args: argparse.Namespace, overrides: dict) -> int:
    """``fracctl robust SCENARIO --radius``: :func:`fracctl.robustness.radius.
    robustness_radius`, printed and written to DIR/radius.json."""
    import dataclasses

    from .._support.io import to_jsonable, write_json
    from ..execution import DaskExecutor
    from ..fjedr._robust_model import ScenarioModel
    from ..robustness.radius import DEFAULT_RADIUS_TOL, robustness_radius

    if args.resume is not None:
        raise ConfigError("--radius runs fresh samples per level; it does not take --resume")
    if args.scenario is None:
        raise ConfigError("--radius needs a SCENARIO (paper-sim2 or a .toml file)")
    model = ScenarioModel.from_scenario(args.scenario, overrides=overrides)
    scen = model.scenario
    if args.uncertainty is not None:
        from ..problem._uncertainty import Uncertainty

        unc = Uncertainty.from_dict(_read_uncertainty_file(args.uncertainty), model.known,
                                    model.default_parameters)
        scen = dataclasses.replace(scen, uncertainty=unc)
    tol = DEFAULT_RADIUS_TOL if args.radius_tol is None else args.radius_tol
    if not (math.isfinite(tol) and tol > 0):
        raise ConfigError(f"--radius-tol must be > 0 percentage points; got {tol:g}")
    executor: Any = None
    if args.scheduler is not None:
        executor = DaskExecutor(args.scheduler, workers=args.workers,
                                connect_timeout=args.connect_timeout)
    res = robustness_radius(
        scen, samples=args.samples if args.samples is not None else 100,
        seed=args.seed if args.seed is not None else 0, start=args.percent or None, tol=tol,
        executor=executor, workers=args.workers,
        progress=False if args.no_progress else None)
    out = out_dir(args.out, default_out_dir(f"{model.name}-radius"))
    out.mkdir(parents=True, exist_ok=True)
    data = {"scenario": model.name, "radius": res.to_dict()}
    write_json(out / "radius.json", data)
    if args.json:
        sys.stdout.write(json.dumps(to_jsonable(data), indent=2) + "\n")
    else:
        print(res.table())
        print(f"wrote {out / 'radius.json'}")
    return 0
