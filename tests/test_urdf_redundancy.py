"""Damped least squares, the null-space posture term and the path IK of fracctl.redundancy."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from fracctl.errors import ConfigError
from fracctl.fjedr import _model as robots
from fracctl.fjedr import _redundancy as redundancy

RNG = np.random.default_rng(2)


@pytest.mark.parametrize("m", [1, 2, 3, 4])
def test_square_dls_is_the_inverse(m):
    J = RNG.normal(size=(m, m)) + 3 * np.eye(m)
    w = RNG.normal(size=m)
    got = np.array(redundancy.dls_rate(ca.DM(J), ca.DM(w))).ravel()
    np.testing.assert_allclose(got, np.linalg.solve(J, w), rtol=1e-12)


def test_damped_least_squares_closed_form():
    J, w, lam = RNG.normal(size=(3, 6)), RNG.normal(size=3), 0.3
    got = np.array(redundancy.dls_rate(ca.DM(J), ca.DM(w), lam)).ravel()
    # the minimiser of |J x - w|^2 + lam^2 |x|^2, from the normal equations in joint space
    ref = np.linalg.solve(J.T @ J + lam**2 * np.eye(6), J.T @ w)
    np.testing.assert_allclose(got, ref, rtol=1e-10)


def test_posture_term_lies_in_the_null_space():
    J, w = RNG.normal(size=(2, 5)), RNG.normal(size=2)
    q, q0 = RNG.normal(size=5), RNG.normal(size=5)
    rate = np.array(redundancy.resolved_rate(ca.DM(J), ca.DM(w), ca.DM(q), ca.DM(q0), 4.0))
    np.testing.assert_allclose(J @ rate.ravel(), w, rtol=1e-10)  # the task rate is met exactly
    extra = rate.ravel() - np.linalg.pinv(J) @ w
    np.testing.assert_allclose(extra, 4.0 * (np.eye(5) - np.linalg.pinv(J) @ J) @ (q0 - q),
                               rtol=1e-10, atol=1e-12)


def _ur5_3():
    arm = robots.from_urdf("fracctl:ur5", joints=["shoulder_pan_joint", "shoulder_lift_joint",
                                                  "elbow_joint"], tip="tool0")
    q = ca.SX.sym("q", 3)
    fk = ca.Function("fk", [q], [arm.tip_position(q)])
    jac = ca.Function("J", [q], [arm.jacobian(q)])
    return (lambda x: np.array(fk(x)).ravel()), (lambda x: np.array(jac(x)))


def test_path_ik_reaches_every_point():
    fk, jac = _ur5_3()
    a = np.linspace(0, 2 * np.pi, 40)
    X = np.stack([0.45 + 0.1 * np.cos(a), 0.15 + 0.1 * np.sin(a), 0.2 + 0 * a], axis=1)
    q = redundancy.solve_ik(fk, jac, X, np.array([0.3, -1.2, 1.8]))
    np.testing.assert_allclose(np.array([fk(v) for v in q]), X, atol=1e-9)


def test_path_ik_names_the_first_unreachable_time():
    fk, jac = _ur5_3()
    t = np.linspace(0, 1, 11)
    X = np.stack([0.4 + 0.1 * t, 0.15 + 0 * t, 0.2 + 0 * t], axis=1)
    X[7:, 0] = 1.5  # beyond the arm's reach (about 0.95 m) from t = 0.7 s on
    with pytest.raises(ConfigError, match=r"leaves the reachable workspace at t = 0.7 s"):
        redundancy.solve_ik(fk, jac, X, np.array([0.3, -1.2, 1.8]), times=t)


def test_path_ik_with_one_evaluation_per_iterate_agrees():
    """``fk_jac`` (X and J in one zero-copy evaluation, as the simulator uses it) reaches the
    same points, and the first point, solved from the start configuration, is the same."""
    arm = robots.from_urdf("fracctl:ur5", joints=["shoulder_pan_joint", "shoulder_lift_joint",
                                                  "elbow_joint"], tip="tool0")
    num = arm.numeric()
    a = np.linspace(0, 2 * np.pi, 200)
    X = np.stack([0.45 + 0.1 * np.cos(a), 0.15 + 0.1 * np.sin(a), 0.2 + 0 * a], axis=1)
    q0 = np.array(arm.home, dtype=float)
    plain = redundancy.solve_ik(num.fk, num.jacobian, X, q0)
    fast = redundancy.solve_ik(num.fk, num.jacobian, X, q0, fk_jac=num.fk_jacobian)
    np.testing.assert_array_equal(fast[0], plain[0])
    np.testing.assert_allclose(np.array([num.fk(v) for v in fast]), X, atol=1e-9)
    np.testing.assert_allclose(fast, plain, atol=1e-7)
    Xj, J = num.fk_jacobian(fast[5])
    np.testing.assert_array_equal(Xj, num.fk(fast[5]))
    np.testing.assert_array_equal(J, num.jacobian(fast[5]))
