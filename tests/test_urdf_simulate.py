"""Closed loops of URDF arms: the paper's arm through the URDF path, UR5 runs, bad paths."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from _tuning import flat_tune

import fracctl
from fracctl.errors import ConfigError
from fracctl.fjedr import _model as robots
from fracctl.fjedr import _urdf as urdf
from fracctl.fjedr._scenario import load_scenario, paper_sim1, paper_sim2

KEYS = ("ts_error_max_ss_m", "ts_error_rms_m", "itae_ts", "u_peak_V", "v_demand_peak_V",
        "saturated_fraction", "chatter")


def _two_link_urdf_arm():
    return urdf.from_urdf("fracctl:two-link", task="xz", home=(0.0, 1.5))


def test_paper_sim1_from_the_two_link_urdf():
    """The paper's preset built from the equivalent URDF reproduces paper-sim1's metrics."""
    links = robots.planar_links(_two_link_urdf_arm())
    sc = paper_sim1()
    built = dataclasses.replace(
        sc, robot=robots.RobotParams(links, sc.robot.motors),
        controller=dataclasses.replace(sc.controller,
                                       link_lengths=tuple(0.9 * v for v in links.length)),
    )
    ref = fracctl.simulate(sc).metrics
    got = fracctl.simulate(built).metrics
    for key in (*KEYS, "js_error_max_ss_rad", "itae"):
        assert got[key] == pytest.approx(ref[key], rel=1e-9, abs=1e-12), key


def test_urdf_path_matches_the_planar_path():
    """Task space, exact kinematics: the URDF loop (RNEA plant, URDF J_hat, CLIK q_d) against
    the planar loop (eq 52 plant, closed-form J_hat) of paper-sim2 with J_hat = J."""
    sc = paper_sim2().with_overrides({"sim.duration": 4.0, "sim.t_ss": 2.0,
                                      "controller.link_lengths": "[1.0, 1.0]"})
    planar = fracctl.simulate(sc).metrics
    arm = _two_link_urdf_arm()
    d = sc.to_dict()
    d["robot"] = {"urdf": arm.to_dict(), "motors": d["robot"]["motors"]}
    d["controller"]["link_lengths"] = []
    d["uncertainty"] = None
    got = fracctl.simulate(fracctl.fjedr._scenario.Scenario.from_dict(d)).metrics
    for key in KEYS:
        assert got[key] == pytest.approx(planar[key], rel=1e-7, abs=1e-12), key
    # q_d: closed-form inverse kinematics against the closed-loop one (gain k_ik = 100 /s)
    assert got["js_error_max_ss_rad"] == pytest.approx(planar["js_error_max_ss_rad"], rel=1e-4)


@pytest.mark.parametrize("name", ["ur5-ts", "ur5-js"])
def test_ur5_tracks_its_circle(name):
    sc = load_scenario(name).with_overrides({"sim.duration": 4.0, "sim.t_ss": 2.0})
    res = fracctl.simulate(sc)
    m = res.metrics
    assert not m["diverged"] and m["saturated_fraction"] == 0 and m["chatter"] < 1
    assert m["ts_error_max_ss_m"] < 3e-3 and m["js_error_max_ss_rad"] < 1e-2
    X, Xd = res.signals["X"], res.signals["X_d"]
    assert X.shape[1] == 3 and res.signals["u"].shape[1] == 3
    assert np.abs(Xd[:, 2] - 0.2).max() < 1e-15  # a horizontal circle
    np.testing.assert_allclose(np.linalg.norm(Xd[:, :2] - [0.45, 0.15], axis=1), 0.1,
                               rtol=1e-12)
    arm = sc.robot.links.numeric()
    fk = np.array([arm.fk(q) for q in res.signals["q"][::500]])
    np.testing.assert_allclose(X[::500], fk, atol=1e-12)  # the measured tip is h(q)


def test_unreachable_path_names_the_first_time():
    sc = load_scenario("ur5-ts").with_overrides({"trajectory.radius": 0.6})
    with pytest.raises(ConfigError, match=r"ur5-ts: trajectory leaves the reachable workspace "
                                          r"at t = \d"):
        fracctl.simulate(sc)


def test_redundant_arm_keeps_its_posture():
    """Four UR5 joints for a 3-D tip: DLS + null-space posture term (controller.k_posture)."""
    sc = load_scenario("ur5-ts")
    d = sc.to_dict()
    d["robot"]["urdf"]["joints"].append("wrist_1_joint")
    d["robot"]["urdf"]["home"].append(0.0)
    for key, v in d["robot"]["motors"].items():
        d["robot"]["motors"][key] = [*v, v[-1]]
    for key in ("R_hat", "kb_hat"):
        d["controller"][key].append(d["controller"][key][-1])
    for key, v in d["disturbance"].items():
        d["disturbance"][key] = [*v, v[-1]]
    d["sim"].update(duration=4.0, t_ss=2.0)
    d["controller"]["damping"] = 1e-3
    d["controller"]["k_posture"] = 1.0  # over 4 s; the default 0.5 is the one safe over 60 s
    sc4 = fracctl.fjedr._scenario.Scenario.from_dict(d)
    res = fracctl.simulate(sc4)
    m = res.metrics
    assert sc4.robot.n == 4 and not m["diverged"] and m["ts_error_max_ss_m"] < 5e-3
    home = np.array(sc4.robot.links.home)
    arm = sc4.robot.links.numeric()

    def null_offset(r, signal):  # mean size of the part of q - home in the null space of J
        out = []
        for q in r.signals[signal][::1000]:
            J = arm.jacobian(q)
            out.append(np.linalg.norm((np.eye(4) - np.linalg.pinv(J) @ J) @ (q - home)))
        return np.mean(out)

    loose = fracctl.simulate(sc4.with_overrides({"controller.k_posture": 0.0}))
    tight = fracctl.simulate(sc4.with_overrides({"controller.k_posture": 3.0}))
    assert loose.metrics["ts_error_max_ss_m"] < 5e-3  # the task does not need the posture term
    assert null_offset(res, "q") < 0.7 * null_offset(loose, "q")  # the arm (k_0 = 1 /s)
    # the closed-loop inverse kinematics q_d: the larger k_0, the closer to home
    assert null_offset(tight, "q_d") < null_offset(res, "q_d") < null_offset(loose, "q_d")


@pytest.mark.parametrize(
    "argv, message",
    [
        (["simulate", "ur5-ts", "--set", "trajectory.radius=0.6"],
         "leaves the reachable workspace at t ="),
        (["simulate", "ur5-ts", "--set", "robot.urdf.joints=[elbow_joint,shoulder_pan_joint]"],
         "listed from the base to the tip"),
        (["check", "ur5-js", "--set", "robot.motors.K=[300,300]"],
         "robot.motors.K must have 3 values"),
    ],
)
def test_cli_bad_urdf_input_is_one_line(tmp_path, argv, message, capsys):
    from fracctl.cli import main

    code = main([*argv, "--out", str(tmp_path / "out")])
    _, err = capsys.readouterr()
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1


def test_cli_check_ur5_per_joint(tmp_path, capsys):
    from fracctl.cli import main

    main(["check", "ur5-ts", "--json", "--out", str(tmp_path)])
    out, _ = capsys.readouterr()
    import json

    data = json.loads(out)
    for loop in ("inner_loop", "paper_test", "true_loop", "full_loop"):
        assert len(data[loop]) == 3  # one entry per joint
    assert len(data["configuration"]["link_inertia_d"]) == 3


@pytest.mark.slow
def test_ur5_tune_and_robust(tmp_path):
    """The tuner and the Monte-Carlo take a URDF scenario (its uncertainty: motors only)."""
    sc = load_scenario("ur5-ts").with_overrides({"sim.duration": 3.0, "sim.t_ss": 1.0})
    res = flat_tune(sc, budget=4, nominal=True, certify=3, out=tmp_path / "tune",
                       progress=False)
    assert res.ratio <= 1.0 and res.comparison["tuned"]["feasible"]
    assert res.scenario.robot.links == sc.robot.links
    study = fracctl.robust(sc, samples=3, workers=1, out=tmp_path / "robust", progress=False,
                           figures=False)
    assert study.summary["fractions"]["failed"] == 0
    assert all(not k.startswith("links.") for k in study.uncertainty.to_dict())


def test_urdf_rk4_with_shared_sines_matches_plain_rk4():
    """A URDF arm's rigid terms take the stages' sines and cosines (two pairs per joint and
    sub-step): the step agrees with :func:`fracctl.integrators.rk4` to rounding."""
    import casadi as ca

    from fracctl.fjedr._integrators import rk4
    from fracctl.fjedr.simulation._step import _rk4_shared_trig

    robot = load_scenario("ur5-ts").robot
    n = robot.n
    x = ca.SX.sym("x", 5 * n)
    u = ca.SX.sym("u", n)

    def f(tt, xx, trig=None):
        return robots.state_derivative(robot, xx, u, trig=trig)

    h = 2e-4
    plain = ca.Function("plain", [x, u], [rk4(f, 0.0, x, h, 1)])
    shared = ca.Function("shared", [x, u], [_rk4_shared_trig(f, 0.0, x, h, 1, n)])
    rng = np.random.default_rng(5)
    for scale in (1.0, 30.0, 300.0):
        x0 = rng.uniform(-1, 1, 5 * n) * np.repeat([2.0, scale, 50.0, 50 * scale, 5.0], n)
        u0 = rng.uniform(-20, 20, n)
        a = np.asarray(plain(x0, u0)).ravel()
        b = np.asarray(shared(x0, u0)).ravel()
        np.testing.assert_allclose(b, a, rtol=1e-12, atol=1e-12 * np.max(np.abs(a)))
