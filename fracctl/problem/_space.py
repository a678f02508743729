"""The search space of the tuner: named, bounded, scaled parameters.

A :class:`SearchSpace` is a tuple of :class:`Parameter` objects.  The optimiser works in the
unit cube ``u in [0, 1]^n``; each parameter maps ``u`` to its value linearly or logarithmically
and rounds it (a grid step, or a number of significant digits), so that every candidate the
tuner evaluates is a short, exactly reproducible set of numbers (the key of the history and
the values written to ``tuned.toml``).

Details: ``docs/methods-tuning.md``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from .._support.validate import real
from ..errors import ConfigError

__all__ = [
    "Parameter",
    "SearchSpace",
    "OUTER",
    "INNER",
    "ESTIMATES",
    "DEFAULT_PARAMETERS",
    "ROBUST_PARAMETERS",
    "ROBUST_GAMMA",
    "PRESETS",
    "default_space",
    "as_space",
    "candidate_key",
]

#: Outer-loop gains (FO-PID^gamma, eqs (21)/(50)).
OUTER: tuple[str, ...] = ("kd", "kp", "ki", "gamma")
#: Inner-loop (SMC) parameters, eqs (13), (20).
INNER: tuple[str, ...] = ("c1", "rho", "epsilon")
#: The controller's motor-model estimates as fractions of the nominal motor (eq (20)).
ESTIMATES: tuple[str, ...] = ("R_hat_frac", "kb_hat_frac")

_SCALES = ("log", "linear")


@dataclass(frozen=True)
class Parameter:
    """One tuned parameter.

    Parameters
    ----------
    name : str
        Parameter name (one of :data:`OUTER` + :data:`INNER` for the built-in problem).
    lo, hi : float
        Bounds, ``lo < hi``; ``lo > 0`` on a log scale.
    scale : {"log", "linear"}
        How the unit interval maps to ``[lo, hi]``.
    step : float or None
        Grid step: values are ``lo + k * step`` (linear scale only).  ``None``: no grid.
    digits : int
        Significant digits kept when there is no grid (default 4).
    domain : tuple of float, optional
        Open interval the value must lie in (e.g. ``(0, 1)`` for gamma); bounds outside it are
        rejected.
    """

    name: str
    lo: float
    hi: float
    scale: str = "log"
    step: float | None = None
    digits: int = 4
    domain: tuple[float, float] = (0.0, math.inf)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ConfigError(f"parameter name must be a non-empty string; got {self.name!r}")
        lo = real(f"lower bound of {self.name}", self.lo)
        hi = real(f"upper bound of {self.name}", self.hi)
        if lo == hi:
            raise ConfigError(
                f"bounds of {self.name} are empty: lo == hi == {lo!r}; give lo < hi "
                "(to fix a parameter, leave it out of the space and set it in the scenario)"
            )
        if lo > hi:
            raise ConfigError(
                f"bounds of {self.name} are reversed: lo = {lo!r} > hi = {hi!r}; give lo < hi"
            )
        dlo, dhi = self.domain
        if not (lo > dlo and hi < dhi):
            raise ConfigError(
                f"bounds of {self.name} must lie inside ({dlo:g}, {dhi:g}); got [{lo:g}, {hi:g}]"
            )
        if self.scale not in _SCALES:
            raise ConfigError(f"scale of {self.name} must be one of {_SCALES}; got {self.scale!r}")
        if self.scale == "log" and lo <= 0:
            raise ConfigError(f"log-scaled {self.name} needs lo > 0; got lo = {lo!r}")
        if self.step is not None:
            step = real(f"grid step of {self.name}", self.step)
            if self.scale != "linear":
                raise ConfigError(f"a grid step needs scale='linear' ({self.name})")
            if not 0 < step <= hi - lo:
                raise ConfigError(
                    f"grid step of {self.name} must be in (0, hi - lo] = (0, {hi - lo:g}]; "
                    f"got {step!r}"
                )
            object.__setattr__(self, "step", step)
        if not isinstance(self.digits, int) or not 1 <= self.digits <= 15:
            raise ConfigError(f"digits of {self.name} must be an integer in [1, 15]; "
                              f"got {self.digits!r}")
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)

    # -- mapping between the unit interval and values ------------------------------------
    def decode(self, u: float) -> float:
        """Map ``u`` in [0, 1] (clipped) to a rounded value in [lo, hi]."""
        u = min(max(float(u), 0.0), 1.0)
        if self.scale == "log":
            value = math.exp(math.log(self.lo) + u * (math.log(self.hi) - math.log(self.lo)))
        else:
            value = self.lo + u * (self.hi - self.lo)
        return self.round(value)

    def encode(self, value: float) -> float:
        """Map a value to the unit interval (clipped to [0, 1])."""
        value = float(value)
        if self.scale == "log":
            u = (math.log(max(value, 1e-300)) - math.log(self.lo)) / (
                math.log(self.hi) - math.log(self.lo)
            )
        else:
            u = (value - self.lo) / (self.hi - self.lo)
        return min(max(u, 0.0), 1.0)

    def round(self, value: float) -> float:
        """Round a value to the parameter's grid or significant digits, inside [lo, hi]."""
        if self.step is not None:
            k = round((value - self.lo) / self.step)
            kmax = math.floor((self.hi - self.lo) / self.step + 1e-9)
            k = min(max(k, 0), kmax)
            out = self.lo + k * self.step
            # tidy binary noise: keep as many decimals as lo and step need
            decimals = max(_decimals(self.lo), _decimals(self.step))
            return float(round(out, decimals))
        if value == 0:
            return 0.0
        out = float(f"{value:.{self.digits - 1}e}")
        return min(max(out, self.lo), self.hi)

    def contains(self, value: float) -> bool:
        """True when ``lo <= value <= hi``."""
        return self.lo <= float(value) <= self.hi

    def to_dict(self) -> dict:
        """JSON-able description."""
        return {
            "name": self.name,
            "lo": self.lo,
            "hi": self.hi,
            "scale": self.scale,
            "step": self.step,
            "digits": self.digits,
        }


