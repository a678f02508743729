"""Linear analysis of the paper's two-loop controller, joint by joint: what the paper's test misses.

The paper (section 5) checks only ``K_d s^(1+gamma) + K_p s + K_I`` (eqs 33-34, 55), which has no
zero in the closed right half plane for any positive gains when 0 < gamma < 1 (notes section 1),
so it cannot fail. This module checks the loop that is really there, per joint:

(a) **Inner loop** (:func:`inner_loop`): the motor (eqs 7-8, eq 7 corrected to J_m theta-ddot)
    under the voltage sliding-mode law (13), (20), linearised inside the boundary layer
    |S| < epsilon and below the voltage limit (23), where sat(S/epsilon) = S/epsilon::

        u   = R_hat I + k_b_hat (theta_d_dot + c1 e) + (rho/epsilon) S       (20)
        S   = e + c1 z,   z_dot = e,   e = theta_d - theta                   (13)
        L I_dot = u - R I - k_b theta_dot                                     (8), phi = 0
        J_m theta_ddot = k_m I - B_m theta_dot - r K (r theta - q)            (7)

    State x = (I, theta, theta_dot, z), inputs (theta_d, theta_d_dot, q), outputs
    (theta, I, u, S). The link angle q is an input ("frozen": the inner loop seen from the
    motor, the link held by the outer loop), or, with ``link="coupled"``, a state of the
    joint's link on its spring, d q_ddot = K (r theta - q) (gravity, Coriolis and the other
    joints left out; d = the joint's link inertia). Eliminating I with q frozen gives the
    characteristic quartic (:func:`inner_loop_polynomial`)::

        (L s + R - R_hat)(J_m s^2 + B_m s + r^2 K) s
            + k_m (k_b s^2 + (k_b_hat c1 + rho/epsilon) s + rho c1/epsilon) = 0.

    Sampling: the simulated controller computes u at t_k = k h and holds it over the step
    (zero-order hold). With ``h > 0`` the hold is modelled as a half-sample delay by its
    first-order Pade approximant (1 - s h/4)/(1 + s h/4) on the applied voltage (one more state);
    at h = 2e-4 s this reproduces the exact sampled-data (ZOH) eigenvalue of the
    electromechanical mode to about 0.5 % and takes about 0.01 from its damping ratio.
    :func:`analyse` uses the scenario's ``sim.h``; the per-joint functions default to h = 0.

    The current feedback R_hat I cancels the armature resistance: with dR = R - R_hat the
    only damping of the electromechanical pair near sqrt(k_m k_b / (L J_m)) (581 rad/s, 92 Hz for
    the paper's motor) is dR/L and B_m/J_m, and the position gain k_m (k_b_hat c1 + rho/epsilon)
    of the quartic's s-coefficient pushes the pair to the right. The Hurwitz condition
    a3 a2 > a4 a1 fails for dR = 0 (R_hat = R): the pair is unstable for R_hat >= R, and its
    damping falls as rho/epsilon and c1 grow (notes section 5). Paper's motor, k_b_hat = 0.9 k_b,
    rho = 2 V, epsilon = 0.2: R_hat = 0.9 R gives -58.3 +- 574.8i (damping 0.101) for c1 = 10
    (Simulation 2) and damping 0.069 for c1 = 50 (Simulation 1); R_hat = R gives
    +21.1 +- 583.2i. Sampled at h = 2e-4 s: damping 0.091 and 0.057, 85 Hz.

(b) **True loop** (:func:`true_loop`): the outer FO-PID^gamma (21) closed around the joint with an
    ideal inner loop (theta = theta_d). theta is the *motor* angle, q = r theta for a rigid joint,
    so with C(s) = kappa (K_d s^gamma + K_p + K_I/s)::

        rigid:     1 + r C(s) = 0  ->  r kappa (K_d s^(1+gamma) + K_p s + K_I) + s
        flexible:  d s^2 q = K (r theta - q)  ->
                   d s^3 + K r kappa K_d s^(1+gamma) + K (1 + r kappa K_p) s + K r kappa K_I

    kappa is the gain the outer law sees between its error and the joint's: 1 for the
    joint-space law (21); for the task-space law (50), linearised at a configuration where the
    Jacobian is locally constant (E_x = J E), kappa is the eigenvalue of J_hat^-1 J, i.e.
    l/l_hat = 1/0.9 for the paper's uniformly under-estimated link lengths. d is the joint's
    link inertia d_jj of D(q) (eq 52) at a representative configuration: by default the centre of
    the reference circle (0.35, 0.35) m, elbow branch q2 in (0, pi) (d11 = 12.985 kg m^2,
    d22 = 3.5 kg m^2). Joint 1 at the paper's Simulation 1 gains then has the lightly damped
    pair -13.3 +- 36.2i that the paper never sees (notes section 4).

(c) **Full loop** (:func:`full_loop_polynomial`): (a) with the coupled link and (b)'s outer law
    together, no ideal inner loop; eliminating I, theta and z (written for h = 0; with h > 0,
    s (L s + dR), N_theta and N_d take the Pade delay, see ``_electrical``)::

        s^2 (L s + dR)(M(s)(d s^2 + K) - r^2 K^2) + k_m s N_theta(s) (d s^2 + K)
            + k_m r K kappa N_d(s) (K_d s^(1+gamma) + K_p s + K_I) = 0,
        M = J_m s^2 + B_m s + r^2 K,
        N_theta = k_b s^2 + (k_b_hat c1 + rho/epsilon) s + rho c1/epsilon,
        N_d     = k_b_hat s^2 + (k_b_hat c1 + rho/epsilon) s + rho c1/epsilon.

(d) **Design check** (:func:`check_joint`, :func:`analyse`): warns when the paper's test
    passes while the true or full loop is unstable or poorly damped (damping of the s-plane
    roots on the principal sheet below ``min_damping``, default 0.4, about 25 % overshoot;
    full-loop roots above half the electromechanical frequency count as inner-loop modes), or
    an inner-loop mode is unstable or has damping below ``inner_min_damping`` (default 0.1).
    Sampled at the scenario's h, it predicts the chatter of the compiled simulation: R_hat = R
    (inner loop unstable) and rho = 3 V in Simulation 1 (joint 2's full loop unstable, its
    electromechanical root at +5.3 +- 522i, while the q-frozen inner loop is still damped).

Assumptions and limits: one joint at a time (the other joints and the coupling terms of D(q),
C(q, q_dot) and g(q) left out; gravity's stiffness dg/dq is small against K); the link inertia
frozen at one configuration; the task-space law reduced to a scalar gain kappa per joint
(the diagonal of J_hat^-1 J, exact for uniformly scaled link lengths); linear inside the
boundary layer and below v_max (the large-signal behaviour, the limit cycle of the voltage, is
not predicted, only its onset); the outer law's discretisation (GL operator, first differences)
not modelled.

All functions take plain frozen dataclasses of numbers (:class:`JointPlant`,
:class:`InnerGains`, :class:`OuterGains`); :func:`joint_models` and :func:`analyse` read them
from a :class:`fracctl.scenario.Scenario`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, fields, replace
from typing import Any

import numpy as np

from ._validate import in_range, positive, real
from .errors import ConfigError

__all__ = [
    "JointPlant",
    "InnerGains",
    "OuterGains",
    "Mode",
    "InnerLoop",
    "InnerSweep",
    "LoopCheck",
    "JointCheck",
    "DesignCheck",
    "electromechanical_frequency",
    "modes_of",
    "inner_loop_matrices",
    "inner_loop",
    "inner_loop_polynomial",
    "inner_loop_tf",
    "inner_loop_sweep",
    "paper_polynomial",
    "rigid_loop_polynomial",
    "flexible_loop_polynomial",
    "full_loop_polynomial",
    "outer_controller",
    "true_loop_open",
    "true_loop",
    "check_joint",
    "joint_models",
    "analyse",
    "DEFAULT_MIN_DAMPING",
    "DEFAULT_INNER_MIN_DAMPING",
    "LOOP_MODELS",
    "SWEEP_PARAMETERS",
    "link_transfer_function",
    "s_plane_roots",
]

#: Damping ratio below which a true/full-loop root pair is reported as poorly damped.
DEFAULT_MIN_DAMPING = 0.4
#: Damping ratio below which an inner-loop mode is reported as poorly damped.
DEFAULT_INNER_MIN_DAMPING = 0.1


# =========================================================================== descriptions


def _check_fields(obj: Any, prefix: str, nonneg: Sequence[str] = ()) -> None:
    for f in fields(obj):
        name = f"{prefix}.{f.name}"
        value = getattr(obj, f.name)
        if f.name in nonneg:
            v = real(name, value)
            if v < 0:
                raise ConfigError(f"{name} must be >= 0; got {v!r}")
        else:
            v = positive(name, value)
        object.__setattr__(obj, f.name, v)


@dataclass(frozen=True)
class JointPlant:
    """The true parameters of one joint (eqs 6-8), as scalars.

    Parameters
    ----------
    R : float
        Armature resistance [Ohm].
    L : float
        Armature inductance [H].
    k_m : float
        Torque constant [N m/A].
    k_b : float
        Back-emf constant [V s/rad].
    J_m : float
        Rotor inertia [kg m^2].
    B_m : float
        Rotor damping [N m s/rad] (0 allowed).
    K : float
        Joint stiffness [N m/rad].
    r : float
        Gear ratio (link angle per motor angle) [-].
    d : float
        Link inertia seen by the joint, d_jj of D(q) at a representative configuration [kg m^2].
    """

    R: float = 1.6
    L: float = 1e-3
    k_m: float = 0.26
    k_b: float = 0.26
    J_m: float = 2e-4
    B_m: float = 1e-3
    K: float = 500.0
    r: float = 0.02
    d: float = 12.985

    def __post_init__(self) -> None:
        _check_fields(self, "plant", nonneg=("R", "B_m"))

    @property
    def electromechanical_frequency(self) -> float:
        """sqrt(k_m k_b / (L J_m)) [rad/s] (notes section 5)."""
        return electromechanical_frequency(self)


@dataclass(frozen=True)
class InnerGains:
    """The inner sliding-mode law (13), (20) of one joint.

    Parameters
    ----------
    c1 : float
        Sliding-surface integral gain [1/s] (13).
    rho : float
        Switching gain [V] (20) (>= 0).
    epsilon : float
        Boundary layer [rad] (20).
    R_hat : float
        The controller's armature resistance [Ohm] (>= 0).
    k_b_hat : float
        The controller's back-emf constant [V s/rad] (>= 0).
    """

    c1: float = 10.0
    rho: float = 2.0
    epsilon: float = 0.2
    R_hat: float = 1.44
    k_b_hat: float = 0.234

    def __post_init__(self) -> None:
        _check_fields(self, "inner", nonneg=("rho", "R_hat", "k_b_hat"))


@dataclass(frozen=True)
class OuterGains:
    """The outer FO-PID^gamma law (21) / (50) of one joint.

    Parameters
    ----------
    kd, kp, ki : float
        K_d, K_p, K_I (>= 0).
    gamma : float
        Fractional order of the derivative, in [0, 2) (the paper uses (0, 1)).
    kappa : float
        Gain between the law's error and the joint's: 1 for the joint-space law (21),
        the eigenvalue of J_hat^-1 J for the task-space law (50) (module docstring).
    """

    kd: float = 70.0
    kp: float = 1400.0
    ki: float = 2000.0
    gamma: float = 0.8
    kappa: float = 1.0

    def __post_init__(self) -> None:
        for name in ("kd", "kp", "ki"):
            v = real(f"outer.{name}", getattr(self, name))
            if v < 0:
                raise ConfigError(f"outer.{name} must be >= 0; got {v!r}")
            object.__setattr__(self, name, v)
        object.__setattr__(self, "kappa", positive("outer.kappa", self.kappa))
        object.__setattr__(
            self, "gamma", in_range("outer.gamma", self.gamma, 0.0, 2.0, lo_closed=True)
        )


# =========================================================================== modes


@dataclass(frozen=True)
class Mode:
    """One eigenvalue (or s-plane root) with its natural frequency and damping ratio.

    ``natural_frequency = |s|`` [rad/s], ``damping = -Re(s)/|s|`` (1 for a real stable root,
    -1 for a real unstable one, negative whenever Re(s) > 0).
    """

    value: complex
    natural_frequency: float
    damping: float

    @property
    def frequency_hz(self) -> float:
        """Damped oscillation frequency |Im s| / (2 pi) [Hz]."""
        return abs(self.value.imag) / (2 * math.pi)

    def to_dict(self) -> dict:
        """JSON-ready dict (the value as {"re", "im"} via fracctl.io)."""
        return {
            "value": complex(self.value),
            "natural_frequency_rad_s": self.natural_frequency,
            "damping": self.damping,
        }


def modes_of(values: Sequence[complex] | np.ndarray) -> tuple[Mode, ...]:
    """Return Modes for the given eigenvalues, sorted by decreasing natural frequency.

    Only one of each complex-conjugate pair is kept (the one with Im > 0).
    """
    vals = np.asarray(values, dtype=complex).ravel()
    out = []
    for v in vals:
        if v.imag < -1e-9 * max(abs(v), 1.0):
            continue
        wn = float(abs(v))
        zeta = float(-v.real / wn) if wn > 0 else 1.0
        if abs(v.imag) <= 1e-9 * max(wn, 1.0):
            v = complex(v.real, 0.0)
        out.append(Mode(complex(v), wn, zeta))
    out.sort(key=lambda m: (-m.natural_frequency, m.value.real))
    return tuple(out)


def electromechanical_frequency(plant: JointPlant) -> float:
    """sqrt(k_m k_b / (L J_m)) [rad/s]: the motor's electromechanical resonance."""
    return math.sqrt(plant.k_m * plant.k_b / (plant.L * plant.J_m))


