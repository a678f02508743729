"""The house rule every figure fracctl draws must pass: titles, and axis labels with units."""

from __future__ import annotations

import io as _io
import re
from typing import Any

__all__ = ["figure_problems"]

_UNIT = re.compile(r"\[[^\]]+\]")


def figure_problems(fig: Any) -> list[str]:
    """Return what a figure lacks for a reader: titles and axis labels with units.

    The house rule for every figure fracctl draws (and the notebooks' test applies): each visible
    axes has a title, or the figure a suptitle; its x and y axes carry a label with a unit in
    square brackets (``"time [s]"``, ``"u [V]"``, ``"ratio [-]"``), on the axes itself, on an axes
    sharing that axis, or as the figure's supxlabel/supylabel; a colorbar has a labelled long
    axis.  The figure is rendered first if it is stale, so broken mathtext raises here.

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
    return problems
