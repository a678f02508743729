"""FO system identification (issue 23): recovery of known plants from data made by an
independent method (Grünwald-Letnikov time stepping, tests/_identify_data.py), the statistics
against their definitions, the files and the chain to ``tune --plant``."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from _identify_data import gl_response, heat_rod, prbs

import fracctl
from fracctl.identify import identify_frequency, template
from fracctl.identify._simulate import Simulator
from fracctl.identify._uncertainty import criteria, fit_percent

#: 2 exp(-0.5 s) / (3 s^0.7 + 1) and FOMCON's G2 = 1 / (0.8 s^2.2 + 0.5 s^0.9 + 1)
PLANTS = {
    "fo1": ([(3.0, 0.7)], 2.0, 0.5, 50.0, {"K": 2.0, "T": 3.0, "alpha": 0.7, "L": 0.5}),
    "fo2": ([(0.8, 2.2), (0.5, 0.9)], 1.0, 0.0, 30.0,
            {"K": 1.0, "a": 0.8, "alpha": 2.2, "b": 0.5, "beta": 0.9, "L": 0.0}),
}
_CACHE: dict = {}
#: (template, input) of the recovery tests (the fo2 fits take seconds each)
RECORDS = [("fo1", "step"), ("fo1", "prbs"),
           pytest.param("fo2", "step", marks=pytest.mark.slow),
           pytest.param("fo2", "prbs", marks=pytest.mark.slow)]


def _record(plant: str, inp: str, n: int = 1001):
    key = (plant, inp, n)
    if key not in _CACHE:
        terms, K, L, T, _ = PLANTS[plant]
        t = np.linspace(0.0, T, n)
        u = np.ones(n) if inp == "step" else prbs(n, 25, 1)
        _CACHE[key] = (t, u, gl_response(terms, K, L, t, u, r=4))
    return _CACHE[key]


def _noisy(y: np.ndarray, level: float, seed: int = 0) -> np.ndarray:
    return y + level * np.ptp(y) * np.random.default_rng(seed).standard_normal(y.size)


def test_gl_test_data_and_the_cq_simulator_agree():
    """Two independent solutions of the same FDE (GL stepping vs the CQ step response
    convolved with the held input) agree to 1e-4 of the output range; the CQ response of the
    undelayed fo1 meets the Mittag-Leffler closed form 2 (1 - E_0.7(-t^0.7 / 3))."""
    for plant in PLANTS:
        terms, K, L, _, truth = PLANTS[plant]
        for inp in ("step", "prbs"):
            t, u, y = _record(plant, inp)
            ys = Simulator(t, u, True).response(template(plant).build(list(truth.values())))
            assert np.sqrt(np.mean((ys - y) ** 2)) < 1e-4 * np.ptp(y), (plant, inp)
    t = np.linspace(0.0, 2.0, 41)
    ys = Simulator(t, np.ones(t.size), True).response(template("fo1").build([2, 3, 0.7, 0]))
    ml = [sum((-(x**0.7) / 3) ** k / math.gamma(0.7 * k + 1) for k in range(120)) for x in t[:8]]
    assert np.allclose(ys[:8], 2 * (1 - np.array(ml)), atol=1e-5)


@pytest.mark.parametrize("plant,inp", RECORDS)
def test_recovery_every_true_value_in_its_95_percent_interval(plant, inp):
    t, u, y = _record(plant, inp)
    truth = PLANTS[plant][4]
    r = fracctl.identify(t, u, _noisy(y, 0.01), plant, input_baseline=0.0, output_baseline=0.0)
    assert r.converged
    outside = {k: (v, r.ci95[k]) for k, v in truth.items()
               if not r.ci95[k][0] <= v <= r.ci95[k][1]}
    assert outside == {}
    # white noise of 1 % of the range: the residual is the noise
    assert r.rmse == pytest.approx(0.01 * np.ptp(y), rel=0.1)


@pytest.mark.parametrize("plant,inp", RECORDS)
def test_recovery_within_2_percent_at_0_1_percent_noise(plant, inp):
    t, u, y = _record(plant, inp)
    truth = PLANTS[plant][4]
    r = fracctl.identify(t, u, _noisy(y, 0.001, seed=1), plant, input_baseline=0.0,
                         output_baseline=0.0)
    for k, v in truth.items():
        assert r.params[k] == pytest.approx(v, rel=0.02, abs=0.01 if v == 0 else 0), k


def test_default_run_prefers_the_fo_template_by_aic_and_lists_every_candidate():
    t, u, y = _record("fo1", "step")
    r = fracctl.identify(t, u, _noisy(y, 0.01), input_baseline=0.0)
    assert [c["template"] for c in r.candidates] == ["fopdt", "fo1", "fo2"]
    by = {c["template"]: c for c in r.candidates}
    assert r.template == min(by, key=lambda k: by[k]["aic"])
    assert r.template in ("fo1", "fo2")
    assert by["fopdt"]["rmse"] > 3 * by["fo1"]["rmse"]
    # fo2 contains fo1: its extra term buys less than the AIC's price of two parameters
    assert r.template == "fo1"
    assert by["fo2"]["rmse"] <= by["fo1"]["rmse"] * (1 + 1e-3)


def test_thermal_step_test_fo_clearly_beats_fopdt():
    """A heated rod (heat equation, 0.3 degC quantisation, 1000 samples): no template holds
    it; the FO model reaches the floor of quantisation and sensor noise, FOPDT does not."""
    t, u, y = heat_rod()
    fopdt = fracctl.identify(t, u, y, "fopdt")
    fo1 = fracctl.identify(t, u, y, "fo1")
    floor = math.sqrt(0.3**2 / 12 + 0.05**2)
    assert fo1.rmse < 1.5 * floor
    assert fopdt.rmse > 2.5 * fo1.rmse
    assert fo1.aic < fopdt.aic - 100
    assert 0.5 < fo1.params["alpha"] < 0.95  # diffusion: between s^0.5 and a lag


def test_non_uniform_samples_are_simulated_not_resampled():
    t, u, y = _record("fo1", "step")
    keep = np.sort(np.random.default_rng(3).choice(t.size, 700, replace=False))
    keep[0] = 0
    r = fracctl.identify(t[keep], u[keep], _noisy(y, 0.001)[keep], "fo1", input_baseline=0.0,
                         output_baseline=0.0)
    assert "non-uniform" in r.info["treatment"]
    for k, v in PLANTS["fo1"][4].items():
        assert r.params[k] == pytest.approx(v, rel=0.03), k


def test_operating_point_is_subtracted():
    t, u, y = _record("fo1", "prbs")
    r0 = fracctl.identify(t, u, _noisy(y, 0.001), "fo1", input_baseline=0.0,
                          output_baseline=0.0)
    r1 = fracctl.identify(t, u + 5.0, _noisy(y, 0.001) + 40.0, "fo1", input_baseline=5.0,
                          output_baseline=40.0)
    assert r1.params == pytest.approx(r0.params, rel=1e-6)
    assert r1.info["output_baseline"] == 40.0


def test_free_template_reproduces_the_built_in_fo1():
    t, u, y = _record("fo1", "step")
    yn = _noisy(y, 0.001)
    built = fracctl.identify(t, u, yn, "fo1", input_baseline=0.0, output_baseline=0.0)
    free = fracctl.identify(t, u, yn, "K/(T s^alpha + 1) exp(-L s)", free="K,T,alpha=0.1:2,L",
                            start={"K": 1.5, "T": 2.0, "alpha": 0.8, "L": 0.3},
                            input_baseline=0.0, output_baseline=0.0)
    assert free.template == "text"
    for k in built.params:
        assert free.params[k] == pytest.approx(built.params[k], rel=1e-3), k


def test_split_validates_on_the_held_out_part():
    t, u, y = _record("fo1", "prbs")
    r = fracctl.identify(t, u, _noisy(y, 0.01), "fo1", split=0.5, input_baseline=0.0,
                         output_baseline=0.0)
    v = r.validation
    assert v["samples"] == t.size - t.size // 2
    # the true structure: held-out residual = noise, as on the estimation part
    assert v["rmse"] == pytest.approx(r.rmse, rel=0.2)
    assert v["fit_percent"] > 90


def test_statistics_follow_their_definitions():
    y = np.array([1.0, 2.0, 3.0])
    assert fit_percent(y, np.array([1.0, 2.0, 4.0])) == pytest.approx(100 * (1 - 1 / math.sqrt(2)))
    r = np.array([0.1, -0.2, 0.3, 0.0])
    c = criteria(r, 2)
    assert c["aic"] == pytest.approx(4 * math.log(0.14 / 4) + 4)
    assert c["bic"] == pytest.approx(4 * math.log(0.14 / 4) + 2 * math.log(4))


@pytest.mark.slow
def test_bootstrap_spread_matches_the_jacobian_standard_errors():
    t, u, y = _record("fo1", "prbs")
    r = fracctl.identify(t, u, _noisy(y, 0.01), "fo1", input_baseline=0.0,
                         output_baseline=0.0, bootstrap_samples=30, seed=2)
    boot = r.info["bootstrap"]["stderr"]
    for k in r.params:
        assert 0.5 < boot[k] / r.stderr[k] < 2.0, k


def test_frequency_domain_recovers_a_delayed_fo1():
    G = template("fo1").build([2.0, 3.0, 0.7, 0.5])
    w = np.geomspace(0.01, 10.0, 80)
    rng = np.random.default_rng(4)
    g = G(1j * w) * np.exp(0.01 * rng.standard_normal(w.size)
                                         + 0.01j * rng.standard_normal(w.size))
    r = identify_frequency(w, g, "fo1")
    assert r.domain == "frequency"
    for k, v in {"K": 2.0, "T": 3.0, "alpha": 0.7, "L": 0.5}.items():
        assert r.ci95[k][0] <= v <= r.ci95[k][1], k
        assert r.params[k] == pytest.approx(v, rel=0.03), k


def test_cli_frequency_response_from_magnitude_and_phase(tmp_path, capsys):
    from fracctl.cli import main

    G = template("fopdt").build([1.5, 2.0, 0.3])
    w = np.geomspace(0.05, 20.0, 60)
    g = G(1j * w)
    rows = ["w,mag,phase_deg"] + [f"{a:.17g},{abs(b):.17g},{np.degrees(np.angle(b)):.17g}"
                                  for a, b in zip(w, g, strict=True)]
    (tmp_path / "frd.csv").write_text("\n".join(rows) + "\n")
    code = main(["identify", str(tmp_path / "frd.csv"), "--frequency", "w", "--magnitude",
                 "mag", "--phase", "phase_deg", "--model", "fopdt", "--json", "--no-figures",
                 "--out", str(tmp_path / "o")])
    assert code == 0
    d = json.loads(capsys.readouterr().out)
    assert d["domain"] == "frequency"
    # exact data (the phase wrapped to (-180, 180] in the file): the model itself
    assert d["params"] == pytest.approx({"K": 1.5, "T": 2.0, "L": 0.3}, rel=1e-6)


@pytest.mark.slow
def test_outputs_and_the_chain_to_tune_plant(tmp_path):
    from fracctl.cli import main
    from fracctl.commands.tune_plant import parse_uncertainty
    from fracctl.fotf import parse_tf
    from fracctl.identify import fitted_uncertainty
    from fracctl.lti import load_lti

    t, u, y = _record("fo1", "step")
    yn = _noisy(y, 0.01)
    csv = tmp_path / "step.csv"
    rows = [",time,u,y"] + [f"{i},{a:.17g},{b:.17g},{c:.17g}"
                            for i, (a, b, c) in enumerate(zip(t, u, yn, strict=True))]
    csv.write_text("\n".join(rows) + "\n")
    out = tmp_path / "o"
    code = main(["identify", str(csv), "--time", "time", "--input", "u", "--output", "y",
                 "--input-baseline", "0", "--model", "fo1", "--out", str(out)])
    assert code == 0
    names = {p.name for p in out.iterdir()}
    assert {"identification.json", "model.toml", "summary.md", "fit.png", "residuals.png",
            "bode.png"} <= names
    d = json.loads((out / "identification.json").read_text())
    for key in ("model", "template", "params", "stderr", "ci95", "rmse", "fit_percent", "aic",
                "validation", "candidates"):
        assert key in d, key
    G = parse_tf(d["model"])
    assert G.dcgain() == pytest.approx(d["params"]["K"], rel=1e-6)
    assert G.delay == pytest.approx(d["params"]["L"], rel=1e-6)
    plant = load_lti(out / "model.toml")
    assert str(plant.G) == str(G)
    spec = fitted_uncertainty(out / "model.toml")
    assert spec == d["plant_uncertainty"]
    unc = parse_uncertainty(spec)
    ci = d["ci95"]
    lo, hi = ci["L"]
    assert unc.delay == pytest.approx((lo, hi), rel=1e-5)
    for k in ("K", "T"):  # the box holds every coefficient's interval
        half = max(ci[k][1] - d["params"][k], d["params"][k] - ci[k][0]) / d["params"][k]
        assert unc.coefficients >= half * (1 - 1e-9)
    half = max(ci["alpha"][1] - d["params"]["alpha"], d["params"]["alpha"] - ci["alpha"][0])
    assert unc.orders >= half / d["params"]["alpha"] * (1 - 1e-9)


def test_json_flag_prints_identification_json(tmp_path, capsys):
    from fracctl.cli import main

    t, u, y = _record("fo1", "prbs")
    np.savez(tmp_path / "r.npz", t=t, u=u, y=_noisy(y, 0.01))
    code = main(["identify", str(tmp_path / "r.npz"), "--time", "t", "--input", "u",
                 "--output", "y", "--model", "fopdt", "--split", "0.6", "--json",
                 "--no-figures", "--out", str(tmp_path / "o")])
    assert code == 0
    printed = json.loads(capsys.readouterr().out)
    written = json.loads((tmp_path / "o" / "identification.json").read_text())
    written.pop("files")
    assert printed == written
    assert printed["validation"]["samples"] == t.size - int(0.6 * t.size)


def test_figures_follow_the_house_rule():
    import matplotlib.pyplot as plt

    from fracctl.figures import figure_problems

    t, u, y = _record("fo1", "prbs")
    res = fracctl.identify(t, u, _noisy(y, 0.01), "fo1", split=0.7, input_baseline=0.0,
                           output_baseline=0.0)
    w = np.geomspace(0.01, 10.0, 40)
    frd = identify_frequency(w, template("fo1").build([2.0, 3.0, 0.7, 0.5])(1j * w), "fo1")
    for r in (res, frd):
        for kind in ("fit", "residuals", "bode"):
            fig = r.plot(kind)
            fig.canvas.draw()
            assert figure_problems(fig) == [], (r.domain, kind)
            plt.close(fig)


def test_a_fit_stopped_by_its_budget_warns_and_keeps_its_best_point():
    from fracctl.identify import ConvergenceWarning

    t, u, y = _record("fo1", "step")
    with pytest.warns(ConvergenceWarning, match="did not converge"):
        r = fracctl.identify(t, u, _noisy(y, 0.01), "fo1", input_baseline=0.0,
                             output_baseline=0.0, max_evaluations=2)
    assert r.converged is False
    # the best point is kept: a usable model (RMSE well below the output's range)
    assert r.rmse < 0.2 * np.ptp(y)
    assert r.to_dict()["converged"] is False


def test_covariance_does_not_depend_on_the_parameters_units():
    """A determined parameter in small units (a Jacobian column 1e-10 of the others) keeps a
    finite standard error: the linear regression's closed form s^2 (X'X)^-1, rescaled."""
    from fracctl.identify._uncertainty import covariance

    rng = np.random.default_rng(0)
    X = rng.standard_normal((200, 3))
    r = 0.1 * rng.standard_normal(200)
    c = np.array([1.0, 1e-10, 1.0])  # the same regression, parameter 2 in other units
    ref = float(r @ r) / 197 * np.linalg.inv(X.T @ X)
    got = covariance(r, X * c)
    assert np.allclose(got, ref / np.outer(c, c), rtol=1e-8)


def test_an_empty_frequency_response_is_a_clear_error():
    """No frequency points (e.g. every row dropped by --dropna) is a ConfigError naming the
    count, not an IndexError from inside the start values."""
    from fracctl.errors import ConfigError

    with pytest.raises(ConfigError, match="0 frequency points"):
        identify_frequency(np.array([]), np.array([], dtype=complex), "fo1")
