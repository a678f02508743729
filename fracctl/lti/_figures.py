"""Figures of FO-PID loops on an FO plant: step, control effort, Bode and Nyquist of C G.

Each takes labelled :class:`~fracctl.lti.LTIRun` objects (e.g. the starting and the
tuned controller) and follows the house rule of :func:`fracctl.figures.figure_problems`; the
starting and the tuned design keep their colours in every figure
(:func:`fracctl.figures.design_color`). The step figure adds a zoom on the first seconds when
the tuned transient is over within a tenth of the horizon. An ideal derivative ``kd s^mu``
makes the effort ``C / (1 + C G)`` improper (a Dirac-like pulse at t = 0, no function to
draw): the effort figure then draws that controller with its derivative band-limited at ten
times the loop's gain crossover, ``kd s^mu / (s/omega_f + 1)^ceil(mu)``, and says so.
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


def _fig(nrows: int = 1, sharex: bool = True):
    import matplotlib.pyplot as plt

    return plt.subplots(nrows, 1, figsize=(7.0, 3.2 * nrows + 0.6), sharex=sharex,
                        squeeze=False, layout="constrained")


def _color(name: str) -> str | None:
    from ..figures._colors import design_color

    return design_color(_label(name))


#: A zoom panel is added when the tuned transient is over within this fraction of the horizon.
ZOOM_FRACTION = 0.1


def _zoom_end(runs: Mapping[str, Any]) -> float | None:
    """3 x the tuned (last) run's settling time, when that is short against the horizon."""
    run = list(runs.values())[-1]
    ts = run.metrics.get("settling_time")
    try:
        ts = float(ts)
    except (TypeError, ValueError):
        return None
    horizon = float(run.t[-1])
    return 3.0 * ts if 0 < ts <= ZOOM_FRACTION * horizon else None


def plot_step(runs: Mapping[str, Any]) -> Any:
    """Output y(t) of a unit step of the reference for each run (and a zoom on the tuned
    transient when it is over within a tenth of the horizon)."""
    end = _zoom_end(runs)
    fig, axes = _fig(2 if end is not None else 1, sharex=False)
    t = next(iter(runs.values())).t
    for k, ax in enumerate(axes[:, 0]):
        for name, run in runs.items():
            m = run.metrics
            ax.plot(run.t, run.y, color=_color(name),
                    label=f"{_label(name)}: ITAE {m['itae']:.4g}, overshoot "
                          f"{m['overshoot']:.3g} %")
        ax.plot(t, np.ones_like(t), "k--", lw=0.8, label="reference")
        if k == 0:
            _labelled(fig, ax, "time [s]", "output y [-]",
                      f"closed-loop unit-step response (exact): G = {_plant(runs)}")
        else:
            ax.set_xlim(0.0, end)
            _labelled(fig, ax, "time [s]", "output y [-]",
                      f"the first {end:.3g} s (3 x the tuned settling time)")
    return fig


def plot_effort(runs: Mapping[str, Any]) -> Any:
    """Control effort u(t) of the unit step; an ideal derivative's is drawn band-limited at
    ten times the gain crossover (module docstring)."""
    end = _zoom_end(runs)
    fig, axes = _fig(2 if end is not None else 1, sharex=False)
    efforts = {}
    for name, run in runs.items():
        if np.all(np.isfinite(run.u)):
            efforts[name] = (run.u, "")
        else:
            u, w_f = _band_limited_effort(run)
            efforts[name] = (u, f", derivative band-limited at {w_f:.3g} rad/s")
    title = "control effort of the unit step (exact)"
    if any(note for _, note in efforts.values()):
        title += ("; an ideal derivative's is a pulse at t = 0+ (unbounded): drawn with "
                  "kd s^mu / (s/omega_f + 1)^ceil(mu), omega_f = 10 x the gain crossover")
    for k, ax in enumerate(axes[:, 0]):
        for name, run in runs.items():
            u, note = efforts[name]
            ax.plot(run.t, u, color=_color(name),
                    label=f"{_label(name)}: peak |u| {np.max(np.abs(u)):.4g}{note}")
        if k == 0:
            _labelled(fig, ax, "time [s]", "control effort u [-]", _wrap(title))
        else:
            ax.set_xlim(0.0, end)
            _labelled(fig, ax, "time [s]", "control effort u [-]", f"the first {end:.3g} s")
    return fig


def _wrap(text: str, width: int = 95) -> str:
    import textwrap

    return "\n".join(textwrap.wrap(text, width))


def _band_limited_effort(run: Any) -> tuple[np.ndarray, float]:
    """The unit-step effort of ``run``'s controller with its derivative band-limited at ten
    times the loop's gain crossover (or ten times its highest feature), and that frequency."""
    import dataclasses
    import math

    from ..fotf import feedback, step_response

    ctrl, G = run.plant.controller, run.plant.G
    L = ctrl.transfer_function() * G
    wgc = L.margins().omega_gain_crossover
    w_f = 10.0 * (wgc if math.isfinite(wgc) else L.undelayed()._feature_range()[1])
    C = dataclasses.replace(ctrl, omega_f=w_f).transfer_function()
    u = np.asarray(step_response(feedback(C, G), run.t).outputs, dtype=float)
    return u, w_f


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
        _loop(run).bode(w).plot(axes=(ax_m, ax_p), color=_color(name),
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
        g = _loop(run)(1j * w)
        keep = np.abs(g) < 20
        (line,) = ax.plot(g.real[keep], g.imag[keep], color=_color(name),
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
