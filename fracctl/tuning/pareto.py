"""``fracctl tune --pareto 10,20,30``: one robust design per uncertainty level, and the
trade-off between performance and robustness they span.

For each level p, :func:`pareto` tunes the scenario with every parameter of its
``[uncertainty]`` table set to +-p % (:meth:`fracctl.uncertainty.Uncertainty.with_percent`;
a ``range`` keeps its bounds), certifies the design on fresh plants of that level and
measures its robustness radius (:mod:`fracctl.robustness.radius`). The table and the figure
put the certified q95 ITAE against the designed level and the measured radius. Plants the
scenario cannot run at a level (e.g. a path that leaves the workspace of shortened links) are
infeasible: the certification counts them (``fraction failed``) and excludes them from the
statistics, as ``fracctl robust`` does, and the table says how many there were; a level where
nothing is feasible is reported as such instead of stopping the other levels.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..errors import ConfigError, FracctlError

__all__ = ["parse_levels", "pareto", "pareto_table", "pareto_figure"]


def parse_levels(text: str) -> tuple[float, ...]:
    """``"10,20,30"`` -> (10.0, 20.0, 30.0): distinct levels in (0, 100) percent."""
    try:
        levels = tuple(float(x) for x in str(text).split(",") if x.strip())
    except ValueError:
        raise ConfigError(f"--pareto takes comma-separated percentages such as 10,20,30; "
                          f"got {text!r}") from None
    if not levels or any(not (0 < x < 100) or not math.isfinite(x) for x in levels):
        raise ConfigError(f"--pareto levels must be percentages in (0, 100); got {text!r}")
    if len(set(levels)) != len(levels):
        raise ConfigError(f"--pareto lists a level twice: {text!r}")
    return tuple(sorted(levels))


def _level_scenario(scenario: Any, percent: float) -> Any:
    unc = scenario.uncertainty.with_percent(percent)
    return dataclasses.replace(scenario, uncertainty=unc)


def pareto(scenario: Any, levels: Sequence[float], *, out: str | Path | None = None,
           **tune_options: Any) -> list[dict]:
    """One robust design per level (module docstring); ``tune_options`` go to
    :func:`fracctl.tune` (each level in ``out/level-<p>``). Returns one row per level:
    ``percent``, ``status`` (``"tuned"``, ``"infeasible"`` with ``reason``), ``params``,
    ``q95`` and ``paper_q95`` (certified ITAE), ``certified``, ``radius`` (tuned and paper
    radius [%]), ``infeasible`` (plants of the certification that could not run)."""
    from .core import tune

    rows = []
    for p in levels:
        sub = None if out is None else Path(out) / f"level-{p:g}"
        try:
            res = tune(_level_scenario(scenario, p), out=sub, **tune_options)
        except FracctlError as exc:  # nothing feasible at this level: say so, go on
            rows.append({"percent": p, "status": "infeasible", "reason": str(exc)})
            continue
        cert = res.certification or {}
        tuned = cert.get("tuned", {})
        rows.append({
            "percent": p, "status": "tuned", "params": dict(res.params),
            "q95": tuned.get("metrics", {}).get("itae", {}).get("q95"),
            "paper_q95": cert.get("paper", {}).get("metrics", {}).get("itae", {}).get("q95"),
            "certified": cert.get("certified"),
            "radius": cert.get("radius_percent", {}),
            "infeasible": len(cert.get("infeasible", [])),
            "samples": cert.get("samples"), "out": None if sub is None else str(sub)})
    return rows


def pareto_table(rows: Sequence[dict]) -> str:
    """Plain-text table of :func:`pareto`'s rows."""
    head = (f"{'designed [%]':>12}  {'q95 ITAE':>10}  {'paper q95':>10}  {'certified':>9}  "
            f"{'radius [%]':>10}  {'paper radius':>12}  {'infeasible plants':>17}")
    lines = [head, "-" * len(head)]
    for r in rows:
        if r["status"] != "tuned":
            lines.append(f"{r['percent']:>12g}  no feasible design: {r['reason']}")
            continue
        rad = r.get("radius") or {}

        def f(x: Any, spec: str = ".4g") -> str:
            return "-" if x is None else format(x, spec)

        lines.append(f"{r['percent']:>12g}  {f(r['q95']):>10}  {f(r['paper_q95']):>10}  "
                     f"{'yes' if r['certified'] else 'NO':>9}  {f(rad.get('tuned'), '.3g'):>10}"
                     f"  {f(rad.get('paper'), '.3g'):>12}  "
                     f"{str(r['infeasible']) + ' of ' + str(r['samples']):>17}")
    lines.append("q95 ITAE: certified on fresh plants of the designed level (infeasible plants "
                 "excluded); radius: largest uniform +-% with no chattering, saturated or "
                 "diverged plant (fracctl robust --radius)")
    return "\n".join(lines)


def pareto_figure(rows: Sequence[dict]) -> Any:
    """q95 ITAE of each level's design against its designed level and its measured radius."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.0, 4.5))
    done = [r for r in rows if r["status"] == "tuned" and r.get("q95")]
    if done:
        ax.plot([r["percent"] for r in done], [r["q95"] for r in done], "o-",
                color="tab:blue", label="designed level")
        meas = [(r["radius"].get("tuned"), r["q95"]) for r in done
                if r.get("radius", {}).get("tuned") is not None]
        if meas:
            ax.plot(*zip(*meas, strict=True), "s--", color="tab:green", label="measured radius")
        for r in done:
            ax.annotate(f"{r['percent']:g} %", (r["percent"], r["q95"]),
                        textcoords="offset points", xytext=(4, 6), fontsize=8)
        ax.set_yscale("log")
    for r in rows:
        if r["status"] != "tuned":
            ax.axvline(r["percent"], color="tab:red", ls=":", lw=1)
    ax.set_xlabel("uncertainty, uniform +- [%]")
    ax.set_ylabel("certified q95 ITAE [m s^2]")
    ax.set_title("performance against robustness: one robust design per level\n"
                 "(red dotted: a level with no feasible design)", fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    fig.tight_layout()
    return fig
