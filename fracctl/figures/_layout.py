"""A cheap layout for a figure whose axes share one grid: :func:`place_grid`, checked after
drawing by :func:`layout_problems`.

matplotlib draws a figure twice when it has a layout engine (once to measure, once to render),
and constrained layout measures every axis on top: 35 % of the time of fracctl's figures.
:func:`place_grid` sets the grid's margins and gaps once, when the figure is built, without
measuring: from the font sizes and what each axes shows (an axis label, x tick labels, a
title), with room for tick labels of up to :data:`TICK_LABEL_CHARS` digits.  The figure then
has no layout engine and is drawn once.  :func:`fracctl.plotting.save_figure` checks the drawn
figure with :func:`layout_problems` (the texts' extents are known once it is drawn) and, when a
text reaches the edge or runs into another axes (tick labels longer than planned, an offset
text), draws it again under constrained layout.

It handles one top-level :class:`~matplotlib.gridspec.GridSpec` with axes spanning cells
(``fig.subplots``, ``fig.add_gridspec``); :func:`place_grid` declines any other figure.
"""

from __future__ import annotations

import weakref

from matplotlib.font_manager import FontProperties

#: padding [pt] at the figure's edge and between neighbours (constrained layout's 3 pt)
PAD_PT = 3.0
#: tick labels (in digit widths) the margin beside a y axis has room for, e.g. "0.0025"
TICK_LABEL_CHARS = 6.5
#: width of a digit and height of a line of text, in units of the font size
_DIGIT_EM, _LINE_EM = 0.64, 1.25
#: tolerance [px] of the overlap check (antialiasing spills a pixel)
_TOL_PX = 1.5

_PLACED: weakref.WeakSet = weakref.WeakSet()


def place_grid(fig) -> bool:
    """Set the margins and gaps of ``fig``'s grid and move its axes into their cells; place
    the suptitle one pad below the top edge.  Call it once the labels and titles are set.

    Returns
    -------
    bool
        False (``fig`` untouched) when the axes do not share one grid or the figure is too
        small for its texts: lay it out otherwise (constrained layout).
    """
    grid = single_grid(fig)
    if grid is None or fig.get_layout_engine() is not None or not _place(fig, grid):
        return False
    _PLACED.add(fig)
    return True


def placed(fig) -> bool:
    """True when :func:`place_grid` laid out ``fig`` (and no layout engine was set since)."""
    return fig in _PLACED and fig.get_layout_engine() is None


def single_grid(fig):
    """The one top-level GridSpec every visible axes of ``fig`` sits in.

    Returns
    -------
    matplotlib.gridspec.GridSpec or None
        None when an axes sits elsewhere (a sub-gridspec, an inset, a colorbar's axes).
    """
    from matplotlib.gridspec import GridSpec

    grids = set()
    for ax in fig.axes:
        if not ax.get_visible():
            continue
        spec = ax.get_subplotspec()
        grid = None if spec is None else spec.get_gridspec()
        if not isinstance(grid, GridSpec) or ax.get_axes_locator() is not None:
            return None
        grids.add(grid)
    return grids.pop() if len(grids) == 1 else None


def _pt(size) -> float:
    """A font size (points or a name such as ``"small"``) in points."""
    return FontProperties(size=size).get_size_in_points()


def _needs(ax) -> tuple[float, float, float, float]:
    """Room [pt] left of, right of, below and above ``ax`` for what it shows."""
    import matplotlib as mpl

    tick = _pt(mpl.rcParams["ytick.labelsize"])
    label = _pt(mpl.rcParams["axes.labelsize"])
    marks = mpl.rcParams["ytick.major.size"] + mpl.rcParams["ytick.major.pad"]
    left = marks + TICK_LABEL_CHARS * _DIGIT_EM * tick
    if ax.get_ylabel():
        left += mpl.rcParams["axes.labelpad"] + _LINE_EM * label
    bottom = mpl.rcParams["xtick.major.size"]
    if ax.xaxis.get_tick_params(which="major").get("labelbottom", True):
        bottom += mpl.rcParams["xtick.major.pad"] + _LINE_EM * _pt(mpl.rcParams["xtick.labelsize"])
        if ax.get_xlabel():
            bottom += mpl.rcParams["axes.labelpad"] + _LINE_EM * label
    right = 2.0 * _DIGIT_EM * tick  # the last x tick label overhangs by half its width
    top = 0.5 * _LINE_EM * tick  # the top y tick label overhangs by half its height
    if any(ax.get_title(loc=loc) for loc in ("center", "left", "right")):
        top = mpl.rcParams["axes.titlepad"] + _LINE_EM * max(
            _pt(t.get_fontsize()) for t in (ax.title, ax._left_title, ax._right_title))
    return left, right, bottom, top


