"""FO-PID search: exact gradients, the multi-start polish, FOMCON's problem checked by an
independent method (numerical inverse Laplace), honest reports and refusals."""

from __future__ import annotations

import math

import numpy as np
import pytest
from _tuning import flat_tune

import fracctl
from fracctl.errors import ConfigError
from fracctl.lti._gradient import integral_gradients
from fracctl.lti._loop import loop_metrics
from fracctl.lti._plant import LTIPlant
from fracctl.problem._objective import Constraint, Objective
from fracctl.problem._space import Parameter, SearchSpace
from fracctl.tuning.history import EvalRecord, History
from fracctl.tuning.search import Problem, run_search

G3 = "(-2s^0.63 + 4)/(2s^3.501 + 3.8s^2.42 + 2.6s^1.798 + 2.5s^1.31 + 1.5)"

#: FOMCON's fpid_optimize figures (ITAE) and designs found by ``scripts/bench_fopid.py``
#: (default budget) on FOMCON's problem: plant, horizon T, FOMCON's ITAE, design
FOMCON_DESIGNS = [
    ("1/(14994s^1.31 + 6009.5s^0.97 + 1.69)", 300.0, 85.05,
     {"kp": 1000.0, "ki": 1000.0, "lambda": 0.01, "kd": 1000.0, "mu": 0.1288}),
    ("1/(0.8s^2.2 + 0.5s^0.9 + 1)", 10.0, 0.00758,
     {"kp": 676.7, "ki": 1000.0, "lambda": 1.305, "kd": 542.8, "mu": 1.161}),
    (G3, 100.0, 3.767,
     {"kp": 0.196, "ki": 0.2003, "lambda": 0.9933, "kd": 0.8492, "mu": 1.027}),
    ("1/(s + 1)^3", 20.0, 0.01269,
     {"kp": 1000.0, "ki": 263.2, "lambda": 1.023, "kd": 903.0, "mu": 1.335}),
]


def talbot(F, t: np.ndarray, M: int = 32) -> np.ndarray:
    """f(t) from its Laplace transform F by the fixed Talbot contour (Abate and Valko 2004)."""
    t = np.asarray(t, dtype=float)[:, None]
    theta = np.arange(1, M)[None, :] * np.pi / M
    cot = 1.0 / np.tan(theta)
    r = 2.0 * M / (5.0 * t)
    s = r * theta * (cot + 1j)
    sigma = theta + (theta * cot - 1.0) * cot
    terms = np.exp(t * s) * F(s) * (1.0 + 1j * sigma)
    first = 0.5 * np.exp(r * t) * F(r + 0j)
    return (r / M * (first.real + terms.real.sum(axis=1, keepdims=True)))[:, 0]


def test_talbot_inverts_a_closed_form():
    t = np.linspace(0.1, 5.0, 20)
    assert np.allclose(talbot(lambda s: 1.0 / (s * (s + 1.0)), t), 1.0 - np.exp(-t),
                       atol=1e-9)


@pytest.mark.parametrize(("tf", "horizon", "fomcon", "design"), FOMCON_DESIGNS)
def test_fomcon_designs_itae_by_inverse_laplace(tf, horizon, fomcon, design):
    """The ITAE of the tuned designs, recomputed from e(t) = L^-1{1/(s (1 + C G))} (Talbot,
    no time stepping), agrees with the tuner's and beats FOMCON's figure."""
    plant = LTIPlant(tf, "fopid", horizon=horizon, margin=0.0).with_parameters(design)
    assert plant.gates()(design)["closed loop"]["verdict"] == "stable"
    G, C = plant.G, plant.controller.transfer_function()
    x = np.linspace(0.0, 1.0, 3001)[1:]
    t = horizon * x**2  # dense where the error moves fast
    e = talbot(lambda s: 1.0 / (s * (1.0 + C(s) * G(s))), t)
    t, e = np.concatenate([[0.0], t]), np.concatenate([[1.0], e])
    itae = float(np.trapezoid(t * np.abs(e), t))
    assert plant.metrics()["itae"] == pytest.approx(itae, rel=1e-3)
    assert itae < fomcon