# =========================================================================== (a) inner loop

_LINK_MODELS = ("frozen", "coupled")


def _link(link: str) -> str:
    if link not in _LINK_MODELS:
        raise ConfigError(f"link must be one of {', '.join(_LINK_MODELS)}; got {link!r}")
    return link


def _sample_period(h: object) -> float:
    v = real("h (controller sample period)", h)
    if v < 0:
        raise ConfigError(f"h (controller sample period) must be >= 0 s; got {v!r}")
    return v


def _electrical(plant: JointPlant, gains: InnerGains, h: float = 0.0):
    """Polynomials (E, N_theta, N_d) of the electrical loop: ``E I = N_d theta_d - N_theta theta``.

    The voltage equation (8) under the law (20), multiplied by s (1 + tau s), tau = h/4, with the
    zero-order hold of the sampled controller modelled as a half-sample delay by its first-order
    Pade approximant P(s) = (1 - tau s)/(1 + tau s) on the applied voltage::

        E       = s (1 + tau s)(L s + R) - (1 - tau s) R_hat s
        N_theta = (1 - tau s)(k_c s + a c1) + (1 + tau s) k_b s^2
        N_d     = (1 - tau s)(k_b_hat s^2 + k_c s + a c1)

    with a = rho/epsilon and k_c = k_b_hat c1 + a. For h = 0 (a continuous controller):
    E = s (L s + R - R_hat).
    """
    p, g = plant, gains
    a = g.rho / g.epsilon
    kc = g.k_b_hat * g.c1 + a
    tau = _sample_period(h) / 4.0
    pn, pd = np.array([-tau, 1.0]), np.array([tau, 1.0])
    e_poly = np.polysub(
        np.polymul(np.polymul([1.0, 0.0], pd), [p.L, p.R]), np.polymul(pn, [g.R_hat, 0.0])
    )
    n_theta = np.polyadd(np.polymul(pn, [kc, a * g.c1]), np.polymul(pd, [p.k_b, 0.0, 0.0]))
    n_d = np.polymul(pn, [g.k_b_hat, kc, a * g.c1])
    return (np.trim_zeros(e_poly, "f"), np.trim_zeros(n_theta, "f"),
            np.trim_zeros(n_d, "f"))


