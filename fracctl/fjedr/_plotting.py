"""Figures of closed-loop runs: the paper's Figures 2-9 and comparisons of several runs.

Every ``plot_*`` function takes one run or several and returns a :class:`matplotlib.figure.Figure`
built without :mod:`matplotlib.pyplot` (no global state, safe on the Agg backend, nothing to
close).  A *run* is anything with the signals of the :class:`~fracctl.simulation.SimResult`
contract.

Details: ``docs/methods-outputs.md``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import ConfigError, DimensionError
from ..figures._rules import figure_problems, log_floor
from ..figures._save import save_figure, save_figures
from ._runs import Run, as_runs, error_norm, scenario_setting

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = [
    "Run",
    "as_runs",
    "error_norm",
    "scenario_setting",
    "plot_task_tracking",
    "plot_error_norms",
    "plot_joint_tracking",
    "plot_voltages",
    "plot_voltage_demand",
    "plot_overview",
    "paper_figures",
    "paper_figure_builders",
    "FigureBuilder",
    "PAPER_FIGURES",
    "FIGURE_NAMES",
    "save_figure",
    "save_figures",
    "thin_minmax",
    "MAX_POINTS",
    "figure_problems",
]

#: Paper figure number -> caption (section 7 of the paper).
PAPER_FIGURES: dict[int, str] = {
    2: "Tracking performance in TS",
    3: "Norm of tracking error in TS",
    4: "Norm of tracking error in JS",
    5: "Tracking performance in JS",
    6: "The control efforts for both joints",
    7: "Tracking performance in TS",
    8: "Norm of tracking error in TS",
    9: "The control efforts for both joints",
}

#: Figure names :func:`paper_figures` returns, by controller space, in display order.
FIGURE_NAMES: dict[str, tuple[str, ...]] = {
    "joint": (
        "fig2_task_tracking",
        "fig3_task_error_norm",
        "fig4_joint_error_norm",
        "fig5_joint_tracking",
        "fig6_voltages",
        "voltage_demand",
    ),
    "task": (
        "fig7_task_tracking",
        "fig8_task_error_norm",
        "fig9_voltages",
        "joint_error_norm",
        "joint_tracking",
        "voltage_demand",
    ),
}

#: The signals :func:`paper_figures` draws from (besides ``t``).
PAPER_FIGURE_SIGNALS: tuple[str, ...] = ("q", "q_d", "X", "X_d", "u", "v")

_REF_STYLE: dict[str, Any] = {"color": "black", "linestyle": "--", "linewidth": 1.2}
_FIGSIZE = (8.0, 4.8)


#: Longest line drawn: longer time series are thinned to a min/max envelope of this many points
#: (every bucket keeps its extremes, so peaks, steady-state maxima and chatter stay visible).
MAX_POINTS = 4000


def thin_minmax(t: np.ndarray, y: np.ndarray, max_points: int | None = None):
    """Thin a time series to at most ``max_points`` samples keeping each bucket's min and max.

    Returns ``(t_sub, y_sub)``; the first and last samples and the global extremes are kept.
    Series no longer than ``max_points`` are returned unchanged.
    """
    t, y = np.asarray(t), np.asarray(y)
    idx = minmax_indices(y, max_points)
    return t[idx], y[idx]


def minmax_indices(y: np.ndarray, max_points: int | None = None) -> np.ndarray:
    """Sorted indices of at most ``max_points`` samples of ``y``: the first, the last, and the
    minimum and maximum of each of ``(max_points - 2) // 2`` equal buckets (all indices when
    ``y`` is no longer than ``max_points``)."""
    max_points = MAX_POINTS if max_points is None else int(max_points)
    y = np.asarray(y)
    n = y.shape[0]
    if n <= max_points or max_points < 4:
        return np.arange(n)
    buckets = (max_points - 2) // 2
    size = -(-n // buckets)
    pad = buckets * size - n
    yy = np.concatenate([y, np.full(pad, y[-1])]) if pad else y
    blocks = yy.reshape(buckets, size)
    base = np.arange(buckets) * size
    idx = np.concatenate([[0, n - 1], base + np.argmin(blocks, axis=1),
                          base + np.argmax(blocks, axis=1)])
    return np.unique(np.minimum(idx, n - 1))


def _path_indices(P: np.ndarray, max_points: int | None = None) -> np.ndarray:
    """Indices thinning a planar path ``P`` (N, 2): the min/max envelope of x and of y, each
    with half the points, so every extreme of either coordinate is drawn."""
    max_points = MAX_POINTS if max_points is None else int(max_points)
    if P.shape[0] <= max_points:
        return np.arange(P.shape[0])
    half = max_points // 2
    return np.union1d(minmax_indices(P[:, 0], half), minmax_indices(P[:, 1], half))


def _line(ax: Axes, t: np.ndarray, y: np.ndarray, **kw):
    """``ax.plot`` of a time series, thinned with :func:`thin_minmax`."""
    tt, yy = thin_minmax(t, y)
    return ax.plot(tt, yy, **kw)


# ----------------------------------------------------------------------------------------------
# Figure helpers
# ----------------------------------------------------------------------------------------------
def _grid_figure(figsize) -> Figure:
    """An empty Figure on an Agg canvas (:func:`save_figure` checks its layout with the
    renderer that drew it), laid out by :func:`_title` once its texts are set."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    return fig