@pytest.mark.parametrize("metric", ["ise", "itse", "iae"])
def test_exact_gradients_match_central_differences(metric):
    plant = LTIPlant("1/(0.8s^2.2 + 0.5s^0.9 + 1)", "fopid", horizon=10.0)
    c = {"kp": 20.0, "ki": 3.0, "lambda": 1.1, "kd": 3.7, "mu": 1.15}

    def m(values, grad=False):
        p = plant.with_parameters(values)
        return loop_metrics(p.G, p.controller.transfer_function(), p.time,
                            controller=p.controller if grad else None)

    grads = m(c, grad=True)["gradients"][metric]
    for name, value in c.items():
        h = 1e-5 * abs(value)
        fd = (m({**c, name: value + h})[metric] - m({**c, name: value - h})[metric]) / (2 * h)
        assert grads[name] == pytest.approx(fd, rel=2e-4, abs=1e-9)


def test_no_gradient_for_a_delayed_plant():
    G = LTIPlant("exp(-0.5s)/(2s + 1)", "fopid").G
    ctrl = LTIPlant("exp(-0.5s)/(2s + 1)", "fopid").controller
    t = np.linspace(0.0, 5.0, 100)
    assert integral_gradients(G, ctrl, t, np.zeros_like(t), 4) is None


def _quadratic_problem(with_gradient: bool) -> Problem:
    """J = 1 + sum((log10 x - c)^2) on a log box, minimum 1 at x = 10^c (inside)."""
    centre = {"a": 0.5, "b": -1.0, "c": 1.2}
    space = SearchSpace(tuple(Parameter(n, 1e-3, 1e3, "log", digits=6) for n in centre),
                        known=None)

    def evaluate(cands):
        out = []
        for c in cands:
            j = 1.0 + sum((math.log10(c[n]) - v) ** 2 for n, v in centre.items())
            m = {"itae": j, "diverged": False}
            if with_gradient:
                m["gradients"] = {"itae": {n: 2 * (math.log10(c[n]) - v) / (c[n] * math.log(10))
                                           for n, v in centre.items()}}
            out.append(m)
        return out

    def margins(c):  # a stability region: a + b + c (log10) > -3
        val = sum(math.log10(c[n]) for n in centre) + 3.0
        return {"gate": {"verdict": "stable" if val > 0 else "unstable", "margin": val,
                         "threshold": 1e-9}}

    return Problem(space=space, objective=Objective("itae", (Constraint("diverged", "==",
                                                                          False),)),
                   delta=1e-9, margins=margins, evaluate=evaluate,
                   reference={"a": 1.0, "b": 1.0, "c": 1.0})


@pytest.mark.parametrize("with_gradient", [True, False])
def test_multistart_polish_reaches_the_minimum(with_gradient):
    out = run_search(_quadratic_problem(with_gradient), budget=150, seed=3,
                     history=History(None, {}), strategy="multistart", initial=16)
    assert out.best is not None
    # forward differences (step h = 0.01 of the unit cube, 0.06 decades) stop within O(h^2)
    assert float(out.best.objective) == pytest.approx(1.0, abs=1e-5 if with_gradient else 3e-3)
    assert out.restarts >= 2  # several starts from the stability region


def test_multistart_is_deterministic_for_a_seed():
    runs = [run_search(_quadratic_problem(True), budget=60, seed=7, history=History(None, {}),
                       strategy="multistart", initial=16) for _ in range(2)]
    assert [r.key for r in runs[0].records] == [r.key for r in runs[1].records]


def test_plant_tuning_is_the_same_for_one_and_two_workers():
    results = [flat_tune(plant="1/(s + 1)^3", budget=40, seed=1, progress=False,
                            workers=w, certify=0, figures=False) for w in (1, 2)]
    assert results[0].params == results[1].params
    assert [r.key for r in results[0].history] == [r.key for r in results[1].history]
    assert results[0].settings["strategy"] == "multistart"