def inner_loop_matrices(
    plant: JointPlant, gains: InnerGains, link: str = "frozen", h: float = 0.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, tuple[str, ...]]:
    """State-space matrices (A, B, C, D, state names) of the linearised inner loop.

    States (I, theta, theta_dot, z), with ``link="coupled"`` also (q, q_dot), and for h > 0 the
    state xi of the Pade half-sample delay (u = 2 xi - u_c, tau xi_dot = u_c - xi, tau = h/4);
    inputs (theta_d, theta_d_dot, q) ("frozen") or (theta_d, theta_d_dot) ("coupled"); outputs
    (theta, I, u, S) and, coupled, q. See the module docstring (a) for the equations.
    """
    p, g = plant, gains
    a = g.rho / g.epsilon  # the boundary-layer gain rho/epsilon [V/rad]
    kc = g.k_b_hat * g.c1 + a
    coupled = _link(link) == "coupled"
    hh = _sample_period(h)
    names: list[str] = ["I", "theta", "theta_dot", "z"] + (["q", "q_dot"] if coupled else [])
    nx, nw = len(names), (2 if coupled else 3)
    # plant without the voltage: L I_dot = -R I - k_b theta_dot + u, motor, integrator, link
    A = np.zeros((nx, nx))
    A[0, 0], A[0, 2] = -p.R / p.L, -p.k_b / p.L
    A[1, 2] = 1.0
    A[2, 0], A[2, 1], A[2, 2] = p.k_m / p.J_m, -p.r**2 * p.K / p.J_m, -p.B_m / p.J_m
    A[3, 1] = -1.0
    Bw = np.zeros((nx, nw))
    Bw[3, 0] = 1.0
    if coupled:
        A[2, 4] = p.r * p.K / p.J_m
        A[4, 5] = 1.0
        A[5, 1], A[5, 4] = p.K * p.r / p.d, -p.K / p.d
    else:
        Bw[2, 2] = p.r * p.K / p.J_m
    bu = np.zeros(nx)
    bu[0] = 1.0 / p.L
    # the law (20) inside the boundary layer: u_c = cu x + du w
    cu = np.zeros(nx)
    cu[0], cu[1], cu[3] = g.R_hat, -kc, a * g.c1
    du = np.zeros(nw)
    du[0], du[1] = kc, g.k_b_hat
    if hh == 0.0:
        Acl = A + np.outer(bu, cu)
        Bcl = Bw + np.outer(bu, du)
        cu_out, du_out = cu, du
    else:
        tau = hh / 4.0
        names.append("xi")
        Acl = np.zeros((nx + 1, nx + 1))
        Acl[:nx, :nx] = A - np.outer(bu, cu)  # u = 2 xi - u_c
        Acl[:nx, nx] = 2.0 * bu
        Acl[nx, :nx] = cu / tau
        Acl[nx, nx] = -1.0 / tau
        Bcl = np.vstack([Bw - np.outer(bu, du), du / tau])
        cu_out = np.concatenate([-cu, [2.0]])
        du_out = -du
    n = Acl.shape[0]
    rows = [np.eye(n)[1], np.eye(n)[0], cu_out, -np.eye(n)[1] + g.c1 * np.eye(n)[3]]
    drows = [np.zeros(nw), np.zeros(nw), du_out, np.eye(nw)[0]]
    if coupled:
        rows.append(np.eye(n)[4])
        drows.append(np.zeros(nw))
    return Acl, Bcl, np.array(rows), np.array(drows), tuple(names)


def inner_loop_polynomial(plant: JointPlant, gains: InnerGains, h: float = 0.0) -> np.ndarray:
    """Coefficients (highest power first) of the inner loop's characteristic polynomial, q frozen.

    ``E(s) (J_m s^2 + B_m s + r^2 K) + k_m N_theta(s)`` (:func:`_electrical`); for h = 0 the
    quartic ``(L s + R - R_hat)(J_m s^2 + B_m s + r^2 K) s + k_m (k_b s^2 + (k_b_hat c1 +
    rho/eps) s + rho c1/eps)`` of the module docstring (a), a quintic with the delay.
    """
    p = plant
    e_poly, n_theta, _ = _electrical(plant, gains, h)
    mech = np.array([p.J_m, p.B_m, p.r**2 * p.K])
    return np.polyadd(np.polymul(e_poly, mech), p.k_m * n_theta)