def _decimals(x: float) -> int:
    text = f"{x:.12g}"
    if "e" in text:
        mant, exp = text.split("e")
        return max(0, len(mant.split(".")[1]) if "." in mant else 0) - int(exp)
    return len(text.split(".")[1]) if "." in text else 0


#: Domain of each known parameter (open intervals).
DOMAINS: dict[str, tuple[float, float]] = {
    "kd": (0.0, math.inf),
    "kp": (0.0, math.inf),
    "ki": (0.0, math.inf),
    "gamma": (0.0, 1.0),
    "c1": (0.0, math.inf),
    "rho": (0.0, math.inf),
    "epsilon": (0.0, math.inf),
    "R_hat_frac": (0.0, math.inf),
    "kb_hat_frac": (0.0, math.inf),
}

#: Default parameters (see the module docstring for the reasons behind each bound).
DEFAULT_PARAMETERS: dict[str, Parameter] = {
    "kd": Parameter("kd", 5.0, 2000.0, "log"),
    "kp": Parameter("kp", 5.0, 2.0e4, "log"),
    "ki": Parameter("ki", 50.0, 2.0e5, "log"),
    "gamma": Parameter("gamma", 0.1, 0.9, "linear", step=0.05, domain=(0.0, 1.0)),
    "c1": Parameter("c1", 1.0, 200.0, "log"),
    "rho": Parameter("rho", 0.5, 3.0, "linear", digits=3),
    "epsilon": Parameter("epsilon", 0.02, 1.0, "log", digits=3),
    "R_hat_frac": Parameter("R_hat_frac", 0.3, 1.0, "linear", digits=3),
    "kb_hat_frac": Parameter("kb_hat_frac", 0.5, 1.5, "linear", digits=3),
}

#: gamma of the robust tuner: continuous (4 significant digits, no grid). Its gate, the design
#: check, judges s-plane roots, whichever route locates them (zero tracking when gamma has no
#: small commensurate form), and the compiled simulator takes gamma at run time.
ROBUST_GAMMA = Parameter("gamma", 0.1, 0.9, "linear", digits=4, domain=(0.0, 1.0))

