"""Figures of FO-PID loops on an FO plant: step, control effort, Bode and Nyquist of C G.

Each takes labelled :class:`~fracctl.plants.lti.LTIRun` objects (e.g. the starting and the
tuned controller) and follows the house rule of :func:`fracctl.plotting.figure_problems`.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["plot_step", "plot_effort", "plot_bode", "plot_nyquist", "write_figures"]



def _labelled(fig: Any, ax: Any, xlabel: str, ylabel: str, title: str) -> Any:
    """The house style of one panel: axis labels with units, a small title, grid, legend."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return fig

def _label(name: str) -> str:
    return "starting controller" if name.startswith("paper") else name.removesuffix(" gains") \
        + (" controller" if name.endswith(" gains") else "")


def _fig(nrows: int = 1):
    import matplotlib.pyplot as plt

    return plt.subplots(nrows, 1, figsize=(7.0, 3.2 * nrows + 0.6), sharex=True, squeeze=False,
                        layout="constrained")


def plot_step(runs: Mapping[str, Any]) -> Any:
    """Output y(t) of a unit step of the reference for each run."""
    fig, ax = _fig()
    ax = ax[0, 0]
    for name, run in runs.items():
        m = run.metrics
        ax.plot(run.t, run.y, label=f"{_label(name)}: ITAE {m['itae']:.4g}, overshoot "
                f"{m['overshoot']:.3g} %")
    t = next(iter(runs.values())).t
    ax.plot(t, np.ones_like(t), "k--", lw=0.8, label="reference")
    return _labelled(fig, ax, "time [s]", "output y [-]",
                     f"closed-loop unit-step response (exact): G = {_plant(runs)}")


def plot_effort(runs: Mapping[str, Any]) -> Any:
    """Control effort u(t) of the unit step (an ideal derivative's is unbounded at 0+)."""
    fig, ax = _fig()
    ax = ax[0, 0]
    for name, run in runs.items():
        if np.all(np.isfinite(run.u)):
            ax.plot(run.t, run.u, label=f"{_label(name)}: peak |u| {np.max(np.abs(run.u)):.4g}")
        else:
            ax.plot([], [], label=f"{_label(name)}: ideal derivative, |u| unbounded at t = 0+")
    return _labelled(fig, ax, "time [s]", "control effort u [-]",
                     "control effort of the unit step (exact)")


def _loop(run: Any) -> Any:
    return run.plant.controller.transfer_function() * run.plant.G


def _omega(runs: Mapping[str, Any]) -> np.ndarray:
    lo, hi = [], []
    for run in runs.values():
        a, b = _loop(run).undelayed()._corner_range()
        lo.append(a)
        hi.append(b)
    return np.geomspace(min(lo) / 100, max(hi) * 100, 2000)


def plot_bode(runs: Mapping[str, Any]) -> Any:
    """Bode diagram of the loop transfer function L = C G (exact) with its margins."""
    fig, axes = _fig(2)
    ax_m, ax_p = axes[:, 0]
    w = _omega(runs)
    for name, run in runs.items():
        m = run.metrics
        _loop(run).bode(w).plot(axes=(ax_m, ax_p),
                                label=f"{_label(name)}: PM {m['pm']:.3g} deg, GM {m['gm']:.3g} dB")
    ax_m.axhline(0, color="k", lw=0.6)
    ax_p.axhline(-180, color="k", lw=0.6)
    ax_m.legend(fontsize=8)
    fig.suptitle("Bode diagram of the loop transfer function L = C G (exact)", fontsize=10)
    return fig


def plot_nyquist(runs: Mapping[str, Any]) -> Any:
    """Nyquist diagram of L = C G with the unit circle around -1 scaled by 1/Ms."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.0, 6.0), layout="constrained")
    w = _omega(runs)
    for name, run in runs.items():
        g = _loop(run).frequency_response(w)
        keep = np.abs(g) < 20
        (line,) = ax.plot(g.real[keep], g.imag[keep],
                          label=f"{_label(name)}: Ms {run.metrics['ms']:.3g}")
        ax.plot(g.real[keep], -g.imag[keep], "--", color=line.get_color(), lw=0.7)
    ax.plot([-1], [0], "r+", markersize=12)
    ax.set_xlim(-3, 2)
    ax.set_ylim(-3, 3)
    ax.set_aspect("equal")
    return _labelled(fig, ax, "Re L(j omega) [-]", "Im L(j omega) [-]",
                     "Nyquist diagram of L = C G near -1 (omega < 0 dashed)")


def _plant(runs: Mapping[str, Any]) -> str:
    return str(next(iter(runs.values())).plant.G)


def write_figures(runs: Mapping[str, Any], directory: Path) -> dict[str, str]:
    """``step.png``, ``control_effort.png``, ``bode.png``, ``nyquist.png`` in ``directory``."""
    import matplotlib.pyplot as plt

    from ..fjedr._plotting import save_figure

    out = {}
    for key, draw in (("step", plot_step), ("control_effort", plot_effort),
                      ("bode", plot_bode), ("nyquist", plot_nyquist)):
        fig = draw(runs)
        save_figure(fig, directory / f"{key}.png")
        plt.close(fig)
        out[key] = f"{key}.png"
    return out
