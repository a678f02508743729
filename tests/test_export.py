"""fracctl export: the exported controller against independent references.

Numbers come from independent methods: the exact step response of C(s) and the exact plant
(convolution quadrature), the compiled simulator's run of the same design, closed forms of the
zero-order hold, and the C compiler replaying the Python code's test vectors.
"""

from __future__ import annotations

import math
import shutil

import numpy as np
import pytest
from _export_targets import G2_FOPID_PM45, write_g2

HAVE_CC = shutil.which("gcc") is not None or shutil.which("cc") is not None


@pytest.fixture(scope="module")
def g2_100(tmp_path_factory):
    import fracctl

    d = write_g2(tmp_path_factory.mktemp("g2"))
    return fracctl.export(d, 100, out=d / "out")


def test_fopid_step_matches_exact_c(g2_100):
    # the ZOH equivalent of C(s): its step response is C(s)'s at the samples, up to the
    # sum-of-exponentials memory's error (the target: 1 % after the first 10 samples)
    s = g2_100.report["step_check"]
    assert s["first"] == 10 and s["samples"] >= 1000
    assert s["max_rel_error"] < 1e-3


def test_fopid_files_and_json(g2_100):
    d = g2_100.directory
    rep = g2_100.report
    for name in ("fracctl_controller.h", "fracctl_controller.c", "controller.py",
                 "test_vectors.csv", "export.json"):
        assert (d / name).is_file()
    head = (d / "fracctl_controller.h").read_text()
    for macro in ("FRACCTL_CONTROLLER_N_IN 1", "FRACCTL_CONTROLLER_N_OUT 1",
                  "FRACCTL_CONTROLLER_RATE_HZ 100.0", "fracctl_controller_t;",
                  "void fracctl_controller_init(fracctl_controller_t *c);",
                  "void fracctl_controller_step(fracctl_controller_t *c, const double *in, "
                  "double *out);", "in[0]  e [", "out[0] u ["):
        assert macro in head
    src = (d / "fracctl_controller.c").read_text()
    assert "#include <math.h>" in src and "malloc" not in src
    assert [line for line in src.splitlines() if line.startswith("#include")] == [
        "#include <math.h>", '#include "fracctl_controller.h"']
    vec = (d / "test_vectors.csv").read_text().splitlines()
    assert vec[0] == "in0,out0" and len(vec) == rep["test_vector_rows"] + 1 == 2002
    assert rep["states"] == sum(o["states"] for o in rep["operators"]) + 1  # + filter state
    assert rep["memory_bytes"] == 8 * rep["states"]
    assert rep["ops_per_step"] > rep["states"]


@pytest.mark.skipif(not HAVE_CC, reason="no C compiler")
def test_c_reproduces_vectors(g2_100):
    c = g2_100.report["c_check"]
    assert c["passed"] and c["max_rel_error"] <= 1e-12
    assert c["flags"].startswith("-std=c99 -Wall -Wextra -Werror -pedantic")


def test_python_class_replays_vectors(g2_100):
    from fracctl.export._python import load_python

    mod = load_python((g2_100.directory / "controller.py").read_text())
    vec = np.loadtxt(g2_100.directory / "test_vectors.csv", delimiter=",", skiprows=1)
    c = mod.Controller()
    out = np.array([c.step(r[:1])[0] for r in vec])
    assert np.array_equal(out, vec[:, 1])
    c.reset()
    assert np.array_equal(c.state, np.zeros(mod.N_STATES))


@pytest.mark.slow
def test_fopid_loop_converges_to_continuous(g2_100, tmp_path):
    # the sampled loop tends to the continuous one as the rate grows (the ZOH's delay h/2)
    import fracctl

    r100 = g2_100.report["closed_loop"]["itae"]["rel_diff"]
    r400 = fracctl.export(write_g2(tmp_path), 400).report["closed_loop"]["itae"]["rel_diff"]
    assert abs(r400) < 0.01
    assert abs(r400) < abs(r100) / 4
    # 100 Hz is below this design's safe rate: reported with the sweep's lowest safe rate
    rep = g2_100.report
    assert rep["degraded"] and rep["sweep"]["lowest_safe_hz"] > 100
    assert any("lowest safe rate" in n for n in rep["notes"])


