"""The worst cases of a Monte-Carlo study of the robot, drawn: what
:meth:`ScenarioModel.case_figures <fracctl.fjedr.ScenarioModel.case_figures>` returns.

``worst_voltages`` and ``worst_tracking`` compare the nominal plant with the plant of the
worst sample of the study's metric; ``worst_chatter_voltages`` draws the voltages of the most
chattering plant (the worst tracking plant rarely is the chattering one: the error hides
chatter, ``docs/paper-notes.md §5``).
"""

from __future__ import annotations

from typing import Any

from ..problem import _metrics as mk

__all__ = ["case_figures"]


def case_figures(model: Any, result: Any, metric: str) -> dict[str, Any]:
    """The worst-case figures of ``result`` (a RobustResult of ``model``) by ``metric``."""
    worst = result.metrics[metric]
    figs = _worst_case_figures(model, result, worst["worst_parameters"], worst["worst_index"])
    if result.summary["chattering_indices"] and mk.CHATTER in result.metrics:
        ch = result.metrics[mk.CHATTER]
        worst_ch = model.resimulate(ch["worst_parameters"])
        if worst_ch is not None:
            from . import _plotting as plotting

            figs["worst_chatter_voltages"] = plotting.plot_voltages(
                {f"worst chatter (sample {ch['worst_index']}, {ch['worst']:.0f} "
                 "reversals/s)": worst_ch},
                title=f"{result.scenario}: voltages of the most chattering plant",
            )
    return figs


def _worst_case_figures(
    model: Any, result: Any, parameters: dict[str, Any], index: int
) -> dict[str, Any]:
    worst = model.resimulate(parameters)
    if worst is None:
        return {}
    from ._comparison import plot_tracking_comparison, plot_voltage_comparison

    nominal = model.resimulate(result.nominal)
    runs = {"nominal plant": nominal, f"worst plant (sample {index})": worst}
    figs = {
        "worst_voltages": plot_voltage_comparison(
            runs, title=f"{result.scenario}: voltages, nominal vs worst plant"
        ),
    }
    try:
        figs["worst_tracking"] = plot_tracking_comparison(
            runs, title=f"{result.scenario}: tracking, nominal vs worst plant"
        )
    except Exception:  # noqa: BLE001 - a model without task-space signals
        figs["worst_tracking"] = plot_tracking_comparison(runs, space="joint")
    return figs
