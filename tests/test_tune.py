"""fracctl.tune: input checking, stability gate, interruption and the no-feasible-answer path.

The simulator is replaced by a counting stand-in here (the search stops before the final
simulations); tests/test_tune_e2e.py runs the real closed loop.
"""

from __future__ import annotations

import json
import math

import pytest
from _tuning import flat_tune

import fracctl
from fracctl._support.io import read_jsonl
from fracctl.errors import ConfigError, TuningError
from fracctl.fjedr._gates import stability_margins


def tune_nominal(*args, **kwargs):
    """The nominal tuner (these tests pin its behaviour; tests/test_tune_robust.py has the
    robust default)."""
    kwargs.setdefault("certify", 0)
    return flat_tune(*args, nominal=True, **kwargs)


class Counting:
    """Stand-in batch simulator: metrics of a smooth bowl; raises after ``stop_after`` calls."""

    def __init__(self, stop_after: int | None = None):
        self.seen: list[dict] = []
        self.stop_after = stop_after

    def __call__(self, cands):
        if self.stop_after is not None and len(self.seen) >= self.stop_after:
            raise KeyboardInterrupt
        out = []
        for c in cands:
            self.seen.append(dict(c))
            j = math.log(c["kd"] / 50.0) ** 2 + math.log(c["kp"] / 800.0) ** 2 + 0.01
            out.append({"itae": j, "u_peak_ss_V": 20.0, "saturated_fraction_ss": 0.0,
                        "chatter": 0.0, "diverged": False})
        return out


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"space": {"kd": (10.0, 10.0)}}, "empty"),
        ({"space": {"kp": (500.0, 50.0)}}, "reversed"),
        ({"space": {"kz": (1.0, 2.0)}}, "unknown parameter"),
        ({"space": {"gamma": (0.2, 1.5)}}, "gamma"),
        ({"budget": 0}, "budget must be >= 1"),
        ({"budget": -5}, "budget must be >= 1"),
        ({"seed": -1}, "seed"),
        ({"delta": 0.0}, "delta"),
        ({"delta": 2.0}, "delta"),
        ({"scenario": "paper-sim9"}, "paper-sim9"),
        ({"popsize": 1}, "popsize"),
        ({"sigma0": 0.0}, "sigma0"),
        ({"margin": "z"}, "margin"),
        ({"objective": 3}, "objective"),
    ],
)
def test_bad_input_is_a_clear_error_before_any_simulation(kwargs, match):
    sim = Counting()
    kw = {"budget": 5, "progress": False, "evaluator": sim, **kwargs}
    with pytest.raises(ConfigError, match=match):
        tune_nominal(kw.pop("scenario", "paper-sim2"), **kw)
    assert sim.seen == []


def test_bad_options_leave_no_history_behind(tmp_path):
    with pytest.raises(ConfigError, match="workers"):
        tune_nominal("paper-sim2", budget=3, out=tmp_path, workers=0, progress=False)
    with pytest.raises(ConfigError, match="popsize"):
        tune_nominal("paper-sim2", budget=3, out=tmp_path, popsize=0, progress=False)
    assert not (tmp_path / "history.jsonl").exists()


def test_out_and_resume_paths_are_checked(tmp_path):
    sim = Counting()
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(ConfigError, match="is a file"):
        tune_nominal("paper-sim2", budget=3, out=f, evaluator=sim, progress=False)
    with pytest.raises(ConfigError, match="no history.jsonl"):
        tune_nominal("paper-sim2", budget=3, resume=tmp_path, evaluator=sim, progress=False)
    assert sim.seen == []


def test_true_loop_margin_of_the_paper_gains():
    # Simulation 2's gains (K_d = 90, K_p = 1000, K_I = 2000, gamma = 0.6, m = 5): the paper's
    # polynomial 90 s^1.6 + 1000 s + 2000 has the margin of an independent root computation,
    # and the true loop (notes section 4) is much closer to the stability limit.
    sc = fracctl.load_scenario("paper-sim2")
    m = stability_margins(sc)
    assert m["paper"]["verdict"] == "stable" and m["paper"]["sheets"] == 5
    assert m["paper"]["margin"] == pytest.approx(0.28654, abs=1e-4)
    assert m["true"]["verdict"] == "stable"
    assert 0 < m["true"]["margin"] < m["paper"]["margin"]


