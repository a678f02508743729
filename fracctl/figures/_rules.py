"""The house rule for figures: what a figure must have before fracctl writes it.

:func:`figure_problems` lists what a reader would miss: a title, axis labels with a unit in
square brackets, a labelled colorbar, and text that the figure's edge cuts off (a long title, a
tick label or an axis label outside the canvas). Every figure a command writes passes it; the
notebooks' test applies it to every figure a notebook draws. :func:`log_floor` is the bottom of
a logarithmic error axis, so that an error near zero (a run that starts on its path) does not
squash the curves into the top of the plot.
"""

from __future__ import annotations

import io as _io
import math
import re
from collections.abc import Sequence
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

__all__ = ["figure_problems", "log_floor", "LOG_FLOOR_DECADES"]

_UNIT = re.compile(r"\[[^\]]+\]")
#: Decades a log error axis shows below the smallest steady-state maximum of its runs.
LOG_FLOOR_DECADES = 2.0
#: Tolerance [px] of the cut-off test (antialiasing spills a pixel over the edge).
_EDGE_PX = 1.5


def _renderer(fig: Figure):
    canvas = fig.canvas
    if not hasattr(canvas, "get_renderer"):
        from matplotlib.backends.backend_agg import FigureCanvasAgg

        canvas = FigureCanvasAgg(fig)
    return canvas.get_renderer()


def _drawn_tick_labels(axis) -> list:
    """Major tick labels inside the view interval (the locator also returns ticks beyond)."""
    lo, hi = sorted(axis.get_view_interval())
    eps = 1e-9 * max(abs(lo), abs(hi), 1e-300)
    labels = []
    for tick in axis.get_major_ticks():
        if lo - eps <= tick.get_loc() <= hi + eps:
            labels += [lab for lab in (tick.label1, tick.label2) if lab.get_visible()]
    return labels


def _texts(fig: Figure) -> list:
    """The texts a reader needs: titles, axis labels, drawn tick labels, legend entries."""
    # matplotlib has no public getter for these Text objects and its stubs omit them
    texts = [fig._suptitle] if getattr(fig, "_suptitle", None) is not None else []  # type: ignore[attr-defined]
    for ax in fig.axes:
        if not (ax.get_visible() and ax.axison):
            continue
        texts += [ax.title, ax._left_title, ax._right_title,  # type: ignore[attr-defined]  # private, as above
                  ax.xaxis.label, ax.yaxis.label]
        for axis in (ax.xaxis, ax.yaxis):
            texts += _drawn_tick_labels(axis)
        legend = ax.get_legend()
        if legend is not None:
            texts += legend.get_texts()
    return [t for t in texts if t.get_visible() and t.get_text().strip()]


def cut_off_texts(fig: Figure) -> list[str]:
    """Texts of ``fig`` that reach beyond its edge (rendered with the Agg renderer)."""
    renderer = _renderer(fig)
    fig.draw(renderer)
    width, height = fig.bbox.width, fig.bbox.height
    out = []
    for text in _texts(fig):
        box = text.get_window_extent(renderer)
        if (box.x0 < -_EDGE_PX or box.y0 < -_EDGE_PX or box.x1 > width + _EDGE_PX
                or box.y1 > height + _EDGE_PX):
            out.append(f"text {text.get_text()!r} is cut off by the figure's edge")
    return out


def figure_problems(fig: Figure) -> list[str]:
    """Return what a figure lacks for a reader: titles, axis labels with units, room for text.

    The house rule for every figure fracctl draws (and the notebooks' test applies): each visible
    axes has a title, or the figure a suptitle; its x and y axes carry a label with a unit in
    square brackets (``"time [s]"``, ``"u [V]"``, ``"ratio [-]"``), on the axes itself, on an axes
    sharing that axis, or as the figure's supxlabel/supylabel; a colorbar has a labelled long
    axis; no title, label, tick label or legend entry is cut off by the figure's edge.  The
    figure is rendered first if it is stale, so broken mathtext raises here.

    Returns
    -------
    list of str
        One line per problem; empty when the figure is complete.
    """
    if fig.stale:
        fig.savefig(_io.BytesIO(), format="png")
    problems = []
    sup = fig.get_suptitle().strip() if hasattr(fig, "get_suptitle") else ""
    axes = [ax for ax in fig.axes if ax.get_visible() and ax.axison]
    if not axes:
        problems.append("no visible axes")
    for k, ax in enumerate(axes, start=1):
        name = f"axes {k} ({sup or ax.get_title() or 'untitled'})"
        cbar = getattr(ax, "_colorbar", None)
        if cbar is not None:
            label = ax.get_ylabel() if cbar.orientation == "vertical" else ax.get_xlabel()
            if not _UNIT.search(label):
                problems.append(f"{name}: colorbar label {label!r} has no [unit]")
            continue
        titles = [ax.get_title(loc=loc).strip() for loc in ("center", "left", "right")]
        if not (sup or any(titles)):
            problems.append(f"{name}: no title (axes title or figure suptitle)")
        for axis in ("x", "y"):
            shared = getattr(ax, f"get_shared_{axis}_axes")().get_siblings(ax)
            labels = [getattr(a, f"get_{axis}label")() for a in shared]
            labels.append(getattr(fig, f"get_sup{axis}label")())
            if not any(_UNIT.search(lab) for lab in labels if lab):
                problems.append(f"{name}: {axis} label {labels[0]!r} missing or has no [unit]")
    return problems + cut_off_texts(fig)


def log_floor(levels: Sequence[float], decades: float = LOG_FLOOR_DECADES) -> float | None:
    """Bottom of a logarithmic error axis: ``decades`` below the smallest positive level.

    Parameters
    ----------
    levels : sequence of float
        The level of each curve on the axis (its steady-state maximum); NaN, inf and values
        <= 0 are skipped.
    decades : float
        How far below the smallest level the axis reaches.

    Returns
    -------
    float or None
        The floor, or None when no level is positive and finite (leave the axis as it is).
    """
    good = [float(x) for x in levels if math.isfinite(x) and x > 0]
    return min(good) * 10.0 ** (-decades) if good else None
