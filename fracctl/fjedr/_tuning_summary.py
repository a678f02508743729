"""The one-page summary (``summary.md``) of a tuning run of the paper's robot.

Shared Markdown pieces (the constraints, the search space, the figure links) are also used by
the summary of an FO plant's run (:mod:`fracctl.plants.lti_report`).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ..polynomial import FOPolynomial
from ..tuning.result import TuningResult, comparison_table
from ..tuning.search import num

__all__ = ["summary_markdown", "constraints_text", "space_text", "figure_lines"]


def constraints_text(objective: Mapping[str, Any]) -> str:
    """The constraints of an objective's dict as ``metric op limit, ...``."""
    return ", ".join(f"{k['metric']} {k['op']} {k['limit']}" for k in objective["constraints"])


def space_text(space: Mapping[str, Any], *, steps: bool) -> str:
    """The search space's parameters as ``name in [lo, hi] (scale[, step s])``, comma-separated."""
    return ", ".join(f"{p['name']} in [{p['lo']:g}, {p['hi']:g}] ({p['scale']}"
                     + (f", step {p['step']:g}" if steps and p.get("step") else "") + ")"
                     for p in space["parameters"])


def figure_lines(figures: Mapping[str, str]) -> list[str]:
    """The ``## Figures`` section linking each figure (nothing when there are none)."""
    if not figures:
        return []
    lines = ["## Figures", ""]
    for name, path in figures.items():
        lines += [f"![{name}]({path})", ""]
    return lines


def _robust_markdown(result: TuningResult) -> list[str]:
    """The summary's sections on the plant set, the warnings and the certification."""
    from ..tuning.certify import certification_table

    lines: list[str] = []
    rs = result.settings.get("robust")
    if rs and rs.get("plant_set"):
        lines += [
            "## Robust design", "",
            f"Every simulated candidate passed the design check of `fracctl check` (sampled "
            f"hold, h = "
            f"{rs['h']:g} s: the constraints damping >= {rs['min_damping']:g} (slow roots) and "
            f"inner_damping >= {rs['inner_min_damping']:g} (inner-loop and electromechanical "
            "roots), `--constraint` sets them) on the nominal plant and on the worst plants of "
            "the "
            f"uncertainty box ({len(rs['box'])} coordinates), found by sensitivities, the "
            "predicted worst vertex and a local search, before any simulation; then it was "
            f"simulated on the nominal plant, {rs['worst_plants']} worst plants and "
            f"{rs['plant_samples']} sampled plants (seed {rs['plant_seed']}); objective: "
            f"{rs['risk']} of {result.settings['objective']['metric']} over those plants, "
            "constraints on every one.", "",
            f"Candidate x plant simulations in this run: "
            f"{result.counts.get('plant_simulations', '-')}; certification simulations: "
            f"{result.counts.get('certification_simulations', 0)}.", ""]
    if result.constraints:
        from ..tuning.result import constraints_table

        lines += ["## Constraints", "",
                  "Every constraint of the run, its limit and its value (design check: least "
                  "over the nominal and the worst plants of the box; simulation: worst over "
                  "the plant set):", "", "```",
                  constraints_table(result.constraints, result.starting_label), "```", ""]
        lines += [f"- `{r['metric']}`: {r['protects']}" for r in result.constraints
                  if r.get("protects")]
        lines.append("")
    if result.binding:
        b = result.binding
        lines += [f"Binding constraint: **{b['name']}** ({b['value']:.4g} against "
                  f"{b['limit']:g}).", ""]
    for w in result.warnings:
        lines += [f"- WARNING {w}"]
    if result.warnings:
        lines.append("")
    if result.certification is not None:
        lines += ["## Certification", "", "```", certification_table(result.certification),
                  "```", ""]
    return lines