def _new_figure(nrows: int = 1, ncols: int = 1, *, figsize=_FIGSIZE, sharex: bool = True):
    fig = _grid_figure(figsize)
    axes = fig.subplots(nrows, ncols, sharex=sharex, squeeze=False)
    return fig, axes


def _colors(k: int) -> list:
    from matplotlib import colormaps

    cmap = colormaps["tab10"]
    return [cmap(i % 10) for i in range(k)]


def _title(fig: Figure, title: str | None, default: str) -> None:
    """The figure's suptitle; then, for a figure without a layout engine, its layout
    (:func:`~fracctl.figure_layout.place_grid`, or constrained layout where that declines)."""
    from ..figures._layout import place_grid

    fig.suptitle(default if title is None else title)
    if fig.get_layout_engine() is None and not place_grid(fig):
        fig.set_layout_engine("constrained")


def _mark_steady_state(ax: Axes, t_ss: float | None) -> None:
    if t_ss is not None and np.isfinite(t_ss):
        ax.axvspan(float(t_ss), ax.get_xlim()[1], color="0.92", zorder=0, lw=0)
        ax.axvline(float(t_ss), color="0.5", lw=0.8, ls=":")


def _t_ss_of(runs: list[Run], t_ss: float | None) -> float | None:
    if t_ss is not None:
        return float(t_ss)
    value = scenario_setting(runs[0], "sim.t_ss")
    return None if value is None else float(value)


def _v_max_of(runs: list[Run], v_max: float | None) -> float | None:
    if v_max is not None:
        return float(v_max)
    value = scenario_setting(runs[0], "controller.v_max")
    return None if value is None else float(value)


def _n_joints(runs: list[Run], name: str) -> int:
    n = {run.signal(name).shape[1] for run in runs}
    if len(n) != 1:
        raise DimensionError(f"runs must have the same number of joints; got {sorted(n)}")
    return n.pop()