def test_binding_names_the_bounds_the_gradient_pushes_against():
    from fracctl.lti._report import binding_constraints

    space = SearchSpace((Parameter("kp", 1e-3, 1e3, "log"), Parameter("ki", 1e-3, 1e3, "log")),
                        known=None)
    rec = EvalRecord(key="k", role="search", generation=1, params={"kp": 1e3, "ki": 0.5},
                     status="feasible", cost=0.1, objective=2.0,
                     margins={"closed loop": {"verdict": "stable", "criteria": [
                         {"name": "margin", "value": 0.8, "threshold": 0.1}]}},
                     metrics={"itae": 2.0, "pm": 45.2, "diverged": False,
                              "gradients": {"itae": {"kp": -0.3, "ki": 0.01}}},
                     violations={})
    obj = Objective("itae", (Constraint("pm", ">=", 45.0),))
    b = binding_constraints(rec, obj, space)
    names = [a["name"] for a in b["active"]]
    assert names == ["kp (upper bound)", "pm >= 45"]  # pm: slack 0.4 % < 1 %
    rec2 = EvalRecord(**{**rec.__dict__, "params": {"kp": 1e3, "ki": 0.5},
                         "metrics": {**rec.metrics, "pm": 60.0,
                                     "gradients": {"itae": {"kp": 0.3, "ki": 0.01}}}})
    b2 = binding_constraints(rec2, obj, space)
    assert not b2["binding"] and b2["name"] == "pm >= 45"  # kp at a bound it is not pushed to


@pytest.mark.parametrize(("extra", "words"), [
    (("--saturation", "10"), "unfiltered derivative"),
    (("--saturation", "-5"), "--saturation must be"),
    (("--constraint", "ms<=0.5"), "ms = max |S"),
    (("--constraint", "overshoot<=-1"), ">= 0 by definition"),
    (("--constraint", "chatter<=1"), "known: itae"),
])
def test_impossible_or_unknown_constraints_are_refused_before_the_search(
        extra, words, capsys, tmp_path):
    code = fracctl.cli.main(["tune", "--plant", "1/(s+1)^3", "--budget", "5", "--no-progress",
                             "--out", str(tmp_path / "o"), *extra])
    err = capsys.readouterr().err.strip()
    assert code == 2 and words in err and len(err.splitlines()) == 1
    assert not (tmp_path / "o" / "history.jsonl").exists()


def test_an_infeasible_constraint_exits_1_with_one_line(capsys, tmp_path):
    code = fracctl.cli.main(["tune", "--plant", "1/(s+1)^3", "--budget", "8", "--no-progress",
                             "--constraint", "settling_time<=0.01", "--out", str(tmp_path)])
    err = capsys.readouterr().err.strip()
    assert code == 1 and len(err.splitlines()) == 1 and "settling_time <= 0.01" in err


def test_bounds_without_a_stabilising_controller_name_the_nearest_one(capsys, tmp_path):
    """1/(s - 1) under kp + ki/s needs kp > 1: bounds below it exclude every stable loop."""
    code = fracctl.cli.main(["tune", "--plant", "1/(s-1)", "--controller", "pi-lambda",
                             "--space", "kp=0.01:0.5,ki=0.01:0.5", "--budget", "8",
                             "--no-progress", "--out", str(tmp_path)])
    err = capsys.readouterr().err.strip()
    assert code == 1 and "nearest stabilising controller" in err
    kp = float(err.split("kp = ")[-1].split(",")[0])
    assert kp > 1.0  # the true stability boundary of this loop


def test_search_space_of_the_orders_is_continuous():
    p = LTIPlant(G3, "fopid").search_parameters()
    assert p["lambda"].step is None and p["lambda"].decode(0.4933) == pytest.approx(0.9933)
    with pytest.raises(ConfigError):
        LTIPlant(G3, "fopid", horizon=-1.0)


def test_the_cli_and_the_api_share_the_plant_budget():
    from fracctl.commands.tune_plant import PLANT_BUDGET

    assert PLANT_BUDGET == LTIPlant.default_budget == 400
