"""Writing figures: :func:`save_figure` (one figure, atomically) and :func:`save_figures`
(many, drawn and rendered by forked copies of this process beside it).

Every figure fracctl writes goes through here, whatever plant drew it; a figure laid out by
:func:`~fracctl.figures.place_grid` whose texts reach the edge or overlap is drawn again
under constrained layout.
"""

from __future__ import annotations

import io as _io
import os
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .._support.io import write_bytes
from .._support.lifetime import die_with, usable_cores
from .._support.validate import integer
from ..errors import ConfigError

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

__all__ = ["save_figure", "save_figures"]


def save_figure(fig: Figure, path: str | os.PathLike, *, dpi: int = 110) -> Path:
    """Render ``fig`` and write it atomically to ``path``; the format follows the suffix.

    Supported suffixes: those of matplotlib's Agg/vector backends (``.png``, ``.pdf``,
    ``.svg``, ...).  A figure laid out by :func:`~fracctl.figure_layout.place_grid` whose
    drawn texts reach the edge or overlap is drawn again under constrained layout.  Returns
    the path.
    """
    target = Path(path)
    fmt = target.suffix.lstrip(".").lower()
    if not fmt:
        raise ConfigError(f"figure path needs a suffix such as .png; got {os.fspath(path)!r}")
    supported = fig.canvas.get_supported_filetypes()
    if fmt not in supported:
        raise ConfigError(
            f"figure format must be one of {', '.join(sorted(supported))}; got {fmt!r}"
        )
    old_dpi = fig.get_dpi()
    fig.set_dpi(dpi)  # drawn at the dpi it is saved at: the layout check reuses the renderer
    try:
        data = _render(fig, fmt, dpi)
        if _layout_fails(fig, drawn_by_agg=fmt in _AGG_FORMATS):
            fig.set_layout_engine("constrained")
            data = _render(fig, fmt, dpi)
    finally:
        fig.set_dpi(old_dpi)
    return write_bytes(target, data)


#: formats the Agg canvas draws itself (its renderer then knows every text's extent)
_AGG_FORMATS = frozenset({"png", "jpg", "jpeg", "tif", "tiff", "webp", "raw", "rgba"})


def _render(fig: Figure, fmt: str, dpi: int) -> bytes:
    """``fig`` saved as ``fmt`` at ``dpi``, as bytes."""
    buf = _io.BytesIO()
    fig.savefig(buf, format=fmt, dpi=dpi)
    return buf.getvalue()


def _layout_fails(fig: Figure, *, drawn_by_agg: bool) -> bool:
    """True when ``fig`` was laid out by :func:`~fracctl.figure_layout.place_grid` and a text
    reaches the edge or overlaps (:func:`~fracctl.figure_layout.layout_problems`).  A figure
    saved in a vector format is drawn with the Agg renderer first (the vector backends draw
    at 72 dpi, where the extents differ)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from ._layout import layout_problems, placed

    if not placed(fig):
        return False
    canvas = fig.canvas if isinstance(fig.canvas, FigureCanvasAgg) else FigureCanvasAgg(fig)
    renderer = canvas.get_renderer()
    if not drawn_by_agg:
        fig.draw(renderer)
    return bool(layout_problems(fig, renderer))


def save_figures(
    figures: Mapping[str, Any], out_dir: str | os.PathLike, *, fmt: str = "png",
    dpi: int = 110, workers: int | None = None,
) -> dict[str, Path]:
    """Save ``{name: Figure}`` as ``out_dir/name.fmt``; return ``{name: path}``.

    A value may also be a :class:`~fracctl.fjedr.FigureBuilder` (or any callable returning a
    Figure), drawn in the process that renders it.  Rendering costs about 0.1-0.3 s a figure,
    so with ``workers`` > 1 (default: two when two cores are usable and ``os.fork`` exists) forked
    copies of this process draw and render a share of the figures each, beside this one (the
    shares balanced by the figures' panels).  A share whose process fails is rendered again
    here, so an error surfaces as it would without the copies.
    """
    out = Path(out_dir)
    names = list(figures)
    paths = {name: out / f"{name}.{fmt}" for name in names}
    shares = _shares(figures, _figure_workers(workers, len(names)))

    def render(share: list[str]) -> None:
        for name in share:
            fig = figures[name]
            save_figure(fig if hasattr(fig, "savefig") else fig(), paths[name], dpi=dpi)

    children = []
    parent = os.getpid()
    for share in shares[1:]:
        pid = os.fork()
        if pid == 0:  # pragma: no cover - the forked copy (its coverage is not collected)
            code = 0
            try:
                die_with(parent)
                render(share)
            except BaseException:  # noqa: BLE001 - reported by the exit code
                code = 1
            os._exit(code)
        children.append((pid, share))
    try:
        render(shares[0])
    finally:  # never leave a copy writing into out_dir after an error here
        statuses = [(os.waitpid(pid, 0)[1], share) for pid, share in children]
    for status, share in statuses:
        if os.waitstatus_to_exitcode(status) != 0 or not all(paths[n].exists() for n in share):
            render(share)
    return paths


def _shares(figures: Mapping[str, Any], k: int) -> list[list[str]]:
    """``k`` lists of names, the heaviest figures first into the lightest list (the cost of a
    Figure is its axes, of a builder its ``cost``); this process takes the lightest list."""
    def cost(fig: Any) -> float:
        return float(len(fig.axes)) if hasattr(fig, "axes") else float(getattr(fig, "cost", 1))

    shares: list[list[str]] = [[] for _ in range(k)]
    load = [0.0] * k
    for name in sorted(figures, key=lambda n: -cost(figures[n])):  # stable: ties keep order
        j = load.index(min(load))
        shares[j].append(name)
        load[j] += cost(figures[name])
    order = sorted(range(k), key=lambda j: load[j])
    return [shares[j] for j in order]


def _figure_workers(workers: int | None, n_figures: int) -> int:
    if workers is None:
        workers = 2 if usable_cores() >= 2 and hasattr(os, "fork") else 1
    return max(1, min(integer("workers", workers, 1), n_figures))
