"""Rigid-body dynamics of a fixed-base tree of revolute joints, symbolic in CasADi.

The rigid part of eq (6), ``D(q) q_ddot + C(q, q_dot) q_dot + g(q) = tau``, of an arm given
as a tree of :class:`Body` (one per actuated revolute joint, with every rigidly attached link
merged into it), by the recursive Newton-Euler algorithm in body coordinates:
``tau = rnea(q, q_dot, q_ddot)``; ``D = d tau / d q_ddot`` (exact, since tau is linear in
q_ddot), ``C q_dot = rnea(q, q_dot, 0)`` without gravity and ``g = rnea(q, 0, 0)``.  The tip
position is the forward kinematics of a point fixed in one body; its Jacobian is the exact
derivative.  Every function takes CasADi SX/MX/DM or NumPy vectors; the tree's numbers are
floats (structural: they enter the generated code as constants).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

__all__ = [
    "Body",
    "Chain",
    "rpy_matrix",
    "axis_rotation",
    "rnea",
    "rigid_terms",
    "tip_position",
    "tip_jacobian",
    "potential_energy",
]


def rpy_matrix(rpy) -> np.ndarray:
    """Rotation matrix of URDF roll-pitch-yaw angles: ``Rz(yaw) Ry(pitch) Rx(roll)``."""
    r, p, y = (float(v) for v in rpy)
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def axis_rotation(axis, angle, cs=None):
    """Rodrigues' rotation by ``angle`` about the unit ``axis`` (numbers), CasADi 3 x 3
    (``cs``: the angle's ``(cos, sin)`` when the caller has them)."""
    a = np.asarray(axis, dtype=float)
    skew = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    c, s = (ca.cos(angle), ca.sin(angle)) if cs is None else cs
    return ca.DM(np.eye(3)) * c + ca.DM(skew) * s + ca.DM(np.outer(a, a)) * (1 - c)


@dataclass(frozen=True)
class Body:
    """One moving body of the tree: the child of an actuated revolute joint.

    Parameters
    ----------
    parent : int
        Index of the parent body (-1 for the fixed base); parents come before children.
    rotation : tuple of 9 float
        Row-major rotation of the joint frame in the parent body's frame (the URDF origin,
        with any fixed joints in between composed into it).
    position : tuple of 3 float
        Position of the joint frame's origin in the parent body's frame [m].
    axis : tuple of 3 float
        Unit joint axis in the joint (= body) frame.
    mass : float
        Mass of the body and of every link rigidly attached to it [kg].
    com : tuple of 3 float
        Centre of mass in the body frame [m].
    inertia : tuple of 9 float
        Row-major inertia about the centre of mass, in the body frame [kg m^2].
    """

    parent: int
    rotation: tuple[float, ...]
    position: tuple[float, ...]
    axis: tuple[float, ...]
    mass: float
    com: tuple[float, ...]
    inertia: tuple[float, ...]

    @property
    def R(self) -> np.ndarray:  # noqa: N802 - the rotation matrix
        """The rotation matrix, (3, 3)."""
        return np.array(self.rotation, dtype=float).reshape(3, 3)

    @property
    def I(self) -> np.ndarray:  # noqa: N802, E743 - the inertia matrix
        """The inertia matrix about the centre of mass, (3, 3) [kg m^2]."""
        return np.array(self.inertia, dtype=float).reshape(3, 3)


@dataclass(frozen=True)
class Chain:
    """A fixed-base tree of revolute joints with a tip point (the model behind eq 6).

    Parameters
    ----------
    bodies : tuple of Body
        One per actuated joint, in joint order (parents first).
    tip_body : int
        Index of the body that carries the tip point (-1: the base).
    tip_rotation, tip_position : tuple of float
        Pose of the tip frame in that body's frame (row-major 3 x 3, and 3 values [m]).
    gravity : tuple of 3 float
        Gravitational acceleration in the base frame [m/s^2] (URDF: z up, (0, 0, -9.81)).
    """

    bodies: tuple[Body, ...]
    tip_body: int
    tip_rotation: tuple[float, ...]
    tip_position: tuple[float, ...]
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)

    @property
    def n(self) -> int:
        """Number of actuated joints."""
        return len(self.bodies)

    def fingerprint(self) -> str:
        """A short hash of every number of the tree (for cache keys of compiled code)."""
        return hashlib.sha256(repr(self).encode()).hexdigest()[:16]


def _cross(a, b):
    return ca.vertcat(
        a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]
    )


def _joint_rotations(chain: Chain, q, trig=None) -> list:
    """Rotation of each body frame in its parent's frame: ``R_joint Rot(axis, q_i)``
    (``trig``: the joint angles' ``(cos, sin)``, else computed from ``q``)."""
    return [ca.mtimes(ca.DM(b.R), axis_rotation(b.axis, None if trig else q[i],
                                                trig[i] if trig else None))
            for i, b in enumerate(chain.bodies)]


