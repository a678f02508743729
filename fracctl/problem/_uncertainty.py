"""Plant-parameter uncertainty for Monte-Carlo studies: the one description.

Details: ``docs/reference-scenario.md``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

from .._support import validate as v
from ..errors import ConfigError
from ._metrics import CHATTER_LIMIT

__all__ = [
    "DISTRIBUTIONS",
    "PLANT_PARAMETERS",
    "DEFAULT_PLANT_PARAMETERS",
    "ParameterUncertainty",
    "Uncertainty",
    "as_uncertainty",
    "plant_uncertainty",
]

#: Uncertain parameters of the paper's plant (the table in the module docstring).
PLANT_PARAMETERS: tuple[str, ...] = (
    "links.mass",
    "links.inertia",
    "links.length",
    "links.com",
    "motors.K",
    "motors.r",
    "motors.J_m",
    "motors.B_m",
    "motors.k_m",
    "motors.L",
    "motors.R",
    "motors.k_b",
    "disturbance.amplitude",
)
#: The default list: every plant parameter but l_ci and the gear ratio.
DEFAULT_PLANT_PARAMETERS: tuple[str, ...] = tuple(
    k for k in PLANT_PARAMETERS if k not in ("links.com", "motors.r")
)

#: Supported distributions (see the module docstring).
DISTRIBUTIONS: tuple[str, ...] = ("uniform", "normal", "range")

_TOP_KEYS = (
    "percent",
    "distribution",
    "parameters",
    "saturation_threshold",
    "chatter_threshold",
)
_PARAM_KEYS = ("distribution", "percent", "low", "high")


def _percent(name: str, value: object) -> float:
    return v.in_range(f"{name} (percent)", value, 0.0, 100.0, lo_closed=True)


@dataclass(frozen=True)
class ParameterUncertainty:
    """The distribution of one plant parameter (each joint drawn independently).

    Parameters
    ----------
    name : str
        Parameter name, one of the plant's uncertain parameters (see ``Uncertainty``).
    distribution : {"uniform", "normal", "range"}
        See the module docstring.
    percent : float
        Half-width (uniform) or standard deviation (normal) in percent of the nominal value,
        in [0, 100).
    low, high : float, optional
        Absolute bounds of the ``range`` distribution, ``low <= high``.
    """

    name: str
    distribution: str = "uniform"
    percent: float = 10.0
    low: float | None = None
    high: float | None = None

    def __post_init__(self) -> None:
        if self.distribution not in DISTRIBUTIONS:
            raise ConfigError(
                f"uncertainty.{self.name}.distribution must be one of {list(DISTRIBUTIONS)}; "
                f"got {self.distribution!r}"
            )
        object.__setattr__(self, "percent", _percent(f"uncertainty.{self.name}", self.percent))
        if self.distribution == "normal" and 3.0 * self.percent >= 100.0:
            raise ConfigError(
                f"uncertainty.{self.name}: a normal spread needs 3 * percent < 100 so the "
                f"parameter keeps its sign; got percent = {self.percent:g}"
            )
        if self.distribution != "range" and (self.low is not None or self.high is not None):
            raise ConfigError(
                f"uncertainty.{self.name}: low / high are the bounds of distribution 'range'; "
                f"got them with distribution {self.distribution!r} (add distribution = "
                f"\"range\", or give percent instead)"
            )
        if self.distribution == "range":
            if self.low is None or self.high is None:
                raise ConfigError(
                    f"uncertainty.{self.name}: distribution 'range' needs both low and high"
                )
            lo = v.real(f"uncertainty.{self.name}.low", self.low)
            hi = v.real(f"uncertainty.{self.name}.high", self.high)
            if lo > hi:
                raise ConfigError(
                    f"uncertainty.{self.name}: low must be <= high; got low = {lo:g}, "
                    f"high = {hi:g}"
                )
            object.__setattr__(self, "low", lo)
            object.__setattr__(self, "high", hi)

    def to_dict(self) -> dict[str, Any]:
        """The parameter's TOML/JSON table: distribution and percent, or low and high."""
        out: dict[str, Any] = {"distribution": self.distribution}
        if self.distribution == "range":
            out.update(low=self.low, high=self.high)
        else:
            out["percent"] = self.percent
        return out

    def describe(self) -> str:
        """One line for reports, e.g. ``"R: uniform +-10 %"``."""
        if self.distribution == "uniform":
            return f"{self.name}: uniform +-{self.percent:g} %"
        if self.distribution == "normal":
            return f"{self.name}: normal, sd {self.percent:g} % (truncated at 3 sd)"
        return f"{self.name}: uniform on [{self.low:g}, {self.high:g}]"


