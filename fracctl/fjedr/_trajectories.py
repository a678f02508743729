"""Task-space references X_d(t) for the simulations of section 7.

The paper's reference is a circle of radius 0.15 m centred at (0.35, 0.35) m; its period and
direction are not given.  The default (docs/paper-notes.md §3) is counter-clockwise from
(0.50, 0.35) with a period of 10 s.  A radius of 0 gives a fixed set point.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .._support.validate import positive, real
from ..errors import ConfigError

__all__ = ["Circle"]


@dataclass(frozen=True)
class Circle:
    """Circular task-space path ``X_d(t) = c + rho (cos w(t), sin w(t))``.

    ``w(t) = phase + direction * 2 pi t / period``.

    Parameters
    ----------
    center : tuple of float
        Centre (x, y) [m]; default (0.35, 0.35).
    radius : float
        Radius [m] (>= 0); default 0.15.
    period : float
        Time for one lap [s] (> 0); default 10.
    phase : float
        Angle of the starting point [rad]; default 0, i.e. start at (0.50, 0.35).
    direction : int
        +1 counter-clockwise (default), -1 clockwise.
    plane : str
        For a 3-D centre (the tip of a URDF arm), the two coordinates the circle turns in,
        from the first towards the second: ``"xy"`` (default, a horizontal circle), ``"xz"``
        or ``"yz"``; the third coordinate stays at the centre's.  A 2-D centre needs "xy".
    """

    center: tuple[float, ...] = (0.35, 0.35)
    radius: float = 0.15
    period: float = 10.0
    phase: float = 0.0
    direction: int = 1
    plane: str = "xy"

    def __post_init__(self) -> None:
        c = tuple(self.center)
        if len(c) not in (2, 3):
            raise ConfigError(
                f"trajectory.center must have 2 values (x, y) or 3 (x, y, z); got {list(c)}"
            )
        planes = ("xy",) if len(c) == 2 else ("xy", "xz", "yz")
        if self.plane not in planes:
            raise ConfigError(
                f"trajectory.plane must be one of {planes} for a {len(c)}-D centre; got "
                f"{self.plane!r}"
            )
        object.__setattr__(
            self, "center", tuple(real(f"trajectory.center[{i}]", v) for i, v in enumerate(c))
        )
        rad = real("trajectory.radius", self.radius)
        if rad < 0:
            raise ConfigError(f"trajectory.radius must be >= 0; got {rad!r}")
        object.__setattr__(self, "radius", rad)
        object.__setattr__(self, "period", positive("trajectory.period", self.period))
        object.__setattr__(self, "phase", real("trajectory.phase", self.phase))
        if self.direction not in (1, -1) or isinstance(self.direction, bool):
            raise ConfigError(f"trajectory.direction must be 1 or -1; got {self.direction!r}")

    @property
    def omega(self) -> float:
        """Signed angular rate [rad/s]."""
        return self.direction * 2 * math.pi / self.period

    def vector(self) -> np.ndarray:
        """Numeric parameters (the compiled simulator's): ``[cx, cy, radius, omega, phase]``
        for a 2-D centre; ``[c (3), u (3), v (3), radius, omega, phase]`` for a 3-D one, with
        u, v the unit vectors of ``plane`` (``X_d = c + rho (u cos w + v sin w)``)."""
        tail = [self.radius, self.omega, self.phase]
        if len(self.center) == 2:
            return np.array([*self.center, *tail])
        eye = np.eye(3)
        u, v = ("xyz".index(k) for k in self.plane)
        return np.array([*self.center, *eye[u], *eye[v], *tail])

    def evaluate(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return ``(X_d, X_d_dot, X_d_ddot)`` at times ``t`` (arrays (..., m), m = 2 or 3)."""
        return evaluate_np(self.vector(), t)


def evaluate_np(p: np.ndarray, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """NumPy circle from the parameter vector of :meth:`Circle.vector`."""
    t = np.asarray(t, dtype=float)
    p = np.asarray(p, dtype=float)
    if p.size == 12:
        c0, u, v = p[:3], p[3:6], p[6:9]
        rad, w, ph = (float(x) for x in p[9:])
        a = (ph + w * t)[..., None]
        co, si = np.cos(a), np.sin(a)
        X = c0 + rad * (u * co + v * si)
        return X, rad * w * (v * co - u * si), -rad * w * w * (u * co + v * si)
    cx, cy, rad, w, ph = (float(v) for v in p)
    a = ph + w * t
    c, s = np.cos(a), np.sin(a)
    X = np.stack([cx + rad * c, cy + rad * s], axis=-1)
    Xd = np.stack([-rad * w * s, rad * w * c], axis=-1)
    Xdd = np.stack([-rad * w * w * c, -rad * w * w * s], axis=-1)
    return X, Xd, Xdd


def evaluate_casadi(p, t):
    """CasADi circle from the parameter vector of :meth:`Circle.vector` (symbols)."""
    size = p.shape[0] if hasattr(p, "shape") else len(p)
    if size == 12:
        c0, u, v = (ca.vertcat(*[p[i] for i in range(k, k + 3)]) for k in (0, 3, 6))
        a = p[11] + p[10] * t
        co, si = ca.cos(a), ca.sin(a)
        return c0 + p[9] * (u * co + v * si), p[9] * p[10] * (v * co - u * si)
    a = p[4] + p[3] * t
    c, s = ca.cos(a), ca.sin(a)
    X = ca.vertcat(p[0] + p[2] * c, p[1] + p[2] * s)
    Xd = ca.vertcat(-p[2] * p[3] * s, p[2] * p[3] * c)
    return X, Xd