def test_zoh_first_order_closed_form():
    from fracctl.export._memory import ContinuousLTI, zoh

    a, h = 7.0, 0.01
    d = zoh(ContinuousLTI(np.array([[-a]]), np.ones(1), np.ones(1), 0.0), h)
    assert d.A[0, 0] == pytest.approx(math.exp(-a * h), rel=1e-14)
    assert d.B[0] == pytest.approx((1 - math.exp(-a * h)) / a, rel=1e-12)


@pytest.mark.parametrize("alpha", [-1.14, -0.5, -0.25])
def test_diffusive_soe_step_response(alpha):
    # s^alpha's unit-step response is t^-alpha / Gamma(1 - alpha) (closed form)
    from fracctl.export._memory import fractional_power, operator_error, zoh

    h = 0.01
    op = zoh(fractional_power(alpha, "soe", h, 20.0), h)
    assert operator_error(op, alpha, h, 2000) < 5e-4


def test_gl_soe_error_is_gl_first_order():
    # GL of a step: sum_{j<=k} w_j h^-a = h^-a Gamma(k+1-a) / (Gamma(1-a) Gamma(k+1)); its
    # relative error at sample 10 is |a (a - 1)| / 20 to first order
    from fracctl.export._memory import gl_operator, operator_error

    a, h = 0.6, 2e-4
    err = operator_error(gl_operator(a, "soe", h, 5000), a, h, 5000)
    k = 10
    exact = math.exp(math.lgamma(k + 1 - a) - math.lgamma(k + 1)) / k ** (-a) - 1
    assert err == pytest.approx(abs(exact), rel=1e-6)


def test_robot_export_reproduces_design(tmp_path):
    import fracctl

    sc = fracctl.load_scenario("paper-sim2").with_overrides(
        {"sim.duration": 2.0, "sim.t_ss": 1.0})
    rep = fracctl.export(sc, 5000, out=tmp_path / "x").report
    cl = rep["closed_loop"]
    # at the design's own rate the exported controller is the simulator's (an independent,
    # compiled implementation of the same laws)
    for key in ("itae", "ts_error_max_ss_m", "u_peak_V"):
        assert abs(cl[key]["rel_diff"]) < 1e-6, key
    assert cl["chatter"]["discrete"] <= cl["chatter"]["continuous"] + 1e-9
    assert rep["python_check"]["max_rel_error"] <= 1e-12
    if HAVE_CC:
        assert rep["c_check"]["passed"]
    names = [s["name"] for s in rep["inputs"]]
    assert names[:4] == ["X_d[0]", "X_d[1]", "X_d_dot[0]", "X_d_dot[1]"]
    assert [s["unit"] for s in rep["outputs"]] == ["V", "V"]


@pytest.mark.slow
def test_max_states_picks_within_budget(tmp_path):
    import fracctl

    rep = fracctl.export(write_g2(tmp_path), 400, max_states=40).report
    assert rep["states"] <= 40 and rep["method"] == "oustaloup"
    assert {t["method"] for t in rep["methods_tried"]} == {"soe", "oustaloup", "gl-short"}


@pytest.mark.slow
def test_robot_export_at_1khz_is_the_simulator_at_1khz(tmp_path):
    # the compiled simulator sampling the controller at 1 ms with the plant in 5 RK4 sub-steps
    # is an independent implementation of the exported loop at 1 kHz
    import fracctl

    sc = fracctl.load_scenario("paper-sim2").with_overrides(
        {"sim.duration": 2.0, "sim.t_ss": 1.0})
    rep = fracctl.export(sc, 1000).report
    sim = fracctl.simulate(sc.with_overrides({"sim.h": 1e-3, "sim.substeps": 5}),
                           signals=False, progress=False).metrics
    for key in ("itae", "ts_error_max_ss_m", "u_peak_V"):
        assert rep["closed_loop"][key]["discrete"] == pytest.approx(sim[key], rel=1e-9), key


