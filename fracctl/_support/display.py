"""Short ``repr`` strings and Jupyter HTML tables for fracctl's result objects.

One line per object for ``repr`` (what a list of results or a traceback shows) and a compact
table for ``_repr_html_`` (what a notebook cell shows): Scenario, SimResult, TuningResult,
RobustResult and StabilityReport call the functions here, which read only public attributes.
"""

from __future__ import annotations

import html
import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from ..problem import _metrics as mk

#: metrics a SimResult's one-line repr shows, when present
SIM_REPR_METRICS = (mk.TS_ERROR_MAX_SS_M, mk.JS_ERROR_MAX_SS_RAD, mk.U_PEAK_V, mk.CHATTER)


def fmt(value: Any) -> str:
    """A value as a reader wants it: 4 significant digits, ``yes``/``no``, lists in brackets."""
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value) or math.isinf(value):
            return str(value)
        return f"{value:.4g}"
    if hasattr(value, "item") and getattr(value, "ndim", None) == 0:  # numpy scalar
        return fmt(value.item())
    if isinstance(value, Sequence) and not isinstance(value, str):
        return "[" + ", ".join(fmt(v) for v in value) + "]"
    return str(value)


def table(rows: Iterable[Sequence[Any]], header: Sequence[str] | None = None,
          caption: str | None = None) -> str:
    """An HTML table of formatted cells (strings are escaped; numbers go through :func:`fmt`)."""
    out = ["<table>"]
    if caption:
        out.append(f"<caption style='text-align:left'><b>{html.escape(caption)}</b></caption>")
    if header:
        out.append("<tr>" + "".join(f"<th>{html.escape(str(h))}</th>" for h in header) + "</tr>")
    for row in rows:
        cells = "".join(f"<td style='text-align:left'>{html.escape(fmt(c))}</td>" for c in row)
        out.append(f"<tr>{cells}</tr>")
    out.append("</table>")
    return "".join(out)


def _gains(controller: Any) -> str:
    names = ("kd", "kp", "ki", "gamma", "c1")
    return ", ".join(f"{n}={fmt(getattr(controller, n))}" for n in names if hasattr(controller, n))


# --- Scenario -------------------------------------------------------------------------------
def scenario_repr(sc: Any) -> str:
    """``Scenario('paper-sim1': joint space, 2 joints, kd=70, ..., h=0.0002 s, 20 s)``."""
    c, sim = sc.controller, sc.sim
    return (f"Scenario({sc.name!r}: {c.space} space, {sc.robot.n} joints, {_gains(c)}, "
            f"h={fmt(sim.h)} s, {fmt(sim.duration)} s)")


def scenario_html(sc: Any) -> str:
    """The scenario's settings that a design varies, as a table of dotted keys."""
    c, sim, m = sc.controller, sc.sim, sc.robot.motors
    rows = [
        ("controller.space", c.space),
        *((f"controller.{k}", getattr(c, k)) for k in ("kd", "kp", "ki", "gamma", "c1", "rho",
                                                          "epsilon", "v_max", "R_hat", "kb_hat",
                                                          "link_lengths")),
        ("robot.motors.R", m.R), ("robot.motors.k_b", m.k_b), ("robot.links.length",
                                                                 sc.robot.links.length),
        ("sim.h", sim.h), ("sim.duration", sim.duration), ("sim.t_ss", sim.t_ss),
        ("uncertainty", f"{len(sc.uncertainty.parameters)} plant parameters"),
    ]
    caption = f"Scenario {sc.name!r}" + (f": {sc.description}" if sc.description else "")
    return table(rows, ("key", "value"), caption)


# --- SimResult ------------------------------------------------------------------------------
def _verdict(stability: Any) -> str | None:
    if stability is None:
        return None
    if isinstance(stability, Mapping):
        stability = stability.get("paper", stability)
        return stability.get("verdict") if isinstance(stability, Mapping) else None
    return getattr(stability, "verdict", None)


def simresult_repr(res: Any) -> str:
    """``SimResult('paper-sim1', 20 s, ts_error_max_ss_m=0.07085, ..., outer loop stable)``."""
    name = getattr(res.scenario, "name", "?")
    t = res.t
    span = f"{fmt(float(t[-1] - t[0]))} s" if len(t) else "no samples"
    parts = [f"{k}={fmt(res.metrics[k])}" for k in SIM_REPR_METRICS if k in res.metrics]
    if res.metrics.get(mk.DIVERGED):
        parts.append("DIVERGED")
    verdict = _verdict(getattr(res, "stability", None))
    if verdict:
        parts.append(f"outer loop {verdict}")
    return f"SimResult({name!r}, {span}, " + ", ".join(parts) + ")"


