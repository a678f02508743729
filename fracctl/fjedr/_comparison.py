"""Figures that compare two or more runs so that no curve hides another.

Runs of a comparison (starting against tuned gains, the nominal against the worst plant) often
agree everywhere but at start-up, or one of them chatters over the other. Each figure here
draws the whole run beside a zoom on the start-up, puts the busier curve behind the smoother
one, and, for two runs, adds their difference:

* :func:`plot_voltage_comparison`: the applied voltages ``u`` per joint, and ``u_b - u_a``;
* :func:`plot_tracking_comparison`: the x-y path beside the error norms on a log axis.

Runs are given as in :mod:`fracctl.plotting` (a mapping ``{label: run}`` or a sequence).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import ConfigError
from . import _plotting as _p

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = ["plot_voltage_comparison", "plot_tracking_comparison", "DEFAULT_STARTUP"]

#: Length of the start-up window of the zoomed panels [s].
DEFAULT_STARTUP = 0.5

#: Line styles by run order: a wide translucent band first, then thin lines on top of it.
_STYLES = (
    {"lw": 2.8, "alpha": 0.45},
    {"lw": 1.0},
    {"lw": 1.0, "ls": "--"},
    {"lw": 1.0, "ls": ":"},
)


def _style(k: int) -> dict:
    return _STYLES[min(k, len(_STYLES) - 1)]


def _busyness(y: np.ndarray) -> float:
    """Mean absolute sample-to-sample change: a chattering curve is drawn behind."""
    return float(np.mean(np.abs(np.diff(y)))) if y.size > 1 else 0.0


def _on_grid(run: _p.Run, t: np.ndarray, name: str) -> np.ndarray:
    y = run.signal(name)
    if run.t.shape == t.shape and np.allclose(run.t, t):
        return y
    return np.column_stack([np.interp(t, run.t, y[:, j]) for j in range(y.shape[1])])


def _comparison_runs(results: Any, labels: Sequence[str] | None) -> list[_p.Run]:
    runs = _p.as_runs(results, labels)
    if len(runs) < 2:
        raise ConfigError(f"a comparison needs at least 2 runs; got {len(runs)}")
    return runs


def _draw_signal(ax: Axes, runs: list[_p.Run], name: str, i: int, window: float | None,
                 colors: list) -> None:
    series = [r.signal(name)[:, i] for r in runs]
    order = sorted(range(len(runs)), key=lambda k: -_busyness(series[k]))
    for z, k in enumerate(order):
        t = runs[k].t
        keep = slice(None) if window is None else t <= window
        _p._line(ax, t[keep], series[k][keep], color=colors[k], label=runs[k].label,
                 zorder=2 + z, **_style(k))


def _limit_lines(ax: Axes, v_max: float | None) -> None:
    """Draw +-v_max where the voltages come near it (else it would squash the curves)."""
    if v_max is None or max(abs(ax.dataLim.y0), abs(ax.dataLim.y1)) < 0.5 * v_max:
        return
    for sign in (1.0, -1.0):
        ax.axhline(sign * v_max, color="tab:red", lw=0.9, ls="--", zorder=1,
                   label=f"limit $\\pm v_{{max}}$ = {v_max:g} V" if sign > 0 else None)


def _legend_in_order(ax: Axes, runs: list[_p.Run]) -> None:
    handles, names = ax.get_legend_handles_labels()
    order = [r.label for r in runs]
    pairs = sorted(zip(names, handles, strict=True),
                   key=lambda p: order.index(p[0]) if p[0] in order else len(order))
    ax.legend([h for _, h in pairs], [n for n, _ in pairs], fontsize="small",
              loc="upper right", ncols=min(3, len(pairs)))


def plot_voltage_comparison(
    results: Any,
    labels: Sequence[str] | None = None,
    *,
    v_max: float | None = None,
    startup: float = DEFAULT_STARTUP,
    t_ss: float | None = None,
    title: str | None = None,
) -> Figure:
    """Applied voltages of two or more runs: the whole run, the start-up, the difference.

    One row per joint (whole run on the left, ``t <= startup`` on the right, sharing the
    voltage axis), and for exactly two runs a last row with ``u_b - u_a`` of every joint. The
    limit ``+-v_max`` of (23)-(24) is drawn where the voltages come near it.

    Parameters
    ----------
    results : sequence of runs or mapping ``{label: run}``
        At least two runs with the signal ``u``.
    labels : sequence of str, optional
    v_max : float, optional
        Voltage limit [V] (default: the first run's ``controller.v_max``).
    startup : float
        Length of the zoomed start-up window [s] (default 0.5).
    t_ss : float, optional
        Start of the steady state [s], shaded (default: the scenario's ``sim.t_ss``).
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    runs = _comparison_runs(results, labels)
    n = _p._n_joints(runs, "u")
    v_max, t_ss = _p._v_max_of(runs, v_max), _p._t_ss_of(runs, t_ss)
    rows = n + (1 if len(runs) == 2 else 0)
    fig, axes = _grid(rows)
    colors = _p._colors(len(runs))
    for i in range(n):
        for ax, window in zip(axes[i], (None, startup), strict=True):
            _draw_signal(ax, runs, "u", i, window, colors)
            _limit_lines(ax, v_max)
        axes[i][0].set_ylabel(f"$u_{i + 1}$ [V]")
    if len(runs) == 2:
        a, b = runs
        du = _on_grid(b, a.t, "u") - a.signal("u")
        joint_colors = _p._colors(len(runs) + n)[len(runs):]
        for ax, window in zip(axes[n], (None, startup), strict=True):
            keep = slice(None) if window is None else a.t <= window
            for i in range(n):
                _p._line(ax, a.t[keep], du[keep, i], color=joint_colors[i], lw=1.0,
                         label=f"joint {i + 1}")
            ax.axhline(0.0, color="0.4", lw=0.6)
        axes[n][0].set_ylabel(r"$\Delta u$ [V]")
        axes[n][0].set_title(f"difference: {b.label} minus {a.label}", loc="left",
                             fontsize="medium")
        axes[n][0].legend(fontsize="small", loc="upper right")
    _finish(axes, runs, startup, t_ss)
    _legend_in_order(axes[0][0], runs)
    _p._title(fig, title, "Motor voltages: " + " vs ".join(r.label for r in runs))
    return fig


def _grid(rows: int) -> tuple[Figure, list[tuple[Axes, Axes]]]:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11.0, 2.3 * rows + 0.8), layout="constrained")
    grid = fig.add_gridspec(rows, 2, width_ratios=(2.3, 1.0))
    axes: list[tuple[Axes, Axes]] = []
    for r in range(rows):
        whole = fig.add_subplot(grid[r, 0], sharex=axes[0][0] if axes else None)
        zoom = fig.add_subplot(grid[r, 1], sharex=axes[0][1] if axes else None, sharey=whole)
        axes.append((whole, zoom))
    return fig, axes