def rnea(chain: Chain, q, qd, qdd, *, gravity: bool = True, trig=None):
    """Joint torques ``tau = D(q) q_ddot + C(q, q_dot) q_dot + g(q)`` (eq 6), CasADi (n, 1).

    Recursive Newton-Euler in body coordinates; gravity enters as an upward acceleration of
    the base (``gravity=False`` leaves it out).
    """
    n = chain.n
    rots = _joint_rotations(chain, q, trig)
    g0 = -np.asarray(chain.gravity, dtype=float) if gravity else np.zeros(3)
    zero = ca.DM.zeros(3, 1)
    w: list[Any] = []  # angular velocity, angular and linear acceleration (body frames)
    wd: list[Any] = []
    a: list[Any] = []
    for i, b in enumerate(chain.bodies):
        RT = rots[i].T
        p = ca.DM(b.position)
        if b.parent < 0:
            wp, wdp, ap = zero, zero, ca.DM(g0)
        else:
            wp, wdp, ap = w[b.parent], wd[b.parent], a[b.parent]
        ax = ca.DM(b.axis)
        wi_p = ca.mtimes(RT, wp)
        w.append(wi_p + ax * qd[i])
        wd.append(ca.mtimes(RT, wdp) + ax * qdd[i] + _cross(wi_p, ax * qd[i]))
        a.append(ca.mtimes(RT, ap + _cross(wdp, p) + _cross(wp, _cross(wp, p))))
    f = [None] * n
    tau_n = [None] * n
    for i in reversed(range(n)):
        b = chain.bodies[i]
        c, inertia = ca.DM(b.com), ca.DM(b.I)
        acc_c = a[i] + _cross(wd[i], c) + _cross(w[i], _cross(w[i], c))
        force = b.mass * acc_c
        moment = ca.mtimes(inertia, wd[i]) + _cross(w[i], ca.mtimes(inertia, w[i]))
        fi = force
        ni = moment + _cross(c, force)
        for j in range(i + 1, n):
            if chain.bodies[j].parent == i:
                Rj = rots[j]
                fj = ca.mtimes(Rj, f[j])
                fi = fi + fj
                ni = ni + ca.mtimes(Rj, tau_n[j]) + _cross(ca.DM(chain.bodies[j].position), fj)
        f[i], tau_n[i] = fi, ni
    return ca.vertcat(*[ca.dot(ca.DM(b.axis), tau_n[i]) for i, b in enumerate(chain.bodies)])


def rigid_terms(chain: Chain, q, qd, trig=None):
    """``(D(q), C(q, q_dot) q_dot, g(q))`` of eq (6) as CasADi expressions of ``q, q_dot``
    (``trig``: the joint angles' ``(cos, sin)``, when the caller has them)."""
    n = chain.n
    cs, qds, qdds = ca.SX.sym("cs", 2 * n), ca.SX.sym("qd", n), ca.SX.sym("qdd", n)
    tr = [(cs[2 * i], cs[2 * i + 1]) for i in range(n)]
    tau = rnea(chain, None, ca.DM.zeros(n), qdds, gravity=False, trig=tr)
    D = ca.jacobian(tau, qdds)
    Cqd = rnea(chain, None, qds, ca.DM.zeros(n), gravity=False, trig=tr)
    g = rnea(chain, None, ca.DM.zeros(n), ca.DM.zeros(n), trig=tr)
    f = ca.Function("rigid_terms", [cs, qds], [D, Cqd, g])
    if trig is None:
        trig = [(ca.cos(q[i]), ca.sin(q[i])) for i in range(n)]
    return f(ca.vertcat(*[v for pair in trig for v in pair]), qd)


def _poses(chain: Chain, q) -> list:
    """World rotation and position of every body frame, CasADi."""
    rots = _joint_rotations(chain, q)
    out: list[Any] = []
    for i, b in enumerate(chain.bodies):
        if b.parent < 0:
            Rp, pp = ca.DM.eye(3), ca.DM.zeros(3, 1)
        else:
            Rp, pp = out[b.parent]
        out.append((ca.mtimes(Rp, rots[i]), pp + ca.mtimes(Rp, ca.DM(b.position))))
    return out


def tip_position(chain: Chain, q):
    """Tip position X = h(q) in the base frame (eq 53 for the URDF arm), CasADi (3, 1)."""
    tp = ca.DM(chain.tip_position)
    if chain.tip_body < 0:
        return tp
    R, p = _poses(chain, q)[chain.tip_body]
    return p + ca.mtimes(R, tp)


def tip_jacobian(chain: Chain, q):
    """Jacobian J(q) = dh/dq of the tip position (eq 54 for the URDF arm), CasADi (3, n)."""
    qs = ca.SX.sym("q", chain.n)
    f = ca.Function("J", [qs], [ca.jacobian(tip_position(chain, qs), qs)])
    return f(q)


def potential_energy(chain: Chain, q):
    """Gravitational potential energy ``-sum m_i g . c_i(q)`` [J], CasADi scalar."""
    g = ca.DM(chain.gravity)
    total = 0
    for (R, p), b in zip(_poses(chain, q), chain.bodies, strict=True):
        total = total - b.mass * ca.dot(g, p + ca.mtimes(R, ca.DM(b.com)))
    return total


def kinetic_energy(chain: Chain, q, qd):
    """Kinetic energy ``q_dot^T D(q) q_dot / 2`` [J], CasADi scalar."""
    D = rigid_terms(chain, q, ca.DM.zeros(chain.n))[0]
    return 0.5 * ca.dot(qd, ca.mtimes(D, qd))
