"""The FJEDR model of eqs (6)-(10) and the two-link preset (52)-(54)."""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import pytest

from fracctl.errors import ConfigError, DimensionError
from fracctl.fjedr import _model as robots

ROBOT = robots.two_link_params()
RNG = np.random.default_rng(7)


def test_paper_parameters():
    r = ROBOT
    assert r.links.mass == (15.0, 6.0) and r.links.length == (1.0, 1.0)
    assert r.links.com == (0.5, 0.5) and r.links.inertia == (5.0, 2.0)
    m = r.motors
    assert m.R == (1.6, 1.6) and m.k_m == m.k_b == (0.26, 0.26) and m.L == (1e-3, 1e-3)
    assert m.J_m == (2e-4, 2e-4) and m.B_m == (1e-3, 1e-3) and m.K == (500.0, 500.0)
    assert m.r == (0.02, 0.02)
    # docs/paper-notes.md §5: the electromechanical mode sqrt(k_m k_b / (L J_m)) of the preset's
    # motor is about 581 rad/s, and the inner-loop analysis finds that mode there
    from fracctl.fjedr import design

    em = [np.sqrt(m.k_m[j] * m.k_b[j] / (m.L[j] * m.J_m[j])) for j in range(2)]
    assert em == pytest.approx([581.4, 581.4], abs=0.1)
    plant = design.JointPlant(R=m.R[0], L=m.L[0], k_m=m.k_m[0], k_b=m.k_b[0], J_m=m.J_m[0],
                              B_m=m.B_m[0], K=m.K[0], r=m.r[0])
    mode = design.inner_loop(plant, design.InnerGains()).electromechanical
    assert mode.natural_frequency == pytest.approx(em[0], rel=0.05)


@pytest.mark.parametrize("seed", range(4))
def test_closed_form_matches_generic_lagrangian(seed):
    rng = np.random.default_rng(seed)
    q, qd = rng.uniform(-3, 3, 2), rng.uniform(-2, 2, 2)
    a = robots.rigid_terms(ROBOT.links, ca.DM(q), ca.DM(qd))
    b = robots.rigid_terms(ROBOT.links, ca.DM(q), ca.DM(qd), closed_form=False)
    c = robots.rigid_terms_np(ROBOT.links, q, qd)
    for x, y, z in zip(a, b, c, strict=True):
        np.testing.assert_allclose(np.array(x), np.array(y), atol=1e-12)
        np.testing.assert_allclose(np.array(x).reshape(z.shape), z, atol=1e-12)


def test_inertia_matrix_is_symmetric_positive_definite():
    for _ in range(5):
        q = RNG.uniform(-np.pi, np.pi, 2)
        D = np.array(robots.inertia_matrix(ROBOT.links, ca.DM(q)))
        np.testing.assert_allclose(D, D.T)
        assert np.all(np.linalg.eigvalsh(D) > 0)


def test_passivity_of_coriolis_terms():
    # skew symmetry of D_dot - 2 C: q_dot^T D_dot q_dot / 2 = q_dot^T C q_dot
    q, qd = RNG.uniform(-2, 2, 2), RNG.uniform(-2, 2, 2)
    qs = ca.SX.sym("q", 2)
    D = robots.inertia_matrix(ROBOT.links, qs)
    Ddot = ca.Function("Dd", [qs], [ca.jtimes(D, qs, ca.DM(qd))])(q)
    Cqd = np.array(robots.coriolis_vector(ROBOT.links, ca.DM(q), ca.DM(qd))).ravel()
    assert qd @ np.array(Ddot) @ qd / 2 == pytest.approx(qd @ Cqd, rel=1e-12)


def test_jacobian_is_derivative_of_forward_kinematics():
    qs = ca.SX.sym("q", 3)
    lengths = (0.7, 0.5, 0.3)
    J_auto = ca.Function("J", [qs], [ca.jacobian(robots.forward_kinematics(lengths, qs), qs)])
    J = ca.Function("J", [qs], [robots.jacobian(lengths, qs)])
    q = RNG.uniform(-2, 2, 3)
    np.testing.assert_allclose(np.array(J(q)), np.array(J_auto(q)), atol=1e-14)
    np.testing.assert_allclose(robots.jacobian_np(lengths, q), np.array(J(q)), atol=1e-14)


