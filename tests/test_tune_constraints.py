"""The robust tuner's named constraints (design check and simulation) and the robustness
radius search (issue 22)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import pytest
from _tuning import flat_tune
from test_tune_robust import Counting  # stand-in evaluator: the gate decides

from fracctl._support.io import read_jsonl
from fracctl.cli import main
from fracctl.errors import ConfigError, TuningError
from fracctl.fjedr import DEFAULT_GATE_LIMITS
from fracctl.fjedr._scenario import load_scenario
from fracctl.problem._objective import (
    Constraint,
    Objective,
    default_objective,
    parse_constraint,
    split_gate_constraints,
)
from fracctl.problem._space import Parameter, SearchSpace
from fracctl.robustness import radius as rad
from fracctl.tuning.robust_setup import binding_constraint

SHORT = {"sim.duration": 1.0, "sim.t_ss": 0.5}
#: outer gains that pass the design check on the nominal plant (tests/test_tune_robust.py)
GAINS = {"controller.kd": 157.1, "controller.kp": 768.2, "controller.ki": 17420.0,
         "controller.gamma": 0.7}


# ------------------------------------------------------------------ named gate constraints
def test_split_keeps_user_limits_and_adds_the_defaults():
    obj = default_objective(40.0).with_constraints((parse_constraint("damping>=0.3"),))
    full, sim, limits = split_gate_constraints(obj, DEFAULT_GATE_LIMITS)
    assert limits == {"damping": 0.3, "inner_damping": DEFAULT_GATE_LIMITS["inner_damping"]}
    assert {c.metric for c in sim.constraints} == {c.metric for c in
                                                   default_objective(40.0).constraints}
    assert {str(c) for c in full.constraints} >= {"damping >= 0.3", "inner_damping >= 0.1"}
    with pytest.raises(ConfigError, match="damping>=VALUE"):
        split_gate_constraints(Objective("itae", (Constraint("damping", "<=", 0.2),)),
                               DEFAULT_GATE_LIMITS)
    with pytest.raises(ConfigError, match=r"\[-1, 1\)"):
        split_gate_constraints(Objective("itae", (Constraint("damping", ">=", 1.5),)),
                               DEFAULT_GATE_LIMITS)


def test_a_user_damping_limit_is_what_the_gate_rejects_on(tmp_path):
    sc = load_scenario("paper-sim2").with_overrides({**SHORT, **GAINS})
    rejected = {}
    for limit in (0.0, 0.5):
        obj = default_objective(sc.controller.v_max).with_constraints(
            (Constraint("damping", ">=", limit), Constraint("inner_damping", ">=", 0.0)))
        out = tmp_path / f"run{limit}"
        try:
            res = flat_tune(sc, space={"kd": (60, 400), "R_hat_frac": (0.4, 0.8)},
                               budget=6, seed=3, objective=obj, evaluator=Counting(),
                               progress=False, certify=0, figures=False, out=out)
            names = [row["name"] for row in res.constraints]
            assert f"damping >= {limit:g}" in names and "inner_damping >= 0" in names
        except TuningError:
            pass  # nothing passed the stricter limit: every record below is a rejection
        header, *recs = read_jsonl(out / "history.jsonl")
        assert header["robust"]["min_damping"] == limit
        for r in recs:
            crit = {c["name"]: c for c in r["margins"]["plant set"]["criteria"]}
            assert crit["damping"]["threshold"] == limit
            ok = r["margins"]["plant set"]["verdict"] == "stable" and all(
                c["value"] >= c["threshold"] for t in r["margins"].values()
                for c in t["criteria"])
            assert (r["status"] != "rejected") == ok  # rejected exactly when one fails
        rejected[limit] = sum(r["status"] == "rejected" for r in recs if r["role"] != "reference")
    assert rejected[0.5] > rejected[0.0]


def test_unknown_constraint_lists_the_known_ones(capsys):
    assert main(["tune", "--constraint", "dampin>=0.3", "--budget", "2"]) == 2
    err = capsys.readouterr().err
    assert "'dampin'" in err and "damping, inner_damping" in err and "chatter" in err
    assert len(err.strip().splitlines()) == 1


def test_binding_names_a_parameter_at_its_bound():
    space = SearchSpace((Parameter("ki", 50.0, 2.0e5, "log"), Parameter("kd", 5.0, 2000.0,
                                                                        "log")))
    rec = {"params": {"ki": 2.0e5, "kd": 300.0},
           "margins": {"plant set": {"criteria": [
               {"name": "damping", "value": 0.025, "threshold": 0.02}]}},
           "metrics": {"u_peak_ss_V": 20.0}}
    b = binding_constraint(rec, default_objective(40.0), space=space)
    assert b["kind"] == "bound" and b["name"].startswith("ki <= 200000")
    rec["params"]["ki"] = 1.0e4  # inside: the damping criterion binds (slack 0.25 < 0.5)
    b = binding_constraint(rec, default_objective(40.0), space=space)
    assert b["name"] == "plant set: damping" and b["slack"] == pytest.approx(0.25)


# --------------------------------------------------------------------- robustness radius
def test_failure_bound_is_the_binomial_zero_failure_bound():
    assert rad.failure_bound(100) == pytest.approx(1 - 0.05 ** 0.01)
    assert rad.failure_bound(100) == pytest.approx(0.0295, abs=1e-4)
    # 0 failures in n plants at a failure rate p happen with probability (1 - p)^n = 0.05
    p = rad.failure_bound(37, 0.9)
    assert (1 - p) ** 37 == pytest.approx(0.1)
    assert math.isnan(rad.failure_bound(0))


def _fake_robust(threshold, infeasible_above=math.inf):
    """robust() stand-in: every plant fails above ``threshold`` %, none runs above
    ``infeasible_above`` %."""
    def robust(scen, *, uncertainty, samples, seed, **_):
        p = uncertainty.parameters[0].percent
        assert all(q.distribution == "uniform" and q.percent == p
                   for q in uncertainty.parameters)
        none = p > infeasible_above
        bad = 0 if none or p <= threshold else samples
        counts = {"completed": 0 if none else samples, "failed": samples if none else 0,
                  "chattering": bad, "saturated": 0, "diverged": 0}
        return SimpleNamespace(summary={"counts": counts})
    return robust


@pytest.mark.parametrize(("threshold", "start"), [(13.7, 10.0), (3.3, 10.0), (41.0, 5.0)])
def test_radius_search_brackets_then_bisects_to_the_threshold(monkeypatch, threshold, start):
    monkeypatch.setattr("fracctl.robustness.study.robust", _fake_robust(threshold))
    res = rad.robustness_radius("paper-sim2", samples=20, start=start, tol=0.5)
    assert threshold - 0.5 <= res.percent <= threshold < res.failing <= threshold + 0.5
    assert res.failure_bound == pytest.approx(rad.failure_bound(20))
    assert res.to_dict()["percent"] == res.percent
    assert "robustness radius" in res.table()


def test_radius_levels_without_feasible_plants_are_excluded(monkeypatch):
    monkeypatch.setattr("fracctl.robustness.study.robust",
                        _fake_robust(threshold=50.0, infeasible_above=18.0))
    res = rad.robustness_radius("paper-sim2", samples=10, start=10.0, tol=1.0)
    assert res.failing is None and res.percent == 10.0  # 20 % had no feasible plant
    assert any(lv["status"] == "infeasible" and lv["infeasible"] == 10 for lv in res.levels)


# ------------------------------------------------------------------------------ --pareto
def test_pareto_levels_are_checked_and_sorted():
    from fracctl.tuning.pareto import parse_levels

    assert parse_levels("20, 10,30") == (10.0, 20.0, 30.0)
    for bad in ("10,abc", "0,10", "10,100", "10,10", ""):
        with pytest.raises(ConfigError, match="--pareto"):
            parse_levels(bad)


@pytest.mark.slow
def test_pareto_designs_each_level_and_reports_an_unreachable_one(tmp_path, capsys):
    # at +-45 % the uncertainty admits no design (check_possible: exit 1 for that level),
    # the other level is tuned, certified and its radius measured
    code = main(["tune", "paper-sim2", "--pareto", "5,45", "--budget", "4", "--certify", "4",
                 "--radius-samples", "3", "--set", "sim.duration=1", "--set", "sim.t_ss=0.5",
                 "--space", "R_hat_frac=0.5:0.8", "--out", str(tmp_path), "--no-progress"])
    out = capsys.readouterr().out
    data = __import__("json").loads((tmp_path / "pareto.json").read_text())
    rows = {r["percent"]: r for r in data["levels"]}
    assert code == 0 and (tmp_path / "pareto.png").is_file()
    assert rows[5.0]["status"] == "tuned" and rows[5.0]["samples"] == 4
    assert rows[5.0]["radius"]["tuned"] >= 0 and (tmp_path / "level-5" / "tuning.json").is_file()
    assert rows[45.0]["status"] == "infeasible" and "no feasible design" in out


def test_plants_the_scenario_cannot_run_are_left_out_of_the_plant_set():
    # at +-20 % a link-length vertex of the box puts the path outside the workspace
    from fracctl.problem import as_plant
    from fracctl.tuning.robust_setup import robust_problem

    sc = load_scenario("paper-sim2").with_overrides({**SHORT, "uncertainty.percent": 20})
    plant = as_plant(sc)
    l1, l2 = sc.robot.links.length  # links 0.8 and 1.2 x: the path's inner point unreachable
    short = {"links.length": [0.8 * l1, 1.2 * l2]}
    assert not plant.runnable({**plant.parameters(), **short})
    assert plant.runnable(plant.parameters())
    rp = robust_problem(plant, plant.parameters(), seed=0, metric="itae", plant_samples=8,
                        executor="serial")
    try:
        cand = {"kd": 356.5, "kp": 1310.0, "ki": 1.465e5, "gamma": 0.7378,
                "R_hat_frac": 0.638, "kb_hat_frac": 0.56}
        rp.margins(cand)
        (out,) = rp.evaluate([cand])
        assert isinstance(out, dict), out  # no failed plant: the infeasible ones are not run
        assert all(p["status"] == "ok" for p in out["plants"])
        assert rp.runnable.infeasible >= 1
    finally:
        rp.close()
