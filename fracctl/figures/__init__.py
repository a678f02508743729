"""One convention for figures: the house rules, the layout, the forked figure worker.

Modules (private; their public names are re-exported here, imported on first use)::

    _rules.py   figure_problems (what a figure must have before fracctl writes it), log_floor
    _layout.py  place_grid: a figure's margins from its font sizes, checked after drawing
    _worker.py  the forked process that loads matplotlib while a command computes
    _save.py    save_figure, save_figures: every figure fracctl writes, atomically
    _colors.py  one colour per design (starting, tuned) in every comparison figure
"""

from __future__ import annotations

from .._support.lazy import attach

#: public name -> the module (in this package) that defines it
_EXPORTS: dict[str, str] = {
    "figure_problems":   "_rules",
    "log_floor":         "_rules",
    "LOG_FLOOR_DECADES": "_rules",
    "place_grid":        "_layout",
    "placed":            "_layout",
    "layout_problems":   "_layout",
    "FigureWorker":      "_worker",
    "figure_worker":     "_worker",
    "save_figure":       "_save",
    "save_figures":      "_save",
    "STARTING_COLOR":    "_colors",
    "TUNED_COLOR":       "_colors",
    "design_color":      "_colors",
}
_SUBMODULES: tuple[str, ...] = ()

__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = attach(__name__, _EXPORTS, _SUBMODULES)