# ----------------------------------------------------------------------------------------------
# The figures
# ----------------------------------------------------------------------------------------------
def plot_task_tracking(
    results: Any,
    labels: Sequence[str] | None = None,
    *,
    kind: str = "both",
    title: str | None = None,
) -> Figure:
    """End effector against its reference in task space (paper Figs 2 and 7).

    Parameters
    ----------
    results : run, sequence of runs or mapping ``{label: run}``
        Needs signals ``X`` and ``X_d``, shape ``(N + 1, 2)``, m.
    labels : sequence of str, optional
        Legend entries, one per run.
    kind : {"both", "path", "components"}
        ``"path"``: the x-y plane (Fig. 2); ``"components"``: x(t) and y(t) (Fig. 7);
        ``"both"``: the path on the left, the components on the right.
    title : str, optional
        Figure title.

    Returns
    -------
    matplotlib.figure.Figure
    """
    if kind not in ("both", "path", "components"):
        raise ConfigError(f"kind must be 'both', 'path' or 'components'; got {kind!r}")
    runs = as_runs(results, labels)
    colors = _colors(len(runs))
    ref = runs[0]
    Xd = ref.signal("X_d")
    m = Xd.shape[1]  # 2 for the planar arm, 3 for the tip of a URDF arm
    size = (10.0, 4.8 if m == 2 else 6.4) if kind == "both" else _FIGSIZE
    fig = _grid_figure(size)
    comps = "xyz"[:m]
    axes: list = []
    if kind == "both":
        grid = fig.add_gridspec(m, 2, width_ratios=(1.0, 1.3))
        ax_path = fig.add_subplot(grid[:, 0])
        for k in range(m):
            axes.append(fig.add_subplot(grid[k, 1], sharex=axes[0] if axes else None))
    elif kind == "path":
        ax_path = fig.add_subplot(1, 1, 1)
    else:
        ax_path = None
        for k in range(m):
            axes.append(fig.add_subplot(m, 1, k + 1, sharex=axes[0] if axes else None))
    if ax_path is not None:
        _draw_path(ax_path, runs)
    if axes:
        for k, (ax, comp) in enumerate(zip(axes, comps, strict=True)):
            _line(ax, ref.t, Xd[:, k], label=f"desired ${comp}_d$", **_REF_STYLE)
            for run, c in zip(runs, colors, strict=True):
                _line(ax, run.t, run.signal("X")[:, k], color=c, lw=1.0, label=run.label)
            ax.set_ylabel(f"{comp} [m]")
            ax.grid(True, alpha=0.3)
            if k < m - 1:
                ax.tick_params(labelbottom=False)
        axes[0].legend(fontsize="small", loc="upper right")
        axes[-1].set_xlabel("time [s]")
    _title(fig, title, "Tracking performance in task space")
    return fig


def _draw_path(ax: Axes, runs: list[Run]) -> None:
    """The path in the plane of the two coordinates X_d spans most (x-y for the planar arm)."""
    Xd = runs[0].signal("X_d")
    a, b = sorted(np.argsort(np.ptp(Xd, axis=0))[::-1][:2]) if Xd.shape[1] > 2 else (0, 1)
    xd_idx = _path_indices(Xd[:, [a, b]])
    ax.plot(Xd[xd_idx, a], Xd[xd_idx, b], label="desired $X_d$", **_REF_STYLE)
    for run, c in zip(runs, _colors(len(runs)), strict=True):
        X = run.signal("X")
        idx = _path_indices(X[:, [a, b]])
        ax.plot(X[idx, a], X[idx, b], color=c, lw=1.2, label=run.label)
        ax.plot(X[0, a], X[0, b], "o", color=c, ms=4)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel(f"{'xyz'[a]} [m]")
    ax.set_ylabel(f"{'xyz'[b]} [m]")
    ax.set_title(f"path in the {'xyz'[a]}-{'xyz'[b]} plane (o: start)", fontsize="medium")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small", loc="best")