@pytest.mark.slow
def test_no_stable_candidate_is_tuning_error_with_the_reason(tmp_path):
    sim = Counting()
    with pytest.raises(TuningError, match="no stable candidate") as info:
        tune_nominal("paper-sim2", budget=12, seed=0, delta=1.5, out=tmp_path, evaluator=sim,
                     progress=False)
    assert info.value.exit_code == 1
    assert len(sim.seen) == 1  # only the reference (the paper's gains) was simulated
    data = json.loads((tmp_path / "tuning.json").read_text())
    assert data["status"] == "infeasible" and data["best_so_far"] is None
    assert data["counts"]["rejected"] == 12
    recs = read_jsonl(tmp_path / "history.jsonl")
    assert len(recs) == 1 + 1 + 12  # header, reference, 12 rejected candidates
    assert all(r["metrics"] is None for r in recs[2:])


@pytest.mark.slow
def test_ctrl_c_keeps_history_and_writes_partial_result(tmp_path):
    sim = Counting(stop_after=6)
    with pytest.raises(KeyboardInterrupt):
        tune_nominal("paper-sim2", budget=60, seed=2, out=tmp_path, evaluator=sim,
                     progress=False)
    data = json.loads((tmp_path / "tuning.json").read_text())
    assert data["status"] == "interrupted" and "resume" in data["reason"]
    recs = read_jsonl(tmp_path / "history.jsonl")
    assert recs[0]["type"] == "header" and recs[0]["seed"] == 2
    simulated = [r for r in recs[1:] if r["metrics"] is not None]
    assert len(simulated) == len(sim.seen)  # every finished simulation is in the history
    # a second run into the same directory must not overwrite it
    with pytest.raises(ConfigError, match="--resume"):
        tune_nominal("paper-sim2", budget=60, seed=2, out=tmp_path, evaluator=Counting(),
                     progress=False)


def _hurwitz_quartic(a):
    """Routh-Hurwitz for a4 s^4 + a3 s^3 + a2 s^2 + a1 s + a0 (all a > 0)."""
    a4, a3, a2, a1, a0 = a
    return all(c > 0 for c in a) and a3 * a2 > a4 * a1 and a3 * a2 * a1 > a4 * a1**2 + a3**2 * a0


@pytest.mark.parametrize("rho, epsilon, r_hat", [
    (2.0, 0.2, None), (1.0, 0.2, None), (3.0, 0.2, None), (3.0, 0.05, None), (6.0, 0.05, None),
    (0.5, 1.0, None), (2.0, 0.2, 1.6),  # R_hat = R: the current feedback cancels all damping
])
def test_inner_loop_test_agrees_with_routh_hurwitz(rho, epsilon, r_hat):
    from fracctl.fjedr._gates import StabilityTests
    from fracctl.fjedr.design import InnerGains, inner_loop_polynomial

    sc = fracctl.load_scenario("paper-sim2")
    if r_hat is not None:
        sc = sc.with_overrides({"controller.R_hat": str(r_hat)})
    tests = StabilityTests(sc, inner=True)
    got = tests({"rho": rho, "epsilon": epsilon})["inner"]
    expect = True
    for plant, (rh, kbh) in zip(tests.plants, tests.estimates, strict=True):
        coef = inner_loop_polynomial(plant, InnerGains(c1=10.0, rho=rho, epsilon=epsilon,
                                                       R_hat=rh, kb_hat=kbh))
        expect = expect and _hurwitz_quartic(coef)
    assert (got["verdict"] == "stable") == expect
    assert got["sheets"] == 1 and got["margin"] == got["margin_s"]
    if r_hat is not None:
        assert got["verdict"] != "stable"  # notes section 5


def test_s_plane_floor_catches_what_the_w_rule_lets_through():
    # gamma = 0.5 (m = 2): for the principal-sheet roots |arg s| = m |arg w|, so the s-plane
    # margin is m times the w-plane one, and delta = 0.05 in w asks for only 0.1 rad in s
    from fracctl.fjedr._gates import StabilityTests

    sc = fracctl.load_scenario("paper-sim2")
    gains = {"kd": 603.1, "kp": 5483.0, "ki": 2.0e5, "gamma": 0.5}
    true = StabilityTests(sc)(gains)["true"]
    assert true["sheets"] == 2
    assert true["margin_s"] == pytest.approx(2 * true["margin_w"], rel=1e-9)
    assert 0.05 <= true["margin_w"] and true["margin_s"] < 0.2
    crit = {c["name"]: c for c in true["criteria"]}
    assert crit["margin_w"]["threshold"] == 0.05 and crit["margin_s"]["threshold"] == 0.2
    assert crit["margin_w"]["value"] >= crit["margin_w"]["threshold"]  # the w rule passes
    assert crit["margin_s"]["value"] < crit["margin_s"]["threshold"]  # rejected by the floor
    off = StabilityTests(sc, delta_s=0.0)(gains)["true"]
    assert [c["name"] for c in off["criteria"]] == ["margin_w"]
    # the paper's own gains: m = 5, s-plane margin 5 x the w-plane one, above the floor
    paper = StabilityTests(sc)()["true"]
    assert paper["margin_s"] == pytest.approx(5 * paper["margin_w"], rel=1e-9) and \
        paper["margin_s"] >= 0.2


