"""Joint rates from task rates for any arm: damped least squares with a null-space posture term.

The task-space law (50) needs ``J_hat^-1``; for an arm whose Jacobian J (m x n) is not square
(more joints than task coordinates) or passes near a singularity the joint rate is the damped
least-squares (DLS) solution plus a posture term in the null space of J::

    q_dot = J^T (J J^T + lambda^2 I)^-1 w + (I - J^# J) k_0 (q_0 - q),   J^# = J^T (J J^T)^-1

With ``lambda = 0`` and a square, regular J the first term is ``J^-1 w`` and the second is
zero.  The same resolution integrates the closed-loop inverse kinematics (CLIK) that gives the
joint-space law (21) its q_d for a URDF arm: ``q_d_dot = J^#(q_d) (X_d_dot + k_ik (X_d -
h(q_d)))`` plus the posture term.  NumPy :func:`solve_ik` finds q_d(0) (and checks that a
whole path is reachable) by Levenberg-Marquardt steps from a start configuration.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..errors import ConfigError

__all__ = ["dls_rate", "null_projector", "resolved_rate", "solve_ik"]


def _inverse_small(A):
    """Inverse of a 1 x 1, 2 x 2 or 3 x 3 CasADi matrix by its adjugate (short SX)."""
    m = A.shape[0]
    if m == 1:
        return 1 / A
    if m == 2:
        det = A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0]
        return ca.vertcat(ca.horzcat(A[1, 1], -A[0, 1]), ca.horzcat(-A[1, 0], A[0, 0])) / det
    if m == 3:
        cof = [[A[(i + 1) % 3, (j + 1) % 3] * A[(i + 2) % 3, (j + 2) % 3]
                - A[(i + 1) % 3, (j + 2) % 3] * A[(i + 2) % 3, (j + 1) % 3]
                for j in range(3)] for i in range(3)]
        det = A[0, 0] * cof[0][0] + A[0, 1] * cof[0][1] + A[0, 2] * cof[0][2]
        return ca.vertcat(*[ca.horzcat(*[cof[j][i] for j in range(3)]) for i in range(3)]) / det
    return ca.inv(A)


def dls_rate(J, w, damping=0.0):
    """``J^T (J J^T + lambda^2 I)^-1 w`` (CasADi); ``J^-1 w`` for a square J when lambda = 0."""
    m, n = J.shape
    if m == n:
        if isinstance(damping, int | float) and damping == 0:
            return ca.mtimes(_inverse_small(J), w) if n <= 3 else ca.solve(J, w)
    A = ca.mtimes(J, J.T) + damping**2 * ca.DM.eye(m)
    return ca.mtimes(J.T, ca.mtimes(_inverse_small(A), w))


def null_projector(J):
    """``I - J^# J`` with ``J^# = J^T (J J^T)^-1`` (CasADi n x n); zero for a square J."""
    m, n = J.shape
    if m == n:
        return ca.DM.zeros(n, n)
    pinv = ca.mtimes(J.T, _inverse_small(ca.mtimes(J, J.T)))
    return ca.DM.eye(n) - ca.mtimes(pinv, J)


def resolved_rate(J, w, q, posture, k_posture=0.0, damping=0.0):
    """Joint rate of a task rate ``w``: DLS plus ``(I - J^# J) k_0 (q_0 - q)`` (module doc)."""
    rate = dls_rate(J, w, damping)
    if J.shape[0] == J.shape[1]:
        return rate
    return rate + ca.mtimes(null_projector(J), k_posture * (posture - q))


def solve_ik(fk, jac, X, q0, *, times=None, tol=1e-9, iters=100, damping=1e-6, fk_jac=None):
    """Joint angles reaching the task points ``X`` (N, m), each started from the previous one.

    Parameters
    ----------
    fk, jac : callable
        NumPy forward kinematics ``q -> X`` (m,) and Jacobian ``q -> J`` (m, n).
    X : array (N, m)
        Points [m] (a path: the solution of one point, moved by the first-order change
        ``J^+ (X_k - X_{k-1})``, starts the next).
    q0 : array (n,)
        Start configuration of the first point (also the posture the iteration keeps).
    times : array (N,), optional
        Times of the points, named in the error.
    tol : float
        Largest accepted distance to a point [m].
    fk_jac : callable, optional
        ``q -> (X, J)`` in one evaluation (fewer calls than ``fk`` and ``jac``).

    Raises
    ------
    ConfigError
        The first point the iteration cannot reach within ``tol`` (its time, the point and the
        distance left): outside the reachable workspace.
    """
    if fk_jac is None:
        def fk_jac(q):
            return fk(q), jac(q)

    X = np.atleast_2d(np.asarray(X, dtype=float))
    q = np.asarray(q0, dtype=float).copy()
    out = np.empty((X.shape[0], q.size))
    x_q, J = fk_jac(q)
    for k, target in enumerate(X):
        if k:  # predictor: the previous solution moved along the path's first-order change
            trial = q + _dls(J, target - X[k - 1], damping)
            x_t, J_t = fk_jac(trial)
            if np.linalg.norm(target - x_t) < np.linalg.norm(target - x_q):
                q, x_q, J = trial, x_t, J_t
        lam = 1e-3
        err = target - x_q
        for _ in range(iters):
            if np.linalg.norm(err) <= tol:
                break
            trial = q + _dls(J, err, lam**2 + damping)
            x_t, J_t = fk_jac(trial)
            terr = target - x_t
            if np.linalg.norm(terr) < np.linalg.norm(err):
                q, x_q, J, err, lam = trial, x_t, J_t, terr, max(lam / 3, 1e-9)
            else:
                lam *= 4
        if np.linalg.norm(err) > tol:
            when = f"t = {times[k]:g} s" if times is not None else f"point {k}"
            raise ConfigError(
                f"trajectory leaves the reachable workspace at {when}: X_d = "
                f"{np.round(target, 6).tolist()} m is {np.linalg.norm(err):.3g} m from the "
                "nearest point the arm reaches (rule: every point of the path reachable)"
            )
        out[k] = q
    return out


def _dls(J, e, mu):
    """``J^T (J J^T + mu I)^-1 e``: the damped least-squares step."""
    return J.T @ np.linalg.solve(J @ J.T + mu * np.eye(J.shape[0]), e)
