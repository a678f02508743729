"""The public API: every exported name resolves, and functions are not shadowed by modules."""

from __future__ import annotations

import importlib
import inspect
import subprocess
import sys

import pytest

import fracctl


def test_every_exported_name_resolves():
    for name in fracctl.__all__:
        assert getattr(fracctl, name) is not None, name
    for name in fracctl._SUBMODULES:
        assert inspect.ismodule(importlib.import_module(f"fracctl.{name}")), name


def test_functions_stay_functions_after_their_modules_are_imported():
    importlib.import_module("fracctl.fjedr.simulation")
    importlib.import_module("fracctl.tuning")
    importlib.import_module("fracctl.robustness")
    for name in ("simulate", "tune", "robust", "check_stability"):
        assert inspect.isfunction(getattr(fracctl, name)), name


def test_stability_check_does_not_load_casadi():
    code = (
        "import sys, fracctl; r = fracctl.check_stability('70s^1.8+1400s+2000'); "
        "print(r.verdict, 'casadi' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.stdout.split() == ["stable", "False"], out.stderr


def test_every_entry_point_takes_a_path(tmp_path):
    """as_scenario: a Scenario, a built-in name, a str path and a PathLike are all accepted."""
    from pathlib import Path

    import fracctl
    from fracctl.fjedr._scenario import as_scenario, load_scenario

    sc = load_scenario("paper-sim2").with_overrides({"sim.duration": 0.2, "sim.t_ss": 0.1})
    path = Path(sc.to_toml(tmp_path / "short.toml"))
    assert as_scenario(path) == as_scenario(str(path)) == load_scenario(path)
    res = fracctl.simulate(path, signals=False)
    assert res.scenario == load_scenario(path) and not res.metrics["diverged"]
    assert fracctl.fjedr.design.analyse(path).scenario == sc.name
    with pytest.raises(fracctl.errors.ConfigError, match="got int"):
        as_scenario(3)
