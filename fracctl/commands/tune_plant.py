"""``fracctl tune --plant TF [--controller FORM] ...``: FO-PID tuning of an FO transfer function.

The plant is text (``"1/(0.8s^2.2+0.5s^0.9+1)"``, ``"exp(-0.1s)/(s+1)"``) or a plant file
written by a run (``DIR/tuned.toml``, read back with its controller as the starting one). The
search is the robot tuner's (:func:`fracctl.tune` with ``plant=``); the files are tuning.json,
tuned.toml, history.jsonl, step.png, control_effort.png, bode.png, nyquist.png and summary.md.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any, cast

from ..errors import ConfigError

#: Candidates evaluated by default for a plant (= ``LTIPlant.default_budget``, which
#: ``fracctl.tune(plant=...)`` uses; tested equal).
PLANT_BUDGET = 400


def add_plant_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the plant options of ``fracctl tune``."""
    g = parser.add_argument_group("FO-PID tuning of a transfer function (--plant)")
    g.add_argument("--plant", metavar="TF", default=None,
                   help="tune an FO-PID for this plant: a transfer function such as "
                        "'1/(0.8s^2.2+0.5s^0.9+1)' or 'exp(-0.1s)/(s+1)', or a plant file "
                        "(DIR/tuned.toml of an earlier run)")
    g.add_argument("--controller", metavar="FORM", default=None,
                   help="fopid (kp, ki, lambda, kd, mu; default), pid, pi-lambda or pd-mu")
    g.add_argument("--horizon", metavar="S", type=float, default=None,
                   help="horizon of the step responses the metrics integrate (default 20 s)")
    g.add_argument("--samples", metavar="N", type=int, default=None,
                   help="samples of each step response (default 2000)")
    g.add_argument("--saturation", metavar="U", type=float, default=None,
                   help="actuator saturation level: adds the constraint u_peak <= U")
    g.add_argument("--filter", metavar="W", type=float, default=None,
                   help="band-limit the derivative at W rad/s (makes peak |u| finite)")
    g.add_argument("--plant-uncertainty", metavar="SPEC", default=None,
                   help="robust design over the plant's uncertainty, e.g. "
                        "'coefficients=10,orders=2,delay=0.1:0.3' (percent; delay range in s), "
                        "or from-fit: the 95 %% box of a model.toml of fracctl identify")


def is_plant_run(args: argparse.Namespace) -> bool:
    """True for ``--plant``, or ``--resume DIR`` of a plant run."""
    if getattr(args, "plant", None) is not None:
        return True
    if args.resume is None:
        return False
    header = _header(Path(args.resume))
    return isinstance(header.get("scenario"), dict) and "plant" in header["scenario"]


def _header(directory: Path) -> dict:
    from ..tuning.resume import resume_header

    return resume_header(directory)


#: Options that change the plant of a resumed run (else the history's plant is taken as is).
_PLANT_OPTIONS = ("controller", "filter", "horizon", "samples", "plant_uncertainty", "delta_s")


def _plant(args: argparse.Namespace, header: dict | None) -> Any:
    """The plant of the options; ``None`` on a resume that changes nothing of the history's
    plant (:func:`fracctl.tune` restores it)."""
    from ..lti._fopid import check_form
    from ..lti._plant import LTIPlant, load_lti
    from ..tuning.resume import resumed_plant

    base: LTIPlant
    if args.plant is None:  # resume: the history's plant
        if all(getattr(args, k) is None for k in _PLANT_OPTIONS):
            return None
        # a resume of a plant run (is_plant_run): its header is read and names an LTIPlant
        base = cast(LTIPlant, resumed_plant(cast(dict, header), args.resume))
    elif args.plant.endswith(".toml") and Path(args.plant).is_file():
        base = load_lti(args.plant)
    else:
        base = LTIPlant(args.plant, "fopid")
    ctrl = base.controller.to_dict()
    if args.controller is not None:
        ctrl = {**ctrl, "form": check_form(args.controller)}
    if args.filter is not None:
        ctrl["omega_f"] = args.filter
    spec = args.plant_uncertainty
    if spec is not None and spec.strip() == "from-fit":
        from ..identify import fitted_uncertainty

        spec = fitted_uncertainty(args.plant)
    uncertainty = parse_uncertainty(spec)
    if uncertainty is None and args.plant is None:  # resume: the history's uncertainty
        uncertainty = base.lti_uncertainty
    return LTIPlant(base.G, ctrl, name=base.name, uncertainty=uncertainty,
                    horizon=base.horizon if args.horizon is None else args.horizon,
                    samples=base.samples if args.samples is None else args.samples,
                    margin=base.margin if args.delta_s is None else args.delta_s)