@dataclass(frozen=True, eq=False)
class InnerLoop:
    """The linearised inner loop of one joint (module docstring (a)).

    Attributes
    ----------
    plant, gains : JointPlant, InnerGains
    link : str
        ``"frozen"`` or ``"coupled"``.
    system : control.StateSpace
        States (I, theta, theta_dot, z[, q, q_dot]); inputs (theta_d, theta_d_dot[, q]);
        outputs (theta, I, u, S[, q]).
    eigenvalues : ndarray of complex
        All eigenvalues of A.
    modes : tuple of Mode
        One per real eigenvalue or conjugate pair, by decreasing natural frequency.
    electromechanical : Mode
        The mode nearest sqrt(k_m k_b / (L J_m)).
    h : float
        Controller sample period [s] (0: continuous).
    """

    plant: JointPlant
    gains: InnerGains
    link: str
    system: Any
    eigenvalues: np.ndarray
    modes: tuple[Mode, ...]
    electromechanical: Mode
    h: float = 0.0

    @property
    def stable(self) -> bool:
        """True when every eigenvalue has Re < 0."""
        return bool(np.all(self.eigenvalues.real < 0))

    @property
    def min_damping(self) -> float:
        """Smallest damping ratio over the modes."""
        return min(m.damping for m in self.modes)

    def to_dict(self) -> dict:
        """JSON-ready dict: modes (complex), damping ratios, natural frequencies, verdict."""
        return {
            "link": self.link,
            "h_s": self.h,
            "states": list(self.system.state_labels),
            "modes": [m.value for m in self.modes],
            "damping": [m.damping for m in self.modes],
            "natural_frequency_rad_s": [m.natural_frequency for m in self.modes],
            "electromechanical": self.electromechanical.to_dict(),
            "electromechanical_reference_rad_s": electromechanical_frequency(self.plant),
            "stable": self.stable,
            "min_damping": self.min_damping,
            "R_hat_over_R": self.gains.R_hat / self.plant.R if self.plant.R > 0 else math.inf,
        }


def inner_loop(
    plant: JointPlant, gains: InnerGains, link: str = "frozen", h: float = 0.0
) -> InnerLoop:
    """Linearise the inner voltage/sliding-mode loop of one joint (module docstring (a)).

    Parameters
    ----------
    plant : JointPlant
    gains : InnerGains
    link : {"frozen", "coupled"}
        q as an input (default), or the joint's link on its spring as two more states.
    h : float
        Controller sample period [s] (zero-order hold); 0 (default) for a continuous
        controller. A hold is modelled as a half-sample delay (first-order Pade, one more
        state); at h = 2e-4 s this reproduces the exact sampled-data eigenvalue of the
        electromechanical mode to about 0.5 %.

    Returns
    -------
    InnerLoop
    """
    import control

    A, B, C, D, names = inner_loop_matrices(plant, gains, link, h)
    inputs = ["theta_d", "theta_d_dot", "q"][: B.shape[1]]
    outputs = ["theta", "I", "u", "S", "q"][: C.shape[0]]
    sys = control.ss(
        A, B, C, D, states=list(names), inputs=inputs, outputs=outputs, name="inner_loop"
    )
    ev = np.linalg.eigvals(A)
    modes = modes_of(ev)
    wem = electromechanical_frequency(plant)
    em = min(modes, key=lambda m: abs(m.natural_frequency - wem) + (0 if m.value.imag else wem))
    return InnerLoop(plant, gains, _link(link), sys, ev, modes, em, _sample_period(h))


def inner_loop_tf(plant: JointPlant, gains: InnerGains, h: float = 0.0) -> Any:
    """theta(s)/theta_d(s) of the inner loop with q frozen and theta_d_dot = s theta_d.

    ``k_m N_d(s) / (E(s) (J_m s^2 + B_m s + r^2 K) + k_m N_theta(s))`` (:func:`_electrical`),
    as a :class:`control.TransferFunction`.
    """
    import control

    _, _, n_d = _electrical(plant, gains, h)
    return control.tf(plant.k_m * n_d, inner_loop_polynomial(plant, gains, h))


#: Parameters :func:`inner_loop_sweep` can vary.
SWEEP_PARAMETERS = ("R_hat_ratio", "rho", "epsilon", "c1", "k_b_hat_ratio")


@dataclass(frozen=True, eq=False)
class InnerSweep:
    """Inner-loop modes as a function of one parameter.

    Attributes
    ----------
    parameter : str
        One of ``R_hat_ratio`` (R_hat/R), ``rho``, ``epsilon``, ``c1``, ``k_b_hat_ratio``.
    values : ndarray (n,)
    electromechanical : ndarray of complex (n,)
        The electromechanical mode (Im >= 0) at each value.
    damping : ndarray (n,)
        Its damping ratio.
    min_damping : ndarray (n,)
        Smallest damping over all modes at each value.
    eigenvalues : ndarray of complex (n, number of states)
    """

    parameter: str
    values: np.ndarray
    electromechanical: np.ndarray
    damping: np.ndarray
    min_damping: np.ndarray
    eigenvalues: np.ndarray

    def to_dict(self) -> dict:
        """JSON-ready dict."""
        return {
            "parameter": self.parameter,
            "values": self.values,
            "electromechanical": self.electromechanical,
            "damping": self.damping,
            "min_damping": self.min_damping,
        }

    def plot(self, ax: Any = None) -> Any:
        """Plot the electromechanical damping ratio against the parameter; return the axes."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(6, 4))
        ax.plot(self.values, self.damping, "o-", label="electromechanical mode")
        ax.plot(self.values, self.min_damping, "--", label="least damped mode")
        ax.axhline(0.0, color="k", lw=0.8)
        ax.set_xlabel(self.parameter)
        ax.set_ylabel("damping ratio [-]")
        ax.set_title(f"Inner-loop damping vs {self.parameter}")
        ax.grid(True, alpha=0.3)
        ax.legend()
        return ax


def inner_loop_sweep(
    plant: JointPlant,
    gains: InnerGains,
    parameter: str,
    values: Sequence[float],
    h: float = 0.0,
) -> InnerSweep:
    """Inner-loop modes (q frozen) over ``values`` of one parameter (see :class:`InnerSweep`).

    ``h``: controller sample period [s] as in :func:`inner_loop`.
    """
    if parameter not in SWEEP_PARAMETERS:
        raise ConfigError(
            f"sweep parameter must be one of {', '.join(SWEEP_PARAMETERS)}; got {parameter!r}"
        )
    vals = np.asarray([real(f"{parameter} value", v) for v in values], dtype=float)
    em, zeta, zmin, eig = [], [], [], []
    for v in vals:
        if parameter == "R_hat_ratio":
            gv = replace(gains, R_hat=v * plant.R)
        elif parameter == "k_b_hat_ratio":
            gv = replace(gains, k_b_hat=v * plant.k_b)
        else:
            gv = replace(gains, **{parameter: v})
        loop = inner_loop(plant, gv, h=h)
        em.append(loop.electromechanical.value)
        zeta.append(loop.electromechanical.damping)
        zmin.append(loop.min_damping)
        eig.append(np.sort_complex(loop.eigenvalues))
    return InnerSweep(
        parameter, vals, np.array(em), np.array(zeta), np.array(zmin), np.array(eig)
    )


# =========================================================================== (b) true loop


def paper_polynomial(outer: OuterGains):
    """The paper's characteristic polynomial K_d s^(1+gamma) + K_p s + K_I (eqs 33, 55)."""
    from .polynomial import FOPolynomial

    o = outer
    return FOPolynomial.from_terms([(o.kd, 1.0 + o.gamma), (o.kp, 1.0), (o.ki, 0.0)])


