"""Figures and the one-page summary of a Monte-Carlo study.

Files written into the study directory (each atomically): histograms, box plots, the
sensitivity figure, worst-case trajectories and ``summary.md``.

Details: ``docs/methods-robustness.md``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._support.io import write_text
from ..problem import _metrics as mk
from ..problem._metrics import metric_label

if TYPE_CHECKING:  # pragma: no cover
    from .models import Model

#: What the figures and the summary read: a :class:`fracctl.robustness.study.RobustResult`
#: (this module does not import the study, which writes its report through it).
RobustResult = Any

__all__ = ["write_report", "summary_markdown", "primary_metric", "FIGURES"]

FIGURES = ("metrics_hist", "metrics_box", "sensitivity", "worst_tracking", "worst_voltages",
           "worst_chatter_voltages")
_PREFERRED = (mk.ITAE, mk.TS_ERROR_MAX_SS_M, mk.JS_ERROR_MAX_SS_RAD)
_MAX_PANELS = 12


def primary_metric(result: RobustResult, model: Any = None) -> str | None:
    """The metric the worst case is taken on: the model's objective, else ITAE, else first."""
    names = list(result.metrics)
    wanted = getattr(model, "primary_metric", None)
    for name in (wanted, *_PREFERRED):
        if name in names:
            return name
    return names[0] if names else None


def _fmt(x: Any) -> str:
    if x is None:
        return "-"
    if isinstance(x, float):
        if not math.isfinite(x):
            return str(x)
        return f"{x:.4g}"
    return str(x)


#: metrics drawn when present (the closed loop's); other models get all of theirs
PANEL_METRICS = (
    mk.TS_ERROR_MAX_SS_M,
    mk.TS_ERROR_RMS_SS_M,
    mk.JS_ERROR_MAX_SS_RAD,
    mk.ITAE,
    mk.U_PEAK_SS_V,
    mk.V_DEMAND_PEAK_V,
    mk.SATURATED_FRACTION_SS,
    mk.CHATTER,
)


def _panels(result: RobustResult) -> list[str]:
    names = [m for m in result.metrics if result.values(m).size]
    if {mk.ITAE, mk.CHATTER, mk.U_PEAK_SS_V} <= set(names):  # the closed loop's metric set
        names = [m for m in PANEL_METRICS if m in names]
    return names[:_MAX_PANELS]


def _grid(k: int) -> tuple[int, int]:
    ncols = min(4, max(1, k))
    return math.ceil(k / ncols), ncols


def _adjust(fig: Any, nrows: int) -> None:
    """Fixed margins (a layout engine costs seconds per figure on a loaded machine)."""
    top = 1.0 - 0.7 / fig.get_figheight()  # the suptitle above the panels' own titles
    left = min(0.25, 0.75 / fig.get_figwidth())  # room for the y label and its tick labels
    fig.subplots_adjust(left=left, right=0.98, bottom=0.6 / fig.get_figheight(), top=top,
                        wspace=0.45, hspace=0.55)


def _panel_figure(result: RobustResult, panel: tuple[float, float], draw: Any,
                  title: str) -> Any:
    """One panel per reported metric (:func:`_panels`), each drawn by ``draw(ax, name)``."""
    from matplotlib.figure import Figure

    names = _panels(result)
    nrows, ncols = _grid(len(names))
    fig = Figure(figsize=(panel[0] * ncols, panel[1] * nrows))
    for k, name in enumerate(names):
        ax = fig.add_subplot(nrows, ncols, k + 1)
        draw(ax, name)
        ax.set_title(name, fontsize=9)
        ax.tick_params(labelsize=7)
    fig.suptitle(title)
    _adjust(fig, nrows)
    return fig


def hist_figure(result: RobustResult) -> Any:
    """Histograms of the metrics over the sampled plants, the worst sample marked."""
    def draw(ax: Any, name: str) -> None:
        vals = result.values(name)
        ax.hist(vals, bins=max(5, min(40, int(np.sqrt(vals.size)) + 1)), color="C0")
        ax.axvline(result.metrics[name]["worst"], color="C3", linestyle="--", label="worst")
        ax.set_xlabel(metric_label(name), fontsize=8)
        ax.set_ylabel("plants [count]", fontsize=8)

    return _panel_figure(result, (3.2, 2.6), draw,
                         f"{result.scenario}: metrics over {result.summary['counts']['ok']} plants")