def test_fopid_pm45_at_100hz_itae_within_2_percent(tmp_path):
    # the design of tune --plant with pm >= 45 deg: the target (ITAE within 2 % of the
    # exact continuous loop at 100 Hz), and its step response against the exact C(s)
    import fracctl

    rep = fracctl.export(write_g2(tmp_path, gains=G2_FOPID_PM45), 100).report
    assert abs(rep["closed_loop"]["itae"]["rel_diff"]) < 0.02
    assert rep["step_check"]["max_rel_error"] < 0.01
    assert rep["degraded"] is None


def test_soe_step_closed_form_equals_streaming_run():
    # the closed-form step response used for operator_error against the operator streamed
    from fracctl.export._memory import gl_operator
    from fracctl.operators import SumOfExponentialsGL

    a, h, n = 0.6, 2e-4, 5000
    ref = SumOfExponentialsGL(a, h, 1e-10, n, 16).run(np.ones(n))
    ks = np.array([0, 5, 16, 17, 100, n - 1])
    got = gl_operator(a, "soe", h, n).step_response_at(ks)
    np.testing.assert_allclose(got, ref[ks], rtol=1e-12)


def test_oustaloup_sos_keeps_the_filter_dc_gain_and_chains_like_its_matrix():
    # Tustin maps s = 0 to z = 1: the cascade's DC gain is Oustaloup's wh^b prod z_k / p_k;
    # the chained step (what is exported) equals the cascade's state-space matrix form
    import casadi as ca

    from fracctl.export._memory import OUSTALOUP_ORDER, oustaloup_sos

    b, h, T = 0.6, 2e-4, 20.0
    cas = oustaloup_sos(b, h, T)
    assert len(cas.sections) == OUSTALOUP_ORDER + 1 and cas.states == 2 * (OUSTALOUP_ORDER + 1)
    lti = cas.lti
    dc = lti.C @ np.linalg.solve(np.eye(lti.states) - lti.A, lti.B) + lti.D
    wb, wh, N = 0.01 / T, 10 / h, OUSTALOUP_ORDER
    k = np.arange(-N, N + 1)
    zs = wb * (wh / wb) ** ((k + N + 0.5 - b / 2) / (2 * N + 1))
    ps = wb * (wh / wb) ** ((k + N + 0.5 + b / 2) / (2 * N + 1))
    # Tustin's coefficients of the slowest section cancel to ~ eps * (2/h) / z_min ~ 1e-9
    assert dc == pytest.approx(wh**b * np.prod(zs / ps), rel=1e-7)
    x, u = ca.SX.sym("x", cas.states), ca.SX.sym("u")
    f = ca.Function("f", [x, u], list(cas.casadi(x, u)))
    rng = np.random.default_rng(1)
    xv, uv = rng.normal(size=cas.states), 0.7
    xn, y = (np.asarray(v).ravel() for v in f(xv, uv))
    np.testing.assert_allclose(xn, lti.A @ xv + lti.B * uv, rtol=1e-12, atol=1e-9)
    assert float(y[0]) == pytest.approx(lti.C @ xv + lti.D * uv, rel=1e-12)


def test_joint_space_export_reproduces_design():
    # paper-sim1: the outer law (21) with its integrator preset made at the first step
    import fracctl

    sc = fracctl.load_scenario("paper-sim1").with_overrides(
        {"sim.duration": 2.0, "sim.t_ss": 1.0})
    cl = fracctl.export(sc, 5000).report["closed_loop"]
    for key in ("itae", "js_error_max_ss_rad", "u_peak_V"):
        assert abs(cl[key]["rel_diff"]) < 1e-6, key