def rigid_loop_polynomial(plant: JointPlant, outer: OuterGains):
    """r kappa (K_d s^(1+gamma) + K_p s + K_I) + s: ideal inner loop, rigid joint (notes 4)."""
    from .polynomial import FOPolynomial

    o, g = outer, plant.r * outer.kappa
    return FOPolynomial.from_terms(
        [(g * o.kd, 1.0 + o.gamma), (g * o.kp + 1.0, 1.0), (g * o.ki, 0.0)]
    )


def flexible_loop_polynomial(plant: JointPlant, outer: OuterGains):
    """d s^3 + K r kappa K_d s^(1+gamma) + K (1 + r kappa K_p) s + K r kappa K_I (notes 4)."""
    from .polynomial import FOPolynomial

    o, p = outer, plant
    g = p.r * o.kappa
    return FOPolynomial.from_terms(
        [
            (p.d, 3.0),
            (p.K * g * o.kd, 1.0 + o.gamma),
            (p.K * (1.0 + g * o.kp), 1.0),
            (p.K * g * o.ki, 0.0),
        ]
    )


def _link_polynomials(plant: JointPlant, inner: InnerGains, h: float):
    """(den, n_d) of q/theta_d = k_m r K N_d / den, den = E (M (d s^2 + K) - r^2 K^2)
    + k_m N_theta (d s^2 + K)."""
    p = plant
    e_poly, n_theta, n_d = _electrical(plant, inner, h)
    mech = np.array([p.J_m, p.B_m, p.r**2 * p.K])
    link = np.array([p.d, 0.0, p.K])
    inner_mech = np.polysub(np.polymul(mech, link), [p.r**2 * p.K**2])
    den = np.polyadd(np.polymul(e_poly, inner_mech), p.k_m * np.polymul(n_theta, link))
    return den, n_d


def full_loop_polynomial(
    plant: JointPlant, inner: InnerGains, outer: OuterGains, h: float = 0.0
):
    """The whole linearised joint loop: inner SMC + motor + spring + link + outer law.

    See the module docstring (c): ``s den(s) + k_m r K kappa N_d(s) (K_d s^(1+gamma) + K_p s +
    K_I)`` with den, N_d of :func:`link_transfer_function`; with h > 0 the sampled controller's
    hold enters as a half-sample Pade delay (:func:`_electrical`); the discretisation of the
    outer law itself (GL operator, Euler sums) is not modelled. A pseudo-polynomial of degree 7
    (8 with the delay) with the fractional terms s^(k+gamma).
    """
    from .polynomial import FOPolynomial

    p, o = plant, outer
    den, n_d = _link_polynomials(plant, inner, h)
    integer = np.polymul(den, [1.0, 0.0])
    deg = integer.size - 1
    terms = [(float(c), float(deg - i)) for i, c in enumerate(integer)]
    gain = p.k_m * p.r * p.K * o.kappa
    nd = n_d.size - 1
    for j, cd in enumerate(n_d):
        pw = float(nd - j)
        terms += [
            (gain * cd * o.kd, pw + 1.0 + o.gamma),
            (gain * cd * o.kp, pw + 1.0),
            (gain * cd * o.ki, pw),
        ]
    return FOPolynomial.from_terms([(c, a_) for c, a_ in terms if c != 0.0])


def link_transfer_function(plant: JointPlant, inner: InnerGains, h: float = 0.0) -> Any:
    """q(s)/theta_d(s) of the inner loop with the coupled link, theta_d_dot = s theta_d.

    ``k_m r K N_d / (E (M (d s^2 + K) - r^2 K^2) + k_m N_theta (d s^2 + K))``, M = J_m s^2 +
    B_m s + r^2 K (module docstring (c), :func:`_electrical`), as a
    :class:`control.TransferFunction`.
    """
    import control

    den, n_d = _link_polynomials(plant, inner, h)
    return control.tf(plant.k_m * plant.r * plant.K * n_d, den)


def outer_controller(outer: OuterGains):
    """kappa (K_d s^gamma + K_p + K_I/s) as an FOTransferFunction (eq 21)."""
    from .fotf import s

    o = outer
    return o.kappa * (o.kd * s**o.gamma + o.kp + o.ki / s)


#: Models of the joint loop checked by :func:`true_loop`.
LOOP_MODELS = ("paper", "rigid", "flexible", "full")


def true_loop_open(
    plant: JointPlant,
    outer: OuterGains,
    model: str = "flexible",
    inner: InnerGains | None = None,
    h: float = 0.0,
):
    """Loop transfer function L(s) of the joint (module docstring (b), (c)).

    ``"rigid"``: r C(s); ``"flexible"``: C(s) K r / (d s^2 + K); ``"full"``: C(s) q(s)/theta_d(s)
    with the real inner loop (needs ``inner``; ``h`` as in :func:`full_loop_polynomial`).
    C(s) = :func:`outer_controller`.
    """
    from .fotf import as_fotf, s

    c = outer_controller(outer)
    if model == "rigid":
        return plant.r * c
    if model == "flexible":
        return c * (plant.K * plant.r / (plant.d * s**2 + plant.K))
    if model == "full":
        if inner is None:
            raise ConfigError("the full loop needs the inner-loop gains (inner=InnerGains(...))")
        return c * as_fotf(link_transfer_function(plant, inner, h))
    raise ConfigError(f"model must be one of rigid, flexible, full; got {model!r}")


def _polish(poly: Any, roots: np.ndarray) -> np.ndarray:
    """Newton-polish s-plane roots of a pseudo-polynomial on the principal branch."""
    terms = poly.terms
    out = []
    for z in roots:
        z0 = complex(z)
        best, best_res = z0, abs(poly(z0))
        for _ in range(30):
            if z0 == 0:
                break
            p0 = poly(z0)
            dp = sum(c * a * z0 ** (a - 1) for c, a in terms if a != 0)
            if dp == 0:
                break
            z0 = z0 - p0 / dp
            res = abs(poly(z0))
            if res < best_res:
                best, best_res = z0, res
            if res <= 1e-14 * sum(abs(c) * abs(z0) ** a for c, a in terms):
                break
        out.append(best if abs(best - complex(z)) < 0.1 * max(abs(complex(z)), 1e-9) else z)
    return np.array(out, dtype=complex)


def s_plane_roots(poly: Any, report: Any) -> np.ndarray:
    """Zeros of ``poly`` on the principal sheet, in the s-plane, from a StabilityReport.

    The report's ``poles`` when it has them; otherwise, with m sheets (w = s^(1/m)), the
    principal sheet is |arg w| < pi/m and s = w^m. The roots are Newton-polished on ``poly``
    itself. Without a commensurate form the report's roots are taken as s-plane roots.
    """
    poles = getattr(report, "poles", None)
    if poles is not None:
        sr = np.asarray(poles, dtype=complex).ravel()
        return _polish(poly, sr) if sr.size else sr
    w = np.asarray(report.roots, dtype=complex).ravel()
    m = report.sheets
    if m is None or m == 1:
        sr = w
    else:
        keep = np.abs(np.angle(w)) < math.pi / m * (1 - 1e-12)
        sr = w[keep] ** m
    return _polish(poly, sr) if sr.size else sr


