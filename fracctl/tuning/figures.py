"""The tuning convergence figure: the objective of every candidate and the best so far.

:func:`plot_history` reads the records of a search (:attr:`TuningResult.history`, or the lines
of ``history.jsonl``) and draws, against the candidate number: the objective of each simulated
candidate (dots when feasible, crosses when a constraint broke), the best feasible objective so
far (a step line), the candidates the stability test rejected before simulation (ticks along
the bottom), the starting gains' objective (dashed) and where the Sobol' design gives way to
CMA-ES. ``fracctl tune`` writes it as ``history.png``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import ConfigError
from ..figures._colors import STARTING_COLOR, TUNED_COLOR
from ..problem._metrics import ITAE

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

__all__ = ["plot_history", "objective_name", "HISTORY_FIGURE"]

#: File name of the convergence figure in a tuning run's directory.
HISTORY_FIGURE = "history.png"


def _objective(rec: Mapping[str, Any]) -> float:
    value: Any = rec.get("objective")  # a number, a spelt "nan"/"inf", None
    try:
        value = float(value)
    except (TypeError, ValueError):
        return math.nan
    return value if math.isfinite(value) else math.nan


def plot_history(records: Iterable[Mapping[str, Any]], *, objective: str = ITAE,
                 starting_label: str = "starting gains", title: str | None = None,
                 risk: str | None = None, unit: str | None = None) -> Figure:
    """Convergence figure of a tuning run: best objective against candidates evaluated.

    Parameters
    ----------
    records : iterable of mapping
        Evaluation records in the order they were evaluated (``type`` ``"eval"``; a header
        line is skipped), each with ``status`` (``"feasible"``, ``"infeasible"``,
        ``"rejected"``, ``"diverged"``, ``"failed"``), ``objective``, ``generation`` (0: the
        Sobol' design) and ``role`` (``"reference"`` for the starting gains).
    objective : str
        Metric key of the objective, for the axis label (:func:`fracctl.metrics.metric_label`).
    starting_label : str
        Name of the reference record in the legend.
    title : str, optional
    risk : str, optional
        The risk measure of a robust run (``"q95"``, ...): the objective is then that measure
        of the metric over each candidate's plant set, and the axis and title say so.
    unit : str, optional
        The objective's unit when the plant has its own (an FO plant's ITAE is in s^2, not the
        robot's m s^2 or rad s^2); default :func:`fracctl.metrics.metric_label`'s.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.figure import Figure

    from ..problem._metrics import metric_label

    evals = [r for r in records if r.get("type", "eval") == "eval"]
    reference = next((r for r in evals if r.get("role") == "reference"), None)
    search = [r for r in evals if r.get("role") != "reference"]
    if not search:
        raise ConfigError("no candidates to plot: the history holds no search records")
    x = np.arange(1, len(search) + 1)
    status = np.array([str(r.get("status")) for r in search])
    obj = np.array([_objective(r) for r in search])
    feasible = status == "feasible"
    rejected = status == "rejected"
    broken = ~feasible & ~rejected & np.isfinite(obj)
    fig = Figure(figsize=(9.0, 5.0), layout="constrained")
    ax = fig.subplots()
    if feasible.any():
        ax.scatter(x[feasible], obj[feasible], s=10, color="0.45", alpha=0.6, zorder=3,
                   label=f"feasible candidates ({int(feasible.sum())})")
        best = np.minimum.accumulate(np.where(feasible, obj, np.inf))
        shown = np.isfinite(best)
        ax.step(x[shown], best[shown], where="post", color=TUNED_COLOR, lw=1.6, zorder=4,
                label=f"best so far ({best[-1]:.3g})")
    if broken.any():
        ax.scatter(x[broken], obj[broken], s=22, marker="x", color="tab:orange", zorder=3,
                   label=f"simulated, a constraint broken ({int(broken.sum())})")
    if np.isfinite(obj).any() and np.nanmin(obj) > 0:
        ax.set_yscale("log")
    if rejected.any():
        ax.plot(x[rejected], np.full(int(rejected.sum()), 0.012), "|", color="tab:red", ms=9,
                mew=0.8, transform=ax.get_xaxis_transform(), zorder=2,
                label=f"rejected by the stability test, not simulated ({int(rejected.sum())})")
    ref_obj = _objective(reference) if reference is not None else math.nan
    if math.isfinite(ref_obj):
        ax.axhline(ref_obj, color=STARTING_COLOR, ls="--", lw=1.2, zorder=2,
                   label=f"{starting_label} ({ref_obj:.3g})")
    _mark_design(ax, x, search)
    ax.set_xlim(0.5, len(search) + 0.5)
    ax.set_xlabel("candidate, in the order evaluated [-]")
    name = objective_name(objective, risk)
    label = metric_label(objective)[len(objective):] if unit is None else f" [{unit}]"
    ax.set_ylabel(f"objective: {name}{label}")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize="small", loc="upper right")
    fig.suptitle(title if title is not None else
                 f"Tuning history: best {name} against candidates evaluated")
    return fig


def objective_name(objective: str, risk: str | None = None) -> str:
    """What a run minimises, in words: ``"itae"``, or ``"q95 ITAE over the plant set"`` for a
    robust run with risk measure ``q95`` (the integral criteria in capitals)."""
    if risk is None:
        return objective
    metric = objective.upper() if objective in ("itae", "iae", "ise", "itse") else objective
    return f"{risk} {metric} over the plant set"


def _mark_design(ax: Any, x: np.ndarray, search: list[Mapping[str, Any]]) -> None:
    """A dotted line where the Sobol' design (generation 0) ends and CMA-ES begins."""
    gens = np.array([int(r.get("generation", 0) or 0) for r in search])
    if not ((gens == 0).any() and (gens > 0).any()):
        return
    edge = float(x[np.argmax(gens > 0)]) - 0.5
    ax.axvline(edge, color="0.4", ls=":", lw=1.0, zorder=1)
    trans = ax.get_xaxis_transform()
    box = {"fc": "white", "ec": "none", "alpha": 0.8, "pad": 1.5}
    ax.text(edge, 0.97, "Sobol' design ", transform=trans, ha="right", va="top",
            fontsize="small", color="0.3", bbox=box)
    ax.text(edge, 0.97, " CMA-ES", transform=trans, ha="left", va="top", fontsize="small",
            color="0.3", bbox=box)
