"""The result of one closed-loop run: :class:`SimResult`."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ...stability import StabilityReport
from .._scenario import Scenario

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
    stability : StabilityReport or None
        :func:`fracctl.check_stability` of the paper's polynomial K_d s^(1+gamma) + K_p s + K_I
        (eq 33); None when it could not be tested (``stability_note`` says why).
    timings : dict
        ``compile_s`` (build + C compile, 0 when cached), ``load_s``, ``run_s``, ``total_s``,
        ``compiled`` (bool), ``cached`` (bool).
    stability_note : str
        Why there is no stability report (e.g. every gain zero), else empty.
    """

    scenario: Scenario
    t: np.ndarray
    signals: dict[str, np.ndarray]
    metrics: dict[str, Any]
    stability: StabilityReport | None = None
    timings: dict[str, Any] = field(default_factory=dict)
    stability_note: str = ""

    def stability_dict(self) -> dict[str, Any]:
        """``{"paper": report.to_dict()}`` (the ``stability`` entry of ``result.json``)."""
        if self.stability is None:
            return {"paper": {"verdict": "inconclusive", "stable": False,
                              "reason": self.stability_note or "not computed"}}
        return {"paper": self.stability.to_dict()}

    def to_dict(self) -> dict[str, Any]:
        """``{"scenario", "metrics", "stability", "timings"}`` (JSON-ready with fracctl.io)."""
        return {
            "scenario": self.scenario.to_dict(),
            "metrics": dict(self.metrics),
            "stability": self.stability_dict(),
            "timings": dict(self.timings),
        }

    def __repr__(self) -> str:
        from ..._support.display import simresult_repr

        return simresult_repr(self)

    def _repr_html_(self) -> str:
        from ..._support.display import simresult_html

        return simresult_html(self)

    def plot(self, **kw):
        """Overview figure (path, error norms, voltages) via :mod:`fracctl.plotting`."""
        from .._plotting import plot_overview

        return plot_overview(self, **kw)
