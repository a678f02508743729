"""Certification of an FO-PID design against the user's own constraints on fresh plants.

:func:`certify_design` evaluates the tuned and the starting controller on the same ``samples``
plants drawn from the plant's uncertainty (:func:`fracctl.robustness.sample_parameters`, a
seed of its own), and reports per design: the fractions diverged (or unstable) and failed,
the fraction of plants that break each constraint of the run's objective (``pm >= 45``,
``ms <= 1.6``, ...), and q50 / q95 / worst of the objective's metric. ``certified`` means no
diverged or failed plant and every constraint met on every plant. Nothing of the robot's
certification (chatter, saturation, task-space errors) appears: those quantities do not exist
for a transfer function under an FO-PID.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..figures._colors import STARTING_COLOR, TUNED_COLOR
from ._loop import UNITS

__all__ = ["certify_design", "certification_table", "certification_figure"]


def _evaluate(design: Any, plants: list[dict], objective: Any) -> dict[str, Any]:
    """One design on the plants: fractions, per-constraint violations, the metric's spread."""
    from ._loop import loop_gate

    values, broken = [], {str(c): 0 for c in objective.constraints}
    diverged = failed = 0
    for p in plants:
        plant = design.with_parameters(p)
        try:
            gate = loop_gate(plant.G, plant.controller.transfer_function(), 0.0)
            m = plant.metrics() if gate["verdict"] == "stable" else {"diverged": True}
        except (ArithmeticError, ValueError, RuntimeError):
            failed += 1
            continue
        if m.get("diverged"):
            diverged += 1
            continue
        values.append(float(m[objective.metric]))
        for con, v in objective.violations(m).items():
            broken[con] += v > 0
    n = len(plants)
    x = np.asarray(values, dtype=float)
    spread = {q: float(np.quantile(x, f)) for q, f in (("q50", 0.5), ("q95", 0.95))} \
        if x.size else {"q50": math.nan, "q95": math.nan}
    spread.update(worst=float(x.max()) if x.size else math.nan,
                  mean=float(x.mean()) if x.size else math.nan)
    return {"fractions": {"diverged": diverged / n, "failed": failed / n},
            "constraints": {k: v / n for k, v in broken.items()},
            "metrics": {objective.metric: spread}, "values": [float(v) for v in values]}


def certify_design(tuned: Any, starting: Any, objective: Any, *, samples: int,
                   seed: int, starting_label: str = "starting controller") -> dict:
    """The certification entry of the module docstring (``tuning.json["certification"]``)."""
    from ..robustness.sampling import sample_parameters

    nominal = starting.nominal()
    plants = [sample_parameters(starting.uncertainty, nominal, seed, i) for i in range(samples)]
    entry: dict[str, Any] = {"kind": "fo-plant", "samples": samples, "seed": seed,
                             "starting": starting_label, "metric": objective.metric,
                             "uncertainty": starting.uncertainty.to_dict(),
                             "itae_unit": starting.metric_units.get("itae", "s^2"),
                             "constraints": [str(c) for c in objective.constraints]}
    for name, design in (("paper", starting), ("tuned", tuned)):
        entry[name] = _evaluate(design, plants, objective)
    a = entry["tuned"]["metrics"][objective.metric]["q95"]
    b = entry["paper"]["metrics"][objective.metric]["q95"]
    entry["ratios"] = {f"{objective.metric}_q95": a / b if b and math.isfinite(b) else math.nan}
    t = entry["tuned"]
    entry["certified"] = bool(t["fractions"]["diverged"] == 0 and t["fractions"]["failed"] == 0
                              and all(v == 0 for v in t["constraints"].values()))
    return entry


def certification_table(entry: dict) -> str:
    """Plain text: both designs on the certification plants (module docstring)."""
    rows: list[tuple[str, ...]] = [("plants", str(entry["samples"]), str(entry["samples"]))]
    for k in ("diverged", "failed"):
        rows.append((f"fraction {k}", *(f"{entry[d]['fractions'][k]:.3f}"
                                        for d in ("paper", "tuned"))))
    for con in entry["constraints"]:
        if con.startswith("diverged"):
            continue  # the row "fraction diverged" above
        rows.append((f"fraction breaking {con}", *(f"{entry[d]['constraints'][con]:.3f}"
                                                   for d in ("paper", "tuned"))))
    metric = entry["metric"]
    for q in ("q50", "q95", "worst"):
        rows.append((f"{metric} {q}", *(f"{entry[d]['metrics'][metric][q]:.4g}"
                                        for d in ("paper", "tuned"))))
    w = max(len(r[0]) for r in rows)
    head = f"{'certification (seed ' + str(entry['seed']) + ')':<{w}}  {'starting':>10}  " \
           f"{'tuned':>10}"
    lines = [head, "-" * len(head)] + [f"{a:<{w}}  {b:>10}  {c:>10}" for a, b, c in rows]
    lines.append(f"certified (no diverged or failed plant, every constraint met on every "
                 f"plant): {'yes' if entry['certified'] else 'NO'}")
    return "\n".join(lines)


def certification_figure(entry: Mapping[str, Any]) -> Any:
    """Empirical CDFs of the objective's metric of both designs over the plants."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    metric = entry["metric"]
    for name, label, colour in (("paper", entry["starting"], STARTING_COLOR),
                                ("tuned", "tuned controller", TUNED_COLOR)):
        x = np.sort(np.asarray(entry[name]["values"], dtype=float))
        x = x[np.isfinite(x) & (x > 0)]
        if x.size:
            q95 = entry[name]["metrics"][metric]["q95"]
            ax.step(x, np.arange(1, x.size + 1) / x.size, where="post", color=colour,
                    label=f"{label}: q95 {q95:.3g}, diverged "
                          f"{entry[name]['fractions']['diverged']:.0%}")
    ax.set_xscale("log")
    ax.set_xlabel(f"{metric} over {entry['samples']} fresh plants [{UNITS.get(metric, '-')}]")
    ax.set_ylabel("fraction of plants [-]")
    ax.set_title("certification: the user's constraints on fresh plants")
    ax.legend(loc="lower right", fontsize=8)
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    return fig