def test_python_resume_restores_the_settings_and_evaluates_nothing_again(tmp_path):
    # a run with non-default settings everywhere, in which no candidate is feasible (the
    # stand-in's voltage 20 V breaks u_peak_ss_V <= 1), so it ends before the final runs
    from fracctl.problem._objective import Constraint, Objective

    sc = fracctl.load_scenario("paper-sim2").with_overrides({"sim.duration": 2.0, "sim.t_ss": 1.0})
    objective = Objective("itae", (Constraint("u_peak_ss_V", "<=", 1.0),
                                   Constraint("diverged", "==", False)))
    first = Counting()
    settings = {"space": {"kd": (20.0, 200.0), "kp": (200.0, 3000.0)}, "objective": objective,
                "seed": 3, "delta": 0.07, "delta_s": 0.1, "margin": "s", "popsize": 5,
                "initial": 4, "sigma0": 0.3}
    with pytest.raises(TuningError, match="no feasible candidate"):
        tune_nominal(sc, budget=10, out=tmp_path, evaluator=first, progress=False, **settings)
    before = json.loads((tmp_path / "tuning.json").read_text())
    lines = (tmp_path / "history.jsonl").read_text()
    assert len(first.seen) > 0

    # fracctl.tune(resume=DIR) alone: plant, space, objective, seed, margins, population,
    # initial design and nominal mode all come from the history's header
    again = Counting()
    with pytest.raises(TuningError, match="no feasible candidate"):
        flat_tune(resume=tmp_path, budget=10, evaluator=again, progress=False, certify=0)
    assert again.seen == []  # nothing evaluated again
    assert (tmp_path / "history.jsonl").read_text() == lines  # nothing appended
    after = json.loads((tmp_path / "tuning.json").read_text())
    assert after["settings"] == before["settings"]
    assert after["counts"]["from_history"] == 10
    assert before["settings"]["seed"] == 3 and before["settings"]["margin"] == "s"
    # a setting given explicitly still wins, and a different one is refused by the header
    with pytest.raises(ConfigError, match="its seed differs"):
        flat_tune(resume=tmp_path, budget=10, seed=4, evaluator=Counting(), progress=False,
                     certify=0)


def test_infeasible_reason_names_the_first_failure(tmp_path):
    # every simulation fails in its worker: the refusal says why, not only "8 failed"
    def failing(cands):
        return [RuntimeError(f"plant {i} ran out of memory") for i, _ in enumerate(cands)]

    sc = fracctl.load_scenario("paper-sim2").with_overrides({"sim.duration": 2.0, "sim.t_ss": 1.0})
    with pytest.raises(TuningError, match=r"diverged or failed \(first failure: RuntimeError: "
                                          r"plant 0 ran out of memory\)"):
        tune_nominal(sc, budget=6, out=tmp_path, evaluator=failing, progress=False)


def test_operator_memory_short_of_its_tolerance_is_refused_before_the_search(tmp_path):
    # operator_tol = 1e-14 is out of the sum-of-exponentials memory's reach (its weights stop
    # near 1e-13): refused up front (exit 2 on the CLI), nothing evaluated
    sc = fracctl.load_scenario("paper-sim2").with_overrides(
        {"sim.duration": 0.5, "sim.t_ss": 0.2, "controller.operator_tol": 1e-14})
    seen = Counting()
    with pytest.raises(ConfigError, match=r"sum-of-exponentials memory does not reach "
                                          r"tol = 1e-14 over a horizon of 2501 steps"):
        tune_nominal(sc, budget=4, out=tmp_path, evaluator=seen, progress=False)
    assert seen.seen == []
