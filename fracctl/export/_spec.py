"""What an exported controller is: its step as an expression graph plus the words around it."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

__all__ = ["Signal", "ControllerSpec"]


@dataclass(frozen=True)
class Signal:
    """One input or output of the exported step: its name, unit and meaning."""

    name: str
    unit: str
    meaning: str

    def to_dict(self) -> dict[str, str]:
        """``name``, ``unit``, ``meaning``."""
        return {"name": self.name, "unit": self.unit, "meaning": self.meaning}


@dataclass(frozen=True, eq=False)
class ControllerSpec:
    """A discrete controller ready to be written as C and Python.

    Parameters
    ----------
    step : casadi.Function
        SX Function ``(x, in) -> (x_next, out)``: one sample of the controller.
    x0 : ndarray
        State after ``init`` / ``reset``.
    inputs, outputs : tuple of Signal
        ``in[k]`` and ``out[k]`` in order.
    rate_hz : float
        Sample rate the step was built for.
    method : str
        How the fractional memory is discretised (``soe``, ``oustaloup``, ``gl-short``).
    title : str
        One line naming the design (scenario or plant and controller).
    notes : tuple of str
        Lines for the header comment (laws, units, limits, what the state holds).
    operators : tuple of dict
        Each fractional operator's ``order``, ``states`` and ``error`` (for export.json).
    """

    step: ca.Function
    x0: np.ndarray
    inputs: tuple[Signal, ...]
    outputs: tuple[Signal, ...]
    rate_hz: float
    method: str
    title: str
    notes: tuple[str, ...] = ()
    operators: tuple[dict[str, Any], ...] = field(default=())

    @property
    def n_states(self) -> int:
        """Length of the state vector."""
        return int(self.x0.size)

    def numeric_step(self, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One step through CasADi (for checks; the exported code is the product)."""
        xn, out = self.step(x, u)
        return np.asarray(xn, dtype=float).ravel(), np.asarray(out, dtype=float).ravel()