def box_figure(result: RobustResult) -> Any:
    """Box plots of the metrics over the sampled plants (whiskers at 5 and 95 %)."""
    def draw(ax: Any, name: str) -> None:
        ax.boxplot([result.values(name)], whis=(5, 95))
        ax.set_xticks([1], [name], fontsize=8)
        ax.set_xlabel(f"{result.values(name).size} plants [-]", fontsize=8)
        ax.set_ylabel(metric_label(name), fontsize=8)

    return _panel_figure(result, (2.6, 2.8), draw,
                         f"{result.scenario}: box plots (whiskers 5-95 %)")


def sensitivity_figure(result: RobustResult, metric: str) -> Any:
    from matplotlib.figure import Figure

    names = [n for n in result.uncertainty.names if n in result.nominal and _varies(result, n)]
    if not names:
        names = [n for n in result.uncertainty.names if n in result.nominal][:1]
    nrows, ncols = _grid(len(names))
    fig = Figure(figsize=(3.0 * ncols, 2.5 * nrows))
    chatter = set(result.summary["chattering_indices"])
    for k, name in enumerate(names):
        ax = fig.add_subplot(nrows, ncols, k + 1)
        nom = np.atleast_1d(np.asarray(result.nominal[name], dtype=float))
        for j in range(nom.size):
            xs, ys, cs = [], [], []
            for r in result.records:
                if r.status != "ok" or metric not in r.metrics:
                    continue
                val = np.atleast_1d(np.asarray(r.parameters[name], dtype=float))[j]
                x = val / nom[j] - 1.0 if nom[j] != 0 else val
                xs.append(100.0 * x if nom[j] != 0 else x)
                ys.append(float(r.metrics[metric]))
                cs.append(r.index in chatter)
            xs_a, ys_a, cs_a = np.array(xs), np.array(ys), np.array(cs, dtype=bool)
            if xs_a.size:
                ax.scatter(xs_a[~cs_a], ys_a[~cs_a], s=6, color=f"C{j}", label=f"joint {j + 1}")
                if cs_a.any():
                    ax.scatter(xs_a[cs_a], ys_a[cs_a], s=14, marker="x", color=f"C{j}")
        # parameters with a zero nominal value (the disturbance amplitude) are drawn absolute
        ax.set_xlabel(f"{name} deviation [%]" if np.all(nom != 0) else f"{name} [SI]", fontsize=8)
        ax.set_ylabel(metric_label(metric), fontsize=8)
        ax.set_title(name, fontsize=9)
        ax.tick_params(labelsize=7)
        if k == 0 and ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=6)
    fig.suptitle(f"{result.scenario}: {metric} against the plant parameters (x: chattering)")
    _adjust(fig, nrows)
    return fig


def _varies(result: RobustResult, name: str) -> bool:
    """True if parameter ``name`` takes more than one value over the sampled plants (a +-% range
    of a zero nominal value, such as an absent disturbance, does not)."""
    vals = [np.asarray(r.parameters[name], dtype=float) for r in result.records
            if name in r.parameters]
    return len(vals) > 1 and bool(np.ptp(np.stack(vals), axis=0).max() > 0)


def _describe_uncertainty(result: RobustResult) -> list[str]:
    lines = []
    for p in result.uncertainty.parameters:
        text = p.describe()
        nom = np.asarray(result.nominal.get(p.name, []), dtype=float)
        if p.distribution != "range" and nom.size and np.all(nom == 0):
            text += " (nominal 0, so it stays 0; sample it with distribution = \"range\")"
        lines.append(text)
    return lines


