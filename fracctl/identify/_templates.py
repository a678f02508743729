"""Model templates: a transfer function with named free parameters and their bounds.

Built in (K the static gain, L >= 0 the delay [s])::

    fopdt  K exp(-L s) / (T s + 1)                      K, T, L
    fo1    K exp(-L s) / (T s^alpha + 1)                K, T, alpha, L
    fo2    K exp(-L s) / (a s^alpha + b s^beta + 1)     K, a, alpha, b, beta, L  (alpha > beta)

and any transfer-function text (the grammar of :func:`fracctl.fotf.parse_tf`) in which the free
parameters are named, e.g. ``"K/(a s^alpha + 1) exp(-L s)"`` with ``free="K,a,alpha,L"`` and
optional bounds ``"alpha=0.1:2"``. Each evaluation substitutes the values into the text and
parses it, so every rule of the grammar holds (an order must stay >= 0, a delay >= 0).
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..errors import ConfigError, FracctlError, ParseError

__all__ = ["Template", "template", "BUILTIN", "parse_free"]

_TOKEN = re.compile(r"(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?|[A-Za-z_][A-Za-z0-9_]*")
_RESERVED = {"s", "S", "exp"}
#: Default bounds of a parameter by its name (others: the whole real line).
_NAMED_BOUNDS = {"K": (-math.inf, math.inf), "L": (0.0, math.inf), "T": (1e-9, math.inf),
                 "a": (1e-9, math.inf), "b": (1e-9, math.inf), "alpha": (0.05, 3.0),
                 "beta": (0.05, 3.0)}


@dataclass(frozen=True)
class Template:
    """A model structure: ``build(values) -> FOTransferFunction`` over named parameters.

    Parameters
    ----------
    name : str
        ``fopdt``, ``fo1``, ``fo2`` or ``text`` for a free template.
    params : tuple of str
        The free parameters, in the order of the fitted vector.
    lower, upper : tuple of float
        Their bounds.
    text : str
        The transfer function with the parameter names (for a free template, the user's).
    start : dict
        Starting values the user gave (checked inside the bounds).
    """

    name: str
    params: tuple[str, ...]
    lower: tuple[float, ...]
    upper: tuple[float, ...]
    text: str
    start: dict = field(default_factory=dict)
    _build: Callable[[np.ndarray], Any] | None = field(default=None, repr=False, compare=False)

    @property
    def gain_index(self) -> int | None:
        """Index of the static gain ``K`` when it multiplies the whole model, else None."""
        return self.params.index("K") if "K" in self.params and self.name != "text" else None

    def build(self, x: ArrayLike) -> Any:
        """The transfer function at the parameter vector ``x``."""
        values = np.asarray(x, dtype=float)
        if self._build is not None:
            return self._build(values)
        return _substitute(self.text, dict(zip(self.params, values, strict=True)))

    def model_text(self, x: ArrayLike, digits: int = 7) -> str:
        """The model at ``x`` as text that :func:`fracctl.fotf.parse_tf` reads, each value
        rounded to ``digits`` significant digits (a delay below 1 ns is 0)."""
        rounded = [0.0 if name == "L" and abs(v) < 1e-9 else float(f"{v:.{digits}g}")
                   for name, v in zip(self.params, np.asarray(x, dtype=float), strict=True)]
        G = self.build(rounded)
        delay = f" exp(-{G.delay!r}s)" if G.delay else ""
        num = str(G.num) if len(G.num.terms) == 1 else f"({G.num})"
        return f"{num}{delay} / ({G.den})"

    def canonical(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(x, permutation)``: fo2's two terms ordered alpha > beta (the same model)."""
        perm = np.arange(len(self.params))
        if self.name == "fo2" and x[2] < x[4]:
            perm[[1, 2, 3, 4]] = [3, 4, 1, 2]
        return x[perm], perm


def _fo(K: float, terms: Sequence[tuple[float, float]], L: float) -> Any:
    from ..fotf import FOTransferFunction
    from ..polynomial import FOPolynomial

    den = FOPolynomial.from_terms([*terms, (1.0, 0.0)])
    return FOTransferFunction(FOPolynomial(((float(K), 0.0),)), den, max(float(L), 0.0))


BUILTIN: dict[str, tuple[str, tuple[str, ...], Callable[[np.ndarray], Any]]] = {
    "fopdt": ("K exp(-L s)/(T s + 1)", ("K", "T", "L"),
              lambda x: _fo(x[0], [(x[1], 1.0)], x[2])),
    "fo1": ("K exp(-L s)/(T s^alpha + 1)", ("K", "T", "alpha", "L"),
            lambda x: _fo(x[0], [(x[1], x[2])], x[3])),
    "fo2": ("K exp(-L s)/(a s^alpha + b s^beta + 1)", ("K", "a", "alpha", "b", "beta", "L"),
            lambda x: _fo(x[0], [(x[1], x[2]), (x[3], x[4])], x[5])),
}


def _substitute(text: str, values: Mapping[str, float]) -> Any:
    from ..fotf import parse_tf

    def repl(m: re.Match) -> str:
        word = m.group()
        return f"({float(values[word])!r})" if word in values else word

    return parse_tf(_TOKEN.sub(repl, text))


def parse_free(free: str | Sequence[str]) -> tuple[list[str], dict[str, tuple[float, float]]]:
    """``"K,a,alpha=0.1:2,L"`` -> names and bounds; ConfigError for a repeated name or bad
    bounds."""
    items = free.split(",") if isinstance(free, str) else list(free)
    names: list[str] = []
    bounds: dict[str, tuple[float, float]] = {}
    for raw in (i.strip() for i in items):
        if not raw:
            continue
        name, sep, rng = raw.partition("=")
        name = name.strip()
        if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", name) or name in _RESERVED:
            raise ConfigError(f"--free: {name!r} is not a parameter name (letters, digits, _; "
                              "not s or exp)")
        if name in names:
            raise ConfigError(f"--free names the parameter {name!r} twice; name each once")
        names.append(name)
        if sep:
            lo, colon, hi = rng.partition(":")
            try:
                b = (float(lo) if lo.strip() else -math.inf, float(hi) if hi.strip() else math.inf)
            except ValueError:
                b = (math.nan, math.nan)
            if not colon or math.isnan(b[0]) or math.isnan(b[1]) or not b[0] < b[1]:
                raise ConfigError(f"--free {raw}: bounds must read NAME=LO:HI with LO < HI; "
                                  f"got {rng!r}")
            bounds[name] = b
    if not names:
        raise ConfigError("--free names no parameter; e.g. --free K,a,alpha,L")
    return names, bounds


def _check_bounds(t: Template) -> Template:
    for name, value in t.start.items():
        if name not in t.params:
            raise ConfigError(f"starting value for {name!r}, which is not a free parameter "
                              f"({', '.join(t.params)})")
        i = t.params.index(name)
        if not t.lower[i] <= value <= t.upper[i]:
            raise ConfigError(f"the starting value {name} = {value:g} lies outside its bounds "
                              f"[{t.lower[i]:g}, {t.upper[i]:g}]; widen the bounds or move it")
    return t


def template(model: str, free: Any = None, bounds: Mapping[str, Any] | None = None,
             start: Mapping[str, float] | None = None) -> Template:
    """The :class:`Template` of ``model`` (a built-in name or text with ``free`` names).

    Raises
    ------
    ConfigError
        An unknown name without ``free``, a free name missing from the text, a name of the
        text that is neither free nor s/exp, bounds that exclude a starting value.
    ParseError
        Text that does not parse as a transfer function.
    """
    bounds = dict(bounds or {})
    start = {k: float(v) for k, v in (start or {}).items()}
    if model in BUILTIN and free is None:
        text, params, build = BUILTIN[model]
        lo, hi = _bounds(params, bounds)
        return _check_bounds(Template(model, params, lo, hi, text, start, build))
    if free is None:
        raise ConfigError(f"unknown model template {model!r}: use fopdt, fo1, fo2 or "
                          "transfer-function text with its parameters named in --free, e.g. "
                          "--model 'K/(a s^alpha + 1) exp(-L s)' --free K,a,alpha,L")
    names, given = parse_free(free)
    given.update(bounds)
    words = {m.group() for m in _TOKEN.finditer(model) if not m.group()[0].isdigit()
             and m.group()[0] != "."} - _RESERVED
    missing = [n for n in names if n not in words]
    if missing:
        raise ConfigError(f"--free names {missing} which the template {model!r} does not "
                          f"contain; its names are {sorted(words)}")
    extra = sorted(words - set(names))
    if extra:
        raise ConfigError(f"the template {model!r} names {extra}, which --free does not "
                          f"list; name every parameter in --free ({', '.join(names)})")
    lo, hi = _bounds(tuple(names), given)
    t = _check_bounds(Template("text", tuple(names), lo, hi, model, start))
    probe = [min(max(start.get(n, 1.0), a), b) for n, a, b in zip(names, lo, hi, strict=True)]
    try:
        t.build(probe)
    except ParseError as exc:
        raise ParseError(f"the template {model!r} does not parse as a transfer function: "
                         f"{exc}") from None
    except FracctlError as exc:
        raise ConfigError(f"the template {model!r} is no transfer function at "
                          f"{dict(zip(names, probe, strict=True))}: {exc}") from None
    return t


def _bounds(params: Sequence[str], given: Mapping[str, Any]) -> tuple[tuple[float, ...], ...]:
    unknown = sorted(set(given) - set(params))
    if unknown:
        raise ConfigError(f"bounds for {unknown}, which are not parameters of the model "
                          f"({', '.join(params)})")
    lo, hi = [], []
    for p in params:
        a, b = given.get(p, _NAMED_BOUNDS.get(p, (-math.inf, math.inf)))
        if not float(a) < float(b):
            raise ConfigError(f"the bounds of {p} must satisfy low < high; got [{a}, {b}]")
        lo.append(float(a))
        hi.append(float(b))
    return tuple(lo), tuple(hi)
