"""The tuner's search machinery on objectives with known optima (no simulator needed)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from fracctl._support.io import read_jsonl
from fracctl.errors import ConfigError
from fracctl.problem._objective import Constraint, Objective, default_objective
from fracctl.problem._space import DEFAULT_PARAMETERS, Parameter, SearchSpace, as_space
from fracctl.tuning.history import History
from fracctl.tuning.search import Problem, run_search

OPT = {"kd": 37.0, "kp": 420.0}
REF = {"kd": 90.0, "kp": 1000.0}


class Quadratic:
    """J = sum (ln x - ln x*)^2, a convex bowl in the log coordinates; counts calls."""

    def __init__(self, fail_after: int | None = None):
        self.seen: list[dict] = []
        self.fail_after = fail_after

    def __call__(self, cands):
        if self.fail_after is not None and len(self.seen) >= self.fail_after:
            raise KeyboardInterrupt
        out = []
        for c in cands:
            self.seen.append(dict(c))
            j = sum(math.log(c[k] / OPT[k]) ** 2 for k in OPT)
            out.append({"itae": j, "u_peak": c["kd"], "diverged": False})
        return out


def stable_everywhere(c):
    return {"paper": {"verdict": "stable", "margin": 0.3}, "true": {"verdict": "stable",
                                                                   "margin": 0.2}}


def problem(evaluate, margins=stable_everywhere, constraints=(), delta=0.05):
    space = as_space({"kd": (1, 1000), "kp": (10, 1e4)})
    return Problem(space, Objective("itae", tuple(constraints)), delta, margins, evaluate, REF)


def run(prob, budget=120, seed=3, path=None, resume=False, **kw):
    hist = History(path, {"seed": seed, "space": prob.space.to_dict()}, resume=resume)
    return run_search(prob, budget=budget, seed=seed, history=hist, **kw)


# ------------------------------------------------------------------------------------ space


@pytest.mark.parametrize(
    "spec, match",
    [
        ({"kd": (10, 10)}, "empty"),
        ({"kd": (100, 10)}, "reversed"),
        ({"kq": (1, 10)}, "unknown parameter"),
        ({"gamma": (0.5, 1.2)}, r"inside \(0, 1\)"),
        ({"kd": (-1, 10)}, r"inside \(0, inf\)"),
        ({"kd": (1, float("nan"))}, "finite"),
        ({}, "empty"),
        ({"kd": "wide"}, "pair"),
        (["kd", "kd"], "more than once"),
        (42, "space must be"),
    ],
)
def test_bad_space_is_a_clear_error(spec, match):
    with pytest.raises(ConfigError, match=match):
        as_space(spec)


def test_parameter_mapping_is_log_or_grid():
    kd = DEFAULT_PARAMETERS["kd"]  # [5, 2000], log
    assert kd.decode(0.0) == 5.0 and kd.decode(1.0) == 2000.0
    assert kd.decode(0.5) == pytest.approx(math.sqrt(5 * 2000), rel=1e-3)  # geometric mean
    assert kd.encode(kd.decode(0.3)) == pytest.approx(0.3, abs=1e-4)
    g = DEFAULT_PARAMETERS["gamma"]  # [0.1, 0.9] step 0.05
    values = {g.decode(u) for u in np.linspace(0, 1, 101)}
    assert values == {round(0.1 + 0.05 * k, 2) for k in range(17)}
    assert g.decode(0.6) == 0.6  # 0.1 + 0.6 * 0.8 = 0.58 -> nearest grid point 0.6


def test_custom_names_need_a_permissive_space():
    p = Parameter("x", -2.0, 2.0, "linear", domain=(-math.inf, math.inf))
    assert SearchSpace((p,), known=None).names == ("x",)
    with pytest.raises(ConfigError, match="unknown parameter"):
        SearchSpace((p,))


@pytest.mark.parametrize("budget", [0, -3, 2.5, "10", True])
def test_bad_budget(budget):
    with pytest.raises(ConfigError, match="budget"):
        run(problem(Quadratic()), budget=budget)


def test_bad_seed():
    with pytest.raises(ConfigError, match="seed"):
        run(problem(Quadratic()), seed=-1)


# --------------------------------------------------------------------------- known optima


def test_unconstrained_quadratic_reaches_its_minimum():
    out = run(problem(Quadratic()), budget=150)
    assert out.status == "completed" and out.n_evaluated == 150
    best = out.best["params"]
    # 4 significant digits of rounding: the minimiser is representable exactly
    assert best["kd"] == pytest.approx(OPT["kd"], rel=2e-3)
    assert best["kp"] == pytest.approx(OPT["kp"], rel=2e-3)
    assert out.best["objective"] < 1e-5


def test_constrained_optimum_is_on_the_boundary_and_feasible():
    # kd <= 20 cuts off the bowl's centre (kd* = 37): the optimum is kd = 20, kp = 420
    cons = (Constraint("u_peak", "<=", 20.0),)
    out = run(problem(Quadratic(), constraints=cons), budget=300)
    best = out.best
    assert best["status"] == "feasible" and best["params"]["kd"] <= 20.0
    assert best["params"]["kd"] == pytest.approx(20.0, rel=5e-3)
    # along the boundary the bowl is flat to second order: kp converges more slowly than J
    assert best["params"]["kp"] == pytest.approx(420.0, rel=3e-2)
    assert best["objective"] == pytest.approx(math.log(20 / 37) ** 2, rel=2e-2)
    # every feasible record meets the constraint; the best is the least-cost feasible one
    feas = [r for r in out.records if r["status"] == "feasible"]
    assert all(r["params"]["kd"] <= 20.0 for r in feas)
    assert best["cost"] == min(r["cost"] for r in feas)
    assert any(r["status"] == "infeasible" for r in out.records)


def test_unstable_candidates_are_rejected_before_simulation():
    # the "true loop" loses its margin linearly in ln kd and goes unstable beyond kd = 60
    def margins(c):
        m = 0.1 * math.log(60.0 / c["kd"])
        return {"paper": {"verdict": "stable", "margin": 0.3},
                "true": {"verdict": "stable" if m > 0 else "unstable", "margin": m}}

    q = Quadratic()
    out = run(problem(q, margins=margins, delta=0.05), budget=200)
    # margin >= 0.05 <=> kd <= 60 / e^0.5 = 36.39: the bowl's centre (37) is cut off
    kd_max = 60.0 / math.exp(0.5)
    assert out.n_rejected > 0
    rejected = [r for r in out.records if r["status"] == "rejected"]
    assert all(r["metrics"] is None and r["params"]["kd"] > kd_max for r in rejected)
    # the evaluator saw the reference (always simulated, kd = 90) and only candidates that pass
    assert q.seen[0] == REF
    assert all(c["kd"] <= kd_max for c in q.seen[1:])
    assert len(q.seen) == 1 + out.n_evaluated - out.n_rejected
    assert out.best["params"]["kd"] == pytest.approx(kd_max, rel=5e-3)
    assert out.best["margins"]["true"]["margin"] >= 0.05
    assert out.reference["status"] == "rejected"  # the reference kd = 90 is unstable here


def test_no_stable_candidate_leaves_no_best():
    def margins(c):
        return {"true": {"verdict": "unstable", "margin": -0.1 - 1e-3 * c["kd"]}}

    q = Quadratic()
    out = run(problem(q, margins=margins), budget=30)
    assert out.best is None and out.n_rejected == 30
    assert q.seen == [REF]  # nothing but the reference was simulated


def test_default_objective_constraints():
    obj = default_objective(40.0)
    ok = {"itae": 1.0, "u_peak_ss_V": 39.0, "saturated_fraction_ss": 0.0, "chatter": 0.0,
          "diverged": False}
    assert obj.score(ok)[0] == "feasible"
    assert obj.score({**ok, "saturated_fraction_ss": 0.01})[0] == "infeasible"
    assert obj.score({**ok, "chatter": 170.0})[0] == "infeasible"
    assert obj.score({**ok, "diverged": True})[0] == "diverged"
    status, cost, viol = obj.score({**ok, "u_peak_ss_V": 44.0})
    assert status == "infeasible" and viol["u_peak_ss_V <= 40"] == pytest.approx(0.1)
    assert cost == pytest.approx(1.1)
    with pytest.raises(ConfigError, match="unknown metric"):
        Objective("itae", (Constraint("nope", "<=", 1),)).score(ok)


# ---------------------------------------------------------------------- reproducibility


def test_same_seed_same_history_other_seed_differs(tmp_path):
    a = run(problem(Quadratic()), budget=40, seed=7, path=tmp_path / "a.jsonl")
    # unrelated use of the global NumPy RNG between runs must not matter
    np.random.seed(12345)  # noqa: NPY002 (cma's legacy global state is what is tested)
    np.random.rand(100)  # noqa: NPY002
    b = run(problem(Quadratic()), budget=40, seed=7, path=tmp_path / "b.jsonl")
    c = run(problem(Quadratic()), budget=40, seed=8)
    assert (tmp_path / "a.jsonl").read_text() == (tmp_path / "b.jsonl").read_text()
    assert [r["params"] for r in a.records] == [r["params"] for r in b.records]
    assert [r["params"] for r in a.records] != [r["params"] for r in c.records]


def test_interrupted_run_resumes_without_reevaluating(tmp_path):
    full = run(problem(Quadratic()), budget=60, seed=5, path=tmp_path / "full.jsonl")

    path = tmp_path / "part.jsonl"
    q1 = Quadratic(fail_after=25)
    with pytest.raises(KeyboardInterrupt):
        run(problem(q1), budget=60, seed=5, path=path)
    done = {json.dumps(r["params"], sort_keys=True) for r in read_jsonl(path)[1:]}
    assert 20 <= len(done) <= 25  # whole batches were written before the interruption

    with pytest.raises(ConfigError, match="resume"):
        run(problem(Quadratic()), budget=60, seed=5, path=path)  # never overwrite silently
    with pytest.raises(ConfigError, match="seed differs"):
        run(problem(Quadratic()), budget=60, seed=6, path=path, resume=True)

    q2 = Quadratic()
    resumed = run(problem(q2), budget=60, seed=5, path=path, resume=True)
    again = {json.dumps(c, sort_keys=True) for c in q2.seen}
    assert not again & done  # nothing in the history was evaluated again
    assert resumed.n_from_history == len(done) - 1  # minus the reference
    assert len(q2.seen) == 60 - resumed.n_from_history
    assert [r["params"] for r in resumed.records] == [r["params"] for r in full.records]
    assert resumed.best == full.best
    assert (tmp_path / "full.jsonl").read_text() == path.read_text()


def test_torn_last_line_is_dropped_and_resumed(tmp_path):
    path = tmp_path / "h.jsonl"
    run(problem(Quadratic()), budget=20, seed=1, path=path)
    text = path.read_text()
    path.write_text(text + '{"type": "eval", "key": "{\\"kd\\": 1')  # a crash mid-write
    q = Quadratic()
    out = run(problem(q), budget=30, seed=1, path=path, resume=True)
    assert out.n_from_history == 20 and len(q.seen) == 10
    assert all(isinstance(r, dict) for r in read_jsonl(path))


def test_a_feasible_optimal_reference_is_returned_not_a_worse_candidate():
    space = as_space({"kd": (1, 1000), "kp": (10, 1e4)})
    prob = Problem(space, Objective("itae"), 0.05, stable_everywhere, Quadratic(), OPT)
    out = run(prob, budget=16)
    assert out.best["role"] == "reference" and out.best["objective"] == 0.0
    assert out.n_evaluated == 16 and all(r["objective"] > 0 for r in out.records)


@pytest.mark.parametrize("kw, match", [({"popsize": 1}, "popsize"), ({"sigma0": 0.0}, "sigma0"),
                                       ({"sigma0": 2.0}, "sigma0")])
def test_bad_search_options_before_any_evaluation(kw, match):
    q = Quadratic()
    with pytest.raises(ConfigError, match=match):
        run(problem(q), **kw)
    assert q.seen == []


def test_one_parameter_space():
    # cma needs two coordinates: the second one is a dummy nothing reads
    space = as_space({"kd": (1, 1000)})
    q = Quadratic()
    prob = Problem(space, Objective("itae"), 0.05, stable_everywhere,
                   lambda cs: q([{**c, "kp": OPT["kp"]} for c in cs]), {"kd": 90.0})
    out = run(prob, budget=150)
    assert out.best["params"] == {"kd": pytest.approx(OPT["kd"], rel=2e-3)}


def test_constraint_text_and_objective_round_trip():
    from fracctl.problem._objective import parse_constraint

    assert parse_constraint("u_peak_ss_V<=30") == Constraint("u_peak_ss_V", "<=", 30.0)
    assert parse_constraint(" chatter >= 1e-3 ") == Constraint("chatter", ">=", 1e-3)
    assert parse_constraint("diverged==false") == Constraint("diverged", "==", False)
    obj = default_objective(40.0).with_constraints((parse_constraint("u_peak_ss_V<=30"),))
    assert [str(c) for c in obj.constraints].count("u_peak_ss_V <= 30") == 1
    assert len(obj.constraints) == 4
    assert Objective.from_dict(obj.to_dict()) == obj


def test_initial_design_is_seeded_sobol_and_optional():
    from scipy.stats import qmc

    from fracctl.tuning.search import _derived_seed

    q = Quadratic()
    out = run(problem(q), budget=30, seed=9, initial=8)
    first = [r["params"] for r in out.records[:8]]
    assert all(r["generation"] == 0 for r in out.records[:8])
    pts = qmc.Sobol(d=2, scramble=True, seed=_derived_seed(9, 10_000)).random_base2(3)
    space = problem(q).space
    assert first == [space.decode(u) for u in pts]
    q0 = Quadratic()
    out0 = run(problem(q0), budget=30, seed=9, initial=0)
    assert out0.records[0]["generation"] == 0 and out0.records[0]["params"] != first[0]
    with pytest.raises(ConfigError, match="initial"):
        run(problem(Quadratic()), initial=-1)
