"""FO-PID tuning of an FO transfer function: parser, controller forms, gate, metrics, tuner, CLI.

References: closed forms (first-order loops), python-control margins and step on integer-order
loops, Podlubny's controller on G2, the critical gain of a delayed loop.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys

import control
import numpy as np
import pytest
from _tuning import flat_tune

from fracctl.errors import ConfigError, FracctlError, ParseError, TuningError
from fracctl.fotf import exp, s
from fracctl.fotf.parse import parse_tf
from fracctl.lti._fopid import FOPID
from fracctl.lti._loop import loop_gate, loop_metrics
from fracctl.lti._plant import SEARCH_RESOLUTION, LTIPlant, load_lti
from fracctl.problem._objective import Constraint, Objective
from fracctl.problem._plant import Plant

pytestmark = pytest.mark.slow  # seconds per test (pytest -m 'not slow': the quick loop)

G2 = "1/(0.8s^2.2+0.5s^0.9+1)"


@pytest.mark.parametrize("text, expected", [
    (G2, 1 / (0.8 * s**2.2 + 0.5 * s**0.9 + 1)),
    ("(-2s^0.63+4)/(2s^3.501+1.5)", (-2 * s**0.63 + 4) / (2 * s**3.501 + 1.5)),
    ("2 exp(-0.1s)/(3s+1)^2", 2 * exp(-0.1 * s) / (3 * s + 1) ** 2),
    ("s**-0.5 + 1/(s^(9/5)+1)", s**-0.5 + 1 / (s**1.8 + 1)),
])
def test_parser_builds_the_same_transfer_function(text, expected):
    G = parse_tf(text)
    pts = np.array([0.3 + 0.7j, 2.0j, 5.0])
    np.testing.assert_allclose(G(pts), expected(pts), rtol=1e-13)
    assert parse_tf(str(G)) == G  # str reads back


@pytest.mark.parametrize("text, pos", [("1/(s+", 5), ("1/(0.8s^2.2+)", 12), ("1/(s q)", 5),
                                       ("exp(0.1s)", 4), ("1/0", 3)])
def test_parser_errors_give_the_position(text, pos):
    with pytest.raises(ParseError) as info:
        parse_tf(text)
    assert info.value.position == pos and f"position {pos}" in str(info.value)


def test_controller_forms_fix_their_values():
    assert FOPID("pid", kp=2, ki=3, lam=0.5, kd=1, mu=0.7).values == {
        "kp": 2.0, "ki": 3.0, "lambda": 1.0, "kd": 1.0, "mu": 1.0}
    assert FOPID("pd-mu", kp=2, ki=3, kd=1, mu=0.7).params == {"kp": 2.0, "kd": 1.0, "mu": 0.7}
    C = FOPID("fopid", 2, 3, 0.5, 4, 0.7).transfer_function()
    z = 1.3 + 0.4j
    assert abs(C(z) - (2 + 3 * z**-0.5 + 4 * z**0.7)) < 1e-12
    with pytest.raises(ConfigError, match="pidd"):
        FOPID("pidd")
    with pytest.raises(ConfigError, match="mu must be in"):
        FOPID("fopid", mu=2.5)


def test_first_order_loop_metrics_match_closed_forms():
    # G = 1/(s+1), C = kp + ki/s with ki = kp: L = kp/s, T = kp/(s+kp): y = 1 - exp(-kp t)
    k = 2.0
    t = np.linspace(0, 10, 4001)
    m = loop_metrics(1 / (s + 1), k + k / s, t)
    assert m["itae"] == pytest.approx(1 / k**2, rel=1e-5)  # int t e^{-kt} dt
    assert m["iae"] == pytest.approx(1 / k, rel=1e-5)
    assert m["ise"] == pytest.approx(1 / (2 * k), rel=5e-5)  # trapezoid and first samples: h^2
    assert m["overshoot"] == pytest.approx(0.0, abs=1e-7)
    assert m["settling_time"] == pytest.approx(math.log(50) / k, abs=2 * t[1])
    assert m["pm"] == pytest.approx(90.0, abs=1e-6) and m["gm"] == math.inf
    assert m["ms"] == pytest.approx(1.0, abs=1e-5)  # sup |s/(s+k)| = 1 at omega -> inf
    assert m["u_peak"] == pytest.approx(k, rel=1e-6)  # u = k (proper C: peak at t = 0)


def test_integer_loop_margins_and_step_agree_with_python_control():
    G = 1 / (s**3 + 3 * s**2 + 3 * s + 1)
    C = 1.5 + 0.4 / s + 0.8 * s
    t = np.linspace(0, 30, 6001)
    m = loop_metrics(G, C, t)
    L = control.tf([0.8, 1.5, 0.4], [1, 3, 3, 1, 0])
    gm, pm, _, _, _, _ = control.stability_margins(L)
    assert m["pm"] == pytest.approx(pm, abs=1e-6)
    assert m["gm"] == pytest.approx(20 * math.log10(gm), abs=1e-6)
    y = control.step_response(control.feedback(L), t).outputs
    e = np.abs(1 - y)
    assert m["itae"] == pytest.approx(np.trapezoid(t * e, t), rel=1e-6)


def test_podlubny_controller_on_g2():
    C = 20.5 + 3.7343 * s**1.15
    G = parse_tf(G2)
    gate = loop_gate(G, C, 0.1)
    assert gate["verdict"] == "stable" and gate["margin"] > 0.1
    m = loop_metrics(G, C, np.linspace(0, 20, 2001))
    assert m["ss_error"] == pytest.approx(1 / 21.5, rel=1e-9)  # PD: T(0) = 20.5/21.5
    assert 44 < m["pm"] < 45  # Podlubny's design sits just below 45 deg with the exact G2


def test_delayed_loop_gate_uses_the_critical_gain():
    G = exp(-1.0 * s) / (s + 1)
    assert loop_gate(G, 2.2 + 0 * s, 1e-3)["verdict"] == "stable"
    assert loop_gate(G, 2.3 + 0 * s, 1e-3)["verdict"] == "unstable"


def test_plant_protocol_and_file_round_trip(tmp_path):
    p = LTIPlant(G2, "pd-mu", horizon=10, samples=1000)
    assert isinstance(p, Plant)
    assert p.parameters() == {"kp": 1.0, "kd": 0.5, "mu": 0.5}
    q = p.with_parameters({"kp": 20.5, "kd": 3.7343, "mu": 1.15}).write(tmp_path / "c.toml")
    back = load_lti(tmp_path / "c.toml")
    assert back.parameters() == {"kp": 20.5, "kd": 3.7343, "mu": 1.15}
    assert back.G == p.G and back.horizon == 10
    assert back.metrics() == q.metrics()
    out = p.evaluator().build()([{"kp": 20.5, "kd": 3.7343, "mu": 1.15}])[0]
    # the search evaluates at omega_gc h <= SEARCH_RESOLUTION (the reports at 0.05)
    assert out["status"] == "ok" and out["metrics"]["itae"] == pytest.approx(
        q.metrics(SEARCH_RESOLUTION)["itae"]) == pytest.approx(q.metrics()["itae"], rel=1e-4)


def test_tune_g2_meets_the_constraint_and_beats_podlubny(tmp_path):
    obj = Objective("itae", (Constraint("pm", ">=", 45.0), Constraint("diverged", "==", False)))
    res = flat_tune(plant=G2, objective=obj, budget=40, out=tmp_path, progress=False,
                       workers=1)
    tuned = res.comparison["tuned"]["metrics"]
    assert tuned["pm"] >= 45.0
    podlubny = loop_metrics(parse_tf(G2), 20.5 + 3.7343 * s**1.15, np.linspace(0, 20, 2000))
    assert tuned["itae"] < podlubny["itae"]
    data = json.loads((tmp_path / "tuning.json").read_text())
    assert set(data["params"]) == {"kp", "ki", "lambda", "kd", "mu"}
    assert data["itae"]["tuned"] == pytest.approx(tuned["itae"])
    assert data["itae"]["start"] == pytest.approx(res.comparison["paper"]["metrics"]["itae"])
    assert load_lti(tmp_path / "tuned.toml").metrics()["itae"] == pytest.approx(tuned["itae"])
    for name in ("step", "control_effort", "bode", "nyquist"):
        assert (tmp_path / f"{name}.png").stat().st_size > 10_000
    assert "open-loop stable" in (tmp_path / "summary.md").read_text()


def test_no_stabilising_controller_is_a_tuning_error():
    space = {"kp": (0.01, 0.5), "ki": (0.01, 1.0), "lambda": (0.5, 1.5)}
    with pytest.raises(TuningError, match="no stable candidate"):
        flat_tune(plant="1/(s-1)", controller="pi-lambda", space=space, budget=12,
                     progress=False, workers=1)


def test_open_loop_unstable_plant_is_tuned_and_said_so(tmp_path):
    res = flat_tune(plant="1/(s^1.5-1)", controller="fopid", budget=30, out=tmp_path,
                       progress=False, workers=1)
    assert res.comparison["tuned"]["verdicts"]["closed loop"] == "stable"
    data = json.loads((tmp_path / "tuning.json").read_text())
    assert data["open_loop"]["stable"] is False and "unstable" in data["open_loop"]["note"]


@pytest.mark.parametrize("args, words", [
    (["--plant", "1/(s+"], ["position 5"]),
    (["--plant", "s^2/(s+1)"], ["proper"]),
    (["--plant", "exp(0.1s)/(s+1)"], ["non-causal"]),
    (["--plant", "1/0"], ["divide", "0"]),
    (["--plant", "1/(s+1)", "--controller", "pidd"], ["fopid", "pidd"]),
    (["--plant", "1/(s+1)", "--constraint", "foo>=3"], ["unknown quantity", "foo"]),
])
def test_cli_bad_input_is_one_line_and_exit_2(args, words, tmp_path):
    r = subprocess.run([sys.executable, "-m", "fracctl", "tune", *args, "--out",
                        str(tmp_path / "x"), "--no-progress"], capture_output=True, text=True)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and all(w in lines[0] for w in words), r.stderr


def test_fracctl_error_for_bad_plants():
    for bad in ("s/(s^0.5+1)", "0*s"):
        with pytest.raises(FracctlError):
            LTIPlant(bad)


@pytest.mark.slow
def test_robust_design_over_the_plant_box_is_certified(tmp_path):
    from fracctl.lti._robust import LTIRobustGate, box_ranges
    from fracctl.lti._uncertainty import LTIUncertainty

    unc = LTIUncertainty(coefficients=0.1, orders=0.02)
    p = LTIPlant(G2, "pd-mu", uncertainty=unc)
    box = box_ranges(p.G, unc)
    assert box["den.c0"] == pytest.approx((0.72, 0.88)) and box["den.a0"] == pytest.approx(
        (2.2 * 0.98, 2.2 * 1.02))
    assert LTIPlant(G2).robust() is None  # no uncertainty: the tuner stays nominal
    assert p.robust() is p
    gate = LTIRobustGate(p, p.parameters())
    rep = gate("k", {"kp": 20.5, "kd": 3.7343, "mu": 1.15})
    worst = rep["worst plant"]
    assert worst["margin"] <= rep["closed loop"]["margin"]  # the box holds a worse plant
    again = p.with_parameters({"kp": 20.5, "kd": 3.7343, "mu": 1.15, **worst["plant"]})
    assert loop_gate(again.G, again.controller.transfer_function(), p.threshold)["margin"] == \
        pytest.approx(worst["margin"])
    obj = Objective("itae", (Constraint("pm", ">=", 45.0), Constraint("diverged", "==", False)))
    res = flat_tune(plant=p, objective=obj, budget=12, out=tmp_path, progress=False,
                       certify=8, plant_samples=1, workers=1)
    assert res.settings["mode"] == "robust" and res.certification["samples"] == 8
    assert res.certification["tuned"]["fractions"]["diverged"] == 0.0
    assert "## Certification" in (tmp_path / "summary.md").read_text()


def test_resuming_a_robust_plant_run_keeps_its_uncertainty_and_reevaluates_nothing(
        tmp_path, capsys):
    from fracctl._support.io import read_jsonl
    from fracctl.cli import main

    out = tmp_path / "run"
    argv = ["tune", "--plant", G2, "--controller", "pd-mu", "--plant-uncertainty",
            "coefficients=10,orders=2", "--budget", "6", "--plant-samples", "1",
            "--certify", "4", "--risk", "max", "--no-progress", "--no-figures"]
    assert main([*argv, "--out", str(out)]) == 0
    first = json.loads((out / "tuning.json").read_text())
    assert first["settings"]["mode"] == "robust" and first["settings"]["robust"]["risk"] == "max"
    capsys.readouterr()
    assert main(["tune", "--resume", str(out), "--budget", "6", "--no-progress",
                 "--no-figures", "--certify", "4"]) == 0
    assert "6 from the history" in capsys.readouterr().out
    again = json.loads((out / "tuning.json").read_text())
    assert again["settings"]["mode"] == "robust"
    assert again["settings"]["robust"] == first["settings"]["robust"]
    assert again["counts"]["simulated"] == 0 and again["params"] == first["params"]
    assert again["certification"]["uncertainty"] == first["certification"]["uncertainty"]
    header = read_jsonl(out / "history.jsonl")[0]
    assert header["scenario"]["uncertainty"] == {"coefficients": 0.1, "orders": 0.02,
                                                 "delay": None}
    # the robust options of the robot tuner hold for a plant too
    assert main([*argv[:-2], "--risk", "q99", "--out", str(tmp_path / "bad")]) == 2
    err = capsys.readouterr().err
    assert "q99" in err and "q95" in err and len(err.strip().splitlines()) == 1


def test_an_impossible_plant_uncertainty_exits_1_saying_what_to_change(capsys, tmp_path):
    from fracctl.cli import main

    base = ["tune", "--plant", G2, "--budget", "6", "--no-progress", "--no-figures",
            "--certify", "0"]
    code = main([*base, "--plant-uncertainty", "coefficients=90,orders=40", "--out",
                 str(tmp_path / "a")])
    err = capsys.readouterr().err.strip()
    assert code == 1 and len(err.splitlines()) == 1
    assert "narrow --plant-uncertainty (coefficients +-90 %, orders +-40 %)" in err
    assert "lower --delta-s (now 0.1 rad)" in err and "--delta " not in err
    assert main([*base, "--plant-uncertainty", "orders=150", "--out", str(tmp_path / "b")]) == 2
    err = capsys.readouterr().err.strip()
    assert "orders=150" in err and "[0, 100)" in err and len(err.splitlines()) == 1


def test_a_delay_range_is_certified_and_each_plant_meets_its_own_threshold(tmp_path):
    # a delay range puts delayed plants (threshold: the relative distance 1e-3) into the box
    # of an undelayed plant (threshold: the angle margin); the certification's samples carry
    # the delay as a scalar (it used to break the study's JSON)
    from fracctl.lti._robust import LTIRobustGate
    from fracctl.lti._uncertainty import LTIUncertainty

    p = LTIPlant(G2, "pd-mu", uncertainty=LTIUncertainty(coefficients=0.05, delay=(0.1, 0.2)))
    rep = LTIRobustGate(p, p.parameters())("k", {"kp": 2.0, "kd": 1.0, "mu": 0.9})
    assert rep["closed loop"]["threshold"] == pytest.approx(0.1)
    worst = rep["worst plant"]
    expected = 1e-3 if worst["plant"].get("delay", 0.0) else 0.1
    assert worst["threshold"] == pytest.approx(expected)
    res = flat_tune(plant=p, budget=6, out=tmp_path, progress=False, certify=4,
                       plant_samples=1, workers=1, figures=False)
    cert = res.certification
    assert cert["samples"] == 4 and cert["starting"] == "starting gains"
    assert cert["itae_unit"] == "s^2"
    # the FO-PID certification checks the run's constraints, nothing of the robot's
    assert cert["kind"] == "fo-plant" and "diverged == False" in cert["constraints"]
    assert "chattering" not in cert["tuned"]["fractions"]
    text = p.table(res)
    assert "certification (seed" in text and "chatter" not in text
