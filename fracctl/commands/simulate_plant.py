"""``fracctl simulate DIR/tuned.toml`` of a ``tune --plant`` run: its closed loop again.

A plant file (a TOML file with a ``[plant]`` table, as ``tune --plant`` writes tuned.toml) is
not a robot scenario: its unit-step response under its controller is computed exactly as the
tuner scored it (:meth:`fracctl.lti.LTIPlant.simulate`) and written as result.json
(``plant``, ``metrics``), signals.npz (``t``, ``y``, ``u``) and the step, control-effort, Bode
and Nyquist figures, so that the run's metrics are reproduced.
"""

from __future__ import annotations

import argparse
import tomllib
from pathlib import Path
from typing import Any

from ..errors import ConfigError, FracctlError

__all__ = ["is_plant_file", "simulate_plant"]


def is_plant_file(text: str) -> bool:
    """True when ``text`` names a TOML file with a ``[plant]`` table and no ``[robot]``."""
    from .._support.io import read_text

    path = Path(text)
    try:
        if path.suffix != ".toml" or not path.is_file():
            return False
        data = tomllib.loads(read_text(path, "scenario file"))
    except (OSError, ValueError, RecursionError, FracctlError, tomllib.TOMLDecodeError):
        return False  # the scenario loader says what is wrong with it
    return isinstance(data.get("plant"), dict) and "robot" not in data


def simulate_plant(args: argparse.Namespace) -> tuple[Path, Any, dict]:
    """Simulate the plant file ``args.scenario``; return (out, run, snapshot before writing).

    Raises
    ------
    ConfigError
        ``--set`` given (a plant file has no scenario settings), or a bad file.
    """
    from .._support.io import write_json, write_npz
    from ..lti import load_lti
    from ._common import SIMULATE_RESULT as RESULT_NAME
    from ._common import (
        default_out_dir,
        fresh_default_dir,
        out_dir,
        refuse_earlier_run,
        snapshot,
    )

    if args.overrides:
        raise ConfigError(f"--set does not apply to the plant file {args.scenario!r}: it has "
                          "no scenario settings; edit the file, or tune again with --plant")
    plant = load_lti(args.scenario)
    if args.out is None:
        out = out_dir(None, fresh_default_dir(default_out_dir(plant.name), RESULT_NAME))
    else:
        out = out_dir(args.out, Path(args.out))
        refuse_earlier_run(out, RESULT_NAME, "simulate", resumable=False)
    before = snapshot(out)
    run = plant.simulate()
    write_npz(out / "signals.npz", t=run.t, y=run.y, u=run.u)
    figures = {} if args.no_figures else plant.write_figures({"tuned": run}, out)
    write_json(out / RESULT_NAME, {"plant": plant.to_dict(), "metrics": run.metrics,
                                   "source": str(args.scenario), "figures": figures})
    return out, run, before


def plant_summary(run: Any) -> str:
    """A few lines: the plant, its controller and the headline metrics."""
    m = run.metrics
    lines = [f"{run.plant.G} under {run.plant.controller.form}: step response over "
             f"{run.t[-1]:g} s"]
    for key, unit in (("itae", ""), ("iae", ""), ("overshoot", "%"), ("settling_time", "s"),
                      ("u_peak", ""), ("pm", "deg"), ("gm", "dB"), ("ms", "")):
        if m.get(key) is not None:
            lines.append(f"  {key}: {float(m[key]):.4g} {unit}".rstrip())
    return "\n".join(lines)