def summary_markdown(
    result: RobustResult, metric: str | None, figures: dict[str, str]
) -> str:
    """The one-page summary (Markdown)."""
    s = result.summary
    c, f = s["counts"], s["fractions"]
    t = result.timings
    lines = [
        f"# Robustness study: {result.scenario}",
        "",
        f"{result.samples} sampled plants, seed {result.seed}, executor "
        f"`{result.executor.get('name')}` ({result.executor.get('slots')} slots); "
        f"{_fmt(t.get('simulated'))} simulated in this run at {_fmt(t.get('sims_per_s'))} "
        "sims/s.",
        "",
        "The sampled parameters are those of the **true plant**; the controller (gains and its "
        "estimates R_hat, kb_hat, link lengths) is the scenario's and never changes.",
        "",
        "## Uncertainty",
        "",
        *[f"- {line}" for line in _describe_uncertainty(result)],
        "",
        "## Outcomes",
        "",
        "| outcome | samples | fraction |",
        "|---|---:|---:|",
        f"| completed | {c['completed']} | |",
        f"| diverged | {c['diverged']} | {_fmt(f['diverged'])} |",
        f"| saturated (saturated fraction in steady state > "
        f"{_fmt(s['thresholds']['saturation'])}) | {c['saturated']} | {_fmt(f['saturated'])} |",
        f"| chattering (chatter > {_fmt(s['thresholds']['chatter'])}) | {c['chattering']} | "
        f"{_fmt(f['chattering'])} |",
        f"| failed (not simulated: error or worker lost) | {c['failed']} | {_fmt(f['failed'])} |",
        "",
        "Fractions of diverged, saturated and chattering samples are shares of the completed "
        "samples. Chatter at about 85 Hz between +-v_max is the inner-loop trap of R_hat >= R "
        "in the inner law (20) (docs/paper-notes.md §5): a plant whose true resistance falls "
        "below the controller's estimate loses the damping of its electromechanical mode. "
        "How the study samples and what it reports: docs/guide/robust.md.",
        "",
        "## Metrics (over the samples that did not diverge)",
        "",
        "| metric | mean | q05 | median | q95 | worst | worst sample |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for name, m in result.metrics.items():
        lines.append(
            f"| {name} | {_fmt(m['mean'])} | {_fmt(m['q05'])} | {_fmt(m['q50'])} | "
            f"{_fmt(m['q95'])} | {_fmt(m['worst'])} | {m['worst_index']} |"
        )
    if metric is not None and metric in result.metrics:
        m = result.metrics[metric]
        lines += ["", f"## Worst case of `{metric}`: sample {m['worst_index']}", ""]
        lines += ["| parameter | value | deviation from nominal |", "|---|---|---|"]
        dev = m.get("worst_deviation") or {}
        for name, val in m["worst_parameters"].items():
            d = dev.get(name)
            dtxt = ", ".join(f"{100 * x:+.1f} %" for x in d) if d else "-"
            vtxt = ", ".join(_fmt(float(x)) for x in np.atleast_1d(val))
            lines.append(f"| {name} | {vtxt} | {dtxt} |")
    if s["failed"]:
        lines += ["", "## Failed samples", ""]
        for item in s["failed"][:20]:
            lines.append(f"- sample {item['index']}: {item['error']}")
        if len(s["failed"]) > 20:
            lines.append(f"- ... and {len(s['failed']) - 20} more (see samples.jsonl)")
    if s["diverged_indices"]:
        shown = ", ".join(str(i) for i in s["diverged_indices"][:30])
        lines += ["", f"Diverged samples: {shown}"]
    if figures:
        lines += ["", "## Figures", ""]
        for name, path in figures.items():
            lines.append(f"![{name}]({path})")
    lines += [
        "",
        "Files: `samples.jsonl` (one line per sample), `robust.json` (these statistics), "
        "`study.json` (what was asked; `fracctl robust --resume DIR` continues it).",
        "",
    ]
    return "\n".join(lines)


def write_report(
    result: RobustResult, model: Model, out: Path, *, figures: bool = True
) -> dict[str, Path]:
    """Write the figures (unless ``figures`` is False) and ``summary.md`` into ``out``; return
    ``{name: path}``. The worst cases' figures are the model's (:meth:`Model.case_figures`)."""
    from ..figures import save_figures

    figs: dict[str, Any] = {}
    metric = primary_metric(result, model)
    if figures and _panels(result):
        figs["metrics_hist"] = hist_figure(result)
        figs["metrics_box"] = box_figure(result)
    if figures and metric is not None:
        figs["sensitivity"] = sensitivity_figure(result, metric)
        figs.update(model.case_figures(result, metric))
    written: dict[str, Path] = dict(save_figures(figs, out)) if figs else {}
    rel = {name: path.name for name, path in written.items()}
    written["summary"] = write_text(out / "summary.md", summary_markdown(result, metric, rel))
    return written
