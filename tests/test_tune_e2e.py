"""fracctl.tune on the real compiled closed loop, with tiny budgets and a 2 s horizon.

The paper's Simulation 2 (task space) shortened to 2 s (steady state from 1 s) so that one run
takes milliseconds; gamma stays at the paper's 0.6 in most tests so that one binary serves
every candidate.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from _tuning import flat_tune

from fracctl._support.io import read_jsonl
from fracctl.execution import LocalExecutor
from fracctl.fjedr._gates import StabilityTests
from fracctl.fjedr._scenario import load_scenario
from fracctl.fjedr.simulation import simulate
from fracctl.problem._space import candidate_key
from fracctl.stability import check_stability
from fracctl.tuning.evaluate import BatchEvaluator

pytestmark = pytest.mark.slow  # seconds per test (pytest -m 'not slow': the quick loop)


def tune_nominal(*args, **kwargs):
    """The nominal tuner (these tests pin its behaviour; tests/test_tune_robust.py has the
    robust default)."""
    kwargs.setdefault("certify", 0)
    return flat_tune(*args, nominal=True, **kwargs)

SHORT = {"sim.duration": 2.0, "sim.t_ss": 1.0}
SPACE = {"kd": (30.0, 600.0), "kp": (300.0, 5000.0), "ki": (500.0, 5.0e4)}
DELTA = 0.05


@pytest.fixture(scope="module")
def short():
    return load_scenario("paper-sim2").with_overrides(SHORT)


class Recording:
    """The real batch evaluator, recording every candidate it is asked to simulate."""

    def __init__(self, scenario, stop_after_calls: int | None = None, workers: int = 1):
        self.inner = BatchEvaluator(scenario, workers=workers)
        self.seen: list[dict] = []
        self.calls = 0
        self.stop_after_calls = stop_after_calls

    def __call__(self, cands):
        if self.stop_after_calls is not None and self.calls >= self.stop_after_calls:
            raise KeyboardInterrupt
        self.calls += 1
        self.seen.extend(dict(c) for c in cands)
        return self.inner(cands)


@pytest.fixture(scope="module")
def run_a(short, tmp_path_factory):
    out = tmp_path_factory.mktemp("tune_a")
    rec = Recording(short)
    res = tune_nominal(short, space=SPACE, budget=24, seed=11, delta=DELTA, out=out,
                       progress=False, evaluator=rec)
    return res, rec, out


def test_best_is_feasible_stable_and_the_best_feasible_record(run_a):
    res, _, out = run_a
    tuned = res.comparison["tuned"]
    assert tuned["feasible"] and res.status == "completed"
    m = tuned["metrics"]
    assert m["u_peak_ss_V"] <= res.scenario.controller.v_max
    assert m["saturated_fraction_ss"] == 0 and not m["diverged"] and m["chatter"] <= 5.0
    # margins recomputed from the polynomials written in tuning.json
    for test in ("paper", "true"):
        rep = check_stability(tuned["polynomials"][test])
        assert rep.verdict == "stable" and rep.margin >= DELTA and rep.margin_s >= 0.2
    rep = check_stability(tuned["polynomials"]["full"])  # inner SMC loop included, s-plane
    assert rep.verdict == "stable" and rep.margin_s >= 0.03
    assert tuned["margins"]["true"] == pytest.approx(min(
        check_stability(p).margin for p in StabilityTests(
            res.scenario).polynomials()["true"]), abs=1e-12)
    recs = read_jsonl(out / "history.jsonl")[1:]
    feas = [r for r in recs if r["status"] == "feasible"]
    assert res.params == min(feas, key=lambda r: r["cost"])["params"]
    assert m["itae"] == pytest.approx(min(r["objective"] for r in feas), rel=1e-12)
    # the paper's gains fail delta on the true loop: reported, not hidden.  Independent check:
    # roots of the w-polynomial (m = 5) of joint 1's d s^3 + K r kappa (K_d s^1.6 + K_p s + K_I)
    # + K s with d = d_11 at the circle centre and kappa = l / l_hat = 1 / 0.9
    d11 = StabilityTests(res.reference_scenario).plants[0].d
    K, r, kappa = 500.0, 0.02, 1 / 0.9
    w = np.zeros(16)
    for c, order in ((d11, 3), (K * r * kappa * 90, 1.6), (K * (1 + r * kappa * 1000), 1),
                     (K * r * kappa * 2000, 0)):
        w[15 - round(order * 5)] += c
    m_true = np.min(np.abs(np.angle(np.roots(w)))) - np.pi / 10
    assert res.comparison["paper"]["margins"]["true"] == pytest.approx(m_true, abs=1e-9)
    assert 0 < m_true < DELTA and not res.comparison["paper"]["feasible"]


def test_unstable_candidates_never_reach_the_simulator(run_a):
    res, rec, out = run_a
    recs = read_jsonl(out / "history.jsonl")[1:]
    rejected = [r for r in recs if r["status"] == "rejected" and r["role"] == "search"]
    assert rejected and res.counts["rejected"] == len(rejected)
    assert all(r["metrics"] is None for r in rejected)
    keys = {json.dumps(r["params"], sort_keys=True) for r in rejected}
    seen = [json.dumps(c, sort_keys=True) for c in rec.seen]
    assert not keys & set(seen)
    # everything simulated (but the reference) passes both tests with margin >= delta
    tests = StabilityTests(res.reference_scenario)
    for c in rec.seen[1:]:
        found = tests(c)
        assert {k: t["threshold"] for k, t in found.items()} == {
            "paper": DELTA, "true": DELTA, "full": 0.03}
        for t in found.values():
            assert t["verdict"] == "stable" and t["margin"] >= t["threshold"]
            assert all(c["value"] >= c["threshold"] for c in t["criteria"])
        assert found["true"]["margin_s"] >= 0.2  # the s-plane floor delta_s
    assert len(rec.seen) == 1 + res.counts["evaluated"] - res.counts["rejected"]


def test_outputs_and_exact_reproduction_from_tuned_toml(run_a):
    res, _, out = run_a
    for name in ("history.jsonl", "tuning.json", "tuned.toml", "error_norm.png",
                 "voltages.png", "summary.md"):
        assert (out / name).is_file(), name
    data = json.loads((out / "tuning.json").read_text())
    assert data["status"] == "completed" and data["params"] == res.params
    again = simulate(load_scenario(out / "tuned.toml"))
    for key, value in data["comparison"]["tuned"]["metrics"].items():
        if isinstance(value, float):
            assert again.metrics[key] == value, key  # bit for bit
    assert "paper gains" in (out / "summary.md").read_text()


def test_same_seed_same_history_whatever_the_workers(run_a, short, tmp_path):
    res, _, out = run_a
    rec = Recording(short, workers=2)  # two worker processes
    try:
        res2 = tune_nominal(short, space=SPACE, budget=24, seed=11, delta=DELTA, out=tmp_path,
                            progress=False, evaluator=rec, figures=False)
        assert isinstance(rec.inner._executor, LocalExecutor)  # the batches ran in the pool
    finally:
        rec.inner.close()
    assert (tmp_path / "history.jsonl").read_text() == (out / "history.jsonl").read_text()
    assert res2.params == res.params
    assert res2.comparison["tuned"]["metrics"] == res.comparison["tuned"]["metrics"]


def test_interrupted_run_resumes_to_the_same_result(run_a, short, tmp_path):
    res, _, out = run_a
    first = Recording(short, stop_after_calls=2)
    with pytest.raises(KeyboardInterrupt):
        tune_nominal(short, space=SPACE, budget=24, seed=11, delta=DELTA, out=tmp_path,
                     progress=False, evaluator=first, figures=False)
    assert json.loads((tmp_path / "tuning.json").read_text())["status"] == "interrupted"
    done = {r["key"] for r in read_jsonl(tmp_path / "history.jsonl")[1:]}
    second = Recording(short)
    res2 = tune_nominal(short, space=SPACE, budget=24, seed=11, delta=DELTA, resume=tmp_path,
                        progress=False, evaluator=second, figures=False)
    assert not {candidate_key(c) for c in second.seen} & done
    assert res2.counts["from_history"] == len(done) - 1  # the reference is not counted
    assert res2.params == res.params
    assert (tmp_path / "history.jsonl").read_text() == (out / "history.jsonl").read_text()


def test_gamma_in_the_space(short, tmp_path):
    # gamma on its 0.05 grid: every simulated gamma is a grid value, each gets its binary
    space = {**SPACE, "gamma": (0.55, 0.65)}
    rec = Recording(short)
    res = tune_nominal(short, space=space, budget=10, seed=0, delta=DELTA, progress=False,
                       evaluator=rec)
    gammas = {c["gamma"] for c in rec.seen}
    assert gammas <= {0.55, 0.6, 0.65}
    assert res.comparison["tuned"]["feasible"]
    assert math.isclose(res.gains["gamma"], res.params["gamma"])


def test_inner_loop_parameters_reach_the_simulator(short):
    # c1, rho, epsilon are numeric inputs of the same binary (no recompilation); with them in
    # the space the inner SMC loop is a third stability test, and a small boundary layer
    # (epsilon < ~0.05 at rho = 2) makes the ~92 Hz mode unstable (notes section 5)
    space = {"kd": (30.0, 600.0), "c1": (5.0, 50.0), "rho": (1.0, 4.0), "epsilon": (0.02, 0.5)}
    rec = Recording(short)
    res = tune_nominal(short, space=space, budget=16, seed=3, delta=DELTA, progress=False,
                       evaluator=rec)
    assert rec.seen[0] == {"kd": 90.0, "c1": 10.0, "rho": 2.0, "epsilon": 0.2}  # the paper's
    tests = StabilityTests(short, inner=True)
    for c in rec.seen[1:]:
        assert 5.0 <= c["c1"] <= 50.0 and 1.0 <= c["rho"] <= 4.0 and 0.02 <= c["epsilon"] <= 0.5
        assert all(t["verdict"] == "stable" and t["margin"] >= t["threshold"]
                   for t in tests(c).values())
    assert "inner" in res.comparison["tuned"]["margins"]
    ctrl = res.scenario.controller
    assert (ctrl.c1, ctrl.rho, ctrl.epsilon) == (res.params["c1"], res.params["rho"],
                                                  res.params["epsilon"])
    metrics = rec.inner([rec.seen[0], rec.seen[1]])
    assert metrics[0]["itae"] != metrics[1]["itae"]
