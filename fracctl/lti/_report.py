"""What a tuning run of an FO plant reports: its table, tuning.json entries and summary page.

The tuner's comparison keeps its two rows under ``paper`` (the starting controller) and
``tuned``; :func:`tuning_entries` adds the names this kind of run is read by: ``plant``,
``controller`` (form and the five values), ``objective`` and the objective's value under its
own name for both controllers (``"itae": {"start": .., "tuned": ..}``), ``start`` (the starting
row), and ``open_loop`` (whether G itself is stable: an unstable plant is allowed).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from ._loop import UNITS

__all__ = ["table", "tuning_entries", "summary_markdown"]

_ROWS = ("itae", "iae", "ise", "itse", "overshoot", "settling_time", "ss_error", "u_peak",
         "pm", "gm", "ms")


def _fmt(v: Any, spec: str = ".5g") -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    try:
        f = float(v)
    except (TypeError, ValueError):
        return str(v)
    return "inf" if math.isinf(f) and f > 0 else format(f, spec)


def table(result: Any) -> str:
    """Plain-text table: parameters, metrics, the gate's margin, feasibility, both controllers."""
    comp = result.comparison
    cols = [("starting controller", comp["paper"]), ("tuned controller", comp["tuned"])]
    rows = [["", *[c for c, _ in cols]]]
    for name in ("kp", "ki", "lambda", "kd", "mu"):
        vals = [row["gains"].get(name) for _, row in cols]
        if any(v is not None for v in vals):
            rows.append([name, *[_fmt(v) for v in vals]])
    metric = result.settings["objective"]["metric"]
    for key in _ROWS:
        label = f"{key} [{UNITS[key]}]" + (" (objective)" if key == metric else "")
        rows.append([label, *[_fmt(row["metrics"].get(key)) for _, row in cols]])
    for test in comp["tuned"]["margins"]:
        rows.append([f"{test}: verdict", *[str(row["verdicts"].get(test)) for _, row in cols]])
        thr = comp["tuned"].get("thresholds", {}).get(test)
        unit = "" if thr is None else f" (>= {thr:g})"  # an angle [rad], or with a delay a
        rows.append([f"{test}: margin{unit}",  # relative distance: the threshold says which
                     *[_fmt(row["margins"].get(test), ".4f") for _, row in cols]])
    rows.append(["meets every constraint", *[_fmt(bool(row["feasible"])) for _, row in cols]])
    widths = [max(len(r[i]) for r in rows) for i in range(3)]
    lines = []
    for k, r in enumerate(rows):
        lines.append("  ".join(c.ljust(w) if i == 0 else c.rjust(w)
                               for i, (c, w) in enumerate(zip(r, widths, strict=True))))
        if k == 0:
            lines.append("  ".join("-" * w for w in widths))
    lines += [f"WARNING {w}" for w in result.warnings]
    if result.binding:
        b = result.binding
        lines.append(f"binding constraint: {b['name']} = {b['value']:.4g} (limit {b['limit']:g})")
    if result.certification is not None:
        from ..tuning.certify import certification_table

        lines += ["", certification_table(result.certification)]
    return "\n".join(lines)


def tuning_entries(result: Any, plant: Any) -> dict[str, Any]:
    """The extra tuning.json entries of the module docstring."""
    metric = result.settings["objective"]["metric"]
    comp = result.comparison
    stable = plant.open_loop_stable
    return {
        "plant": str(plant.G),
        "controller": result.scenario.controller.to_dict(),
        "objective": metric,
        metric: {"start": comp["paper"]["metrics"].get(metric),
                 "tuned": comp["tuned"]["metrics"].get(metric)},
        "start": comp["paper"],
        "open_loop": {"stable": stable, "note": (
            "the plant is open-loop unstable: allowed, feedback stabilises it" if stable is False
            else "the plant is open-loop stable" if stable else "open-loop stability unknown")},
    }


def summary_markdown(result: Any, figures: Mapping[str, str], plant: Any) -> str:
    """The one-page summary of a tuning run of an FO plant (Markdown)."""
    from ..fjedr._tuning_summary import constraints_text, figure_lines, space_text

    s = result.settings
    obj = s["objective"]
    cons = constraints_text(obj)
    entries = tuning_entries(result, plant)
    c = result.counts
    lines = [
        f"# fracctl tune: plant {plant.G}",
        "",
        f"Controller: {plant.controller.form} C(s) = kp + ki s^-lambda + kd s^mu"
        + (f", derivative filtered at {plant.controller.omega_f:g} rad/s"
           if plant.controller.omega_f else "") + ".",
        f"Open loop: {entries['open_loop']['note']}.",
        "",
        f"Objective: minimise **{obj['metric']}** of the exact closed-loop unit-step response on "
        f"[0, {plant.horizon:g}] s ({plant.samples} samples) subject to {cons or 'nothing'}; "
        "every candidate's closed loop is checked for stability first ("
        + ("argument principle on the delayed characteristic function"
           if plant.G.delay else f"s-plane margin >= {plant.margin:g} rad on its "
           "characteristic pseudo-polynomial") + ") and rejected without a time response when "
        "it fails.",
        "",
        f"Search: {s['initial']} seeded Sobol' points, then CMA-ES; seed {s['seed']}, "
        f"population {s['popsize']}, budget {s['budget']}; space: "
        + space_text(s["space"], steps=False),
        "",
        f"Status: **{result.status}**. Tuned/starting {obj['metric']}: **{result.ratio:.3g}**.",
        "",
        "```",
        table(result),
        "```",
        "",
        f"- candidates evaluated: {c['evaluated']} (rejected by the stability gate: "
        f"{c['rejected']}; from a resumed history: {c['from_history']})",
        f"- search {result.timings['search_s']:.1f} s, total {result.timings['total_s']:.1f} s",
        "",
        "Reproduce: `fracctl.plants.lti.load_lti(\"tuned.toml\").metrics()` gives the tuned "
        "column exactly; `fracctl tune --plant tuned.toml` reads the plant and the tuned "
        "controller back (as the starting one).",
        "",
    ]
    lines += _robust_lines(result)
    lines += figure_lines(figures)
    return "\n".join(lines)


def _robust_lines(result: Any) -> list[str]:
    """The plant set, the risk measure and the certification of a robust run."""
    rs = result.settings.get("robust")
    lines: list[str] = []
    if rs:
        box = ", ".join(f"{b['parameter']} in [{b['lo']:.4g}, {b['hi']:.4g}]" for b in rs["box"])
        lines += ["## Robust design", "",
                  f"Every candidate's closed loop passed the stability gate on the nominal plant "
                  f"and on the worst plants of the box ({box}), found by moving each coordinate "
                  "to both ends and then to the predicted worst vertex, before any time "
                  f"response; it was then evaluated on the nominal plant, {rs['worst_plants']} "
                  f"worst and {rs['plant_samples']} sampled plants (seed {rs['plant_seed']}); "
                  f"objective: {rs['risk']} over those plants, constraints on every one.", ""]
    if result.certification is not None:
        from ..tuning.certify import certification_table

        lines += ["## Certification", "", "```", certification_table(result.certification),
                  "```", ""]
    return lines
