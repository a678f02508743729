"""The controller building blocks: eqs (19), (23)-(25), (21)/(31) and (50)."""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import pytest

from fracctl.errors import ConfigError, DimensionError
from fracctl.fjedr import _controllers as ctl
from fracctl.fjedr import _model as robots

x = ca.SX.sym("x")
SAT = ca.Function("sat", [x], [ctl.sat(x)])
LIM = ca.Function("lim", [x], [ctl.voltage_limiter(x, 40.0)])


@pytest.mark.parametrize(
    ("value", "sat", "lim"),
    [(0.0, 0.0, 0.0), (0.5, 0.5, 0.5), (-0.99, -0.99, -0.99), (1.0, 1.0, 1.0), (3.0, 1.0, 3.0),
     (-7.0, -1.0, -7.0), (40.0, 1.0, 40.0), (41.0, 1.0, 40.0), (-1e4, -1.0, -40.0)],
)
def test_sat_eq19_and_limiter_eq23_24(value, sat, lim):
    assert float(SAT(value)) == sat
    assert float(LIM(value)) == lim
    assert float(ctl.sat_np(value)) == sat
    assert float(ctl.voltage_limiter_np(value, 40.0)) == lim


def test_limiter_propagates_nan():
    # fmin/fmax would hide a NaN demand as +-v_max; the sign form of (24) keeps it
    assert np.isnan(float(LIM(float("nan"))))
    assert np.isnan(ctl.voltage_limiter_np(float("nan"), 40.0))


def test_inner_voltage_eq25():
    v = ctl.inner_voltage(1.44, 0.234, 50.0, 2.0, 0.2, 3.0, 10.0, 0.01, 0.05)
    assert float(v) == pytest.approx(1.44 * 3 + 0.234 * 10 + 0.234 * 50 * 0.01 + 2 * 0.25)
    v = ctl.inner_voltage(1.44, 0.234, 50.0, 2.0, 0.2, 0.0, 0.0, 0.0, -1.0)
    assert float(v) == pytest.approx(-2.0)  # rho sat(S/eps) at the boundary layer's edge


def test_inv2():
    A = np.array([[0.3, -1.2], [0.7, 2.0]])
    np.testing.assert_allclose(np.array(ctl.inv2(ca.DM(A))), np.linalg.inv(A), rtol=1e-14)


def _cfg(**kw):
    base = dict(space="joint", c1=50.0, kd=70.0, kp=1400.0, ki=2000.0, gamma=0.8,
                R_hat=(1.44, 1.44), kb_hat=(0.234, 0.234), link_lengths=(0.9, 0.9))
    base.update(kw)
    return ctl.ControllerConfig(**base)


def test_outer_joint_eq21_and_eq31():
    c = _cfg()
    y, y_prev, h = np.array([0.2, -0.1]), np.array([0.19, -0.1]), 2e-4
    E, E_dot, zeta = np.array([1e-3, -2e-3]), np.array([0.01, 0.0]), np.array([5.0, 60.0])
    th_d, thd_d, z_next = ctl.outer_joint(c, y, y_prev, h, E, E_dot, zeta)
    np.testing.assert_allclose(th_d, 70 * y + 1400 * E + zeta)
    np.testing.assert_allclose(thd_d, 70 * (y - y_prev) / h + 1400 * E_dot + 2000 * E)
    np.testing.assert_allclose(z_next, zeta + h * 2000 * E)


def test_outer_task_eq50():
    c = _cfg(space="task", c1=10.0, kd=90.0, kp=1000.0, gamma=0.6)
    J = np.array([[-0.9, -0.5], [0.3, 0.2]])
    y, y_prev, h = np.array([0.01, 0.02]), np.array([0.0, 0.01]), 2e-4
    Ex, Exd, Th = np.array([1e-3, 2e-3]), np.array([-0.01, 0.02]), np.array([10.0, 50.0])
    th_d, thd_d, th_next = ctl.outer_task(c, y, y_prev, h, Ex, Exd, ca.DM(J), Th)
    w = 90 * (y - y_prev) / h + 1000 * Exd + 2000 * Ex
    np.testing.assert_allclose(np.array(thd_d).ravel(), np.linalg.solve(J, w), rtol=1e-13)
    np.testing.assert_allclose(th_d, Th)
    np.testing.assert_allclose(np.array(th_next).ravel(), Th + h * np.linalg.solve(J, w))


def test_polynomial_terms_eq33():
    assert _cfg().polynomial_terms() == ((70.0, 1.8), (1400.0, 1.0), (2000.0, 0.0))


@pytest.mark.parametrize(
    ("kw", "error", "match"),
    [
        ({"space": "cartesian"}, ConfigError, "controller.space must be one of"),
        ({"gamma": 1.0}, ConfigError, r"controller.gamma must be in \(0, 1\); got 1.0"),
        ({"gamma": 0.0}, ConfigError, "controller.gamma"),
        ({"c1": 0.0}, ConfigError, "controller.c1 must be > 0"),
        ({"kp": -1.0}, ConfigError, "controller.kp must be >= 0"),
        ({"epsilon": 0.0}, ConfigError, "controller.epsilon must be > 0"),
        ({"v_max": -40.0}, ConfigError, "controller.v_max"),
        ({"R_hat": (1.0, -1.0)}, ConfigError, "controller.R_hat must be >= 0"),
        ({"kb_hat": (0.2, 0.2, 0.2)}, DimensionError, "controller.kb_hat must have 2 values"),
        ({"R_hat": (1.4, 1.4, 1.4)}, DimensionError, "controller.kb_hat must have 3 values"),
        ({"measurement": "camera"}, ConfigError, "controller.measurement"),
        ({"operator_recent": 1}, ConfigError, "operator_recent"),
        ({"kd": "70"}, ConfigError, "controller.kd must be a real number"),
    ],
)
def test_controller_config_errors(kw, error, match):
    with pytest.raises(error, match=match):
        _cfg(**kw)


def test_planar_arm_needs_two_links():
    from fracctl.fjedr._scenario import paper_sim2

    sc = paper_sim2()
    three = robots.LinkParams(mass=(1.0,) * 3, length=(1.0,) * 3, com=(0.5,) * 3,
                              inertia=(0.1,) * 3)
    motors = robots.MotorParams(**{k: (v[0],) * 3 for k, v in vars(sc.robot.motors).items()})
    cfg = _cfg(space="task", R_hat=(1.0,) * 3, kb_hat=(0.2,) * 3, link_lengths=(1.0,) * 3)
    dist = type(sc.disturbance)(amplitude=(0.0,) * 3, frequency=(1.0,) * 3, phase=(0.0,) * 3,
                                bias=(0.0,) * 3)
    with pytest.raises(DimensionError, match=r"planar arm \(robot.links\) must have 2 links"):
        dataclasses.replace(sc, robot=robots.RobotParams(three, motors), controller=cfg,
                            disturbance=dist)