def _place(fig, grid) -> bool:
    """Margins and gaps [pt] from every axes' needs; the grid and its axes set from them."""
    nrows, ncols = grid.get_geometry()
    left, right = [0.0] * ncols, [0.0] * ncols  # per column: room left / right of it
    top, bottom = [0.0] * nrows, [0.0] * nrows  # per row: room above / below it
    for ax in fig.axes:
        if not ax.get_visible():
            continue
        spec = ax.get_subplotspec()
        n_left, n_right, n_bottom, n_top = _needs(ax)
        c0, c1 = spec.colspan.start, spec.colspan.stop - 1
        r0, r1 = spec.rowspan.start, spec.rowspan.stop - 1
        left[c0], right[c1] = max(left[c0], n_left), max(right[c1], n_right)
        top[r0], bottom[r1] = max(top[r0], n_top), max(bottom[r1], n_bottom)
    width, height = fig.get_size_inches() * 72.0
    m_top = top[0] + PAD_PT + _suptitle_room(fig)
    m_left, m_right, m_bottom = left[0] + PAD_PT, right[-1] + PAD_PT, bottom[-1] + PAD_PT
    gap_w = _gap(right[:-1], left[1:])
    gap_h = _gap(bottom[:-1], top[1:])
    axes_w = (width - m_left - m_right - (ncols - 1) * gap_w) / ncols
    axes_h = (height - m_bottom - m_top - (nrows - 1) * gap_h) / nrows
    if axes_w <= 0 or axes_h <= 0:  # the figure is too small for its texts
        return False
    _place_suptitle(fig, height)
    grid.update(left=m_left / width, right=1 - m_right / width, bottom=m_bottom / height,
                top=1 - m_top / height, wspace=gap_w / axes_w, hspace=gap_h / axes_h)
    for ax in fig.axes:  # GridSpec.update moves only the axes of pyplot's figures
        if ax.get_visible():
            ax._set_position(ax.get_subplotspec().get_position(fig))
    return True


def _gap(before: list[float], after: list[float]) -> float:
    """The gap [pt] between neighbouring columns (rows): the most room their sides need."""
    return max([a + b for a, b in zip(before, after, strict=True)], default=0.0) + 2 * PAD_PT


def _suptitle_room(fig) -> float:
    """Room [pt] the suptitle takes at the top; 0 without one."""
    sup = getattr(fig, "_suptitle", None)
    if sup is None or not sup.get_visible() or not sup.get_text():
        return 0.0
    lines = sup.get_text().count("\n") + 1
    return PAD_PT + lines * _LINE_EM * _pt(sup.get_fontsize())


def _place_suptitle(fig, height_pt: float) -> None:
    """The suptitle one pad below the top edge, unless its position was given."""
    sup = getattr(fig, "_suptitle", None)
    if sup is not None and getattr(sup, "_autopos", False):
        sup.set_y(1.0 - PAD_PT / height_pt)
        sup.set_verticalalignment("top")


def layout_problems(fig, renderer) -> list[str]:
    """What a drawn figure's layout gets wrong.

    A text around an axes (tick label, axis label, offset text, title) or the suptitle that
    comes within half a pad of the figure's edge, or that runs into another axes or another
    axes' texts (the suptitle: into any axes or text).  Legends inside the axes and texts
    placed on the figure other than the suptitle are not checked.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        Drawn with ``renderer`` (the extents are then known).
    renderer : RendererAgg

    Returns
    -------
    list of str
        One line per problem, naming the text; empty when the layout is right.
    """
    width, height = fig.bbox.width, fig.bbox.height
    edge = 0.5 * PAD_PT * fig.dpi / 72.0  # a text closer to the edge looks cut off
    boxes = {ax: _decoration_boxes(ax, renderer) for ax in fig.axes if ax.get_visible()}
    frames = {ax: ax.get_window_extent(renderer) for ax in boxes}
    sup = getattr(fig, "_suptitle", None)
    sup_boxes = ([(sup.get_text(), sup.get_window_extent(renderer))]
                 if sup is not None and sup.get_visible() and sup.get_text() else [])
    owners = [(ax, text, box) for ax, texts in boxes.items() for text, box in texts]
    owners += [(None, text, box) for text, box in sup_boxes]
    problems = []
    for ax, text, box in owners:
        if box.x0 < edge or box.y0 < edge or box.x1 > width - edge or box.y1 > height - edge:
            problems.append(f"{_short(text)!r} reaches the figure's edge")
        others = [frames[o] for o in boxes if o is not ax]
        others += [b for o, _, b in owners if o is not ax]
        if any(_overlap(box, other) for other in others):
            problems.append(f"{_short(text)!r} runs into another axes or text")
    return problems


def _decoration_boxes(ax, renderer) -> list:
    """``(text, bbox)`` of the visible tick labels, axis labels, offset texts and titles."""
    texts = [ax.title, ax._left_title, ax._right_title, ax.xaxis.label, ax.yaxis.label,
             ax.xaxis.get_offset_text(), ax.yaxis.get_offset_text()]
    for axis in (ax.xaxis, ax.yaxis):
        lo, hi = sorted(axis.get_view_interval())
        eps = 1e-9 * max(abs(lo), abs(hi), 1e-300)
        for tick in axis.get_major_ticks():
            if lo - eps <= tick.get_loc() <= hi + eps:
                texts += [tick.label1, tick.label2]
    return [(t.get_text(), t.get_window_extent(renderer)) for t in texts
            if t.get_visible() and t.get_text().strip()]


def _short(text: str, n: int = 40) -> str:
    """``text`` cut to ``n`` characters for a message."""
    return text if len(text) <= n else text[: n - 3] + "..."


def _overlap(a, b) -> bool:
    """True when bounding boxes ``a`` and ``b`` share more than the tolerance."""
    return (min(a.x1, b.x1) - max(a.x0, b.x0) > _TOL_PX
            and min(a.y1, b.y1) - max(a.y0, b.y0) > _TOL_PX)
