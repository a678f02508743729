"""Robust FO-PID design of an FO plant: the uncertainty table and the gate over its box.

:func:`uncertainty_table` writes an :class:`~fracctl.plants.lti_uncertain.LTIUncertainty`
(coefficients and orders +- fractions, a delay range) as the :class:`fracctl.uncertainty.
Uncertainty` that ``fracctl robust`` samples (names of
:func:`~fracctl.plants.lti_uncertain.nominal_values`). :class:`LTIRobustGate` is the robust
tuner's gate (:mod:`fracctl.tuning.robust_setup`): a candidate must keep its closed loop stable
with the plant's margin on the nominal plant and on the worst plants of the box, found without
any time response: each coordinate moved alone to both ends of its range (the worse end kept),
then the predicted worst vertex (every coordinate at its worse end). The worst plants are then
simulated with the sampled ones, and the risk measure and the certification are the robot
tuner's.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

__all__ = ["uncertainty_table", "box_ranges", "LTIRobustGate"]


def box_ranges(G: Any, unc: Any) -> dict[str, tuple[float, float]]:
    """The uncertain coordinates of ``G`` under ``unc`` and their (lo, hi) ranges."""
    from ._uncertainty import nominal_values

    out: dict[str, tuple[float, float]] = {}
    for key, value in nominal_values(G).items():
        v = float(value)
        if key == "delay":
            if unc.delay is not None:
                out[key] = tuple(unc.delay)
            continue
        spread = unc.coefficients if ".c" in key else unc.orders
        if spread and v != 0:
            lo, hi = sorted((v * (1 - spread), v * (1 + spread)))
            out[key] = (lo, hi)
    return out


def uncertainty_table(G: Any, unc: Any) -> Any:
    """``unc`` over the coefficients, orders and delay of ``G`` as a ``fracctl.uncertainty
    .Uncertainty`` (uniform +- percent, the delay as a range)."""
    from ..problem._uncertainty import ParameterUncertainty, Uncertainty

    params = []
    for key, (lo, hi) in box_ranges(G, unc).items():
        if key == "delay":
            params.append(ParameterUncertainty(key, "range", low=lo, high=hi))
        else:
            spread = unc.coefficients if ".c" in key else unc.orders
            params.append(ParameterUncertainty(key, "uniform", 100.0 * spread))
    return Uncertainty(tuple(params))


class LTIRobustGate:
    """``gate(key, candidate) -> {test: report}`` over the box (module docstring).

    Attributes
    ----------
    worst : dict
        Candidate key -> worst plants found (values for ``LTIPlant.with_parameters``), worst
        first.
    """

    def __init__(self, plant: Any, reference: Mapping[str, float]) -> None:
        self.plant = plant
        self.reference = dict(reference)
        self.ranges = box_ranges(plant.G, plant.lti_uncertainty)
        self.worst: dict[str, list[dict]] = {}

    def nominal_plant(self) -> dict:
        """The nominal plant (no value changed)."""
        return {}

    def settings(self) -> dict:
        """The gate's threshold and box (for ``tuning.json``)."""
        return {"threshold": self.plant.threshold,
                "box": [{"parameter": k, "lo": lo, "hi": hi}
                        for k, (lo, hi) in self.ranges.items()],
                "min_damping": float("nan"), "inner_min_damping": float("nan"),
                "h": float(self.plant.horizon / max(self.plant.samples - 1, 1))}

    def _margin(self, cand: Mapping[str, float], values: Mapping[str, float]) -> dict:
        """The gate of one plant of the box, against that plant's own threshold (an angle
        without delay, the relative distance 1e-3 with one: a delay range makes the box mix
        both)."""
        from ._loop import loop_gate

        p = self.plant.with_parameters({**self.reference, **cand, **values})
        return loop_gate(p.G, p.controller.transfer_function(), p.threshold)

    def __call__(self, key: str, cand: Mapping[str, float]) -> dict[str, dict]:
        nominal = self._margin(cand, {})
        out = {"closed loop": nominal}
        if nominal["verdict"] != "stable" or not self.ranges:
            self.worst[key] = []
            return out
        tried: list[tuple[float, dict, dict]] = []
        vertex: dict[str, float] = {}
        for name, (lo, hi) in self.ranges.items():
            ends = [(_slack(r), {name: v}, r) for v in (lo, hi)
                    for r in (self._margin(cand, {name: v}),)]
            vertex.update(min(ends, key=lambda e: e[0])[1])
            tried.extend(ends)
        rep = self._margin(cand, vertex)
        tried.append((_slack(rep), vertex, rep))
        tried.sort(key=lambda e: e[0])
        self.worst[key] = [dict(v) for _, v, _ in tried]
        _, worst_values, report = tried[0]
        values = {k: float(v) for k, v in worst_values.items()}
        out["worst plant"] = {**report, "plant": values,
                              "worst_vertex": {k: f"{v:.4g}" for k, v in values.items()}}
        return out


def _slack(report: Mapping[str, Any]) -> float:
    """Relative slack ``margin / threshold - 1`` of a gate report (-inf when not finite), so
    that angle margins and delay distances compare."""
    v, thr = float(report["margin"]), float(report["threshold"])
    if not np.isfinite(v):
        return -np.inf
    return v / thr - 1.0 if thr > 0 else v