def simresult_html(res: Any) -> str:
    """Every scalar metric with its unit and meaning (the metric table of fracctl.metrics)."""
    from ..problem._metrics import METRIC_DOCS

    rows = []
    for key, value in res.metrics.items():
        if isinstance(value, list | tuple):
            continue
        meaning, unit = METRIC_DOCS.get(key, ("", ""))
        rows.append((key, value, unit, meaning))
    verdict = _verdict(getattr(res, "stability", None))
    caption = f"SimResult of {getattr(res.scenario, 'name', '?')!r}"
    if verdict:
        caption += f" (outer-loop polynomial: {verdict})"
    return table(rows, ("metric", "value", "unit", "meaning"), caption)


# --- TuningResult ---------------------------------------------------------------------------
def tuning_repr(res: Any) -> str:
    """``TuningResult('paper-sim2', completed, objective ratio 0.0109, kd=812.2, ...)``."""
    name = getattr(res.reference_scenario, "name", "?")
    params = ", ".join(f"{k}={fmt(v)}" for k, v in res.params.items())
    evaluated = res.counts.get("evaluated") if isinstance(res.counts, Mapping) else None
    tail = f", {evaluated} candidates" if evaluated is not None else ""
    return (f"TuningResult({name!r}, {res.status}, tuned/starting objective "
            f"{fmt(res.ratio)}, {params}{tail})")


def tuning_html(res: Any, labels: Mapping[str, str]) -> str:
    """The starting and the tuned gains and metrics side by side (``labels``: column titles)."""
    rows_by_key: dict[str, list[Any]] = {}
    keys = list(res.comparison)
    for col, role in enumerate(keys):
        row = res.comparison[role]
        for group in ("gains", "metrics"):
            for k, v in (row.get(group) or {}).items():
                if isinstance(v, list | tuple | Mapping):
                    continue
                rows_by_key.setdefault(k, [None] * len(keys))[col] = v
    rows = [(k, *vals) for k, vals in rows_by_key.items()]
    header = ("", *(labels.get(k, k) for k in keys))
    caption = (f"TuningResult of {getattr(res.reference_scenario, 'name', '?')!r}: {res.status}, "
               f"tuned/starting objective {fmt(res.ratio)}")
    return table(rows, header, caption)


# --- RobustResult ---------------------------------------------------------------------------
def robust_repr(res: Any) -> str:
    """``RobustResult('paper-sim2', 16 plants, seed 1, diverged 0, saturated 0.44, ...)``."""
    fr = ", ".join(f"{k} {fmt(v)}" for k, v in res.fractions.items())
    return f"RobustResult({res.scenario!r}, {res.samples} plants, seed {res.seed}, {fr})"


def robust_html(res: Any) -> str:
    """Fractions of diverged/saturated/chattering plants, then per-metric statistics."""
    from ..problem._metrics import METRIC_DOCS

    head = table(res.fractions.items(), ("outcome", "fraction of plants"),
                 f"RobustResult of {res.scenario!r}: {res.samples} plants, seed {res.seed}")
    stats = ("mean", "q50", "q95", "max")
    rows = [(k, *(v.get(s) for s in stats), METRIC_DOCS.get(k, ("", ""))[1])
            for k, v in res.metrics.items() if isinstance(v, Mapping)]
    return head + table(rows, ("metric", *stats, "unit"))


# --- StabilityReport ------------------------------------------------------------------------
def stability_repr(rep: Any) -> str:
    """``StabilityReport('70s^1.8 + 1400s + 2000': stable, m=5, margin 0.3051 rad)``."""
    parts = [rep.verdict]
    if rep.sheets is not None:
        parts.append(f"m={rep.sheets}")
    if rep.margin is not None and math.isfinite(rep.margin):
        parts.append(f"margin {rep.margin:.4g} rad")
    return f"StabilityReport({str(rep.polynomial)!r}: " + ", ".join(parts) + ")"


def stability_html(rep: Any) -> str:
    """The root table (the paper's table (57)) under the verdict."""
    rows = []
    roots = list(rep.roots) if rep.roots is not None else []
    args = list(rep.root_abs_arg) if rep.root_abs_arg is not None else [None] * len(roots)
    sheets = list(rep.root_sheet) if rep.root_sheet is not None else [None] * len(roots)
    for w, a, sheet in zip(roots, args, sheets, strict=False):
        rows.append((f"{w.real:.4f} {'+' if w.imag >= 0 else '-'} {abs(w.imag):.4f}i", a,
                     "principal" if sheet == 0 else sheet))
    caption = stability_repr(rep)[len("StabilityReport("):-1]
    header = ("w" if rep.sheets else "s", "|arg|", "sheet")
    return table(rows, header, caption)
