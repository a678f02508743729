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

__all__ = ["table", "tuning_entries", "summary_markdown", "impossible_constraint",
           "binding_constraints"]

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


#: Quantities that are >= 0 by definition (a bound "<= negative" can never be met).
_NON_NEGATIVE = ("itae", "iae", "ise", "itse", "overshoot", "settling_time", "ss_error",
                 "u_peak")


def impossible_constraint(con: Any, controller: Any, G: Any) -> str | None:
    """Why the constraint ``con`` can never be met by any controller of the form of
    ``controller`` on the plant ``G``, or None (then only the search can tell)."""
    if isinstance(con.limit, bool):
        return None
    lim = float(con.limit)
    if con.op == "<=" and con.metric in _NON_NEGATIVE and lim < 0:
        return f"{con.metric} is >= 0 by definition; give a limit >= 0"
    if con.op == "<=" and con.metric == "ms" and lim < 1 and G.is_strictly_proper:
        return ("ms = max |S(j omega)| is >= 1 for a strictly proper loop (S -> 1 at high "
                "frequency); give a limit >= 1")
    kd_free = "kd" in controller.params or controller.kd != 0
    if con.metric == "u_peak" and con.op in ("<=", "==") and kd_free \
            and controller.omega_f is None:
        return ("with an unfiltered derivative kd s^mu the control effort of a unit step is "
                "unbounded at t = 0+ (u_peak = inf for every kd > 0); band-limit the "
                "derivative with --filter W (rad/s) or use --controller pi-lambda")
    return None


#: A constraint whose relative slack is below this binds (a gate's margin, a simulated bound).
BINDING_SLACK = 0.01
#: A parameter this close to a bound (fraction of its log or linear range) is on it.
ON_BOUND = 1e-3


def _bound_items(record: Any, objective: Any, space: Any) -> list[dict]:
    """Parameters on a bound that the objective pushes against (the gradient of the
    objective points out of the box there; without a gradient, every one on a bound)."""
    grads = ((record.metrics or {}).get("gradients") or {}).get(objective.metric) or {}
    out = []
    for p in space.parameters:
        u = p.encode(record.params[p.name])
        g = grads.get(p.name)
        for side, at, pushes in (("lower", u <= ON_BOUND, g is None or g > 0),
                                 ("upper", u >= 1 - ON_BOUND, g is None or g < 0)):
            if at and pushes:
                limit = p.lo if side == "lower" else p.hi
                out.append({"kind": "bound", "name": f"{p.name} ({side} bound)",
                            "value": float(record.params[p.name]), "limit": float(limit),
                            "slack": 0.0, "gradient": g})
    return out


def _constraint_items(record: Any, objective: Any) -> list[dict]:
    """Every gate criterion and every numeric simulated constraint with its relative slack."""
    out = []
    for test, rep in (record.margins or {}).items():
        for c in rep.get("criteria") or []:
            thr, val = float(c["threshold"]), float(c["value"])
            out.append({"kind": "stability", "name": f"{test}: {c.get('name', 'margin')}",
                        "value": val, "limit": thr,
                        "slack": (val - thr) / abs(thr) if thr else val})
    metrics = record.metrics or {}
    for con in objective.constraints:
        if isinstance(con.limit, bool) or con.metric not in metrics:
            continue
        try:
            val = float(metrics[con.metric])
        except (TypeError, ValueError):
            continue
        lim = float(con.limit)
        if not math.isfinite(val):
            continue
        excess = (lim - val) if con.op == "<=" else (val - lim)
        out.append({"kind": "simulation", "name": str(con), "value": val, "limit": lim,
                    "slack": excess / abs(lim) if lim else excess})
    return out


def binding_constraints(record: Any, objective: Any, space: Any,
                        warnings: Any = ()) -> dict:
    """What binds at the tuned design: the parameters on a bound the objective pushes
    against and the constraints within :data:`BINDING_SLACK` of their limit (``active``),
    and the tightest of all (``name``, ``value``, ``limit``, ``slack``, ``kind``: the bound
    first, else the constraint of least slack, ``binding`` False when that one is slack)."""
    bounds = _bound_items(record, objective, space)
    cons = sorted(_constraint_items(record, objective), key=lambda c: c["slack"])
    active = bounds + [c for c in cons if c["slack"] <= BINDING_SLACK]
    top = active[0] if active else (cons[0] if cons else None)
    if top is None:
        return {}
    return {**top, "binding": bool(active), "active": active, "bounds": list(warnings)}


def _binding_lines(b: Mapping[str, Any]) -> list[str]:
    if not b:
        return []
    if b.get("active"):
        parts = [f"{a['name']} = {a['value']:.4g}" + (f" (limit {a['limit']:g})"
                 if a["kind"] != "bound" else "") for a in b["active"]]
        return [f"binding: {'; '.join(parts)}"]
    if "name" in b:
        slack = f", slack {100 * b['slack']:.3g} %" if abs(b["limit"]) > 1e-6 else ""
        return [f"binding: none (an interior optimum); closest constraint {b['name']} = "
                f"{b['value']:.4g} (limit {b['limit']:g}{slack})"]
    return []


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
    robust = result.settings.get("robust")
    if robust:  # what the search minimised: the risk over the plant set, not the nominal value
        rows.append([f"objective: {robust['risk']} {metric} over the plant set",
                     *[_fmt(v) for v in _risk_values(result)]])
    for key in _ROWS:
        label = f"{key} [{UNITS[key]}]" + ("" if key != metric else
                                            " (nominal)" if robust else " (objective)")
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
    lines += _binding_lines(result.binding or {})
    if result.certification is not None:
        lines += ["", _certification_text(result.certification)]
    return "\n".join(lines)


def _risk_values(result: Any) -> tuple[Any, Any]:
    """The objective's value (the risk over the plant set) of the starting and the tuned
    controller, from the search's records."""
    start = tuned = None
    for rec in result.history:
        if rec.role == "reference":
            start = rec.objective
        elif rec.params == result.params and rec.status == "feasible":
            tuned = rec.objective
    return start, tuned


def _certification_text(entry: Mapping[str, Any]) -> str:
    """The certification table: an FO plant's own (the user's constraints), else the
    tuner's (an entry written before FO plants had their own)."""
    if entry.get("kind") == "fo-plant":
        from ._certify import certification_table as own

        return own(dict(entry))
    from ..tuning.certify import certification_table

    return certification_table(dict(entry))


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
        f"Search: {s['initial']} seeded Sobol' points, then "
        + ("restarts from the stability region: distinct feasible points polished by "
           "quasi-Newton steps with the exact gradient of the objective"
           if s.get("strategy") == "multistart" else "CMA-ES")
        + f"; seed {s['seed']}, population {s['popsize']}, budget {s['budget']}; space: "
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
        lines += ["## Certification", "", "```", _certification_text(result.certification),
                  "```", ""]
    return lines