@dataclass(frozen=True)
class Uncertainty:
    """The uncertain parameters of a Monte-Carlo study and the flags' thresholds.

    Parameters
    ----------
    parameters : tuple of ParameterUncertainty
        One entry per uncertain parameter, in a canonical order.
    saturation_threshold : float
        A sample counts as saturating when its steady-state saturated fraction (share of
        steps with |v| > v_max, eqs (23)-(24)) exceeds this value, in [0, 1).
    chatter_threshold : float
        A sample counts as chattering when its ``chatter`` metric exceeds this value (voltage
        reversals per second in the steady state). Default: the one chatter limit of
        simulate, tune and robust, :data:`fracctl.metrics.CHATTER_LIMIT`; a study may set its
        own.
    """

    parameters: tuple[ParameterUncertainty, ...] = ()
    saturation_threshold: float = 0.01
    chatter_threshold: float = CHATTER_LIMIT
    names: tuple[str, ...] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        names = tuple(p.name for p in self.parameters)
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ConfigError(f"uncertainty lists a parameter twice: {dup}")
        object.__setattr__(self, "names", names)
        object.__setattr__(
            self,
            "saturation_threshold",
            v.in_range(
                "uncertainty.saturation_threshold", self.saturation_threshold, 0.0, 1.0,
                lo_closed=True,
            ),
        )
        thr = v.real("uncertainty.chatter_threshold", self.chatter_threshold)
        if thr < 0:
            raise ConfigError(f"uncertainty.chatter_threshold must be >= 0; got {thr!r}")
        object.__setattr__(self, "chatter_threshold", thr)

    def __getitem__(self, name: str) -> ParameterUncertainty:
        for p in self.parameters:
            if p.name == name:
                return p
        raise KeyError(name)

    def check_names(self, known: Sequence[str]) -> Uncertainty:
        """Raise ConfigError naming any parameter that is not in ``known``; return self."""
        unknown = [n for n in self.names if n not in known]
        if unknown:
            raise ConfigError(
                f"unknown uncertain parameter {unknown[0]!r}; known parameters: {list(known)}"
            )
        return self

    def to_dict(self) -> dict[str, Any]:
        """The TOML/JSON form (per-parameter tables; see the module docstring)."""
        out: dict[str, Any] = {
            "parameters": list(self.names),
            "saturation_threshold": self.saturation_threshold,
            "chatter_threshold": self.chatter_threshold,
        }
        for p in self.parameters:
            out[p.name] = p.to_dict()
        return out

    @classmethod
    def from_dict(
        cls,
        data: Mapping[str, Any] | None,
        known: Sequence[str],
        defaults: Sequence[str] | None = None,
    ) -> Uncertainty:
        """Read the ``[uncertainty]`` table (module docstring); ``known`` are the model's
        parameter names.

        Missing entries take the defaults: the parameters ``defaults`` (default: every known
        parameter), the table's ``distribution`` (default uniform) and ``percent`` (default 10).

        Raises
        ------
        ConfigError
            Naming the key: an unknown parameter or key, a bad distribution or value.
        """
        if data is not None and not isinstance(data, Mapping):
            raise ConfigError(f"uncertainty must be a table; got {data!r}")
        data = dict(data or {})
        known = tuple(known)
        if "relative" in data:
            raise ConfigError(
                "uncertainty.relative (fractions per parameter) is not read any more; give "
                "per-parameter tables instead, e.g. [uncertainty.\"motors.R\"] percent = 10 "
                f"for relative = {{\"motors.R\" = 0.1}}; got relative = {data['relative']!r}"
            )
        for key, value in data.items():
            if key in _TOP_KEYS:
                continue
            if key not in known:
                raise ConfigError(
                    f"unknown uncertain parameter {key!r}; known parameters: {list(known)}"
                )
            if not isinstance(value, Mapping):
                raise ConfigError(
                    f"uncertainty.{key} must be a table (distribution, percent, low, high); "
                    f"got {value!r}"
                )
            for sub in value:
                if sub not in _PARAM_KEYS:
                    raise ConfigError(
                        f"unknown key uncertainty.{key}.{sub}; expected one of {list(_PARAM_KEYS)}"
                    )
        percent = _percent("uncertainty", data.get("percent", 10.0))
        distribution = data.get("distribution", "uniform")
        if distribution not in DISTRIBUTIONS:
            raise ConfigError(
                f"uncertainty.distribution must be one of {list(DISTRIBUTIONS)}; "
                f"got {distribution!r}"
            )
        names = data.get("parameters")
        if names is None:
            names = list(known if defaults is None else defaults)
        elif isinstance(names, str) or not isinstance(names, Sequence):
            raise ConfigError(f"uncertainty.parameters must be a list of names; got {names!r}")
        names = list(names)
        extra = [k for k in data if k not in _TOP_KEYS and k not in names]
        names += extra
        # canonical order: the plant's order, so that equal studies compare equal
        unknown = [n for n in names if n not in known]
        if unknown:
            raise ConfigError(
                f"unknown uncertain parameter {unknown[0]!r}; known parameters: {list(known)}"
            )
        params = []
        for name in known:
            if name not in names:
                continue
            spec = dict(data.get(name, {}))
            spec.setdefault("distribution", distribution)
            if spec["distribution"] != "range":
                spec.setdefault("percent", percent)
            params.append(ParameterUncertainty(name=name, **spec))
        kwargs = {k: data[k] for k in ("saturation_threshold", "chatter_threshold") if k in data}
        return cls(parameters=tuple(params), **kwargs)

    @classmethod
    def uniform(cls, percent: float, known: Sequence[str], **kwargs: Any) -> Uncertainty:
        """Every parameter in ``known`` uniform +-``percent`` %."""
        p = _percent("uncertainty", percent)
        return cls(parameters=tuple(ParameterUncertainty(n, "uniform", p) for n in known), **kwargs)

    def with_percent(self, percent: float) -> Uncertainty:
        """The same parameters, every relative spread set to ``percent``."""
        p = _percent("uncertainty", percent)
        return replace(
            self,
            parameters=tuple(
                q if q.distribution == "range" else replace(q, percent=p) for q in self.parameters
            ),
        )

    def describe(self) -> list[str]:
        """One line per uncertain parameter (:meth:`ParameterUncertainty.describe`)."""
        return [p.describe() for p in self.parameters]


