"""Robust tuning (the default of fracctl.tune): the design-check gate over the uncertainty box,
candidate x plant simulations on the robust executors, certification, honest output.

Tiny budgets and a 2 s horizon; gamma is searched continuously (one compiled simulator takes
every gamma at run time).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from _tuning import flat_tune

from fracctl._support.io import read_jsonl
from fracctl.cli import main
from fracctl.errors import ConfigError
from fracctl.fjedr import design
from fracctl.fjedr._params import tunable_values, with_values
from fracctl.fjedr._plantset import LinearGate, UncertaintyBox
from fracctl.fjedr._scenario import load_scenario
from fracctl.fjedr.simulation import simulate
from fracctl.problem._space import SearchSpace, as_space
from fracctl.tuning.plant_eval import RISK_MEASURES, aggregate, risk
from fracctl.tuning.robust_setup import binding_constraint, bound_warnings

pytestmark = pytest.mark.slow  # seconds per test (pytest -m 'not slow': the quick loop)

try:  # the real cluster of tests/test_dask_cluster.py: a dask scheduler + two dask workers
    from test_dask_cluster import cluster  # noqa: F401
except pytest.skip.Exception:  # distributed is not installed
    pass

SHORT = {"sim.duration": "2", "sim.t_ss": "1"}
#: outer gains that pass the design check on the nominal plant (a robust run of paper-sim2)
GAINS = {"controller.kd": "157.1", "controller.kp": "768.2", "controller.ki": "17420",
         "controller.gamma": "0.7"}
SPACE = {"kd": (60.0, 400.0), "kp": (200.0, 3000.0), "ki": (2000.0, 5e4),
         "gamma": (0.62, 0.78), "R_hat_frac": (0.4, 0.8)}
#: the seed of the small runs (with 10 candidates, some pass the gate)
SEED = 4


def _scenario(**extra):
    return load_scenario("paper-sim2").with_overrides({**SHORT, **GAINS, **extra})


def _gate(sc):
    ref = tunable_values(sc)
    return LinearGate(sc, UncertaintyBox(sc), lambda c: with_values(sc, {**ref, **c}))


class Counting:
    """Stand-in evaluator: records what it is asked to simulate."""

    def __init__(self):
        self.seen = []

    def __call__(self, cands):
        self.seen += [dict(c) for c in cands]
        return [{"itae": 1.0, "u_peak_ss_V": 20.0, "saturated_fraction_ss": 0.0,
                 "chatter": 0.0, "diverged": False} for _ in cands]


# ------------------------------------------------------------------------------- the gate
def test_design_margins_say_pass_exactly_when_check_joint_has_no_warning():
    sc = _scenario()
    gate = _gate(sc)
    rng = np.random.default_rng(3)
    verdicts = []
    for k in range(16):
        cand = {"kd": float(rng.uniform(40, 600)), "kp": float(rng.uniform(100, 3000)),
                "ki": float(rng.uniform(500, 4e4)), "R_hat_frac": float(rng.uniform(0.5, 0.95))}
        scen = gate.apply(cand)
        u = rng.uniform(-1, 1, gate.box.dim) if k % 2 else np.zeros(gate.box.dim)
        for jc, m in gate.exact(scen, u):
            ok = m["stable"] and m["outer"] >= gate.zmin and m["inner"] >= gate.zin
            assert ok == jc.passed, (cand, jc.warnings, m)
            verdicts.append(ok)
    assert any(verdicts) and not all(verdicts)  # both outcomes were exercised


def test_the_design_check_judges_roots_whatever_route_locates_them():
    # gamma continuous: the Riemann-sheet test and zero tracking (the only route for, e.g.,
    # gamma = 0.6834) locate the same s-plane zeros, and the check judges only those; the
    # full loop at gamma = 0.65 (m = 20, a w-polynomial of degree 173) goes to zero tracking
    from fracctl.fjedr._plantset import design_margins

    gate = _gate(_scenario())
    plants, kappas = gate.joint_plants(np.zeros(gate.box.dim))
    for gamma, route in ((0.7, "riemann-sheet"), (0.65, "zero-tracking")):
        scen = gate.apply({"gamma": gamma, "R_hat_frac": 0.65})
        inner, outer = gate._gains(scen, kappas)
        by = {}
        for how, opts in (("default", {}), ("zero-tracking", {"method": "zero-tracking"}),
                          ("riemann-sheet", {"method": "riemann-sheet", "max_degree": 1000})):
            by[how] = design.check_joint(plants[1], inner[1], outer[1], h=gate.h,
                                         margins=False, **opts)
        assert by["default"].loops["full"].report.method == route
        for how in ("zero-tracking", "riemann-sheet"):
            assert design_margins(by[how]) == pytest.approx(design_margins(by["default"]),
                                                            abs=1e-9)
            for key in ("rigid", "flexible", "full"):
                ref = sorted((m.value for m in by["default"].loops[key].roots
                              if abs(m.value) < 1e4), key=abs)  # the hold's real pole aside
                got = sorted((m.value for m in by[how].loops[key].roots
                              if abs(m.value) < 1e4), key=abs)
                assert np.allclose(got, ref, rtol=1e-8), (gamma, how, key)


def test_the_gate_finds_plants_worse_than_random_sampling():
    sc = _scenario()
    gate = _gate(sc)
    cand = {"R_hat_frac": 0.6}
    rep = gate("k", cand)
    least = min(c["value"] - c["threshold"] for c in rep["plant set"]["criteria"])
    scen = gate.apply(cand)
    rng = np.random.default_rng(0)
    sampled = []
    for _ in range(24):
        checks = gate.exact(scen, rng.uniform(-1, 1, gate.box.dim))
        sampled.append(min(min(m["outer"] - gate.zmin, m["inner"] - gate.zin)
                           for _, m in checks))
    assert least <= min(sampled) + 1e-12
    assert least < min(c["value"] - c["threshold"] for c in rep["nominal"]["criteria"])


def test_a_vertex_unstable_candidate_is_rejected_before_any_simulation(tmp_path):
    # R +-20 %: with R_hat = 0.8 R_nom the nominal inner loop is damped (0.18) but the plant
    # R = 0.8 R_nom has R_hat/R = 1 (an unstable electromechanical mode)
    sc = _scenario(**{"uncertainty.parameters": '["motors.R"]', "uncertainty.percent": "20"})
    sim = Counting()
    flat_tune(sc, space={"R_hat_frac": (0.6, 0.86)}, budget=8, seed=0, evaluator=sim,
                 progress=False, certify=0, out=tmp_path, figures=False)
    recs = [r for r in read_jsonl(tmp_path / "history.jsonl")[1:] if r["role"] == "search"]
    simulated = {json.dumps(s, sort_keys=True) for s in sim.seen}
    caught = 0
    for r in recs:
        nominal, full = r["margins"]["nominal"], r["margins"]["plant set"]
        nominal_ok = nominal["verdict"] == "stable" and all(
            c["value"] >= c["threshold"] for c in nominal["criteria"])
        if nominal_ok and full["verdict"] == "unstable":
            caught += 1
            assert r["status"] == "rejected" and r["metrics"] is None
            assert json.dumps(r["params"], sort_keys=True) not in simulated
            assert full["worst_vertex"]["motors.R[0]"] == "lo" or \
                full["worst_vertex"]["motors.R[1]"] == "lo"
    assert caught >= 1 and len(sim.seen) >= 2  # some candidates did pass and were simulated
    # the adversarial plant is real: simulated, it chatters between +-v_max
    gate = _gate(sc)
    gate("k", {"R_hat_frac": 0.8})
    worst = gate.worst["k"][0]
    res = simulate(with_values(gate.apply({"R_hat_frac": 0.8}), worst), on_divergence="return")
    assert res.metrics["chatter"] > 20 or res.metrics["saturated_fraction_ss"] > 0.01


# ------------------------------------------------------------------------ the real loop
@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("robust")
    res = flat_tune(_scenario(), space=SPACE, budget=10, seed=SEED, out=out, progress=False,
                       plant_samples=1, worst_plants=1, certify=6, workers=2)
    return res, out


def test_the_tuned_design_passes_fracctl_check(run, capsys, tmp_path):
    res, out = run
    # gamma is continuous: the tuned value is off every grid a commensurate test would need
    # (no m <= 20 sheets), so the gate and the check decide its loops by zero tracking
    gamma = res.params["gamma"]
    assert all(abs(gamma * m - round(gamma * m)) > 1e-9 for m in range(1, 21)), gamma
    # at the run's own limits (the constraints damping and inner_damping)
    lim = res.settings["robust"]["constraints"]
    check = design.analyse(load_scenario(out / "tuned.toml"), min_damping=lim["damping"],
                           inner_min_damping=lim["inner_damping"])
    assert check.passed, check.warnings
    assert {jc.loops["full"].report.method for jc in check.joints} == {"zero-tracking"}
    assert main(["check", str(out / "tuned.toml"), "--out", str(tmp_path / "check"),
                 "--min-damping", str(lim["damping"]),
                 "--inner-min-damping", str(lim["inner_damping"])]) == 0
    capsys.readouterr()
    # the gate's nominal criteria are those of the check's table
    crit = res.comparison["tuned"]["criteria"]["nominal"]
    outer = min(min(m.damping for lc in ("rigid", "flexible") for m in jc.loops[lc].roots
                    if m.value.imag != 0) for jc in check.joints)
    assert crit[0]["value"] <= outer + 1e-9


def test_records_hold_every_plant_and_the_risk_of_the_objective(run):
    res, out = run
    recs = [r for r in read_jsonl(out / "history.jsonl")[1:] if r["status"] == "feasible"]
    assert recs
    for r in recs:
        plants = r["metrics"]["plants"]
        assert [p["kind"] for p in plants] == ["nominal", "worst", "sampled"]
        vals = [p["itae"] for p in plants]
        assert r["metrics"]["itae"] == pytest.approx(float(np.quantile(vals, 0.95)))
        assert r["metrics"]["chatter"] == max(p["chatter"] for p in plants)


def test_certification_is_a_fresh_monte_carlo_in_json_summary_and_figure(run):
    res, out = run
    data = json.loads((out / "tuning.json").read_text())
    cert = data["certification"]
    assert cert["samples"] == 6 and cert["seed"] == SEED + 1_000_003
    study = json.loads((out / "certification" / "tuned" / "study.json").read_text())
    assert study["seed"] == cert["seed"] and study["samples"] == 6
    samples = read_jsonl(out / "certification" / "tuned" / "samples.jsonl")
    itae = sorted(float(s["metrics"]["itae"]) for s in samples)
    assert cert["tuned"]["metrics"]["itae"]["q95"] == pytest.approx(np.quantile(itae, 0.95))
    assert cert["ratios"]["itae_q95"] == pytest.approx(
        cert["tuned"]["metrics"]["itae"]["q95"] / cert["paper"]["metrics"]["itae"]["q95"])
    assert (out / "certification.png").is_file()
    summary = (out / "summary.md").read_text()
    assert "## Certification" in summary and "certification.png" in summary
    assert data["binding"]["name"] and isinstance(data["warnings"], list)


def test_fixed_seed_gives_identical_results_and_resume_reevaluates_nothing(run, tmp_path):
    res, out = run
    again = flat_tune(_scenario(), space=SPACE, budget=10, seed=SEED, out=tmp_path,
                         progress=False, plant_samples=1, worst_plants=1, certify=0, workers=1)
    a = [(r["key"], r["status"], r["cost"]) for r in read_jsonl(out / "history.jsonl")[1:]]
    b = [(r["key"], r["status"], r["cost"]) for r in read_jsonl(tmp_path / "history.jsonl")[1:]]
    assert a == b and again.params == res.params
    resumed = flat_tune(_scenario(), space=SPACE, budget=10, seed=SEED, resume=tmp_path,
                           progress=False, plant_samples=1, worst_plants=1, certify=0)
    assert resumed.counts["simulated"] == 0 and resumed.counts["from_history"] == 10
    assert resumed.params == res.params


# ------------------------------------------------------------------------ bad input, output
def test_unknown_risk_measure_or_plant_set_exit_2_naming_the_accepted_values(capsys):
    assert main(["tune", "--risk", "q99", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "q99" in err and all(m in err for m in RISK_MEASURES) and len(err.splitlines()) == 1
    assert main(["tune", "--plant-set", "vertices", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "vertices" in err and "adversarial" in err and "sampled" in err


def test_an_impossible_uncertainty_exits_1_naming_the_range(capsys, tmp_path):
    code = main(["tune", "--set", "uncertainty.percent=60", "--out", str(tmp_path / "o"),
                 "--no-progress", "--certify", "0"])
    err = capsys.readouterr().err
    assert code == 1
    assert "+-60 %" in err and "motors.R" in err and "R_hat_frac in [0.3, 1]" in err


def test_bound_warnings_follow_the_log_range():
    sp = as_space({"kd": (5.0, 2000.0), "R_hat_frac": (0.3, 1.0)})
    # u = ln(kd/5)/ln(400): 1800 -> 0.9824 (warn), 1700 -> 0.9729 (not); linear 0.31 -> 0.0143
    w = bound_warnings(sp, {"kd": 1800.0, "R_hat_frac": 0.31})
    assert len(w) == 2 and "upper bound 2000" in w[0] and "lower bound 0.3" in w[1]
    assert bound_warnings(sp, {"kd": 1700.0, "R_hat_frac": 0.33}) == []


def test_binding_constraint_is_the_least_relative_slack():
    from fracctl.problem._objective import default_objective

    rec = {"margins": {"plant set": {"criteria": [
        {"name": "damping", "value": 0.42, "threshold": 0.4},
        {"name": "inner_damping", "value": 0.2, "threshold": 0.1}]}},
        "metrics": {"u_peak_ss_V": 39.0, "chatter": 0.2, "saturated_fraction_ss": 0.0,
                    "diverged": False}}
    b = binding_constraint(rec, default_objective(40.0))
    assert b["name"] == "u_peak_ss_V <= 40" and b["slack"] == pytest.approx(1 / 40)
    rec["metrics"]["u_peak_ss_V"] = 20.0
    assert binding_constraint(rec, default_objective(40.0))["name"] == "plant set: damping"


def test_risk_measures_and_aggregation():
    x = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0]
    assert risk(x, "q95") == pytest.approx(6.7)  # 0.95 * 6 = 5.7: 6 + 0.7 (7 - 6)
    assert risk(x, "max") == 7.0 and risk(x, "mean") == 4.0
    assert math.isnan(risk([1.0, math.inf], "q95"))
    with pytest.raises(ConfigError, match="q95, q90, max, mean"):
        risk(x, "cvar")
    outs = [{"status": "ok", "metrics": {"itae": v, "chatter": c}}
            for v, c in ((1.0, 0.1), (3.0, 9.0))]
    agg = aggregate(outs, ["nominal", "sampled"], "itae", "max")
    assert agg["itae"] == 3.0 and agg["chatter"] == 9.0 and agg["diverged"] is False
    outs[1]["status"] = "failed"
    assert isinstance(aggregate(outs, ["nominal", "sampled"], "itae", "max"), Exception)


def test_estimates_as_fractions_of_the_nominal_motor():
    sc = load_scenario("paper-sim2")
    ref = tunable_values(sc)
    assert ref["R_hat_frac"] == pytest.approx(0.9) and ref["kb_hat_frac"] == pytest.approx(0.9)
    assert with_values(sc, ref) == sc  # the reference fractions reproduce the scenario exactly
    out = with_values(sc, {"R_hat_frac": 0.5, "kb_hat_frac": 1.2, "motors.R": [2.0, 2.0]})
    # fractions of the incoming (nominal) motor, not of the sampled one
    assert out.controller.R_hat == pytest.approx(tuple(0.5 * r for r in sc.robot.motors.R))
    assert out.controller.kb_hat == pytest.approx(tuple(1.2 * k for k in sc.robot.motors.k_b))
    assert out.robot.motors.R == (2.0, 2.0)
    assert SearchSpace(as_space(["R_hat_frac"]).parameters).names == ("R_hat_frac",)
    uneven = sc.with_overrides({"controller.R_hat": "[1.0, 1.44]"})
    assert "R_hat_frac" not in tunable_values(uneven)  # no single fraction reproduces it


# ------------------------------------------------------------------------ scale-out
def test_a_real_dask_cluster_gives_the_local_results(run, tmp_path, cluster):  # noqa: F811
    address = cluster["address"]
    res, out = run
    dask = flat_tune(_scenario(), space=SPACE, budget=10, seed=SEED, out=tmp_path,
                        progress=False, plant_samples=1, worst_plants=1, certify=0,
                        scheduler=address)
    local = read_jsonl(out / "history.jsonl")[1:]
    remote = read_jsonl(tmp_path / "history.jsonl")[1:]
    assert [(r["key"], r["status"], r["cost"], r["metrics"]) for r in remote] == \
        [(r["key"], r["status"], r["cost"], r["metrics"]) for r in local]
    assert dask.params == res.params
    assert dask.settings["scheduler"] == address


def test_ctrl_c_keeps_the_history_and_resume_finishes_it(tmp_path, monkeypatch, capsys):
    from fracctl.tuning import plant_eval

    calls = {"n": 0}
    real = plant_eval.PlantEvaluator.__call__

    def interrupted(self, cands):
        calls["n"] += 1
        if calls["n"] == 2:
            raise KeyboardInterrupt
        return real(self, cands)

    monkeypatch.setattr(plant_eval.PlantEvaluator, "__call__", interrupted)
    out = tmp_path / "run"
    argv = ["tune", "--budget", "8", "--seed", "2", "--no-progress", "--no-figures",
            "--certify", "0", "--plant-samples", "1", "--space",
            "kd=60:400,kp=200:3000,ki=2000:5e4,R_hat_frac=0.4:0.8",
            *[x for k, v in {**SHORT, **GAINS}.items() for x in ("--set", f"{k}={v}")]]
    assert main([*argv, "--out", str(out)]) == 130
    assert json.loads((out / "tuning.json").read_text())["status"] == "interrupted"
    kept = sum(r.get("role") == "search" for r in read_jsonl(out / "history.jsonl")[1:])
    assert kept >= 1
    monkeypatch.setattr(plant_eval.PlantEvaluator, "__call__", real)
    capsys.readouterr()
    code = main(["tune", "--resume", str(out), "--budget", "8", "--no-progress",
                 "--no-figures", "--certify", "0"])
    text = capsys.readouterr().out
    assert code in (0, 1)  # tuned, or nothing feasible in 8 candidates: either way, finished
    assert f"{kept} from the history" in text or code == 1
    assert sum(r.get("role") == "search" for r in read_jsonl(out / "history.jsonl")[1:]) == 8


# ------------------------------------------------------------------------ figures, labels
def _cert_entry(starting, paper_itae, tuned_itae):
    def design(values):
        return {"fractions": {"diverged": 0.0, "chattering": 0.0, "saturated": 0.0,
                              "failed": 0.0},
                "metrics": {"itae": {"q50": float(np.median(values)),
                                     "q95": float(np.quantile(values, 0.95)),
                                     "worst": float(np.max(values))}},
                "itae_values": list(values)}
    paper, tuned = design(paper_itae), design(tuned_itae)
    return {"samples": len(paper_itae), "seed": 7, "starting": starting, "paper": paper,
            "tuned": tuned, "certified": True,
            "ratios": {"itae_q95": tuned["metrics"]["itae"]["q95"]
                       / paper["metrics"]["itae"]["q95"]}}


def _overlapping_tick_labels(ax):
    fig = ax.figure
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    lo, hi = ax.get_xlim()
    boxes = [t.label1.get_window_extent(renderer) for t in
             ax.xaxis.get_major_ticks() + ax.xaxis.get_minor_ticks()
             if lo <= t.get_loc() <= hi and t.label1.get_visible()
             and t.label1.get_text().strip()]
    boxes.sort(key=lambda b: b.x0)
    return len(boxes), [(a, b) for a, b in zip(boxes, boxes[1:], strict=False) if b.x0 < a.x1]


def test_certification_names_the_starting_design_and_its_ticks_never_overlap():
    from fracctl.fjedr import _plotting as plotting
    from fracctl.tuning.certify import certification_figure, certification_table

    rng = np.random.default_rng(0)
    for starting, short in (("paper gains", "paper"), ("starting gains", "starting")):
        entry = _cert_entry(starting, 0.4 + 0.05 * rng.random(50), 0.022 + 0.004 * rng.random(50))
        text = certification_table(entry)
        assert f"tuned/{short} q95 ITAE" in text and text.splitlines()[0].split()[-2] == short
        legend = [t.get_text() for t in certification_figure(entry).axes[0].get_legend()
                  .get_texts()]
        assert legend[0].startswith(f"{starting}: q95")
    for lo, hi in ((0.02, 0.05), (0.11, 0.46), (0.043, 0.45), (0.022, 0.45), (1e-5, 3.0)):
        entry = _cert_entry("paper gains", np.geomspace(hi / 2, hi, 40),
                            np.geomspace(lo, 2 * lo, 40))
        fig = certification_figure(entry)
        assert plotting.figure_problems(fig) == []
        n, overlaps = _overlapping_tick_labels(fig.axes[0])
        assert overlaps == []
        assert n >= (4 if np.log10(hi / lo) < 1.2 else 2)  # a narrow axis gets more labels


def test_the_history_figure_names_the_robust_objective():
    from fracctl.tuning.figures import plot_history

    recs = [{"type": "eval", "role": "reference", "status": "feasible", "objective": 0.4}]
    recs += [{"type": "eval", "role": "search", "generation": g, "status": "feasible",
              "objective": o} for g, o in ((0, 0.5), (1, 0.2), (1, 0.1))]
    fig = plot_history(recs, objective="itae", risk="q95", starting_label="paper gains")
    ax = fig.axes[0]
    assert ax.get_ylabel() == "objective: q95 ITAE over the plant set [m s^2 or rad s^2]"
    assert "best q95 ITAE over the plant set" in fig.get_suptitle()
    assert plot_history(recs).axes[0].get_ylabel() == "objective: itae [m s^2 or rad s^2]"