@dataclass(frozen=True, eq=False)
class LoopCheck:
    """Stability of one model of a joint's loop.

    Attributes
    ----------
    model : str
        ``"paper"`` (eq 33), ``"rigid"``, ``"flexible"`` (notes 4) or ``"full"``.
    polynomial : FOPolynomial
    report : StabilityReport
        :func:`fracctl.stability.check_stability` of the polynomial.
    roots : tuple of Mode
        s-plane zeros on the principal sheet (Im >= 0 of each pair).
    margins : Margins or None
        Gain/phase margins of the loop transfer function from its exact response
        (not for ``"paper"``, which is not a loop).
    """

    model: str
    polynomial: Any
    report: Any
    roots: tuple[Mode, ...]
    margins: Any = None

    @property
    def stable(self) -> bool:
        """The report's verdict is "stable"."""
        return bool(self.report.stable)

    @property
    def min_damping(self) -> float:
        """Least damping ratio of the principal-sheet roots (nan if there are none)."""
        return min((m.damping for m in self.roots), default=math.nan)

    @property
    def dominant(self) -> Mode | None:
        """The least damped principal-sheet root."""
        return min(self.roots, key=lambda m: m.damping, default=None)

    def to_dict(self) -> dict:
        """JSON-ready dict: polynomial, stability report, s-plane roots, damping, margins."""
        return {
            "model": self.model,
            "polynomial": str(self.polynomial),
            "terms": [[c, a] for c, a in self.polynomial.terms],
            "stability": self.report.to_dict(),
            "roots_s": [m.value for m in self.roots],
            "damping": [m.damping for m in self.roots],
            "natural_frequency_rad_s": [m.natural_frequency for m in self.roots],
            "min_damping": self.min_damping,
            "margins": None if self.margins is None else self.margins.to_dict(),
        }


def _loop_check(model: str, poly: Any, loop: Any = None, **options: Any) -> LoopCheck:
    from .stability import check_stability

    report = check_stability(poly, **options)
    roots = modes_of(s_plane_roots(poly, report))
    margins = None
    if loop is not None:
        margins = loop.margins()
    return LoopCheck(model, poly, report, roots, margins)


def true_loop(
    plant: JointPlant,
    outer: OuterGains,
    inner: InnerGains | None = None,
    *,
    models: Sequence[str] = LOOP_MODELS,
    margins: bool = True,
    h: float = 0.0,
    **options: Any,
) -> dict[str, LoopCheck]:
    """Check the paper's polynomial and the true joint loops (module docstring (b), (c)).

    Parameters
    ----------
    plant, outer : JointPlant, OuterGains
    inner : InnerGains, optional
        Needed for the ``"full"`` model.
    models : sequence of str
        Any of ``"paper"``, ``"rigid"``, ``"flexible"``, ``"full"``.
    margins : bool
        Also compute gain/phase margins from the exact loop response.
    h : float
        Controller sample period [s] for the full loop (0: continuous).
    **options
        Passed to :func:`fracctl.stability.check_stability`.

    Returns
    -------
    dict of str to LoopCheck
    """
    out: dict[str, LoopCheck] = {}
    for model in models:
        if model == "paper":
            out[model] = _loop_check(model, paper_polynomial(outer), **options)
            continue
        if model == "rigid":
            poly = rigid_loop_polynomial(plant, outer)
        elif model == "flexible":
            poly = flexible_loop_polynomial(plant, outer)
        elif model == "full":
            if inner is None:
                raise ConfigError("the full loop needs the inner-loop gains (inner=...)")
            poly = full_loop_polynomial(plant, inner, outer, h)
        else:
            raise ConfigError(f"model must be one of {', '.join(LOOP_MODELS)}; got {model!r}")
        loop = true_loop_open(plant, outer, model, inner, h) if margins else None
        out[model] = _loop_check(model, poly, loop, **options)
    return out


# =========================================================================== (d) design check


@dataclass(frozen=True, eq=False)
class JointCheck:
    """The design check of one joint.

    Attributes
    ----------
    joint : int
        1-based joint number.
    plant, inner_gains, outer_gains : JointPlant, InnerGains, OuterGains
    inner : InnerLoop
        Linearised inner loop, q frozen.
    loops : dict of str to LoopCheck
        ``"paper"``, ``"rigid"``, ``"flexible"``, ``"full"``.
    warnings : tuple of str
    """

    joint: int
    plant: JointPlant
    inner_gains: InnerGains
    outer_gains: OuterGains
    inner: InnerLoop
    loops: dict
    warnings: tuple[str, ...]

    @property
    def passed(self) -> bool:
        """No warning."""
        return not self.warnings


def check_joint(
    plant: JointPlant,
    inner: InnerGains,
    outer: OuterGains,
    *,
    joint: int = 1,
    min_damping: float = DEFAULT_MIN_DAMPING,
    inner_min_damping: float = DEFAULT_INNER_MIN_DAMPING,
    h: float = 0.0,
    **options: Any,
) -> JointCheck:
    """Run the whole design check of one joint (module docstring (d)).

    Warnings are issued when the paper's test fails; when an inner-loop mode is unstable or its
    damping is below ``inner_min_damping``; when the rigid, flexible or full loop is not stable
    or one of its complex principal-sheet roots has damping below ``min_damping`` (in the full
    loop, roots at or above half the electromechanical frequency are inner-loop modes and are
    judged by ``inner_min_damping``). Each warning says whether the paper's test passes (the
    case the paper cannot see). ``h`` is the controller's sample period [s] for the inner and
    full loops (0: continuous; see :func:`inner_loop`).
    """
    zmin = in_range("min_damping", min_damping, -1.0, 1.0, lo_closed=True, hi_closed=True)
    zin = in_range(
        "inner_min_damping", inner_min_damping, -1.0, 1.0, lo_closed=True, hi_closed=True
    )
    il = inner_loop(plant, inner, h=h)
    loops = true_loop(plant, outer, inner, h=h, **options)
    paper = loops["paper"]
    tag = "although the paper's test passes" if paper.stable else "and the paper's test fails"
    warns: list[str] = []
    j = f"joint {joint}"
    if not paper.stable:
        warns.append(
            f"{j}: the paper's test (eq 33) says {paper.report.verdict}: {paper.polynomial}"
        )
    ratio = inner.R_hat / plant.R if plant.R > 0 else math.inf
    for mode in il.modes:
        if mode.value.real >= 0:
            warns.append(
                f"{j}: inner loop UNSTABLE: mode {_c(mode.value)} rad/s "
                f"(damping {mode.damping:.3f}, {mode.frequency_hz:.1f} Hz) with R_hat/R = "
                f"{ratio:.3g}, rho = {inner.rho:g} V, epsilon = {inner.epsilon:g}, c1 = "
                f"{inner.c1:g}, {tag}; expect voltage chatter (notes section 5)"
            )
        elif mode.value.imag != 0 and mode.damping < zin:
            warns.append(
                f"{j}: inner loop poorly damped: mode {_c(mode.value)} rad/s has damping "
                f"{mode.damping:.3f} < {zin:g} ({mode.frequency_hz:.1f} Hz, R_hat/R = "
                f"{ratio:.3g}), {tag}"
            )
    names = {"rigid": "rigid-joint loop", "flexible": "flexible-joint loop",
             "full": "full loop (real inner loop)"}
    w_fast = 0.5 * electromechanical_frequency(plant)
    for key in ("rigid", "flexible", "full"):
        lc = loops[key]
        if not lc.stable:
            bad = [m for m in lc.roots if m.value.real >= 0]
            where = f" (root {_c(bad[0].value)}, damping {bad[0].damping:.3f})" if bad else ""
            warns.append(f"{j}: {names[key]} is {lc.report.verdict.upper()}{where} {tag}")
            continue
        for root in lc.roots:
            # in the full loop, the electromechanical (inner-loop) modes are judged by the
            # inner-loop threshold, the others by the outer one
            fast = key == "full" and root.natural_frequency >= w_fast
            limit = zin if fast else zmin
            if root.value.imag != 0 and root.damping < limit:
                what = "electromechanical root" if fast else "root"
                warns.append(
                    f"{j}: {names[key]} poorly damped: {what} {_c(root.value)} has damping "
                    f"{root.damping:.3f} < {limit:g}, {tag}"
                )
    return JointCheck(joint, plant, inner, outer, il, loops, tuple(warns))