def _finish(axes: list[tuple[Axes, Axes]], runs: list[_p.Run], startup: float,
            t_ss: float | None) -> None:
    t_end = max(float(r.t[-1]) for r in runs)
    for whole, zoom in axes:
        whole.set_xlim(float(runs[0].t[0]), t_end)
        zoom.set_xlim(float(runs[0].t[0]), startup)
        _p._mark_steady_state(whole, t_ss)
        for ax in (whole, zoom):
            ax.grid(True, alpha=0.3)
    shaded = " (shaded: steady state)" if t_ss is not None else ""
    axes[0][0].set_title(f"whole run{shaded}", loc="left", fontsize="medium")
    axes[0][1].set_title(f"start-up, t <= {startup:g} s", loc="left", fontsize="medium")
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")


def plot_tracking_comparison(
    results: Any,
    labels: Sequence[str] | None = None,
    *,
    space: str = "task",
    t_ss: float | None = None,
    title: str | None = None,
) -> Figure:
    """The x-y path of two or more runs beside their error norms on a log axis.

    Errors of millimetres do not show on the path of a 0.15 m circle, so the right panel draws
    ``||X_d - X||`` (or ``||q_d - q||`` with ``space="joint"``) of each run, log scale, with its
    steady-state maximum.

    Parameters
    ----------
    results : sequence of runs or mapping ``{label: run}``
        At least two runs with the signals ``X``, ``X_d`` (and ``q``, ``q_d`` for joint space).
    labels : sequence of str, optional
    space : {"task", "joint"}
    t_ss : float, optional
        Start of the steady state [s] (default: the scenario's ``sim.t_ss``).
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.figure import Figure

    runs = _comparison_runs(results, labels)
    t_ss = _p._t_ss_of(runs, t_ss)
    fig = Figure(figsize=(12.0, 5.0), layout="constrained")
    left, right = fig.subplots(1, 2, width_ratios=(1.0, 1.4))
    _p._draw_path(left, runs)
    left.set_title("path in the x-y plane (o: start)", fontsize="medium")
    _p._draw_error_norm(right, runs, space, t_ss, True)
    right.set_title(f"{space}-space error norm, log scale", fontsize="medium")
    _p._title(fig, title, "Tracking: " + " vs ".join(r.label for r in runs))
    return fig