def plant_uncertainty(data: Mapping[str, Any] | None = None) -> Uncertainty:
    """The ``[uncertainty]`` table of a scenario over :data:`PLANT_PARAMETERS`.

    ``None`` or ``{}`` gives the default: every parameter of :data:`DEFAULT_PLANT_PARAMETERS`
    uniform +-10 % (the paper's "10 % uncertainty"; the zero disturbance amplitude stays zero).
    """
    return Uncertainty.from_dict(data, PLANT_PARAMETERS, DEFAULT_PLANT_PARAMETERS)


def as_uncertainty(
    obj: Any, known: Sequence[str], defaults: Sequence[str] | None = None
) -> Uncertainty:
    """Coerce ``obj`` to an :class:`Uncertainty` over the plant parameters ``known``.

    ``obj`` may be an Uncertainty, ``None`` (the ``defaults`` parameters, or every known one,
    uniform +-10 %), a number (the same parameters uniform +-that percent), a mapping (the TOML
    table), or an object with ``to_dict()``.
    """
    if isinstance(obj, Uncertainty):
        return obj.check_names(known)
    if obj is None:
        return Uncertainty.from_dict({}, known, defaults)
    if isinstance(obj, bool):
        raise ConfigError(f"uncertainty must be a percent, a table or None; got {obj!r}")
    if isinstance(obj, int | float):
        if not math.isfinite(float(obj)):
            raise ConfigError(f"uncertainty percent must be finite; got {obj!r}")
        return Uncertainty.from_dict({"percent": obj}, known, defaults)
    if isinstance(obj, Mapping):
        return Uncertainty.from_dict(obj, known, defaults)
    if hasattr(obj, "to_dict"):
        return Uncertainty.from_dict(obj.to_dict(), known, defaults)
    raise ConfigError(f"uncertainty must be a percent, a table or None; got {obj!r}")