def _objective_line(s: Mapping[str, Any], obj: Mapping[str, Any], cons: str) -> str:
    """The summary's objective sentence (robust or nominal design)."""
    rs = s.get("robust")
    if rs and rs.get("plant_set"):
        gate = rs.get("constraints") or {}
        sim = constraints_text({"constraints": [c for c in obj["constraints"]
                                                if c["metric"] not in gate]})
        checked = ", ".join(f"{k} >= {v:g}" for k, v in gate.items())
        return (f"Objective: minimise the **{rs['risk']} of {obj['metric']}** over each "
                f"candidate's plant set subject to {sim} on every plant of the set, and to "
                f"the design check's {checked or 'criteria'} on the nominal plant and on the "
                "worst plants of the uncertainty box, before any simulation (see Robust "
                "design below).")
    return (f"Objective: minimise **{obj['metric']}** subject to {cons}; stability margins "
            f"(the Riemann-sheet test of the paper's eqs (32)-(34) on its polynomial, eq (33), "
            f"and on the true per-joint loop, docs/paper-notes.md §4) >= delta = "
            f"{s['delta']:g} rad"
            + (f" and s-plane margins >= {s['delta_s']:g} rad" if s.get("delta_s") else "")
            + (f", and the full linearised loop with the inner SMC loop of eqs (13), (20) "
               f"(docs/paper-notes.md §5) >= {s['delta_full']:g} rad in the s-plane"
               if s.get("delta_full") else "")
            + ", all checked before any simulation. How the search works: docs/guide/tune.md.")


def summary_markdown(result: TuningResult, figures: Mapping[str, str]) -> str:
    """The one-page summary of a tuning run (Markdown)."""
    s = result.settings
    c = result.counts
    ref = result.reference_scenario
    obj = s["objective"]
    cons = constraints_text(obj)
    lines = [
        f"# fracctl tune: {ref.name}",
        "",
        _objective_line(s, obj, cons),
        "",
        f"Search: {s['initial']} seeded Sobol' points, then CMA-ES from the best; seed "
        f"{s['seed']}, population {s['popsize']}, budget {s['budget']} candidates; space: "
        + space_text(s["space"], steps=True),
        "",
        f"Status: **{result.status}**. Tuned/starting {obj['metric']}: "
        f"**{result.ratio:.3g}**.",
        "",
        f"## {result.starting_label.capitalize()} against tuned gains",
        "",
        "```",
        comparison_table(result.comparison, s, starting=result.starting_label),
        "```",
        "",
    ]
    polys = result.comparison["tuned"].get("polynomials") or {}
    if polys:
        lines += ["Stability polynomials of the tuned gains:", ""]
    for test, poly in polys.items():
        shown = format(FOPolynomial.parse(poly), ".6g") if isinstance(poly, str) else poly
        lines.append(f"- {test}: `{shown}` (m = {result.comparison['tuned']['sheets'][test]}"
                     + ("; the worst joint" if test != "paper" else "") + ")")
    paper = result.comparison["paper"]
    if not paper["feasible"]:
        why = [f"{test}: {c.get('name', 'margin')} {num(c['value']):.4g} < "
               f"{num(c['threshold']):g}"
               for test, crit in (paper.get("criteria") or {}).items() for c in crit or []
               if not num(c["value"]) >= num(c["threshold"])]
        why += [k for k, v in (paper.get("violations") or {}).items() if v > 0]
        lines += ["", f"The {result.starting_label} do not meet every requirement: "
                  + "; ".join(why) + "."]
    lines += [
        "",
        "## Counts and timings",
        "",
        f"- candidates evaluated: {c['evaluated']} (rejected by the stability test without "
        f"simulation: {c['rejected']}; answered from a resumed history: {c['from_history']})",
        f"- new simulations in this run: {c['simulated']}; generations: {c['generations']}; "
        f"restarts: {c['restarts']}",
        f"- search {result.timings['search_s']:.1f} s, final simulations "
        f"{result.timings['final_s']:.1f} s, total {result.timings['total_s']:.1f} s",
        "",
        "Reproduce: `fracctl simulate tuned.toml` gives the tuned column's metrics exactly.",
        "",
    ]
    lines += _robust_markdown(result)
    lines += figure_lines(figures)
    return "\n".join(lines)