#: The robust tuner's default space: the outer gains (gamma continuous) and the motor-model
#: estimates of eq (20).
ROBUST_PARAMETERS: tuple[Parameter, ...] = (
    DEFAULT_PARAMETERS["kd"], DEFAULT_PARAMETERS["kp"], DEFAULT_PARAMETERS["ki"],
    ROBUST_GAMMA, DEFAULT_PARAMETERS["R_hat_frac"], DEFAULT_PARAMETERS["kb_hat_frac"],
)


@dataclass(frozen=True)
class SearchSpace:
    """An ordered tuple of :class:`Parameter` with distinct names.

    Parameters
    ----------
    parameters : tuple of Parameter
    known : tuple of str, optional
        Names a problem accepts; any other name is a :class:`~fracctl.errors.ConfigError`.
        ``None`` accepts any name (for custom objectives).
    """

    parameters: tuple[Parameter, ...]
    known: tuple[str, ...] | None = field(default=OUTER + INNER + ESTIMATES)

    def __post_init__(self) -> None:
        params = tuple(self.parameters)
        if not params:
            raise ConfigError("the search space is empty; name at least one parameter "
                              f"(e.g. {', '.join(OUTER)})")
        names = [p.name for p in params]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ConfigError(f"the search space names {dup} more than once")
        if self.known is not None:
            unknown = [n for n in names if n not in self.known]
            if unknown:
                raise ConfigError(
                    f"the search space names unknown parameter(s) {unknown}; "
                    f"known parameters are {list(self.known)}"
                )
        object.__setattr__(self, "parameters", params)

    @property
    def names(self) -> tuple[str, ...]:
        """Parameter names in order."""
        return tuple(p.name for p in self.parameters)

    @property
    def dim(self) -> int:
        """Number of parameters."""
        return len(self.parameters)

    def __getitem__(self, name: str) -> Parameter:
        for p in self.parameters:
            if p.name == name:
                return p
        raise KeyError(name)

    def decode(self, u: Sequence[float]) -> dict[str, float]:
        """Map a point of the unit cube to a rounded candidate ``{name: value}``."""
        point = np.asarray(u, dtype=float).ravel()
        if point.shape != (self.dim,):
            raise ConfigError(f"a point of the unit cube needs {self.dim} entries; "
                              f"got {point.size}")
        return {p.name: p.decode(ui) for p, ui in zip(self.parameters, point, strict=True)}

    def encode(self, candidate: Mapping[str, float]) -> np.ndarray:
        """Map a candidate to the unit cube (values clipped to the bounds)."""
        return np.array([p.encode(candidate[p.name]) for p in self.parameters])

    def contains(self, candidate: Mapping[str, float]) -> bool:
        """True when every parameter of the space is inside its bounds."""
        return all(p.contains(candidate[p.name]) for p in self.parameters)

    def to_dict(self) -> dict:
        """JSON-able description (used to check that a resumed history matches)."""
        return {"parameters": [p.to_dict() for p in self.parameters]}


def default_space(inner: bool = False) -> SearchSpace:
    """The default space: outer gains (kd, kp, ki, gamma), plus c1, rho, epsilon if ``inner``."""
    names = OUTER + (INNER if inner else ())
    return SearchSpace(tuple(DEFAULT_PARAMETERS[n] for n in names))


#: Named spaces of the paper's controller (``as_space("all")``); "default" when none is named.
PRESETS: dict[str, tuple[str, ...]] = {
    "default": OUTER, "outer": OUTER, "all": OUTER + INNER, "outer+inner": OUTER + INNER,
    "estimates": OUTER + ESTIMATES, "all+estimates": OUTER + INNER + ESTIMATES,
}