def plot_error_norms(
    results: Any,
    labels: Sequence[str] | None = None,
    *,
    space: str = "task",
    t_ss: float | None = None,
    logy: bool = False,
    title: str | None = None,
) -> Figure:
    """Norm of the tracking error against time (paper Figs 3, 4 and 8).

    Parameters
    ----------
    results : run, sequence of runs or mapping ``{label: run}``
    labels : sequence of str, optional
    space : {"task", "joint"}
        ``||X_d - X||`` in m, or ``||q_d - q||`` in rad.
    t_ss : float, optional
        Start of the steady state, s (default: the scenario's ``sim.t_ss``).  The steady-state
        region is shaded and each run's steady-state maximum drawn as a dotted line and given in
        the legend.
    logy : bool
        Logarithmic error axis (useful when runs differ by orders of magnitude).
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    runs = as_runs(results, labels)
    t_ss = _t_ss_of(runs, t_ss)
    fig, axes = _new_figure()
    _draw_error_norm(axes[0, 0], runs, space, t_ss, logy)
    default = "Norm of tracking error in " + ("task space" if space == "task" else "joint space")
    if t_ss is not None:
        default += " (shaded: steady state)"
    _title(fig, title, default)
    return fig


def _draw_error_norm(ax: Axes, runs: list[Run], space: str, t_ss: float | None,
                     logy: bool) -> None:
    unit = {"task": "m", "joint": "rad"}.get(space)
    if unit is None:
        raise ConfigError(f"space must be 'task' or 'joint'; got {space!r}")
    symbol = r"\|X_d - X\|" if space == "task" else r"\|q_d - q\|"
    levels = []  # each run's steady-state maximum (without a steady state, its whole run's)
    for run, c in zip(runs, _colors(len(runs)), strict=True):
        e = error_norm(run, space)
        label = run.label
        steady = run.t >= t_ss if t_ss is not None else np.zeros(run.t.shape, bool)
        levels.append(float(np.max(e[steady] if steady.any() else e)) if e.size else np.nan)
        if steady.any():
            label = f"{run.label} (max for t >= {t_ss:g} s: {levels[-1]:.3g} {unit})"
            ax.axhline(levels[-1], color=c, lw=0.8, ls=":")
        _line(ax, run.t, e, color=c, lw=1.0, label=label)
    if logy:
        ax.set_yscale("log")
        if (floor := log_floor(levels)) is not None:  # an error near 0 squashes no plot
            ax.set_ylim(bottom=floor)
    else:
        ax.set_ylim(bottom=0.0)
    ax.set_xlim(min(r.t[0] for r in runs), max(r.t[-1] for r in runs))
    _mark_steady_state(ax, t_ss)
    ax.set_xlabel("time [s]")
    ax.set_ylabel(f"${symbol}$ [{unit}]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small", loc="best")


def plot_joint_tracking(
    results: Any,
    labels: Sequence[str] | None = None,
    *,
    title: str | None = None,
) -> Figure:
    """Link angles ``q`` against the desired ``q_d``, one panel per joint (paper Fig. 5)."""
    runs = as_runs(results, labels)
    n = _n_joints(runs, "q")
    fig, axes = _new_figure(n, 1, figsize=(8.0, 2.4 * n + 0.6))
    colors = _colors(len(runs))
    ref = runs[0]
    qd = ref.signal("q_d")
    for i in range(n):
        ax = axes[i, 0]
        _line(ax, ref.t, qd[:, i], label=f"desired $q_{{d,{i + 1}}}$", **_REF_STYLE)
        for run, c in zip(runs, colors, strict=True):
            _line(ax, run.t, run.signal("q")[:, i], color=c, lw=1.0, label=run.label)
        ax.set_ylabel(f"$q_{i + 1}$ [rad]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="small", loc="upper right")
    axes[-1, 0].set_xlabel("time [s]")
    _title(fig, title, "Tracking performance in joint space")
    return fig


def plot_voltages(
    results: Any,
    labels: Sequence[str] | None = None,
    *,
    v_max: float | None = None,
    show_demand: bool = False,
    title: str | None = None,
) -> Figure:
    """Applied motor voltages ``u``, one panel per joint (paper Figs 6 and 9).

    Parameters
    ----------
    results : run, sequence of runs or mapping ``{label: run}``
    labels : sequence of str, optional
    v_max : float, optional
        Limit of the voltage limiter (23)-(24), V (default: the scenario's
        ``controller.v_max``); drawn as dashed lines at +-v_max.
    show_demand : bool
        Also draw the unclipped demand ``v`` (thin, translucent); the voltage axis stays at
        +-1.3 v_max so that a kilovolt start-up spike does not flatten the picture.
    title : str, optional
    """
    runs = as_runs(results, labels)
    v_max = _v_max_of(runs, v_max)
    n = _n_joints(runs, "u")
    fig, axes = _new_figure(n, 1, figsize=(8.0, 2.4 * n + 0.6))
    for i in range(n):
        _draw_voltages(axes[i, 0], runs, i, v_max, show_demand)
    axes[-1, 0].set_xlabel("time [s]")
    _title(fig, title, "Control voltages (after the limiter)")
    return fig


def _draw_voltages(ax: Axes, runs: list[Run], i: int, v_max: float | None,
                   show_demand: bool) -> None:
    for run, c in zip(runs, _colors(len(runs)), strict=True):
        if show_demand:
            _line(ax, run.t, run.signal("v")[:, i], color=c, lw=0.6, alpha=0.35,
                    label=f"{run.label}: demand v")
        _line(ax, run.t, run.signal("u")[:, i], color=c, lw=0.9, label=run.label)
    if v_max is not None:
        for sign in (1.0, -1.0):
            ax.axhline(sign * v_max, color="tab:red", lw=0.9, ls="--",
                       label=f"limit $\\pm v_{{max}}$ = {v_max:g} V" if sign > 0 else None)
        if show_demand:
            ax.set_ylim(-1.3 * v_max, 1.3 * v_max)
    ax.set_ylabel(f"$u_{i + 1}$ [V]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small", loc="upper right")


def plot_overview(
    results: Any,
    labels: Sequence[str] | None = None,
    *,
    t_ss: float | None = None,
    v_max: float | None = None,
    logy: bool = False,
    title: str | None = None,
) -> Figure:
    """One figure with the essentials of one or several runs (what ``SimResult.plot()`` shows).

    Panels: the x-y path (Figs 2, 7), the task- and joint-space error norms (Figs 3, 4, 8) and
    the voltage of each joint (Figs 6, 9).  Handy to compare gains (``{"paper": r0, "tuned":
    r1}``) or worst-case Monte-Carlo samples.
    """
    runs = as_runs(results, labels)
    t_ss = _t_ss_of(runs, t_ss)
    v_max = _v_max_of(runs, v_max)
    n = _n_joints(runs, "u")
    from matplotlib.figure import Figure

    fig = Figure(figsize=(12.0, 2.2 * (n + 1) + 0.6), layout="constrained")
    outer = fig.add_gridspec(1, 2, width_ratios=(1.0, 1.2))
    left = outer[0, 0].subgridspec(2, 1)
    right = outer[0, 1].subgridspec(n + 1, 1)
    _draw_path(fig.add_subplot(left[0, 0]), runs)
    ax_ts = fig.add_subplot(left[1, 0])
    _draw_error_norm(ax_ts, runs, "task", t_ss, logy)
    ax_js = fig.add_subplot(right[0, 0], sharex=ax_ts)
    _draw_error_norm(ax_js, runs, "joint", t_ss, logy)
    for i in range(n):
        ax = fig.add_subplot(right[i + 1, 0], sharex=ax_ts)
        _draw_voltages(ax, runs, i, v_max, False)
        ax.set_xlabel("time [s]" if i == n - 1 else "")
    _title(fig, title, "Closed-loop overview")
    return fig


def plot_voltage_demand(
    results: Any,
    labels: Sequence[str] | None = None,
    *,
    v_max: float | None = None,
    t_max: float | None = 1.0,
    title: str | None = None,
) -> Figure:
    """The unclipped voltage demand ``v`` on a symmetric-log axis, with the applied ``u``.

    Starting from rest, the D^(1+gamma) term of the outer loop makes the demand spike to
    kilovolts for a fraction of a second; the limiter (23)-(24) hides it from Figs 6 and 9.

    Parameters
    ----------
    t_max : float or None
        Show ``t <= t_max`` s (default 1 s, the start-up); ``None`` for the whole run.
    """
    runs = as_runs(results, labels)
    v_max = _v_max_of(runs, v_max)
    n = _n_joints(runs, "v")
    fig, axes = _new_figure(n, 1, figsize=(8.0, 2.4 * n + 0.6))
    colors = _colors(len(runs))
    for i in range(n):
        ax = axes[i, 0]
        for run, c in zip(runs, colors, strict=True):
            keep = slice(None) if t_max is None else run.t <= t_max
            v = run.signal("v")[keep, i]
            peak = float(np.max(np.abs(v))) if v.size else float("nan")
            _line(ax, run.t[keep], run.signal("u")[keep, i], color=c, lw=3.0, alpha=0.3,
                    label=f"{run.label}: applied u")
            _line(ax, run.t[keep], v, color=c, lw=0.9,
                    label=f"{run.label}: demand v (peak {peak:.3g} V)")
        if v_max is not None:
            for sign in (1.0, -1.0):
                ax.axhline(sign * v_max, color="tab:red", lw=0.8, ls="--",
                           label=f"$\\pm v_{{max}}$ = {v_max:g} V" if sign > 0 else None)
        ax.set_yscale("symlog", linthresh=max(1.0, (v_max or 10.0) / 4))
        ax.set_ylabel(f"$v_{i + 1}$, symlog [V]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="small", loc="upper right")
    axes[-1, 0].set_xlabel("time [s]")
    window = "" if t_max is None else f", t <= {t_max:g} s"
    _title(fig, title, f"Unclipped voltage demand vs applied voltage{window}")
    return fig


@dataclass(frozen=True)
class FigureBuilder:
    """A figure not drawn yet: ``builder()`` draws it.  ``cost`` (about the number of panels)
    lets :func:`save_figures` share the drawing between processes evenly."""

    draw: Any
    cost: float = 1.0

    def __call__(self) -> Figure:
        return self.draw()


def paper_figure_builders(result: Any, *, label: str | None = None) -> dict[str, FigureBuilder]:
    """:func:`paper_figures` not drawn yet: name -> :class:`FigureBuilder` (for
    :func:`save_figures`, which then draws each figure in the process that renders it)."""
    run = as_runs(result, None if label is None else [label])[0]
    space = scenario_setting(run, "controller.space", "joint")
    if space not in FIGURE_NAMES:
        raise ConfigError(f"controller.space must be 'joint' or 'task'; got {space!r}")
    name = scenario_setting(run, "name") or run.label

    n_joints = run.signal("u").shape[1]
    m = run.signal("X_d").shape[1]

    def cap(num: int | None, text: str) -> str:
        prefix = f"Fig. {num}: " if num is not None else ""
        if n_joints != 2:
            text = text.replace("for both joints", f"for the {n_joints} joints")
        return f"{prefix}{text} ({name})"

    def b(cost: float, fn: Any, *args: Any, **kw: Any) -> FigureBuilder:
        return FigureBuilder(lambda: fn(run, *args, **kw), cost)

    demand = b(n_joints, plot_voltage_demand, title=cap(None, "Unclipped voltage demand at "
                                                              "start-up"))
    if space == "joint":
        return {
            "fig2_task_tracking": b(m + 1, plot_task_tracking, title=cap(2, PAPER_FIGURES[2])),
            "fig3_task_error_norm": b(1, plot_error_norms, space="task",
                                      title=cap(3, PAPER_FIGURES[3])),
            "fig4_joint_error_norm": b(1, plot_error_norms, space="joint",
                                       title=cap(4, PAPER_FIGURES[4])),
            "fig5_joint_tracking": b(n_joints, plot_joint_tracking,
                                     title=cap(5, PAPER_FIGURES[5])),
            "fig6_voltages": b(n_joints, plot_voltages, title=cap(6, PAPER_FIGURES[6])),
            "voltage_demand": demand,
        }
    return {
        "fig7_task_tracking": b(m + 1, plot_task_tracking, title=cap(7, PAPER_FIGURES[7])),
        "fig8_task_error_norm": b(1, plot_error_norms, space="task",
                                  title=cap(8, PAPER_FIGURES[8])),
        "fig9_voltages": b(n_joints, plot_voltages, title=cap(9, PAPER_FIGURES[9])),
        "joint_error_norm": b(1, plot_error_norms, space="joint",
                              title=cap(None, "Norm of tracking error in JS")),
        "joint_tracking": b(n_joints, plot_joint_tracking,
                            title=cap(None, "Tracking performance in JS")),
        "voltage_demand": demand,
    }


def paper_figures(result: Any, *, label: str | None = None) -> dict[str, Figure]:
    """Draw the paper's figures for one run: name -> Figure (names in :data:`FIGURE_NAMES`).

    A joint-space controller (``controller.space == "joint"``, Simulation 1) gives Figs 2-6; a
    task-space one (Simulation 2) gives Figs 7-9 and the joint-space figures the paper does not
    show.  Both add ``"voltage_demand"`` (:func:`plot_voltage_demand`), which the paper omits.
    """
    return {k: b() for k, b in paper_figure_builders(result, label=label).items()}
