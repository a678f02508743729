"""Small validators shared by every module that takes user input.

Each raises the given :class:`~fracctl.errors.FracctlError` subclass (``ConfigError`` by
default) with a message that names the value and the rule.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from numbers import Integral, Real
from typing import TypeVar

import numpy as np

from ..errors import ConfigError, DimensionError, FracctlError

_T = TypeVar("_T")

__all__ = [
    "real",
    "positive",
    "in_range",
    "integer",
    "seed",
    "flag",
    "choice",
    "finite_array",
    "shape",
]


def real(name: str, value: object, error: type[FracctlError] = ConfigError) -> float:
    """Return ``value`` as a finite float, or raise naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, Real | np.floating | np.integer):
        raise error(f"{name} must be a real number; got {value!r}")
    try:
        out = float(value)
    except OverflowError:  # an integer beyond the float range
        raise error(f"{name} must be finite; got an integer of {len(str(value))} digits") from None
    if not math.isfinite(out):
        raise error(f"{name} must be finite; got {out!r}")
    return out


def positive(name: str, value: object, error: type[FracctlError] = ConfigError) -> float:
    """Return ``value`` as a float > 0, or raise naming ``name``."""
    out = real(name, value, error)
    if out <= 0:
        raise error(f"{name} must be > 0; got {out!r}")
    return out


def in_range(
    name: str,
    value: object,
    lo: float,
    hi: float,
    *,
    lo_closed: bool = False,
    hi_closed: bool = False,
    error: type[FracctlError] = ConfigError,
) -> float:
    """Return ``value`` as a float inside the interval, or raise naming it and the interval.

    The interval is written as in mathematics: ``(0, 2)``, ``[0, 100)``, ...
    """
    out = real(name, value, error)
    ok_lo = out >= lo if lo_closed else out > lo
    ok_hi = out <= hi if hi_closed else out < hi
    if not (ok_lo and ok_hi):
        interval = f"{'[' if lo_closed else '('}{lo:g}, {hi:g}{']' if hi_closed else ')'}"
        raise error(f"{name} must be in {interval}; got {out!r}")
    return out


def finite_array(
    name: str, value: object, error: type[FracctlError] = ConfigError
) -> np.ndarray:
    """Return ``value`` as a float ndarray with only finite entries, or raise naming ``name``."""
    try:
        raw = np.asarray(value)
        if raw.dtype.kind == "c":
            raise error(f"{name} must be an array of real numbers; got complex values (treat "
                        "the real and imaginary parts separately)")
        arr = np.asarray(raw, dtype=float)
    except (TypeError, ValueError, OverflowError) as exc:
        if isinstance(exc, FracctlError):
            raise
        shown = " ".join(repr(value).split())[:80]
        raise error(f"{name} must be an array of real numbers; got {shown}") from None
    bad = ~np.isfinite(arr)
    if bad.any():
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        raise error(f"{name} must be finite; got {float(arr[idx])!r} at index {idx}")
    return arr


def shape(name: str, arr: np.ndarray, expected: tuple[int, ...]) -> np.ndarray:
    """Check ``arr.shape == expected``; raise DimensionError ``"name: expected (2,), got (3,)"``."""
    if tuple(arr.shape) != tuple(expected):
        raise DimensionError(f"{name} must have shape {tuple(expected)}; got {tuple(arr.shape)}")
    return arr


def integer(
    name: str,
    value: object,
    minimum: int | None = None,
    maximum: int | None = None,
    error: type[FracctlError] = ConfigError,
) -> int:
    """Return ``value`` as an int in ``[minimum, maximum]`` (bools and floats refused).

    The message names the rule: "a positive integer" (minimum 1), "a non-negative integer"
    (minimum 0), "an integer >= m", "an integer in [a, b]".
    """
    if minimum is not None and maximum is not None:
        rule = f"an integer in [{minimum}, {maximum}]"
    elif minimum == 1:
        rule = "a positive integer"
    elif minimum == 0:
        rule = "a non-negative integer"
    elif minimum is not None:
        rule = f"an integer >= {minimum}"
    elif maximum is not None:
        rule = f"an integer <= {maximum}"
    else:
        rule = "an integer"
    if isinstance(value, bool) or not isinstance(value, Integral):
        raise error(f"{name} must be {rule}; got {value!r:.80}")
    out = int(value)
    if (minimum is not None and out < minimum) or (maximum is not None and out > maximum):
        shown = f"{out!r}" if abs(out) < 10**30 else f"an integer of {len(str(abs(out)))} digits"
        raise error(f"{name} must be {rule}; got {shown}")
    return out


def seed(value: object, name: str = "seed") -> int:
    """Return a random seed: an integer >= 0."""
    return integer(name, value, 0)


def flag(name: str, value: object, error: type[FracctlError] = ConfigError) -> bool:
    """Return ``value`` if it is a bool (numpy bools included), or raise naming ``name``."""
    if not isinstance(value, bool | np.bool_):
        raise error(f"{name} must be true or false; got {value!r}")
    return bool(value)


def choice(name: str, value: object, options: Iterable[_T],
           error: type[FracctlError] = ConfigError) -> _T:
    """Return ``value`` if it is one of ``options``, or raise listing them (a value that is
    not a plain scalar, e.g. an array, is never one of them)."""
    opts = tuple(options)
    scalar = value is None or isinstance(value, (str, bool, Real))
    if not scalar or value not in opts:
        shown = ", ".join(repr(o) for o in opts)
        raise error(f"{name} must be one of {shown}; got {value!r}")
    return value  # one of options (checked above), so mypy types it _T
