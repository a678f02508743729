"""Input checks shared by the operator modules (one place for the messages)."""

from __future__ import annotations

import math
from numbers import Integral

from .._support.validate import in_range, positive, real
from ..errors import ConfigError, OrderError

#: Orders supported everywhere: alpha in (-2, 2], alpha != 0 (negative alpha = RL integral).
ORDER_RULE = "alpha must be in (-2, 2] and nonzero (negative alpha is a RL integral)"


def check_order(alpha: object, name: str = "alpha") -> float:
    """Return ``alpha`` as a float in (-2, 2] \\ {0}, or raise :class:`OrderError`."""
    a = real(name, alpha, OrderError)
    if not (-2.0 < a <= 2.0) or a == 0.0:
        raise OrderError(f"{ORDER_RULE.replace('alpha', name, 1)}; got {a!r}")
    return a


def check_step(h: object) -> float:
    """Return the grid step ``h`` as a float > 0, or raise :class:`ConfigError`."""
    return positive("h (the grid step)", h)


def check_count(name: str, value: object, minimum: int = 1) -> int:
    """Return ``value`` as an int >= ``minimum`` (bools and floats refused)."""
    if isinstance(value, bool) or not isinstance(value, Integral):
        raise ConfigError(f"{name} must be an integer >= {minimum}; got {value!r}")
    out = int(value)
    if out < minimum:
        raise ConfigError(f"{name} must be an integer >= {minimum}; got {out!r}")
    return out


def check_tol(tol: object) -> float:
    """Return a tolerance in the open interval (0, 1), or raise :class:`ConfigError`."""
    return in_range("tol", tol, 0.0, 1.0)


def is_integer(a: float) -> bool:
    """True when ``a`` is (numerically exactly) an integer."""
    return math.isclose(a, round(a), rel_tol=0.0, abs_tol=1e-14)
