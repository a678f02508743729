"""What the design check is about: one joint's plant and gains, and the modes it reports.

Frozen dataclasses of plain numbers: :class:`JointPlant` (eqs 6-8 for one joint),
:class:`InnerGains` (the sliding-mode law (13), (20)), :class:`OuterGains` (the FO-PID^gamma
law (21)/(50) with the task-space gain kappa), and :class:`Mode` (an eigenvalue or s-plane root
with its natural frequency and damping ratio).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from ..._support.validate import in_range, positive, real
from ...errors import ConfigError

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
        """sqrt(k_m k_b / (L J_m)) [rad/s] (docs/paper-notes.md §5)."""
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
    kb_hat : float
        The controller's back-emf constant [V s/rad] (>= 0).
    """

    c1: float = 10.0
    rho: float = 2.0
    epsilon: float = 0.2
    R_hat: float = 1.44
    kb_hat: float = 0.234

    def __post_init__(self) -> None:
        _check_fields(self, "inner", nonneg=("rho", "R_hat", "kb_hat"))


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

