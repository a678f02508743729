"""The paper's two-loop voltage controller: inner sliding-mode law and FO-PID^gamma outer loops.

:class:`ControllerConfig` holds the gains and estimates; :func:`inner_voltage` is eq (25),
:func:`voltage_limiter` eqs (23)-(24), :func:`outer_joint` eq (21) and :func:`outer_task`
eq (50) (CasADi), with NumPy versions for the reference loop.

Details: ``docs/reference-scenario.md``.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from .._support.validate import choice, flag, in_range, integer, positive, real
from ..errors import ConfigError
from ._model import _tuple, reciprocal

__all__ = [
    "ControllerConfig",
    "sat",
    "voltage_limiter",
    "inner_voltage",
    "inv2",
    "sat_np",
    "voltage_limiter_np",
]

SPACES = ("joint", "task")
MEASUREMENTS = ("external", "model")


@dataclass(frozen=True)
class ControllerConfig:
    """Gains and estimates of the controller (eqs 13, 20-25, 50).

    Parameters
    ----------
    space : {"joint", "task"}
        Outer loop: joint space (21) or task space (50).
    c1 : float
        Sliding-surface integral gain of (13) [1/s], > 0.
    kd, kp, ki : float
        Outer-loop gains K_d, K_p, K_I (>= 0; in joint space they produce a motor angle
        [rad motor / rad link ...]; the gear ratio makes them act as r*K on the link side).
    gamma : float
        Fractional order of D^gamma, in (0, 1); a runtime input of the compiled simulator.
    epsilon : float
        Boundary-layer width of sat(S/epsilon) in (20) [rad s], > 0.  Default 0.2.
    rho : float
        Switching gain of (20) [V], >= 0.  Default 2 V (must exceed the motor-model mismatch,
        about 1.7 V; 3 V and more makes the voltage chatter, docs/paper-notes.md §5).
    v_max : float
        Voltage limit of (23)-(24) [V], > 0.  Default 40 V.
    R_hat : tuple of float
        Estimated armature resistance per joint [Ohm] (default 0.9 R).  R_hat >= R makes the
        electromechanical mode at about 92 Hz unstable (docs/paper-notes.md §5).
    kb_hat : tuple of float
        Estimated back-emf constant per joint [V s/rad] (default 0.9 k_b).
    link_lengths : tuple of float
        Estimated link lengths of a planar arm, used by the inverse kinematics (joint space)
        and J_hat (task space) [m] (default 0.9x the true lengths).  Empty for a URDF arm,
        whose controller uses the URDF's kinematics.
    measurement : {"external", "model"}
        How X and X_dot are measured in task space (see the module docstring).
    operator_tol : float
        Weight tolerance of the sum-of-exponentials GL operator (default 1e-10).
    operator_recent : int
        Exact recent taps of that operator (default 16).
    integrator_preset : bool
        Start the outer integrator so that theta_d(0) = theta(0) (default True,
        docs/paper-notes.md §3); False starts it at zero (K_I int E = 0 in (21),
        theta_d(0) = 0 in (50)).
    damping : float
        Damping lambda [m] of the damped least-squares joint rate of a URDF arm
        (:mod:`fracctl.redundancy`; default 0: J^-1 for a square Jacobian), >= 0.
    k_posture : float
        Gain k_0 [1/s] of the null-space posture term of a redundant URDF arm (default 0.5:
        1 destabilises a 4-joint UR5 within 20 s, docs/guide/urdf.md), >= 0.
    k_ik : float
        Gain [1/s] of the closed-loop inverse kinematics that gives a URDF arm's joint-space
        law its q_d (default 100), > 0.
    """

    space: str
    c1: float
    kd: float
    kp: float
    ki: float
    gamma: float
    R_hat: tuple[float, ...]
    kb_hat: tuple[float, ...]
    link_lengths: tuple[float, ...]
    epsilon: float = 0.2
    rho: float = 2.0
    v_max: float = 40.0
    measurement: str = "external"
    operator_tol: float = 1e-10
    operator_recent: int = 16
    integrator_preset: bool = True
    damping: float = 0.0
    k_posture: float = 0.5
    k_ik: float = 100.0

    def __post_init__(self) -> None:
        choice("controller.space", self.space, SPACES)
        if self.measurement not in MEASUREMENTS:
            raise ConfigError(
                f"controller.measurement must be one of {MEASUREMENTS}; got {self.measurement!r}"
            )
        object.__setattr__(self, "c1", positive("controller.c1", self.c1))
        object.__setattr__(self, "k_ik", positive("controller.k_ik", self.k_ik))
        for name in ("kd", "kp", "ki", "rho", "damping", "k_posture"):
            val = real(f"controller.{name}", getattr(self, name))
            if val < 0:
                raise ConfigError(f"controller.{name} must be >= 0; got {val!r}")
            object.__setattr__(self, name, val)
        object.__setattr__(self, "gamma", in_range("controller.gamma", self.gamma, 0.0, 1.0))
        object.__setattr__(self, "epsilon", positive("controller.epsilon", self.epsilon))
        object.__setattr__(self, "v_max", positive("controller.v_max", self.v_max))
        # the joint count comes from R_hat; every other per-joint vector is checked against it
        r_hat = _tuple("controller.R_hat", self.R_hat, pos=False)
        n = len(r_hat)
        if any(v < 0 for v in r_hat):
            raise ConfigError(f"controller.R_hat must be >= 0; got {list(r_hat)}")
        object.__setattr__(self, "R_hat", r_hat)
        object.__setattr__(self, "kb_hat", _tuple("controller.kb_hat", self.kb_hat, n))
        if isinstance(self.link_lengths, tuple | list) and len(self.link_lengths) == 0:
            object.__setattr__(self, "link_lengths", ())
        else:
            lengths = _tuple("controller.link_lengths", self.link_lengths, n)
            object.__setattr__(self, "link_lengths", lengths)
        object.__setattr__(
            self, "operator_tol", in_range("controller.operator_tol", self.operator_tol, 0, 1)
        )
        object.__setattr__(self, "operator_recent",
                           integer("controller.operator_recent", self.operator_recent, 2))
        object.__setattr__(self, "integrator_preset",
                           flag("controller.integrator_preset", self.integrator_preset))

    @property
    def n(self) -> int:
        """Number of joints."""
        return len(self.kb_hat)

    def polynomial_terms(self) -> tuple[tuple[float, float], ...]:
        """The paper's characteristic pseudo-polynomial of (33): K_d s^(1+gamma) + K_p s + K_I."""
        return ((self.kd, 1.0 + self.gamma), (self.kp, 1.0), (self.ki, 0.0))


