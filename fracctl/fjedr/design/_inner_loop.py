"""The linearised inner loop of one joint: motor, current and the sliding-mode voltage law.

The motor (eqs 7-8) under the law (13), (20), linear inside the boundary layer and below the
voltage limit, with the link angle frozen or coupled on its spring, and optionally the
controller's zero-order hold as a half-sample Pade delay. The derivation of the matrices, the
characteristic quartic and the hidden requirement R_hat < R are in
``docs/methods-design-check.md`` and ``docs/paper-notes.md §5``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..._support.validate import real
from ...errors import ConfigError
from ._models import InnerGains, JointPlant, Mode, electromechanical_frequency, modes_of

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
        N_d     = (1 - tau s)(kb_hat s^2 + k_c s + a c1)

    with a = rho/epsilon and k_c = kb_hat c1 + a. For h = 0 (a continuous controller):
    E = s (L s + R - R_hat).
    """
    p, g = plant, gains
    a = g.rho / g.epsilon
    kc = g.kb_hat * g.c1 + a
    tau = _sample_period(h) / 4.0
    pn, pd = np.array([-tau, 1.0]), np.array([tau, 1.0])
    e_poly = np.polysub(
        np.polymul(np.polymul([1.0, 0.0], pd), [p.L, p.R]), np.polymul(pn, [g.R_hat, 0.0])
    )
    n_theta = np.polyadd(np.polymul(pn, [kc, a * g.c1]), np.polymul(pd, [p.k_b, 0.0, 0.0]))
    n_d = np.polymul(pn, [g.kb_hat, kc, a * g.c1])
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
    kc = g.kb_hat * g.c1 + a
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
    du[0], du[1] = kc, g.kb_hat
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
    quartic ``(L s + R - R_hat)(J_m s^2 + B_m s + r^2 K) s + k_m (k_b s^2 + (kb_hat c1 +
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
SWEEP_PARAMETERS = ("R_hat_ratio", "rho", "epsilon", "c1", "kb_hat_ratio")


@dataclass(frozen=True, eq=False)
class InnerSweep:
    """Inner-loop modes as a function of one parameter.

    Attributes
    ----------
    parameter : str
        One of ``R_hat_ratio`` (R_hat/R), ``rho``, ``epsilon``, ``c1``, ``kb_hat_ratio``.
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
        elif parameter == "kb_hat_ratio":
            gv = replace(gains, kb_hat=v * plant.k_b)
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