def _c(z: complex) -> str:
    return f"{z.real:.4g}{'+' if z.imag >= 0 else '-'}{abs(z.imag):.4g}i"


@dataclass(frozen=True, eq=False)
class DesignCheck:
    """The design check of a scenario: one :class:`JointCheck` per joint.

    Attributes
    ----------
    scenario : str
        Scenario name.
    joints : tuple of JointCheck
    configuration : dict
        Where the link inertia and the task-space gain kappa were evaluated.
    min_damping, inner_min_damping : float
        The thresholds used.
    h : float
        Controller sample period [s] used for the inner and full loops (0: continuous).
    """

    scenario: str
    joints: tuple[JointCheck, ...]
    configuration: dict = field(default_factory=dict)
    min_damping: float = DEFAULT_MIN_DAMPING
    inner_min_damping: float = DEFAULT_INNER_MIN_DAMPING
    h: float = 0.0

    @property
    def warnings(self) -> tuple[str, ...]:
        """Every joint's warnings."""
        return tuple(w for jc in self.joints for w in jc.warnings)

    @property
    def passed(self) -> bool:
        """No warning in any joint."""
        return not self.warnings

    def to_dict(self) -> dict:
        """JSON-ready dict with ``inner_loop`` and ``true_loop`` per joint (and more)."""
        per = {key: [] for key in ("paper_test", "true_loop", "rigid_loop", "full_loop")}
        inner = []
        for jc in self.joints:
            inner.append({"joint": jc.joint, **jc.inner.to_dict()})
            for key, model in (("paper_test", "paper"), ("true_loop", "flexible"),
                               ("rigid_loop", "rigid"), ("full_loop", "full")):
                per[key].append({"joint": jc.joint, **jc.loops[model].to_dict()})
        return {
            "scenario": self.scenario,
            "configuration": self.configuration,
            "thresholds": {
                "min_damping": self.min_damping,
                "inner_min_damping": self.inner_min_damping,
            },
            "h_s": self.h,
            "inner_loop": inner,
            **per,
            "warnings": list(self.warnings),
            "passed": self.passed,
        }

    def table(self) -> str:
        """A text table per joint followed by the warnings."""
        rows = [
            f"design check of {self.scenario}",
            f"  link inertia and kappa at {self.configuration.get('description', '?')}",
            "  inner and full loops "
            + (f"with the sampled controller's hold (h = {self.h:g} s)" if self.h
               else "with a continuous controller"),
            "",
        ]
        head = (
            f"{'joint':>5}  {'loop':<22} {'verdict':<12} {'least damped root':>22} "
            f"{'damping':>8} {'margin':>8} {'PM deg':>7} {'GM dB':>7}"
        )
        rows += [head, "-" * len(head)]
        for jc in self.joints:
            em = jc.inner.electromechanical
            verdict = "stable" if jc.inner.stable else "UNSTABLE"
            rows.append(
                f"{jc.joint:>5}  {'inner (q frozen)':<22} {verdict:<12} "
                f"{_c(em.value):>22} {em.damping:>8.3f} {'':>8} {'':>7} {'':>7}"
            )
            for model, label in (("paper", "paper test (eq 33)"), ("rigid", "rigid joint"),
                                 ("flexible", "flexible joint"), ("full", "full loop")):
                lc = jc.loops[model]
                dom = lc.dominant
                root = _c(dom.value) if dom is not None else "-"
                zeta = f"{dom.damping:.3f}" if dom is not None else "-"
                pm = gm = ""
                if lc.margins is not None:
                    pm = f"{lc.margins.phase_margin_deg:.1f}"
                    gm = f"{lc.margins.gain_margin_db:.1f}"
                rows.append(
                    f"{'':>5}  {label:<22} {lc.report.verdict:<12} {root:>22} {zeta:>8} "
                    f"{lc.report.margin:>8.4f} {pm:>7} {gm:>7}"
                )
        rows.append("")
        rows.append(
            "margin: the stability report's angle margin [rad] (> 0 stable); PM, GM: phase "
            "and gain margins of the loop\n  from its exact response (GM < 0 dB: unstable if "
            "the loop gain is reduced by that much)"
        )
        if self.warnings:
            rows.append(f"{len(self.warnings)} warning(s):")
            rows += [f"  WARNING {w}" for w in self.warnings]
        else:
            rows.append("all checks passed")
        return "\n".join(rows)

    def plot_root_map(self) -> Any:
        """Figure: s-plane roots of the loops (left) and inner-loop eigenvalues (right)."""
        import matplotlib.pyplot as plt

        fig, (ax_o, ax_i) = plt.subplots(1, 2, figsize=(11, 5))
        styles = {"paper": "o", "rigid": "s", "flexible": "^", "full": "x"}
        colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
        w_max_o, w_max_i = 1.0, 1.0
        for k, jc in enumerate(self.joints):
            col = colours[k % len(colours)]
            for model, mk in styles.items():
                vals = [m.value for m in jc.loops[model].roots]
                vals = [v for v in vals if abs(v) < 300] + [v.conjugate() for v in vals
                                                           if abs(v) < 300]
                if vals:
                    w_max_o = max(w_max_o, max(abs(v) for v in vals))
                    ax_o.plot([v.real for v in vals], [v.imag for v in vals], mk, color=col,
                              mfc="none", label=f"joint {jc.joint}: {model}")
            # the Pade pole of the hold (-4/h) is far out: show up to 3x the 92 Hz mode
            w_cap = 3.0 * electromechanical_frequency(jc.plant)
            ev = jc.inner.eigenvalues[np.abs(jc.inner.eigenvalues) <= w_cap]
            w_max_i = max(w_max_i, float(np.max(np.abs(ev), initial=0.0)))
            ax_i.plot(ev.real, ev.imag, "x", color=col, label=f"joint {jc.joint}: inner loop")
            full = [m.value for m in jc.loops["full"].roots if abs(m.value) <= w_cap]
            full += [v.conjugate() for v in full]
            ax_i.plot([v.real for v in full], [v.imag for v in full], "+", color=col,
                      label=f"joint {jc.joint}: full loop")
        for ax, wmax, zeta, title in (
            (ax_o, w_max_o, self.min_damping, "Joint loops: principal-sheet roots"),
            (ax_i, w_max_i, self.inner_min_damping,
             "Inner loop eigenvalues and full loop, |s| < 3 sqrt(k_m k_b/(L J_m))"),
        ):
            r = 1.1 * wmax
            t = math.acos(max(min(zeta, 1.0), -1.0))
            for sgn in (1, -1):
                ax.plot([0, -r * math.cos(t)], [0, sgn * r * math.sin(t)], ":", color="grey")
            ax.axvline(0.0, color="k", lw=0.8)
            ax.axhline(0.0, color="k", lw=0.5)
            ax.set_xlabel("Re s [rad/s]")
            ax.set_ylabel("Im s [rad/s]")
            ax.set_title(f"{title}\n(dotted: damping {zeta:g})", fontsize=9)
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=7, loc="best")
        fig.suptitle(f"fracctl check: {self.scenario}")
        fig.tight_layout()
        return fig

    def save_root_map(self, path: Any) -> Any:
        """Write :meth:`plot_root_map` as a PNG atomically; return the path."""
        import matplotlib.pyplot as plt

        from .io import atomic_writer

        fig = self.plot_root_map()
        try:
            with atomic_writer(path, "wb") as fh:
                fig.savefig(fh, format="png", dpi=110)
        finally:
            plt.close(fig)
        return path


