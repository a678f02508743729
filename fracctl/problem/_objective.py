"""What the tuner minimises and what it must respect.

An :class:`Objective` names one metric of a simulation (default ``"itae"``: the integral of
time times the absolute tracking error, task space for a task-space scenario) and a tuple of
:class:`Constraint` on other metrics (:func:`default_objective`: voltage, saturation,
chatter and divergence); candidates are ranked by a tiered cost.

Details: ``docs/methods-tuning.md``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from .._support.validate import real
from ..errors import ConfigError
from . import _metrics as mk
from ._metrics import CHATTER_LIMIT

__all__ = [
    "Constraint",
    "Objective",
    "default_objective",
    "as_objective",
    "parse_constraint",
    "TIER_INFEASIBLE",
    "TIER_FAILED",
    "TIER_REJECTED",
    "DEFAULT_CHATTER_MAX",
    "split_gate_constraints",
]

TIER_INFEASIBLE = 1.0
TIER_FAILED = 1.0e4
TIER_REJECTED = 1.0e5
_CAP = 1.0e3

#: Default upper bound of the chatter metric: :data:`fracctl.metrics.CHATTER_LIMIT`.
DEFAULT_CHATTER_MAX = CHATTER_LIMIT

_OPS = ("<=", ">=", "==")


@dataclass(frozen=True)
class Constraint:
    """``metric op limit`` on a simulation metric.

    Parameters
    ----------
    metric : str
        Key of ``SimResult.metrics``.
    op : {"<=", ">=", "=="}
    limit : float or bool
    """

    metric: str
    op: str
    limit: float | bool

    def __post_init__(self) -> None:
        if not isinstance(self.metric, str) or not self.metric:
            raise ConfigError(f"constraint metric must be a non-empty string; got {self.metric!r}")
        if self.op not in _OPS:
            raise ConfigError(f"constraint operator must be one of {_OPS}; got {self.op!r}")
        if not isinstance(self.limit, bool):
            object.__setattr__(self, "limit", real(f"limit of {self.metric}", self.limit))

    def violation(self, metrics: Mapping[str, Any]) -> float:
        """Relative violation (0 when met, > 0 when broken, inf when the metric is missing)."""
        if self.metric not in metrics:
            raise ConfigError(
                f"constraint on unknown metric {self.metric!r}; available: {sorted(metrics)}"
            )
        value = metrics[self.metric]
        if isinstance(self.limit, bool) or self.op == "==":
            return 0.0 if _as_float(value) == _as_float(self.limit) else 1.0
        x = _as_float(value)
        if not math.isfinite(x):
            return math.inf
        lim = float(self.limit)
        excess = x - lim if self.op == "<=" else lim - x
        if excess <= 0:
            return 0.0
        return excess / max(abs(lim), 1e-3) if lim != 0 else excess

    def __str__(self) -> str:
        return f"{self.metric} {self.op} {self.limit:g}" if not isinstance(
            self.limit, bool) else f"{self.metric} {self.op} {self.limit}"

    def to_dict(self) -> dict:
        """JSON-able description."""
        return {"metric": self.metric, "op": self.op, "limit": self.limit}


def _as_float(value: Any) -> float:
    if isinstance(value, bool):
        return 1.0 if value else 0.0
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan


@dataclass(frozen=True)
class Objective:
    """The metric to minimise and the constraints to meet.

    Parameters
    ----------
    metric : str
        Key of ``SimResult.metrics`` to minimise (default ``"itae"``).
    constraints : tuple of Constraint
    scale : float or None
        ``J0`` of the feasible tier ``J / (J + J0)``; ``None``: the reference (paper) value
        measured in the same run (falls back to 1).
    """

    metric: str = mk.ITAE
    constraints: tuple[Constraint, ...] = field(default=())
    scale: float | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.metric, str) or not self.metric:
            raise ConfigError(f"objective metric must be a non-empty string; got {self.metric!r}")
        cons = tuple(self.constraints)
        for c in cons:
            if not isinstance(c, Constraint):
                raise ConfigError(f"constraints must be Constraint objects; got {c!r}")
        object.__setattr__(self, "constraints", cons)
        if self.scale is not None:
            s = real("objective scale", self.scale)
            if s <= 0:
                raise ConfigError(f"objective scale must be > 0; got {s!r}")

    def violations(self, metrics: Mapping[str, Any]) -> dict[str, float]:
        """Relative violation of every constraint, keyed by ``str(constraint)``."""
        return {str(c): c.violation(metrics) for c in self.constraints}

    def value(self, metrics: Mapping[str, Any]) -> float:
        """The objective metric as a float (nan when absent or not a number)."""
        if self.metric not in metrics:
            raise ConfigError(
                f"objective metric {self.metric!r} is not a simulation metric; "
                f"available: {sorted(metrics)}"
            )
        return _as_float(metrics[self.metric])

    def score(self, metrics: Mapping[str, Any], scale: float = 1.0) -> tuple[str, float, dict]:
        """Return ``(status, cost, violations)`` for a simulated candidate (see module doc)."""
        viol = self.violations(metrics)
        diverged = bool(metrics.get(mk.DIVERGED, False))
        j = self.value(metrics)
        if diverged or not math.isfinite(j):
            return "diverged", TIER_FAILED, viol
        total = sum(viol.values())
        if total > 0:
            return "infeasible", TIER_INFEASIBLE + min(total, _CAP), viol
        j0 = self.scale if self.scale is not None else scale
        j = max(j, 0.0)
        return "feasible", j / (j + j0), viol

    def to_dict(self) -> dict:
        """JSON-able description."""
        return {
            "metric": self.metric,
            "constraints": [c.to_dict() for c in self.constraints],
            "scale": self.scale,
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Objective:
        """Inverse of :meth:`to_dict` (e.g. from a history header)."""
        try:
            cons = tuple(Constraint(c["metric"], c["op"], c["limit"])
                         for c in d.get("constraints", ()))
            return cls(d["metric"], cons, d.get("scale"))
        except (KeyError, TypeError) as exc:
            raise ConfigError(f"not an objective description: {d!r}") from exc

    def with_constraints(self, extra: tuple[Constraint, ...]) -> Objective:
        """A copy where each of ``extra`` replaces the constraint on the same metric (or is
        added)."""
        metrics = {c.metric for c in extra}
        kept = tuple(c for c in self.constraints if c.metric not in metrics)
        return Objective(self.metric, kept + tuple(extra), self.scale)


def rejected_cost(shortfall: float) -> float:
    """Cost of a candidate rejected by the stability tests, smooth in its margins.

    ``shortfall`` is the sum over the tests of ``max(0, (threshold - margin) / threshold)``.
    """
    if not math.isfinite(shortfall):
        return TIER_REJECTED + _CAP
    return TIER_REJECTED + min(max(shortfall, 0.0), _CAP)


def default_objective(v_max: float, chatter_max: float = DEFAULT_CHATTER_MAX) -> Objective:
    """ITAE subject to the default constraints (module docstring)."""
    v_max = real("v_max", v_max)
    return Objective(
        mk.ITAE,
        (
            Constraint(mk.U_PEAK_SS_V, "<=", v_max),
            Constraint(mk.SATURATED_FRACTION_SS, "<=", 0.0),
            Constraint(mk.CHATTER, "<=", chatter_max),
            Constraint(mk.DIVERGED, "==", False),
        ),
    )


def parse_constraint(text: str) -> Constraint:
    """``"u_peak_ss_V<=30"``, ``"chatter <= 2"``, ``"diverged==false"`` -> Constraint."""
    for op in _OPS:
        if op in text:
            metric, _, value = text.partition(op)
            metric, value = metric.strip(), value.strip()
            if not metric or not value:
                break
            low = value.lower()
            if low in ("true", "false"):
                return Constraint(metric, op, low == "true")
            try:
                return Constraint(metric, op, float(value))
            except ValueError:
                raise ConfigError(f"constraint {text!r}: the limit must be a number or "
                                  f"true/false; got {value!r}") from None
    raise ConfigError(f"constraint must read METRIC<=LIMIT, METRIC>=LIMIT or METRIC==LIMIT; "
                      f"got {text!r}")


def as_objective(spec: object, v_max: float | None = None, *,
                 base: Objective | None = None) -> Objective:
    """Build an :class:`Objective` from ``None`` (default), a metric name or an Objective.

    The default (and a bare metric name's constraints) is ``base`` (a plant's
    ``default_objective()``) when given, else :func:`default_objective` of ``v_max``.
    """
    if isinstance(spec, Objective):
        return spec
    if spec is None or isinstance(spec, str):
        if base is None:
            base = Objective(mk.ITAE, (Constraint(mk.DIVERGED, "==", False),)) \
                if v_max is None else default_objective(v_max)
        return base if spec is None else Objective(spec, base.constraints)
    raise ConfigError(f"objective must be None, a metric name or an Objective; got {spec!r}")


def split_gate_constraints(objective: Objective, defaults: Mapping[str, float]
                           ) -> tuple[Objective, Objective, dict[str, float]]:
    """Separate the constraints a plant's robust gate decides (``defaults``: name -> default
    lower limit, e.g. ``{"damping": 0.02, "inner_damping": 0.02}`` of the robot's design check)
    from the simulated ones.

    Returns ``(full, simulated, limits)``: ``full`` is ``objective`` with every gate
    constraint it lacks added at its default (what ``tuning.json`` records), ``simulated`` the
    objective without them (what scores a simulation), ``limits`` ``{name: lower limit}``.
    A gate constraint must read ``name >= limit`` (ConfigError otherwise).
    """
    limits = dict(defaults)
    for c in objective.constraints:
        if c.metric not in defaults:
            continue
        if c.op != ">=" or isinstance(c.limit, bool):
            raise ConfigError(f"constraint {c}: {c.metric} is a lower limit of the design "
                              f"check; write it as '{c.metric}>=VALUE'")
        if not -1.0 <= float(c.limit) < 1.0:
            raise ConfigError(f"constraint {c}: a damping limit must be in [-1, 1); "
                              f"got {c.limit:g}")
        limits[c.metric] = float(c.limit)
    sim = tuple(c for c in objective.constraints if c.metric not in defaults)
    gate = tuple(Constraint(n, ">=", v) for n, v in limits.items())
    full = Objective(objective.metric, sim + gate, objective.scale)
    return full, Objective(objective.metric, sim, objective.scale), limits
