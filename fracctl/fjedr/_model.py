"""The n-link flexible-joint electrically driven robot (FJEDR), eqs (6)-(10) of the paper.

State (eq. 9): ``x = [q, q_dot, theta, theta_dot, I]`` (five blocks of n); the rigid terms
D(q), C(q, q_dot), g(q) (eq 52) in closed form for two links, by a generic Lagrangian otherwise,
or from a URDF; CasADi and NumPy versions of every function.

Details: ``docs/reference-scenario.md``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, fields
from typing import Any

import casadi as ca
import numpy as np

from .._support.validate import positive, real
from ..errors import ConfigError, DimensionError
from ._urdf import URDFArm, from_urdf

__all__ = [
    "LinkParams",
    "MotorParams",
    "RobotParams",
    "two_link_params",
    "inertia_matrix",
    "coriolis_vector",
    "rigid_terms",
    "forward_kinematics",
    "jacobian",
    "inverse_kinematics",
    "state_derivative",
    "energy",
    "equilibrium_state",
    "state_derivative_np",
    "rigid_terms_np",
    "forward_kinematics_np",
    "jacobian_np",
    "inverse_kinematics_np",
    "casadi_model",
    "URDFArm",
    "from_urdf",
    "planar_links",
]

GRAVITY = 9.81
#: Longest link accepted [m]: far beyond any arm, far below where squares overflow a float.
MAX_LINK_LENGTH = 1e3


def _tuple(name: str, values: object, n: int | None = None, *, pos: bool = True) -> tuple:
    if isinstance(values, int | float) and not isinstance(values, bool):
        values = (values,) * (n if n is not None else 1)
    try:
        seq: tuple[Any, ...] = tuple(values)  # type: ignore[arg-type]  # TypeError caught
    except TypeError as exc:
        raise ConfigError(f"{name} must be a sequence of real numbers; got {values!r}") from exc
    check = positive if pos else real
    out = tuple(check(f"{name}[{i}]", v) for i, v in enumerate(seq))
    if n is not None and len(out) != n:
        raise DimensionError(
            f"{name} must have {n} values (one per joint); got {len(out)}: {list(out)}"
        )
    if not out:
        raise DimensionError(f"{name} must have at least one value; got none")
    return out


@dataclass(frozen=True)
class LinkParams:
    """Rigid-arm parameters of a planar serial arm (eq. 52).

    Parameters
    ----------
    mass : tuple of float
        Link masses m_i [kg].
    length : tuple of float
        Link lengths l_i [m].
    com : tuple of float
        Distance from joint i to the centre of mass of link i, l_ci [m].
    inertia : tuple of float
        Moment of inertia of link i about its centre of mass, I_i [kg m^2].
    gravity : float
        Gravitational acceleration [m/s^2], acting along -y (0 removes gravity).
    """

    mass: tuple[float, ...]
    length: tuple[float, ...]
    com: tuple[float, ...]
    inertia: tuple[float, ...]
    gravity: float = GRAVITY

    def __post_init__(self) -> None:
        n = len(_tuple("robot.links.mass", self.mass))
        object.__setattr__(self, "mass", _tuple("robot.links.mass", self.mass, n))
        length = _tuple("robot.links.length", self.length, n)
        if max(length) > MAX_LINK_LENGTH:
            raise ConfigError(f"robot.links.length must be at most {MAX_LINK_LENGTH:g} m per link "
                              f"(the arm's kinematics square them); got {max(length):g}")
        object.__setattr__(self, "length", length)
        object.__setattr__(self, "com", _tuple("robot.links.com", self.com, n, pos=False))
        inertia = _tuple("robot.links.inertia", self.inertia, n, pos=False)
        object.__setattr__(self, "inertia", inertia)
        g = real("robot.links.gravity", self.gravity)
        if g < 0:
            raise ConfigError(f"robot.links.gravity must be >= 0; got {g!r}")
        object.__setattr__(self, "gravity", g)

    @property
    def n(self) -> int:
        """Number of links."""
        return len(self.mass)


@dataclass(frozen=True)
class MotorParams:
    """Actuator and joint parameters, diagonal matrices given by their diagonals (eqs 6-8).

    Parameters
    ----------
    K : tuple of float
        Joint stiffness [N m/rad].
    r : tuple of float
        Gear (transmission) ratio, link angle per motor angle [-] (theta is about q/r).
    J_m : tuple of float
        Rotor inertia [kg m^2].
    B_m : tuple of float
        Rotor damping [N m s/rad] (0 allowed).
    k_m : tuple of float
        Torque constant [N m/A].
    L : tuple of float
        Armature inductance [H].
    R : tuple of float
        Armature resistance [Ohm] (0 allowed).
    k_b : tuple of float
        Back-emf constant [V s/rad].
    """

    K: tuple[float, ...]
    r: tuple[float, ...]
    J_m: tuple[float, ...]
    B_m: tuple[float, ...]
    k_m: tuple[float, ...]
    L: tuple[float, ...]
    R: tuple[float, ...]
    k_b: tuple[float, ...]

    def __post_init__(self) -> None:
        n = len(_tuple("robot.motors.K", self.K))
        for f in fields(self):
            nonneg = f.name in ("B_m", "R")
            vals = _tuple(f"robot.motors.{f.name}", getattr(self, f.name), n, pos=not nonneg)
            if nonneg and any(v < 0 for v in vals):
                raise ConfigError(f"robot.motors.{f.name} must be >= 0; got {list(vals)}")
            object.__setattr__(self, f.name, vals)

    @property
    def n(self) -> int:
        """Number of joints."""
        return len(self.K)


@dataclass(frozen=True)
class RobotParams:
    """The FJEDR: rigid arm plus flexible joints and DC motors.

    Parameters
    ----------
    links : LinkParams or URDFArm
        A planar arm (eq 52) or the rigid arm of a URDF (:func:`from_urdf`).
    motors : MotorParams
        Must describe the same number of joints as ``links``.
    """

    links: LinkParams
    motors: MotorParams

    def __post_init__(self) -> None:
        if self.links.n != self.motors.n:
            raise DimensionError(
                f"robot: links describe {self.links.n} joints but motors describe "
                f"{self.motors.n}; expected equal"
            )

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.links.n


def two_link_params() -> RobotParams:
    """The paper's two-link robot (section 7): true plant parameters.

    l1 = l2 = 1 m, lc1 = lc2 = 0.5 m, m1 = 15 kg, m2 = 6 kg, I1 = 5, I2 = 2 kg m^2,
    R = 1.6 Ohm, k_m = k_b = 0.26, L = 1e-3 H, J_m = 2e-4 kg m^2, B_m = 1e-3 N m s/rad,
    K = 500 N m/rad, r = 0.02.
    """
    return RobotParams(
        links=LinkParams(
            mass=(15.0, 6.0), length=(1.0, 1.0), com=(0.5, 0.5), inertia=(5.0, 2.0)
        ),
        motors=MotorParams(
            K=(500.0, 500.0),
            r=(0.02, 0.02),
            J_m=(2e-4, 2e-4),
            B_m=(1e-3, 1e-3),
            k_m=(0.26, 0.26),
            L=(1e-3, 1e-3),
            R=(1.6, 1.6),
            k_b=(0.26, 0.26),
        ),
    )


# ---------------------------------------------------------------------------------------------
# CasADi (backend-agnostic) model.  ``links``/``motors`` may be the dataclasses above or any
# object with the same attribute names whose entries are indexable (floats or SX scalars).
# ---------------------------------------------------------------------------------------------


def _n(q) -> int:
    return int(q.shape[0]) if hasattr(q, "shape") else len(q)


def _check_len(name: str, v, n: int) -> None:
    m = _n(v)
    if m != n:
        raise DimensionError(f"{name} must have {n} entries (one per joint); got {m}")


def _two_link(links, q, qd, trig=None):
    """Closed forms of eq (52) as CasADi expressions (``trig``: see :func:`rigid_terms`)."""
    m1, m2 = links.mass[0], links.mass[1]
    l1 = links.length[0]
    lc1, lc2 = links.com[0], links.com[1]
    i1, i2 = links.inertia[0], links.inertia[1]
    g0 = links.gravity
    (c1, _), (c12, _) = _cumulative_angles(q, 2, trig)
    c2, s2 = (ca.cos(q[1]), ca.sin(q[1])) if trig is None else trig[1]
    d11 = m2 * (l1**2 + lc2**2 + 2 * l1 * lc2 * c2) + m1 * lc1**2 + i1 + i2
    d12 = m2 * lc2**2 + m2 * l1 * lc2 * c2 + i2
    d22 = m2 * lc2**2 + i2
    D = ca.vertcat(ca.horzcat(d11, d12), ca.horzcat(d12, d22))
    hh = m2 * l1 * lc2 * s2
    Cqd = ca.vertcat(-2 * hh * (qd[0] * qd[1] + 0.5 * qd[1] ** 2), hh * qd[0] ** 2)
    g = ca.vertcat((m1 * lc1 + m2 * l1) * g0 * c1 + m2 * lc2 * g0 * c12, m2 * lc2 * g0 * c12)
    return D, Cqd, g


def _lagrangian_terms(links, q, qd):
    """Generic planar serial arm: D, C q_dot, g from the Lagrangian (any n, CasADi SX)."""
    n = _n(q)
    qs = ca.SX.sym("q", n)
    qds = ca.SX.sym("qd", n)
    lengths = [links.length[i] for i in range(n)]
    x = 0
    y = 0
    phi = 0
    kinetic = 0
    potential = 0
    for i in range(n):
        phi = phi + qs[i]
        xc = x + links.com[i] * ca.cos(phi)
        yc = y + links.com[i] * ca.sin(phi)
        vx = ca.jtimes(xc, qs, qds)
        vy = ca.jtimes(yc, qs, qds)
        w = ca.sum1(qds[: i + 1])
        kinetic = kinetic + 0.5 * links.mass[i] * (vx**2 + vy**2) + 0.5 * links.inertia[i] * w**2
        potential = potential + links.mass[i] * links.gravity * yc
        x = x + lengths[i] * ca.cos(phi)
        y = y + lengths[i] * ca.sin(phi)
    D = ca.hessian(kinetic, qds)[0]
    Dqd = ca.mtimes(D, qds)
    Cqd = ca.mtimes(ca.jacobian(Dqd, qs), qds) - ca.gradient(kinetic, qs)
    g = ca.gradient(potential, qs)
    f = ca.Function("lagrange", [qs, qds], [D, Cqd, g])
    return f(q, qd)


def rigid_terms(links, q, qd, *, closed_form: bool = True, trig=None):
    """Return ``(D(q), C(q, q_dot) q_dot, g(q))`` of eq (6) as CasADi expressions.

    Parameters
    ----------
    links : LinkParams or an object with the same attributes (entries may be CasADi symbols)
    q, qd : casadi SX/MX/DM (n, 1)
        Link angles [rad] and velocities [rad/s].
    closed_form : bool
        For n = 2 use the closed forms of eq (52) (default); otherwise (or for n != 2) the
        generic Lagrangian of a planar serial arm.
    trig : sequence of (cos q_i, sin q_i), optional
        The joint angles' cosines and sines, when the caller has them (the closed forms and a
        URDF arm use them instead of computing their own); ignored by the generic Lagrangian.
    """
    n = links.n if isinstance(links, URDFArm) else len(links.mass)
    _check_len("q", q, n)
    _check_len("q_dot", qd, n)
    if isinstance(links, URDFArm):
        return links.rigid_terms(q, qd, trig)
    if closed_form and n == 2:
        return _two_link(links, q, qd, trig)
    return _lagrangian_terms(links, q, qd)


def inertia_matrix(links, q):
    """Manipulator inertia matrix D(q) (eq 52 for n = 2), CasADi."""
    return rigid_terms(links, q, q * 0)[0]


def coriolis_vector(links, q, qd):
    """C(q, q_dot) q_dot of eq (52), CasADi."""
    return rigid_terms(links, q, qd)[1]


def _cumulative_angles(q, n: int, trig=None) -> list[tuple]:
    """``(cos, sin)`` of the absolute link angles q_1 + ... + q_i by the angle-addition
    formulas from ``cos q_i, sin q_i`` (given as ``trig``, or computed): one sin/cos pair per
    joint, shared by the kinematics and the dynamics of a step (the compiled loop's costliest
    calls)."""
    out = []
    c_acc = s_acc = None
    for i in range(n):
        ci, si = (ca.cos(q[i]), ca.sin(q[i])) if trig is None else trig[i]
        if c_acc is None:
            c_acc, s_acc = ci, si
        else:
            c_acc, s_acc = c_acc * ci - s_acc * si, s_acc * ci + c_acc * si
        out.append((c_acc, s_acc))
    return out


def forward_kinematics(lengths: Sequence, q):
    """End-effector position X = h(q) of eq (53), generalised to n links (CasADi)."""
    n = len(lengths)
    _check_len("q", q, n)
    x = 0
    y = 0
    for i, (c, s) in enumerate(_cumulative_angles(q, n)):
        x = x + lengths[i] * c
        y = y + lengths[i] * s
    return ca.vertcat(x, y)


def jacobian(lengths: Sequence, q):
    """Jacobian J(q) = dh/dq of eq (54), generalised to n links (CasADi, 2 x n)."""
    n = len(lengths)
    _check_len("q", q, n)
    cols = []
    angles = _cumulative_angles(q, n)
    for i in range(n):
        sx = 0
        sy = 0
        for j in range(i, n):
            sx = sx - lengths[j] * angles[j][1]
            sy = sy + lengths[j] * angles[j][0]
        cols.append(ca.vertcat(sx, sy))
    return ca.horzcat(*cols)


def inverse_kinematics(lengths: Sequence, X):
    """Two-link inverse kinematics with the elbow branch q2 in (0, pi) (CasADi).

    The paper is silent on the branch; q2 in (0, pi) is the documented default (notes sec. 3).
    Points outside the workspace give NaN (acos of a value beyond 1); callers validate the
    trajectory against the workspace first (:func:`inverse_kinematics_np`).
    """
    if len(lengths) != 2:
        raise DimensionError(f"inverse kinematics needs 2 links; got {len(lengths)}")
    l1, l2 = lengths[0], lengths[1]
    c2 = (X[0] ** 2 + X[1] ** 2 - l1**2 - l2**2) / (2 * l1 * l2)
    q2 = ca.acos(c2)
    s2 = ca.sqrt(1 - c2 * c2)  # sin(acos c2) on the branch q2 in (0, pi)
    q1 = ca.atan2(X[1], X[0]) - ca.atan2(l2 * s2, l1 + l2 * c2)
    return ca.vertcat(q1, q2)


def state_derivative(robot, x, u, phi=None, *, closed_form: bool = True, trig=None):
    """Right-hand side of eq (9)-(10): ``x_dot = f(x) + B u - B phi``.

    Parameters
    ----------
    robot : RobotParams or an object with ``links`` and ``motors`` (entries may be symbols)
    x : casadi (5n, 1)
        ``[q, q_dot, theta, theta_dot, I]``.
    u : casadi (n, 1)
        Armature voltages [V].
    phi : casadi (n, 1), optional
        Voltage disturbance of eq (8) [V]; zero when omitted.
    trig : sequence of (cos q_i, sin q_i), optional
        Passed to :func:`rigid_terms`.
    """
    links, mot = robot.links, robot.motors
    n = robot.links.n if isinstance(links, URDFArm) else len(links.mass)
    _check_len("x", x, 5 * n)
    _check_len("u", u, n)
    q, qd, th, thd, cur = (x[i * n : (i + 1) * n] for i in range(5))
    D, Cqd, g = rigid_terms(links, q, qd, closed_form=closed_form, trig=trig)
    K = ca.vertcat(*[mot.K[i] for i in range(n)])
    r = ca.vertcat(*[mot.r[i] for i in range(n)])
    spring = K * (r * th - q)
    rhs = -Cqd - g + spring
    if n == 2:
        inv_det = reciprocal(D[0, 0] * D[1, 1] - D[0, 1] * D[1, 0])  # one division, not two
        qdd = ca.vertcat(
            (D[1, 1] * rhs[0] - D[0, 1] * rhs[1]) * inv_det,
            (D[0, 0] * rhs[1] - D[1, 0] * rhs[0]) * inv_det,
        )
    else:
        qdd = _spd_solve(D, rhs)
    vec = lambda name: ca.vertcat(*[getattr(mot, name)[i] for i in range(n)])  # noqa: E731
    thdd = (-vec("B_m") * thd - r * spring + vec("k_m") * cur) * reciprocal(vec("J_m"))
    dist = 0 if phi is None else phi
    curd = (u - dist - vec("R") * cur - vec("k_b") * thd) * reciprocal(vec("L"))
    return ca.vertcat(qd, qdd, thd, thdd, curd)


def _spd_solve(A, b):
    """``A^-1 b`` for a symmetric positive definite A (an inertia matrix), by ``A = L diag(d)
    L^T``: n reciprocals and about n^3 / 3 products as SX, where CasADi's general solve
    builds a QR with many more divisions."""
    n = A.shape[0]
    L: list[list[Any]] = [[None] * n for _ in range(n)]
    d: list[Any] = [None] * n
    inv_d: list[Any] = [None] * n
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s = s - L[j][k] * L[j][k] * d[k]
        d[j], inv_d[j] = s, reciprocal(s)
        for i in range(j + 1, n):
            s = A[i, j]
            for k in range(j):
                s = s - L[i][k] * L[j][k] * d[k]
            L[i][j] = s * inv_d[j]
    y: list[Any] = []
    for i in range(n):  # L y = b
        s = b[i]
        for k in range(i):
            s = s - L[i][k] * y[k]
        y.append(s)
    x: list[Any] = [None] * n
    for i in reversed(range(n)):  # L^T x = y / d
        s = y[i] * inv_d[i]
        for k in range(i + 1, n):
            s = s - L[k][i] * x[k]
        x[i] = s
    return ca.vertcat(*x)


def reciprocal(x):
    """``1 / x`` as a value of its own (CasADi): products with it stay multiplications.

    CasADi's simplifier turns ``a * (1 / x)`` back into ``a / x``; ``0.5 * (2 / x)`` is the same
    number (scaling by powers of two is exact) and stays one division shared by every product.
    """
    return 0.5 * (2 / x)


def energy(robot, x):
    """Stored energy: link kinetic + gravity + spring + rotor kinetic + magnetic [J] (CasADi).

    With B_m = 0, R = 0, no input and k_m = k_b (SI units: the torque constant in N m/A equals
    the back-emf constant in V s/rad) this is conserved by eqs (6)-(8).
    """
    links, mot = robot.links, robot.motors
    n = robot.n
    q, qd, th, thd, cur = (x[i * n : (i + 1) * n] for i in range(5))
    D, _, _ = rigid_terms(links, q, qd)
    kin = 0.5 * ca.dot(qd, ca.mtimes(D, qd))
    if isinstance(links, URDFArm):
        pot = links.potential_energy(q)
    else:
        pot = 0
        phi = 0
        y = 0
        for i in range(n):
            phi = phi + q[i]
            pot = pot + links.mass[i] * links.gravity * (y + links.com[i] * ca.sin(phi))
            y = y + links.length[i] * ca.sin(phi)
    el = 0
    for i in range(n):
        dz = mot.r[i] * th[i] - q[i]
        el = el + 0.5 * mot.K[i] * dz**2 + 0.5 * mot.J_m[i] * thd[i] ** 2
        el = el + 0.5 * mot.L[i] * cur[i] ** 2
    return kin + pot + el


def equilibrium_state(robot: RobotParams, q, q_dot=None) -> np.ndarray:
    """State at (or, with a velocity, near) static equilibrium at link angles ``q``.

    From eq (6) with q-ddot = 0 and q-dot = 0: K (r theta - q) = g(q), so
    ``theta = (q + K^-1 g(q)) / r``; the motor moves with ``theta_dot = q_dot / r``; eq (7) with
    theta-ddot = 0 gives ``I = (B_m theta_dot + r K (r theta - q)) / k_m
    = (B_m theta_dot + r g(q)) / k_m`` (docs/paper-notes.md §3).  With q_dot = 0 this is an exact
    equilibrium with u = R I (eq 8).
    """
    n = robot.n
    q = np.asarray(q, dtype=float).reshape(-1)
    if q.shape != (n,):
        raise DimensionError(f"q must have shape ({n},); got {q.shape}")
    qd = np.zeros(n) if q_dot is None else np.asarray(q_dot, dtype=float).reshape(-1)
    if qd.shape != (n,):
        raise DimensionError(f"q_dot must have shape ({n},); got {qd.shape}")
    if isinstance(robot.links, URDFArm):
        g = robot.links.numeric().rigid_terms(q, np.zeros(n))[2]
    else:
        _, _, g = rigid_terms_np(robot.links, q, np.zeros(n))
    m = robot.motors
    K, r = np.array(m.K), np.array(m.r)
    th = (q + g / K) / r
    thd = qd / r
    cur = (np.array(m.B_m) * thd + r * g) / np.array(m.k_m)
    return np.concatenate([q, qd, th, thd, cur])


def casadi_model(robot: RobotParams, *, closed_form: bool = True) -> ca.Function:
    """``f(x, u, phi) -> x_dot`` of eq (9) as a CasADi Function with numeric parameters."""
    n = robot.n
    x = ca.SX.sym("x", 5 * n)
    u = ca.SX.sym("u", n)
    phi = ca.SX.sym("phi", n)
    xd = state_derivative(robot, x, u, phi, closed_form=closed_form)
    return ca.Function("fjedr", [x, u, phi], [xd], ["x", "u", "phi"], ["x_dot"])


# ---------------------------------------------------------------------------------------------
# Plain NumPy versions (two-link closed forms; independent code for the reference simulator)
# ---------------------------------------------------------------------------------------------


def rigid_terms_np(links: LinkParams, q: np.ndarray, qd: np.ndarray):
    """NumPy ``(D, C q_dot, g)`` of eq (52); two links only."""
    if links.n != 2:
        raise DimensionError(f"rigid_terms_np supports 2 links; got {links.n}")
    m1, m2 = links.mass
    l1, _ = links.length
    lc1, lc2 = links.com
    i1, i2 = links.inertia
    g0 = links.gravity
    c2, s2 = math.cos(q[1]), math.sin(q[1])
    d11 = m2 * (l1**2 + lc2**2 + 2 * l1 * lc2 * c2) + m1 * lc1**2 + i1 + i2
    d12 = m2 * lc2**2 + m2 * l1 * lc2 * c2 + i2
    d22 = m2 * lc2**2 + i2
    D = np.array([[d11, d12], [d12, d22]])
    hh = m2 * l1 * lc2 * s2
    Cqd = np.array([-2 * hh * (qd[0] * qd[1] + 0.5 * qd[1] ** 2), hh * qd[0] ** 2])
    c1, c12 = math.cos(q[0]), math.cos(q[0] + q[1])
    g = np.array([(m1 * lc1 + m2 * l1) * g0 * c1 + m2 * lc2 * g0 * c12, m2 * lc2 * g0 * c12])
    return D, Cqd, g


def state_derivative_np(robot: RobotParams, x: np.ndarray, u, phi=None) -> np.ndarray:
    """NumPy right-hand side of eq (9); two links only."""
    n = robot.n
    q, qd, th, thd, cur = (x[i * n : (i + 1) * n] for i in range(5))
    D, Cqd, g = rigid_terms_np(robot.links, q, qd)
    m = robot.motors
    K, r = np.array(m.K), np.array(m.r)
    spring = K * (r * th - q)
    qdd = np.linalg.solve(D, -Cqd - g + spring)
    thdd = (-np.array(m.B_m) * thd - r * spring + np.array(m.k_m) * cur) / np.array(m.J_m)
    dist = 0.0 if phi is None else np.asarray(phi, dtype=float)
    curd = (np.asarray(u, dtype=float) - dist - np.array(m.R) * cur - np.array(m.k_b) * thd)
    curd = curd / np.array(m.L)
    return np.concatenate([qd, qdd, thd, thdd, curd])


def forward_kinematics_np(lengths: Sequence[float] | np.ndarray, q: np.ndarray) -> np.ndarray:
    """NumPy forward kinematics, eq (53); q may be (n,) or (N, n)."""
    q = np.asarray(q, dtype=float)
    phi = np.cumsum(q, axis=-1)
    lengths = np.asarray(lengths, dtype=float)
    return np.stack(
        [np.sum(lengths * np.cos(phi), axis=-1), np.sum(lengths * np.sin(phi), axis=-1)],
        axis=-1,
    )


def jacobian_np(lengths: Sequence[float] | np.ndarray, q: np.ndarray) -> np.ndarray:
    """NumPy Jacobian, eq (54) (2 x n)."""
    q = np.asarray(q, dtype=float)
    phi = np.cumsum(q)
    lengths = np.asarray(lengths, dtype=float)
    n = q.shape[0]
    J = np.zeros((2, n))
    for i in range(n):
        J[0, i] = -np.sum(lengths[i:] * np.sin(phi[i:]))
        J[1, i] = np.sum(lengths[i:] * np.cos(phi[i:]))
    return J


def inverse_kinematics_np(lengths: Sequence[float] | np.ndarray, X) -> np.ndarray:
    """NumPy two-link inverse kinematics, elbow branch q2 in (0, pi).

    Raises
    ------
    ConfigError
        If a point is outside the reachable annulus |l1 - l2| < |X| < l1 + l2 (including the
        singular boundary, where the elbow branch is not defined).
    """
    if len(lengths) != 2:
        raise DimensionError(f"inverse kinematics needs 2 links; got {len(lengths)}")
    l1, l2 = float(lengths[0]), float(lengths[1])
    X = np.asarray(X, dtype=float)
    c2 = (X[..., 0] ** 2 + X[..., 1] ** 2 - l1**2 - l2**2) / (2 * l1 * l2)
    if np.any(np.abs(c2) >= 1):
        bad = np.atleast_1d(np.asarray(X).reshape(-1, 2))[np.atleast_1d(np.abs(c2) >= 1).ravel()]
        raise ConfigError(
            f"point {bad[0].tolist()} m is outside the workspace of links {[l1, l2]} m "
            f"(reachable radius in ({abs(l1 - l2):g}, {l1 + l2:g}))"
        )
    q2 = np.arccos(c2)
    q1 = np.arctan2(X[..., 1], X[..., 0]) - np.arctan2(l2 * np.sin(q2), l1 + l2 * np.cos(q2))
    return np.stack([q1, q2], axis=-1)


def planar_links(arm: URDFArm, tol: float = 1e-12) -> LinkParams:
    """The planar-arm parameters (eq 52) of a URDF arm that is one: a
    :class:`LinkParams` with the same D, C q_dot, g and kinematics.

    The arm must be a serial chain whose joint axes (at q = 0) are one unit vector a
    perpendicular to gravity, stretched out at q = 0 along ``e_x = e_y x a`` (``e_y`` against
    gravity) from the base origin, each centre of mass on its link's line (offsets along a
    do not matter).  Its planar (x, y) are the base's coordinates along (e_x, e_y).

    Raises
    ------
    ConfigError
        Naming the first condition the arm breaks.
    """
    chain = arm.chain
    g = np.asarray(chain.gravity, dtype=float)
    g0 = float(np.linalg.norm(g))
    if g0 == 0:
        raise ConfigError("planar_links needs gravity to fix the plane's vertical; got zero")
    poses, R, p = [], np.eye(3), np.zeros(3)
    for i, b in enumerate(chain.bodies):
        if b.parent != i - 1:
            raise ConfigError(f"planar_links needs a serial chain; body {i} hangs from {b.parent}")
        p, R = p + R @ np.array(b.position), R @ b.R
        poses.append((R, p))
    axes = [R_ @ np.array(b.axis) for (R_, _), b in zip(poses, chain.bodies, strict=True)]
    a = axes[0]
    ey = -g / g0
    ex = np.cross(ey, a)
    if any(np.abs(ax - a).max() > tol for ax in axes) or abs(a @ ey) > tol:
        raise ConfigError("planar_links: the joint axes must be one vector perpendicular to "
                          f"gravity; got axes {np.round(axes, 6).tolist()}")
    Rt, pt = poses[chain.tip_body] if chain.tip_body >= 0 else (np.eye(3), np.zeros(3))
    points = [p_ for _, p_ in poses] + [pt + Rt @ np.array(chain.tip_position)]
    lengths, coms, inertias = [], [], []
    for i, b in enumerate(chain.bodies):
        Ri, pi = poses[i]
        step = points[i + 1] - pi
        c = Ri @ np.array(b.com)
        off = [abs(points[0] @ ex), abs(points[0] @ ey), abs(step @ ey), abs(c @ ey)]
        if max(off) > tol or step @ ex <= 0:
            raise ConfigError(f"planar_links: link {i + 1} is not stretched along e_x = "
                              f"{ex.round(6).tolist()} from the base origin at q = 0")
        lengths.append(float(step @ ex))
        coms.append(float(c @ ex))
        inertias.append(float(a @ (Ri @ b.I @ Ri.T) @ a))
    return LinkParams(mass=tuple(b.mass for b in chain.bodies), length=tuple(lengths),
                      com=tuple(coms), inertia=tuple(inertias), gravity=g0)