# =========================================================================== scenarios


def joint_models(
    scenario: Any, q: Sequence[float] | None = None
) -> tuple[tuple[tuple[JointPlant, InnerGains, OuterGains], ...], dict]:
    """Per-joint plant and gains of a :class:`fracctl.scenario.Scenario`.

    Parameters
    ----------
    scenario : Scenario
    q : sequence of float, optional
        Link angles [rad] of the representative configuration. Default: the inverse kinematics
        (true link lengths, elbow q2 in (0, pi)) of the reference circle's centre.

    Returns
    -------
    models : tuple of (JointPlant, InnerGains, OuterGains), one per joint
    configuration : dict
        ``q``, ``X``, link inertias ``d`` (the diagonal of D(q), eq 52), ``kappa`` and, in task
        space, the matrix ``J_hat^-1 J`` whose diagonal gives kappa, and a description.
    """
    from .robots import forward_kinematics_np, inverse_kinematics_np, jacobian_np, rigid_terms_np

    robot, ctrl = scenario.robot, scenario.controller
    n = robot.n
    lengths = robot.links.length
    if q is None:
        if n != 2:
            raise ConfigError(
                f"give the configuration q explicitly for a {n}-link robot (the default, the "
                "inverse kinematics of the reference centre, needs 2 links)"
            )
        centre = np.asarray(scenario.trajectory.center, dtype=float)
        qv = np.asarray(inverse_kinematics_np(lengths, centre), dtype=float)
        desc = (
            f"the reference centre X = ({centre[0]:g}, {centre[1]:g}) m, q = "
            f"({', '.join(f'{v:.4f}' for v in qv)}) rad (elbow q2 in (0, pi))"
        )
    else:
        qv = np.asarray([real(f"q[{i}]", v) for i, v in enumerate(q)], dtype=float)
        if qv.size != n:
            raise ConfigError(f"q must have {n} values (one per joint); got {qv.size}")
        desc = f"q = ({', '.join(f'{v:.4f}' for v in qv)}) rad"
    D, _, _ = rigid_terms_np(robot.links, qv, np.zeros(n))
    d = np.diag(np.asarray(D, dtype=float))
    config: dict[str, Any] = {
        "description": desc,
        "q_rad": qv,
        "X_m": np.asarray(forward_kinematics_np(lengths, qv), dtype=float),
        "link_inertia_d": d,
    }
    if ctrl.space == "task":
        J = np.asarray(jacobian_np(lengths, qv), dtype=float)
        J_hat = np.asarray(jacobian_np(ctrl.link_lengths, qv), dtype=float)
        M = np.linalg.solve(J_hat, J)
        kappa = np.diag(M)
        config["J_hat_inv_J"] = M
    else:
        kappa = np.ones(n)
    config["kappa"] = kappa
    m = robot.motors
    out = []
    for j in range(n):
        plant = JointPlant(
            R=m.R[j], L=m.L[j], k_m=m.k_m[j], k_b=m.k_b[j], J_m=m.J_m[j], B_m=m.B_m[j],
            K=m.K[j], r=m.r[j], d=float(d[j]),
        )
        gains = InnerGains(
            c1=ctrl.c1, rho=ctrl.rho, epsilon=ctrl.epsilon, R_hat=ctrl.R_hat[j],
            k_b_hat=ctrl.kb_hat[j],
        )
        outer = OuterGains(
            kd=ctrl.kd, kp=ctrl.kp, ki=ctrl.ki, gamma=ctrl.gamma, kappa=float(kappa[j])
        )
        out.append((plant, gains, outer))
    return tuple(out), config


def analyse(
    scenario: Any,
    *,
    q: Sequence[float] | None = None,
    min_damping: float = DEFAULT_MIN_DAMPING,
    inner_min_damping: float = DEFAULT_INNER_MIN_DAMPING,
    h: float | None = None,
    **options: Any,
) -> DesignCheck:
    """The design check of every joint of a scenario (:func:`check_joint`, :func:`joint_models`).

    Parameters
    ----------
    scenario : Scenario or str
        A scenario, or a name/path for :func:`fracctl.scenario.load_scenario`.
    q : sequence of float, optional
        Representative configuration (default: the reference circle's centre).
    min_damping, inner_min_damping : float
        Thresholds of "poorly damped" (defaults 0.4 and 0.1).
    h : float, optional
        Controller sample period [s]; default the scenario's ``sim.h`` (the simulated
        controller holds its voltage over each step); 0 for a continuous controller.
    **options
        Passed to :func:`fracctl.stability.check_stability`.
    """
    if isinstance(scenario, str):
        from .scenario import load_scenario

        scenario = load_scenario(scenario)
    models, config = joint_models(scenario, q)
    hh = _sample_period(scenario.sim.h if h is None else h)
    joints = tuple(
        check_joint(
            plant, inner, outer, joint=j + 1, min_damping=min_damping,
            inner_min_damping=inner_min_damping, h=hh, **options,
        )
        for j, (plant, inner, outer) in enumerate(models)
    )
    return DesignCheck(
        scenario.name, joints, config, float(min_damping), float(inner_min_damping), hh
    )
