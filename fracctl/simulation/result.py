"""The result of one closed-loop run: :class:`SimResult`."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..scenario import Scenario

__all__ = ["SimResult"]


@dataclass(frozen=True)
class SimResult:
    """One closed-loop run.

    Attributes
    ----------
    scenario : Scenario
    t : ndarray (N + 1,)
        Sample times [s].
    signals : dict of str to ndarray
        Per-sample signals by name (empty for a metrics-only run); ``docs/methods-simulation.md``
        lists them.
    metrics : dict
        See :mod:`fracctl.metrics` and :meth:`CompiledSimulator.metrics_from_acc`.
    stability : dict
        ``{"paper": check_stability(K_d s^(1+gamma) + K_p s + K_I).to_dict()}``.
    timings : dict
        ``compile_s`` (build + C compile, 0 when cached), ``load_s``, ``run_s``, ``total_s``,
        ``compiled`` (bool), ``cached`` (bool).
    """

    scenario: Scenario
    t: np.ndarray
    signals: dict[str, np.ndarray]
    metrics: dict[str, Any]
    stability: dict[str, Any] = field(default_factory=dict)
    timings: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """``{"scenario", "metrics", "stability", "timings"}`` (JSON-ready with fracctl.io)."""
        return {
            "scenario": self.scenario.to_dict(),
            "metrics": dict(self.metrics),
            "stability": dict(self.stability),
            "timings": dict(self.timings),
        }

    def plot(self, **kw):
        """Overview figure (path, error norms, voltages) via :mod:`fracctl.plotting`."""
        from ..plotting import plot_overview

        return plot_overview(self, **kw)
