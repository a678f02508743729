"""Closed-loop verdicts: is the exported controller as good as the design at its rate, and
the lowest rate at which it is (a sweep)."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

__all__ = ["DEGRADE_ITAE", "degraded", "sweep_rates", "lowest_safe_rate"]

#: ITAE more than this much worse than the design's counts as degraded
DEGRADE_ITAE = 0.05


def degraded(loop: dict[str, Any]) -> str | None:
    """Why the loop ``loop`` (``closed_loop``, ``diverged``) is degraded, or None."""
    if loop["diverged"]:
        return "the closed loop diverges (loss of stability)"
    rel = loop["closed_loop"]["itae"]["rel_diff"]
    if not math.isfinite(rel) or rel > DEGRADE_ITAE:
        return (f"the closed-loop ITAE is {rel * 100:+.1f} % against the design's (more than "
                f"{DEGRADE_ITAE * 100:g} % worse)")
    return None


def sweep_rates(lo: float, hi: float, count: int = 9) -> list[float]:
    """``count`` rates from ``lo`` to ``hi`` [Hz], geometric, rounded to 2 significant
    digits (never below ``lo``)."""
    out = []
    for r in np.geomspace(lo, hi, count):
        p = 10 ** (math.floor(math.log10(r)) - 1)
        out.append(max(math.ceil(r / p) * p, lo))
    return sorted(set(out))


def lowest_safe_rate(rates: list[float], check: Callable[[float], dict[str, Any]]
                     ) -> tuple[float | None, dict[float, str | None]]:
    """The lowest of ``rates`` whose loop is not degraded, by bisection (degradation assumed
    monotone in the rate), and the verdict of each rate tried."""
    tried: dict[float, str | None] = {}

    def ok(r: float) -> bool:
        tried[r] = degraded(check(r))
        return tried[r] is None

    if not ok(rates[-1]):
        return None, tried
    lo, hi = -1, len(rates) - 1  # rates[hi] is safe; rates[lo] (if >= 0) is not
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if ok(rates[mid]):
            hi = mid
        else:
            lo = mid
    return rates[hi], tried