# --------------------------------------------------------------------------------------------
# CasADi building blocks (work on SX/MX; ``v_max`` etc. may be symbols)
# --------------------------------------------------------------------------------------------


def sat(x):
    """Saturation function of eq (19): ``sign(x)`` for ``|x| >= 1``, else ``x`` (CasADi)."""
    return ca.if_else(ca.fabs(x) >= 1, ca.sign(x), x)


def voltage_limiter(v, v_max):
    """Voltage limiter of eqs (23)-(24): ``v`` if ``|v| <= v_max``, else ``v_max sign(v)``.

    Written with ``sign`` as in the paper (not ``fmin/fmax``), so that a NaN demand stays NaN
    and divergence is detected.
    """
    return ca.if_else(ca.fabs(v) <= v_max, v, v_max * ca.sign(v))


def inner_voltage(R_hat, kb_hat, c1, rho, epsilon, current, thd_d, e, S):
    """Unclipped voltage demand v of eq (25) (element-wise, CasADi)."""
    return R_hat * current + kb_hat * thd_d + kb_hat * c1 * e + rho * sat(S / epsilon)


def inv2(A):
    """Closed-form inverse of a 2 x 2 CasADi matrix (the Jacobians of a planar two-link arm)."""
    inv_det = reciprocal(A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0])
    return ca.vertcat(
        ca.horzcat(A[1, 1] * inv_det, -A[0, 1] * inv_det),
        ca.horzcat(-A[1, 0] * inv_det, A[0, 0] * inv_det),
    )


def outer_joint(cfg_sym, y, y_prev, h, E, E_dot, zeta):
    """Joint-space outer loop (21) and its derivative (31).

    ``zeta`` is the integrator state ``K_I int E`` (preset included); ``y`` = D^gamma E of the
    current sample, ``y_prev`` that of the previous one.  Returns ``(theta_d, theta_d_dot,
    zeta_next)``.
    """
    d1 = (y - y_prev) * (1.0 / h)
    theta_d = cfg_sym.kd * y + cfg_sym.kp * E + zeta
    theta_d_dot = cfg_sym.kd * d1 + cfg_sym.kp * E_dot + cfg_sym.ki * E
    return theta_d, theta_d_dot, zeta + h * cfg_sym.ki * E


def outer_task(cfg_sym, y, y_prev, h, E_x, E_x_dot, J_hat, Theta, resolve=None):
    """Task-space outer loop (50).  ``Theta`` is the integral (theta_d); returns like
    :func:`outer_joint`.  ``resolve(w)`` replaces ``J_hat^-1 w`` (a URDF arm: damped least
    squares with a null-space posture term, :func:`fracctl.redundancy.resolved_rate`)."""
    d1 = (y - y_prev) * (1.0 / h)
    w = cfg_sym.kd * d1 + cfg_sym.kp * E_x_dot + cfg_sym.ki * E_x
    theta_d_dot = ca.mtimes(inv2(J_hat), w) if resolve is None else resolve(w)
    return Theta, theta_d_dot, Theta + h * theta_d_dot


# --------------------------------------------------------------------------------------------
# NumPy versions (reference simulator)
# --------------------------------------------------------------------------------------------


def sat_np(x: np.ndarray) -> np.ndarray:
    """NumPy eq (19)."""
    x = np.asarray(x, dtype=float)
    return np.where(np.abs(x) >= 1, np.sign(x), x)


def voltage_limiter_np(v: np.ndarray, v_max: float) -> np.ndarray:
    """NumPy eqs (23)-(24)."""
    v = np.asarray(v, dtype=float)
    return np.where(np.abs(v) <= v_max, v, v_max * np.sign(v))