def parse_uncertainty(text: str | None) -> Any:
    """``coefficients=10,orders=2,delay=0.1:0.3`` -> LTIUncertainty (None for None)."""
    from ..lti._uncertainty import LTIUncertainty

    if text is None:
        return None
    kw: dict[str, Any] = {}
    for part in filter(None, (p.strip() for p in text.split(","))):
        name, sep, value = part.partition("=")
        name = name.strip()
        if name in kw:
            raise ConfigError(f"--plant-uncertainty: {name} is given twice in {text!r}; give "
                              "each once")
        try:
            if name in ("coefficients", "orders") and sep:
                kw[name] = float(value) / 100.0
            elif name == "delay" and sep and ":" in value:
                lo, hi = value.split(":", 1)
                kw["delay"] = (float(lo), float(hi))
            else:
                raise ValueError
        except ValueError:
            raise ConfigError(f"--plant-uncertainty: expected coefficients=PCT, orders=PCT or "
                              f"delay=LO:HI; got {part!r}") from None
        if name in ("coefficients", "orders") and not 0 <= kw[name] < 1:
            raise ConfigError(f"--plant-uncertainty {part}: the spread must be a percent in "
                              "[0, 100) (each coefficient and order keeps its sign); lower it")
    return LTIUncertainty(**kw)


def run_plant(args: argparse.Namespace) -> int:
    """Run ``fracctl tune --plant``; return the exit code."""
    from .._support.io import to_jsonable
    from ..problem._objective import Constraint, as_objective, parse_constraint
    from ..tuning.core import tune
    from ..tuning.resume import resumed_plant
    from ._common import (
        default_out_dir,
        fresh_default_dir,
        interrupted_hint,
        parse_space,
        robust_tuning_options,
        search_options,
    )

    header = _header(Path(args.resume)) if args.resume is not None else None
    plant = _plant(args, header)
    if plant is not None:  # every loop C G outside the stability test: refused before the search
        from ._tune_common import check_loop_gain

        check_loop_gain(plant.G, plant.controller.form, plant.controller.omega_f is not None)
    extra = tuple(parse_constraint(c) for c in args.constraints)
    if args.saturation is not None:
        if not args.saturation > 0 or args.saturation == float("inf"):
            raise ConfigError(f"--saturation must be a finite level > 0 (the largest |u| the "
                              f"actuator gives); got {args.saturation:g}")
        extra += (Constraint("u_peak", "<=", float(args.saturation)),)
    objective = None  # the plant's default, or the history's on --resume
    if header is None or args.objective is not None or extra:
        base = plant if plant is not None else resumed_plant(
            cast(dict, header), args.resume)  # plant is None only on a resume: header read
        objective = as_objective(args.objective, base=base.default_objective())
        objective = objective.with_constraints(extra) if extra else objective
        base.check_objective(objective)
    out = args.out
    if args.resume is None and out is None:
        out = fresh_default_dir(default_out_dir("tune-plant"))
    interrupted_hint(args, args.resume if args.resume is not None else out)
    result = tune(
        plant, space=parse_space(args.space) if args.space else None, objective=objective,
        search=search_options(args, PLANT_BUDGET if args.budget is None else args.budget),
        out=out, resume=args.resume, **robust_tuning_options(args),
    )
    plant = result.reference_scenario
    if args.json:
        data = {**result.to_dict(), **plant.tuning_entries(result)}
        print(json.dumps(to_jsonable(data), indent=2, allow_nan=False))
    else:
        c = result.counts
        metric = result.settings["objective"]["metric"]
        print(plant.table(result))
        print()
        print(f"tuned/starting {metric} = {result.ratio:.3g}; {c['evaluated']} candidates "
              f"({c['rejected']} rejected by the stability gate before any time response, "
              f"{c['from_history']} from the history), {result.timings['total_s']:.1f} s")
        print(f"wrote {result.out}/tuning.json, tuned.toml, history.jsonl, summary.md, figures")
    sys.stdout.flush()
    return 0
