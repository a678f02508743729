"""Synthetic SimResult-shaped runs built from closed forms (for plotting and report tests).

The reference is the paper's circle (centre (0.35, 0.35) m, radius 0.15 m, period 10 s).  The
"measured" end effector is X = X_d / kappa, the kinematic error of a controller that believes
the links are kappa times their length (paper notes, section 3), so

    ||X_d - X|| = (1/kappa - 1) ||X_d||,   max over a lap = (1/kappa - 1) (|c| + r),
    RMS over [t_ss, T] = (1/kappa - 1) sqrt(|c|^2 + r^2 + 2 r mean(c . [cos wt, sin wt])).

The joint error is q - q_d = (A + B exp(-t/tau)) [cos(W t), sin(W t)], whose norm is
A + B exp(-t/tau) exactly.  The demand is v = V0 exp(-t/tau_v) + a sin(2 pi t) on joint 1, and
u = clip(v, -v_max, v_max).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np

CENTRE = np.array([0.35, 0.35])
RADIUS = 0.15
PERIOD = 10.0
A_JS, B_JS, TAU_JS, W_JS = 3e-3, 0.05, 0.5, 2.0
V0, TAU_V, A_V = 1500.0, 0.01, 12.0


@dataclass(frozen=True)
class Controller:
    space: str = "joint"
    v_max: float = 40.0
    kd: float = 70.0
    kp: float = 1400.0
    ki: float = 2000.0
    gamma: float = 0.8


@dataclass(frozen=True)
class Sim:
    h: float = 1e-3
    duration: float = 20.0
    t_ss: float = 5.0


@dataclass(frozen=True)
class Robot:
    l1: float = 1.0
    l2: float = 1.0
    R: tuple = (1.6, 1.6)


@dataclass(frozen=True)
class Scenario:
    name: str = "paper-sim1"
    controller: Controller = field(default_factory=Controller)
    sim: Sim = field(default_factory=Sim)
    robot: Robot = field(default_factory=Robot)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class PaperStability:
    """Stands in for the StabilityReport of the paper's polynomial (the fields reports read)."""

    verdict: str
    stable: bool
    sheets: int
    margin: float
    method: str
    reason: str
    roots: tuple[complex, ...]

    def to_dict(self) -> dict[str, Any]:
        return {**asdict(self), "roots": list(self.roots)}


@dataclass(frozen=True)
class Result:
    scenario: Scenario
    t: np.ndarray
    signals: dict
    metrics: dict
    stability: PaperStability
    timings: dict

    def to_dict(self) -> dict[str, Any]:
        return {
            "scenario": self.scenario.to_dict(),
            "metrics": self.metrics,
            "stability": {"paper": self.stability.to_dict()},
            "timings": self.timings,
        }


def closed_form_metrics(
    kappa: float, t_ss: float, v_max: float, duration: float
) -> dict[str, Any]:
    """The metrics of :func:`make_result`, from the closed forms above.

    The steady state [t_ss, duration] must contain t = 1.25 s + k PERIOD, where ||X_d|| peaks.
    """
    g = 1.0 / kappa - 1.0
    c = float(np.hypot(*CENTRE))
    w = 2.0 * math.pi / PERIOD
    a, b = t_ss, duration
    mean_dot = (CENTRE[0] * (math.sin(w * b) - math.sin(w * a))
                - CENTRE[1] * (math.cos(w * b) - math.cos(w * a))) / (w * (b - a))
    return {
        "ts_error_max_ss_m": g * (c + RADIUS),
        "ts_error_rms_ss_m": g * math.sqrt(c * c + RADIUS**2 + 2 * RADIUS * mean_dot),
        "js_error_max_ss_rad": A_JS + B_JS * math.exp(-t_ss / TAU_JS),
        "u_peak_V": v_max,
        "v_demand_peak_V": V0,
        "saturated_fraction_ss": 0.0,
        "chatter": 0.2,
        "diverged": False,
    }


def make_result(
    *, name: str = "paper-sim1", space: str = "joint", kappa: float = 0.9, n: int = 20001,
    duration: float = 20.0, t_ss: float = 5.0, v_max: float = 40.0, verdict: str = "stable",
    **metric_overrides: Any,
) -> Result:
    """A SimResult-shaped run with the closed-form signals of the module docstring."""
    t = np.linspace(0.0, duration, n)
    w = 2.0 * math.pi / PERIOD
    ring = np.stack([np.cos(w * t), np.sin(w * t)], axis=1)
    Xd = CENTRE + RADIUS * ring
    X = Xd / kappa
    q_d = np.stack([0.3 + 0.2 * np.sin(w * t), 1.2 + 0.1 * np.cos(w * t)], axis=1)
    amp = A_JS + B_JS * np.exp(-t / TAU_JS)
    q = q_d + amp[:, None] * np.stack([np.cos(W_JS * t), np.sin(W_JS * t)], axis=1)
    v = np.stack([V0 * np.exp(-t / TAU_V) + A_V * np.sin(2 * math.pi * t),
                  -0.5 * A_V * np.sin(2 * math.pi * t)], axis=1)
    u = np.clip(v, -v_max, v_max)
    zeros = np.zeros_like(q)
    signals = {
        "q": q, "q_dot": zeros, "theta": q / 0.02, "theta_dot": zeros, "current": zeros,
        "q_d": q_d, "theta_d": q_d / 0.02, "u": u, "v": v, "X": X, "X_d": Xd,
    }
    metrics = closed_form_metrics(kappa, t_ss, v_max, duration)
    metrics.update(metric_overrides)
    stability = PaperStability(verdict, verdict == "stable", 5, 0.3051, "commensurate (Matignon)",
                               "all principal-sheet roots have |arg w| > pi/(2m)",
                               (complex(0.8842, 0.6303), complex(0.8842, -0.6303)))
    scenario = Scenario(name=name, controller=Controller(space=space, v_max=v_max),
                        sim=Sim(h=duration / (n - 1), duration=duration, t_ss=t_ss))
    timings = {"compile_s": 0.5, "run_s": 0.25, "total_s": 0.75}
    return Result(scenario, t, signals, metrics, stability, timings)


def with_scenario(result: Result, **changes: Any) -> Result:
    return replace(result, scenario=replace(result.scenario, **changes))