def test_kinematics_eq53_eq54_closed_forms():
    q = np.array([0.4, 1.1])
    X = robots.forward_kinematics_np((1.0, 1.0), q)
    np.testing.assert_allclose(X, [np.cos(0.4) + np.cos(1.5), np.sin(0.4) + np.sin(1.5)])
    J = robots.jacobian_np((1.0, 1.0), q)
    np.testing.assert_allclose(
        J,
        [[-np.sin(0.4) - np.sin(1.5), -np.sin(1.5)], [np.cos(0.4) + np.cos(1.5), np.cos(1.5)]],
    )


def test_inverse_kinematics_round_trip_and_elbow_branch():
    ang = np.linspace(0, 2 * np.pi, 50)
    X = np.stack([0.35 + 0.15 * np.cos(ang), 0.35 + 0.15 * np.sin(ang)], axis=1)
    for lengths in ((1.0, 1.0), (0.9, 0.9)):
        q = robots.inverse_kinematics_np(lengths, X)
        assert np.all((q[:, 1] > 0) & (q[:, 1] < np.pi))
        np.testing.assert_allclose(robots.forward_kinematics_np(lengths, q), X, atol=1e-13)
        qc = np.array(robots.inverse_kinematics(lengths, ca.DM(X[3])))
        np.testing.assert_allclose(qc.ravel(), q[3], atol=1e-14)
    # the 0.9x model reaches X / 0.9 with the true arm (notes: Simulation 1's 7 cm)
    q_hat = robots.inverse_kinematics_np((0.9, 0.9), X)
    np.testing.assert_allclose(robots.forward_kinematics_np((1.0, 1.0), q_hat), X / 0.9)


def test_inverse_kinematics_outside_workspace():
    with pytest.raises(ConfigError, match="outside the workspace"):
        robots.inverse_kinematics_np((1.0, 1.0), [2.5, 0.0])


def test_static_equilibrium_has_zero_derivative():
    f = robots.casadi_model(ROBOT)
    for q in ([0.3, 1.2], [-1.0, 2.5], [1.2, 0.4]):
        x = robots.equilibrium_state(ROBOT, q)
        u = np.array(ROBOT.motors.R) * x[8:]  # eq (8) at rest: u = R I
        xd = np.array(f(x, u, 0)).ravel()
        scale = np.abs(robots.state_derivative_np(ROBOT, x, np.zeros(2))).max()
        assert np.abs(xd).max() < 1e-12 * scale
        # eq (6): K (r theta - q) = g(q); eq (7): r K (r theta - q) = k_m I
        _, _, g = robots.rigid_terms_np(ROBOT.links, np.array(q), np.zeros(2))
        np.testing.assert_allclose(500 * (0.02 * x[4:6] - x[:2]), g, rtol=1e-12)
        np.testing.assert_allclose(0.26 * x[8:], 0.02 * g, rtol=1e-12)


def test_numpy_and_casadi_right_hand_sides_agree():
    f = robots.casadi_model(ROBOT)
    for _ in range(5):
        x = RNG.normal(size=10)
        u, phi = RNG.normal(size=2), RNG.normal(size=2)
        np.testing.assert_allclose(
            np.array(f(x, u, phi)).ravel(),
            robots.state_derivative_np(ROBOT, x, u, phi),
            rtol=1e-12,
            atol=1e-9,
        )


