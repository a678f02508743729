"""``fracctl identify DATA --time COL --input COL --output COL``: an FO model from measured data.

Reads a CSV (header row) or NPZ record, fits the templates (default fopdt, fo1, fo2; the one
the information criterion prefers is kept) by the exact convolution-quadrature response, and
writes identification.json, model.toml (``fracctl tune --plant DIR/model.toml``), fit.png,
residuals.png, bode.png and summary.md. With ``--frequency COL --magnitude COL --phase COL``
a frequency response is fitted instead (log magnitude and phase).
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from pathlib import Path
from typing import Any

from ..errors import ConfigError

HELP = "identify an FO model (fopdt, fo1, fo2 or your template) from measured data"

DESCRIPTION = """Identify a fractional-order model from a step test, a PRBS test or a measured
frequency response. The start of the record is the operating point: deviations from u(0) and
from the output's mean before the input changes are fitted, unless --input-baseline or
--output-baseline are given; a step switched on at the first sample needs --input-baseline
(the value before the step). The result carries standard errors, 95 % intervals, RMSE, the
NRMSE fit percentage (as MATLAB's compare) and a --plant-uncertainty box:
`fracctl tune --plant DIR/model.toml --plant-uncertainty from-fit` designs for it."""

EPILOG = """examples:
  fracctl identify step.csv --time t --input u --output y --input-baseline 0
  fracctl identify heater.csv --time t --input P --output T --model fo1 --split 0.5
  fracctl identify rec.npz --time t --input u --output y \\
      --model "K/(a s^alpha + 1) exp(-L s)" --free K,a,alpha=0.1:2,L
  fracctl identify frd.csv --frequency w --magnitude mag --phase phase_deg

exit codes: 0 identified, 1 the fit did not converge (its best point is written), 2 bad input
"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the options of ``fracctl identify``."""
    from ._common import add_json, add_out

    parser.add_argument("data", metavar="DATA", help="a CSV file with a header row, or an NPZ")
    g = parser.add_argument_group("time-domain record")
    g.add_argument("--time", metavar="COL", help="the time column [s]")
    g.add_argument("--input", metavar="COL", help="the input column")
    g.add_argument("--output", metavar="COL", help="the output column")
    g.add_argument("--input-baseline", metavar="U0", type=float, default=None,
                   help="the input's operating point (default: its first sample)")
    g.add_argument("--output-baseline", metavar="Y0", type=float, default=None,
                   help="the output's operating point (default: its mean before the input "
                        "first changes, y(0) when it changes at once)")
    g.add_argument("--split", metavar="F", type=float, default=None,
                   help="fit the first fraction F of the record, validate on the rest")
    g.add_argument("--dropna", action="store_true",
                   help="drop rows with NaN or infinite samples (default: refuse them)")
    f = parser.add_argument_group("frequency response (instead of --time/--input/--output)")
    f.add_argument("--frequency", metavar="COL", help="the frequency column [rad/s]")
    f.add_argument("--magnitude", metavar="COL", help="the magnitude column (absolute)")
    f.add_argument("--phase", metavar="COL", help="the phase column [deg]")
    f.add_argument("--real", metavar="COL", help="the real part (instead of magnitude/phase)")
    f.add_argument("--imag", metavar="COL", help="the imaginary part")
    m = parser.add_argument_group("model")
    m.add_argument("--model", metavar="TEMPLATE", default=None,
                   help="fopdt, fo1, fo2 or transfer-function text with free names "
                        "(default: all three templates, the criterion chooses)")
    m.add_argument("--free", metavar="NAMES", default=None,
                   help="free parameters of a text template with optional bounds, "
                        "e.g. K,a,alpha=0.1:2,L")
    m.add_argument("--start", metavar="NAME=V,...", default=None,
                   help="starting values, e.g. alpha=0.8,L=0.2 (inside the bounds)")
    m.add_argument("--criterion", choices=("aic", "bic"), default="aic",
                   help="information criterion that chooses the template (default aic)")
    m.add_argument("--bootstrap", metavar="N", type=int, default=0,
                   help="parametric-bootstrap refits for percentile intervals (default 0)")
    m.add_argument("--seed", metavar="S", type=int, default=0, help="seed of the bootstrap")
    m.add_argument("--max-evaluations", metavar="N", type=int, default=None,
                   help="model evaluations per start before the fit gives up (default 400)")
    add_out(parser, "./fracctl-out/identify-<DATA name>")
    add_json(parser, "identification.json")
    parser.add_argument("--no-figures", action="store_true", help="write no figures")


def _starts(text: str | None) -> dict[str, float] | None:
    if text is None:
        return None
    out = {}
    for part in filter(None, (p.strip() for p in text.split(","))):
        name, sep, value = part.partition("=")
        try:
            out[name.strip()] = float(value)
        except ValueError:
            sep = ""
        if not sep:
            raise ConfigError(f"--start: expected NAME=VALUE; got {part!r}")
    return out


def _refuse_time_options(args: argparse.Namespace) -> None:
    """A frequency response takes none of the time-domain options: name those given."""
    given = [f"--{k.replace('_', '-')}" for k in ("time", "input", "output", "split",
                                                   "input_baseline", "output_baseline")
             if getattr(args, k) is not None] + (["--bootstrap"] if args.bootstrap else [])
    if given:
        raise ConfigError(f"{', '.join(given)} apply to a time-domain record, not to a "
                          "frequency response (--frequency); leave them out")


def _identify(args: argparse.Namespace) -> Any:
    from ..identify import identify
    from ..identify._data import columns
    from ..identify._frequency import frequency_from_file, identify_frequency

    opts = {"model": args.model, "free": args.free, "start": _starts(args.start),
            "criterion": args.criterion, "max_evaluations": args.max_evaluations}
    if args.frequency is not None:
        _refuse_time_options(args)
        omega, response = frequency_from_file(args.data, args.frequency, args.magnitude,
                                              args.phase, args.real, args.imag,
                                              dropna=args.dropna)
        return identify_frequency(omega, response, **opts)
    missing = [f"--{k}" for k in ("time", "input", "output") if getattr(args, k) is None]
    if missing:
        raise ConfigError(f"a time-domain record needs {', '.join(missing)} (the column "
                          "names), or --frequency/--magnitude/--phase for a frequency response")
    t, u, y = columns(args.data, args.time, args.input, args.output,
                      roles=("time", "input", "output"))
    return identify(t, u, y, **opts, split=args.split, input_baseline=args.input_baseline,
                    output_baseline=args.output_baseline, dropna=args.dropna,
                    bootstrap_samples=args.bootstrap, seed=args.seed,
                    names={"time": args.time, "input": args.input, "output": args.output})


def run(args: argparse.Namespace) -> int:
    """Identify, write the files; 0, or 1 when the fit did not converge."""
    from ..identify import ConvergenceWarning
    from ._common import default_out_dir, out_dir, snapshot, written_line

    out = out_dir(args.out, default_out_dir(f"identify-{Path(args.data).stem}"))
    before = snapshot(out)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        result = _identify(args)
    result.write(out, figures=not args.no_figures)
    if args.json:
        from .._support.io import to_jsonable

        print(json.dumps(to_jsonable(result.to_dict()), indent=2, allow_nan=False))
    else:
        print(_table(result))
        print(written_line(out, before))
    sys.stdout.flush()
    if not result.converged:
        print(f"fracctl identify: error: the {result.template} fit did not converge "
              f"({result.info.get('solver', '')}); its best point is in "
              f"{out}/identification.json (raise --max-evaluations or give --start)",
              file=sys.stderr)
        return 1
    return 0


def _table(r: Any) -> str:
    lines = [f"model ({r.template}, {r.criterion.upper()}): {r.model}"]
    for k, v in r.params.items():
        lo, hi = r.ci95[k]
        lines.append(f"  {k:<6} {v:>11.5g}  +- {r.stderr[k]:<10.3g} 95 % [{lo:.5g}, {hi:.5g}]")
    text = f"RMSE {r.rmse:.4g}, fit {r.fit_percent:.2f} %"
    if r.validation:
        text += (f"; held out: RMSE {r.validation['rmse']:.4g}, fit "
                 f"{r.validation['fit_percent']:.2f} %")
    lines.append(text)
    others = [c for c in r.candidates if "skipped" not in c]
    if len(others) > 1:
        lines.append("candidates: " + ", ".join(
            f"{c['template']} RMSE {c['rmse']:.4g} {r.criterion.upper()} {c[r.criterion]:.1f}"
            for c in others))
    if r.plant_uncertainty:
        lines.append(f"plant uncertainty: {r.plant_uncertainty}")
    return "\n".join(lines)
