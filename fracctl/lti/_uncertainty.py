"""Uncertainty of an FO plant: its coefficients and orders (± %) and its delay (a range).

A plant's uncertain parameters are named by the term they belong to, in the order
``str(G)`` prints them: ``num.c0, num.c1, ...`` (coefficients of the numerator), ``num.a0, ...``
(their orders), ``den.c0, ..., den.a0, ...`` and ``delay``. :class:`LTIUncertainty` states the
relative spread of coefficients and orders (uniform ± fraction, orders kept >= 0, a zero order
kept at zero: the constant term stays constant) and a delay range; it samples plants with a
seeded generator.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._support.validate import real
from ..errors import ConfigError

__all__ = ["LTIUncertainty", "nominal_values", "apply_values"]


def nominal_values(G: Any) -> dict[str, np.ndarray]:
    """Every coefficient and order of ``G`` and its delay, by name (module docstring)."""
    out: dict[str, np.ndarray] = {}
    for part, poly in (("num", G.num), ("den", G.den)):
        for i, (c, a) in enumerate(poly.terms):
            out[f"{part}.c{i}"] = np.array(c)
            out[f"{part}.a{i}"] = np.array(a)
    out["delay"] = np.array(G.delay)
    return out


def apply_values(G: Any, values: Mapping[str, Any]) -> Any:
    """``G`` with some of its named coefficients, orders or delay replaced."""
    from ..fotf import FOTransferFunction
    from ..polynomial import FOPolynomial

    nominal = nominal_values(G)
    unknown = sorted(set(values) - set(nominal))
    if unknown:
        raise ConfigError(f"unknown plant parameter(s) {unknown}; known: {sorted(nominal)}")
    merged = {**nominal, **{k: np.asarray(v, dtype=float) for k, v in values.items()}}

    def poly(part: str, n: int) -> FOPolynomial:
        return FOPolynomial(tuple((float(merged[f"{part}.c{i}"]), float(merged[f"{part}.a{i}"]))
                                  for i in range(n)))

    return FOTransferFunction(poly("num", len(G.num.terms)), poly("den", len(G.den.terms)),
                              float(merged["delay"]))


@dataclass(frozen=True)
class LTIUncertainty:
    """Relative spread of the plant's coefficients and orders and a delay range.

    Parameters
    ----------
    coefficients : float
        Each coefficient uniform in ``c (1 ± coefficients)`` (e.g. 0.1 for ±10 %).
    orders : float
        Each non-zero order uniform in ``a (1 ± orders)``.
    delay : (float, float) or None
        Delay range [s] (uniform); None keeps the nominal delay.
    """

    coefficients: float = 0.0
    orders: float = 0.0
    delay: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        for name in ("coefficients", "orders"):
            v = real(f"uncertainty of the {name}", getattr(self, name))
            if not 0 <= v < 1:
                raise ConfigError(f"uncertainty of the {name} must be a fraction in [0, 1); "
                                  f"got {v:g}")
            object.__setattr__(self, name, v)
        if self.delay is not None:
            lo, hi = (real("delay range low", self.delay[0]), real("delay range high",
                                                                  self.delay[1]))
            if not 0 <= lo <= hi:
                raise ConfigError(f"the delay range must satisfy 0 <= low <= high; got "
                                  f"({lo:g}, {hi:g})")
            object.__setattr__(self, "delay", (lo, hi))

    def sample(self, G: Any, n: int, seed: int) -> list[dict[str, float]]:
        """``n`` seeded draws of the uncertain values of ``G`` (names as :func:`nominal_values`)."""
        rng = np.random.default_rng(seed)
        nominal = nominal_values(G)
        out = []
        for _ in range(int(n)):
            draw: dict[str, float] = {}
            for key, value in nominal.items():
                v = float(value)
                if key == "delay":
                    if self.delay is not None:
                        draw[key] = float(rng.uniform(*self.delay))
                    continue
                spread = self.coefficients if ".c" in key else self.orders
                if spread and v != 0:
                    draw[key] = v * float(rng.uniform(1 - spread, 1 + spread))
            out.append(draw)
        return out

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict."""
        return {"coefficients": self.coefficients, "orders": self.orders,
                "delay": list(self.delay) if self.delay else None}
