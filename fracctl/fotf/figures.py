"""Bode and Nyquist figures of exact frequency responses.

:func:`bode_figure` draws magnitude [dB] and phase [deg] against ω [rad/s] under a title that
reads as a formula, ``G(s) = 1 / (70s^1.8 + 1400s + 2000)``. :func:`nyquist_figure` draws
``G(jω)`` for ω > 0 (solid, arrows in the direction of increasing ω) and its mirror image
(dashed) with both axes labelled and the critical point -1 marked; the axes range follows the
curve (a curve far smaller than 1 is not squashed next to -1: an overview panel shows where it
lies relative to -1), and a loop whose magnitude grows without bound at low frequency is shown
within a few times the unit circle.
"""

from __future__ import annotations

import re
import textwrap
from typing import Any

import numpy as np

__all__ = ["bode_figure", "nyquist_figure", "readable_label"]

_SINGLE = re.compile(r"^\(([^()+]*?[^()+\s-][^()+]*)\)(?= / )")


def readable_label(label: str, width: int = 70) -> str:
    """``"(1) / (70s^1.8 + 1400s + 2000)"`` -> ``"1 / (70s^1.8 + 1400s + 2000)"``, wrapped."""
    text = label.strip()
    m = _SINGLE.match(text)
    if m and " - " not in m.group(1):
        text = m.group(1) + text[m.end():]
    m = re.search(r" / \(([^()+]*)\)$", text)  # a single-term denominator
    if m and " - " not in m.group(1):
        text = text[:m.start()] + " / " + m.group(1)
    return "\n".join(textwrap.wrap(text, width)) if len(text) > width else text


def _title(kind: str, label: str, width: int = 55) -> str:
    if not label:
        return kind
    return "\n".join(textwrap.wrap(f"{kind} of G(s) = {readable_label(label, 10**6)}", width))


def bode_figure(omega: np.ndarray, magnitude_db: np.ndarray, phase_deg: np.ndarray,
                name: str = "", axes: Any = None, **kwargs: Any) -> Any:
    """Bode plot into ``axes`` (two axes) or a new pyplot figure; return the two axes.

    ``name`` is the transfer function's text (the title); ``kwargs`` go to the lines.
    """
    if axes is None:
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(2, 1, sharex=True, figsize=(7.0, 5.6), layout="constrained")
        fig.suptitle(_title("Bode diagram", name, 60))
    ax_m, ax_p = axes
    ax_m.semilogx(omega, magnitude_db, **kwargs)
    ax_p.semilogx(omega, phase_deg, **kwargs)
    ax_m.set_ylabel("magnitude [dB]")
    ax_p.set_ylabel("phase [deg]")
    ax_p.set_xlabel("frequency ω [rad/s]")
    for ax in axes:
        ax.grid(True, which="both", alpha=0.3)
    return axes


def _view(g: np.ndarray) -> tuple[np.ndarray, bool]:
    """Points of the curve that set the axes range, and whether -1 belongs in that range."""
    mag = np.abs(g)
    finite = np.isfinite(g)
    crossing = np.any(mag[finite] >= 1.0) and np.any(mag[finite] <= 1.0)
    if crossing:  # a loop through the unit circle: show it within 4x the unit circle
        keep = finite & (mag <= 4.0)
        return (g[keep] if keep.sum() >= 2 else g[finite]), True
    shown = g[finite]
    span = max(np.ptp(shown.real), np.ptp(shown.imag), 1e-300)
    distance = float(np.min(np.abs(shown + 1.0)))
    return shown, distance <= 3.0 * span


def _draw_curve(ax: Any, g: np.ndarray, **kwargs: Any) -> Any:
    (line,) = ax.plot(g.real, g.imag, **kwargs)
    ax.plot(g.real, -g.imag, "--", color=line.get_color(), lw=line.get_linewidth() * 0.8)
    idx = np.linspace(0, g.size - 1, 6).astype(int)[1:-1]
    for i in idx:  # arrows along increasing omega
        if i + 1 < g.size and np.isfinite(g[i]) and np.isfinite(g[i + 1]):
            ax.annotate("", xy=(g[i + 1].real, g[i + 1].imag), xytext=(g[i].real, g[i].imag),
                        arrowprops={"arrowstyle": "->", "color": line.get_color()})
    return line


def _mark_minus_one(ax: Any) -> None:
    ax.plot([-1.0], [0.0], "r+", markersize=12, mew=1.5, label="critical point -1")
    ax.axhline(0.0, color="0.6", lw=0.6)
    ax.axvline(0.0, color="0.6", lw=0.6)


def _labels(ax: Any, title: str | None = None) -> None:
    ax.set_xlabel("Re G(jω) [-]")
    ax.set_ylabel("Im G(jω) [-]")
    ax.grid(True, alpha=0.3)
    if title:
        ax.set_title(title)


def _limits(ax: Any, pts: np.ndarray, with_minus_one: bool) -> None:
    x = np.append(pts.real, -1.0 if with_minus_one else [])
    y = np.concatenate([pts.imag, -pts.imag, [0.0]])
    pad_x = 0.08 * max(np.ptp(x), 1e-300)
    pad_y = 0.08 * max(np.ptp(y), 1e-300)
    ax.set_xlim(x.min() - pad_x, x.max() + pad_x)
    ax.set_ylim(y.min() - pad_y, y.max() + pad_y)


def nyquist_figure(omega: np.ndarray, response: np.ndarray, name: str = "", ax: Any = None,
                   **kwargs: Any) -> Any:
    """Nyquist plot into ``ax`` or a new pyplot figure; return the axes of the curve.

    ``name`` is the transfer function's text (the title); ``kwargs`` go to the curve.
    """
    g = np.asarray(response, dtype=complex)
    pts, near = _view(g)
    if ax is not None:
        _draw_curve(ax, g, **kwargs)
        _mark_minus_one(ax)
        _limits(ax, pts, near)
        _labels(ax)
        return ax
    import matplotlib.pyplot as plt

    if near:
        fig, ax = plt.subplots(figsize=(6.4, 6.0), layout="constrained")
        axes = [ax]
    else:  # the curve is small and far from -1: its own range, and an overview with -1
        fig, axes = plt.subplots(1, 2, figsize=(11.0, 5.2), layout="constrained",
                                 width_ratios=(1.3, 1.0))
        ax = axes[0]
    title = _title("Nyquist diagram", name, 55 if near else 95)
    if not near:
        fig.suptitle(title)
    for k, a in enumerate(axes):
        _draw_curve(a, g, **kwargs)
        _mark_minus_one(a)
        if k == 0:
            _limits(a, pts, near)
            _labels(a, title if near else "the curve (ω > 0 solid, ω < 0 dashed)")
        else:
            _limits(a, pts, True)
            _labels(a, "overview with the critical point -1")
    ax.legend(fontsize="small", loc="best")
    return ax