@pytest.mark.slow
def test_energy_is_conserved_without_losses():
    """B_m = 0, R = 0, no gravity, no input: eqs (6)-(8) conserve the stored energy (k_m = k_b)."""
    m = dataclasses.replace(ROBOT.motors, B_m=(0.0, 0.0), R=(0.0, 0.0))
    lossless = robots.RobotParams(dataclasses.replace(ROBOT.links, gravity=0.0), m)
    x = ca.SX.sym("x", 10)
    h = 1e-5
    f = lambda z: robots.state_derivative(lossless, z, ca.DM.zeros(2))  # noqa: E731
    k1 = f(x)
    k2 = f(x + h / 2 * k1)
    k3 = f(x + h / 2 * k2)
    k4 = f(x + h * k3)
    step = ca.Function("rk4", [x], [x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)])
    run = step.mapaccum("run", 1000).mapaccum("run2", 100)  # 1e5 steps: 1 s
    # links moving, joints deflected, motors spinning, currents flowing
    # [q, q_dot, theta, theta_dot, I]
    x0 = np.array([0.3, 1.0, 0.5, -0.8, 16.0, 52.0, 20.0, -35.0, 3.0, -2.0])
    energy = ca.Function("E", [x], [robots.energy(lossless, x)])
    xs = np.array(run(x0))
    e0 = float(energy(x0))
    e = np.array(energy.map(xs.shape[1])(xs)).ravel()
    assert e0 > 1.0 and np.ptp(xs[0]) > 0.05  # energy and real motion
    assert np.max(np.abs(e - e0)) / e0 < 1e-8
    # and with the losses back the energy decays
    lossy = robots.RobotParams(dataclasses.replace(ROBOT.links, gravity=0.0), ROBOT.motors)
    g = ca.Function("d", [x], [ca.jtimes(robots.energy(lossy, x), x,
                                         robots.state_derivative(lossy, x, ca.DM.zeros(2)))])
    assert float(g(x0)) < 0


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"mass": (1.0, 2.0, 3.0)}, DimensionError, "robot.links.length must have 3 values"),
        ({"mass": (1.0, -2.0)}, ConfigError, r"robot.links.mass\[1\] must be > 0"),
        ({"gravity": -9.81}, ConfigError, "gravity must be >= 0"),
        ({"length": (1.0, float("nan"))}, ConfigError, "must be finite"),
    ],
)
def test_link_parameter_errors(kwargs, error, match):
    base = dict(mass=(15.0, 6.0), length=(1.0, 1.0), com=(0.5, 0.5), inertia=(5.0, 2.0))
    base.update(kwargs)
    with pytest.raises(error, match=match):
        robots.LinkParams(**base)


def test_motor_and_robot_dimension_errors():
    with pytest.raises(DimensionError, match=r"robot.motors.R must have 2 values .* got 3"):
        dataclasses.replace(ROBOT.motors, R=(1.0, 1.0, 1.0))
    with pytest.raises(ConfigError, match="robot.motors.L"):
        dataclasses.replace(ROBOT.motors, L=(0.0, 1e-3))
    three = robots.LinkParams((1.0,) * 3, (1.0,) * 3, (0.5,) * 3, (1.0,) * 3)
    with pytest.raises(DimensionError, match="links describe 3 joints but motors describe 2"):
        robots.RobotParams(three, ROBOT.motors)
    with pytest.raises(DimensionError, match="x must have 10 entries"):
        robots.state_derivative(ROBOT, ca.SX.sym("x", 8), ca.SX.sym("u", 2))
    with pytest.raises(DimensionError, match=r"q must have shape \(2,\)"):
        robots.equilibrium_state(ROBOT, [0.1, 0.2, 0.3])


@pytest.mark.parametrize("n", [1, 3, 6])
def test_spd_solve_matches_numpy(n):
    """The LDL^T solve used for the inertia matrix of n != 2 joints."""
    rng = np.random.default_rng(n)
    M = rng.normal(size=(n, n))
    A = M @ M.T + n * np.eye(n)
    b = rng.normal(size=n)
    x = np.array(ca.evalf(robots._spd_solve(ca.DM(A), ca.DM(b)))).ravel()
    np.testing.assert_allclose(x, np.linalg.solve(A, b), rtol=1e-13, atol=1e-14)


@pytest.mark.parametrize("length", [1e200, 1e308, 1000.5])
def test_links_longer_than_a_kilometre_are_refused_before_the_kinematics_overflow(length):
    base = robots.two_link_params().links
    with pytest.raises(ConfigError, match=r"robot.links.length must be at most 1000 m per link"):
        dataclasses.replace(base, length=(1.0, length))
    assert dataclasses.replace(base, length=(1.0, 1000.0)).length == (1.0, 1000.0)