def as_space(spec: object = None,
             known: tuple[str, ...] | None = OUTER + INNER + ESTIMATES, *,
             defaults: Mapping[str, Parameter] | None = None,
             presets: Mapping[str, tuple[str, ...]] | None = None) -> SearchSpace:
    """Build a :class:`SearchSpace` from a user specification.

    Parameters
    ----------
    spec : None, str, SearchSpace, sequence of str, or mapping
        ``None``: the ``"default"`` preset; a preset name (``"outer"``: the outer gains,
        ``"all"`` or ``"outer+inner"``: outer and inner); a comma-separated string or a sequence
        of names: those parameters with default bounds; a mapping ``{name: (lo, hi)}``,
        ``{name: Parameter}`` or ``{name: {"lo": .., "hi": .., ...}}``: the named parameters with
        the given bounds and the default scale and grid of the name.
    known : tuple of str or None
        Accepted names (``None``: any; custom names then need a full Parameter or dict).
    defaults, presets : mapping, optional
        Default parameters by name and named spaces (a plant's ``search_parameters()`` and
        ``space_presets()``); default those of the paper's controller.
    """
    defaults = DEFAULT_PARAMETERS if defaults is None else defaults
    presets = PRESETS if presets is None else presets
    if isinstance(spec, SearchSpace):
        return SearchSpace(spec.parameters, known=known) if known is not None else spec
    if spec is None:
        spec = "default"
    if isinstance(spec, str) and spec in presets:
        return SearchSpace(tuple(defaults[n] for n in presets[spec]), known=known)
    if isinstance(spec, str):
        spec = [s.strip() for s in spec.split(",") if s.strip()]
    if isinstance(spec, Mapping):
        params = [_parameter_from(str(name), value, known, defaults)
                  for name, value in spec.items()]
        return SearchSpace(tuple(params), known=known)
    if isinstance(spec, Sequence):
        names = list(spec)
        _check_known(names, known)
        missing = [n for n in names if n not in defaults]
        if missing:
            raise ConfigError(f"no default bounds for {missing}; give bounds as a mapping")
        return SearchSpace(tuple(defaults[n] for n in names), known=known)
    raise ConfigError(
        f"space must be None, a preset ({', '.join(sorted(presets))}), a list of names, a "
        f"mapping name -> (lo, hi) or a SearchSpace; got {spec!r}"
    )


def _check_known(names: Sequence[str], known: tuple[str, ...] | None) -> None:
    if known is None:
        return
    unknown = [n for n in names if n not in known]
    if unknown:
        raise ConfigError(
            f"the search space names unknown parameter(s) {unknown}; "
            f"known parameters are {list(known)}"
        )


def _parameter_from(name: str, value: object, known: tuple[str, ...] | None,
                    defaults: Mapping[str, Parameter]) -> Parameter:
    _check_known([name], known)
    if isinstance(value, Parameter):
        return value if value.name == name else replace(value, name=name)
    base = defaults.get(name)
    if isinstance(value, Mapping):
        opts = dict(value)
        if "lo" not in opts or "hi" not in opts:
            raise ConfigError(f"bounds of {name} need 'lo' and 'hi'; got {sorted(opts)}")
    elif isinstance(value, Sequence) and not isinstance(value, str) and len(value) == 2:
        opts = {"lo": value[0], "hi": value[1]}
    else:
        raise ConfigError(f"bounds of {name} must be a pair (lo, hi); got {value!r}")
    kwargs: dict = {}
    if base is not None:
        kwargs = {"scale": base.scale, "step": base.step, "digits": base.digits,
                  "domain": base.domain}
        if base.step is not None and "step" not in opts:
            kwargs["step"] = min(base.step, abs(real(f"upper bound of {name}", opts["hi"])
                                                - real(f"lower bound of {name}", opts["lo"])))
    kwargs.update({k: v for k, v in opts.items() if k not in ("lo", "hi")})
    if "domain" in kwargs:
        kwargs["domain"] = tuple(kwargs["domain"])
    try:
        return Parameter(name, opts["lo"], opts["hi"], **kwargs)
    except TypeError as exc:
        raise ConfigError(f"bad options for parameter {name}: {exc}") from exc


def candidate_key(candidate: Mapping[str, float]) -> str:
    """Canonical text key of a candidate (sorted names, exact float repr)."""
    return json.dumps({k: float(candidate[k]) for k in sorted(candidate)}, sort_keys=True)
