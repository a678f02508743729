"""Certification of a tuned design: a fresh Monte-Carlo of the scenario's uncertainty.

:func:`certify` runs the tuned and the starting (paper) design through :func:`fracctl.robust`
on the same ``samples`` plants (seed ``seed``, different from the plants the search saw) and
returns the side-by-side entry stored as ``tuning.json["certification"]``: fractions diverged /
chattering / saturated (the study's thresholds), q50 / q95 / worst of the ITAE and of the
steady-state errors, and the ratios tuned/paper.  :func:`certification_figure` draws the two
ITAE distributions (empirical CDFs on a log axis) with the fractions in the legend.
"""

from __future__ import annotations

import math
import os
import shutil
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ConfigError
from ..problem import _metrics as mk
from ..problem._registry import as_plant

__all__ = ["certify", "certification_figure", "certification_table", "DEFAULT_CERTIFY",
           "CERT_METRICS", "certification_seed", "DEFAULT_RADIUS_SAMPLES", "DEFAULT_RADIUS_TOL",
           "design_radii"]

#: Default number of fresh samples.
DEFAULT_CERTIFY = 200
#: Fresh plants per level of the robustness radius reported by ``fracctl tune`` (0 failures
#: in 50 plants: failure rate < 5.8 % at 95 % confidence; ``fracctl robust --radius`` uses 100).
DEFAULT_RADIUS_SAMPLES = 50
#: Bisection tolerance of that radius [percentage points].
DEFAULT_RADIUS_TOL = 2.0
#: Metrics summarised per design: (key, label).
CERT_METRICS: tuple[tuple[str, str], ...] = (
    (mk.ITAE, "ITAE"),
    (mk.TS_ERROR_MAX_SS_M, "max steady-state task error [m]"),
    (mk.JS_ERROR_MAX_SS_RAD, "max steady-state joint error [rad]"),
    (mk.U_PEAK_SS_V, "peak |u| in steady state [V]"),
)
_SEED_OFFSET = 1_000_003


def certification_seed(search_seed: int) -> int:
    """The default certification seed: never the search's plant seed."""
    return int(search_seed) + _SEED_OFFSET


def _summary(res: Any) -> dict[str, Any]:
    s = res.summary
    out: dict[str, Any] = {"fractions": dict(s["fractions"]), "counts": dict(s["counts"]),
                           "metrics": {}}
    for key, _ in CERT_METRICS:
        m = s["metrics"].get(key)
        if m is not None:
            out["metrics"][key] = {"q50": m["q50"], "q95": m["q95"], "worst": m["worst"],
                                   "mean": m["mean"]}
    out["itae_values"] = [float(x) for x in res.values(mk.ITAE)]
    return out


def design_radii(designs: dict[str, Any], *, samples: int, seed: int, executor: Any = None,
                 workers: int | None = None, tol: float = DEFAULT_RADIUS_TOL) -> dict:
    """``{"radius_percent": {name: %}, "radius": {name: RadiusResult dict}}`` of scenarios
    (:func:`fracctl.robustness.radius.robustness_radius`, the same level seeds for each)."""
    from ..robustness.radius import robustness_radius

    radii = {name: robustness_radius(scen, samples=samples, seed=seed, executor=executor,
                                     workers=workers, tol=tol)
             for name, scen in designs.items()}
    return {"radius_percent": {n: r.percent for n, r in radii.items()},
            "radius": {n: r.to_dict() for n, r in radii.items()}}


def certify(tuned: Any, reference: Any, *, samples: int = DEFAULT_CERTIFY, seed: int,
            executor: Any = None, workers: int | None = None,
            out: str | os.PathLike | None = None, progress: bool | None = False,
            starting: str = "starting gains", radius_samples: int = 0) -> dict:
    """Monte-Carlo of ``tuned`` and ``reference`` (plants or scenarios) on the same fresh
    plants (module docstring).

    ``out`` receives ``certification/tuned`` and ``certification/paper`` (the two studies,
    resumable with ``fracctl robust --resume``); ``executor`` as in :func:`fracctl.robust`;
    ``starting`` names the reference design in the table
    (:func:`fracctl.tuning.result.starting_label`); ``radius_samples`` > 0 adds each design's
    robustness radius (:func:`design_radii`, that many fresh plants per level).
    """
    from ..robustness import robust

    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise ConfigError(f"certification samples must be an integer >= 1; got {samples!r}")
    designs = {"paper": as_plant(reference), "tuned": as_plant(tuned)}
    from .._support.progress import labelled

    results = {}
    for name, scen in designs.items():
        sub = None if out is None else Path(out) / "certification" / name
        kw = {"samples": samples, "seed": seed, "executor": executor, "workers": workers,
              "out": sub, "figures": False, "progress": progress}
        if sub is not None and (sub / "study.json").exists():
            try:  # a resumed tuning run: the same study continues, nothing is re-simulated
                with labelled(f"certify {name}"):
                    results[name] = robust(scen, resume=sub, **kw)
                continue
            except ConfigError:  # another design or seed: this run's study replaces it
                shutil.rmtree(sub)
        with labelled(f"certify {name}"):  # the two runs' reports are told apart
            results[name] = robust(scen, **kw)
    entry: dict[str, Any] = {"samples": samples, "seed": seed, "starting": starting,
                             "itae_unit": _itae_unit(reference),
                             "uncertainty": results["tuned"].uncertainty.to_dict(),
                             "thresholds": results["tuned"].summary["thresholds"]}
    for name, res in results.items():
        entry[name] = _summary(res)
    ratios = {}
    for key, _ in CERT_METRICS:
        for q in ("q50", "q95", "worst"):
            a = entry["tuned"]["metrics"].get(key, {}).get(q)
            b = entry["paper"]["metrics"].get(key, {}).get(q)
            if a is not None and b is not None and b > 0:
                ratios[f"{key}_{q}"] = a / b
    entry["ratios"] = ratios
    fr = entry["tuned"]["fractions"]
    # a plant neither design can run (e.g. a path outside the workspace of shortened links)
    # is infeasible: counted and excluded, as fracctl robust does; a plant only the tuned
    # design fails on is a failure of the design
    failed = {d: {int(f["index"]) for f in r.summary["failed"]} for d, r in results.items()}
    infeasible = failed["tuned"] & failed["paper"]
    entry["infeasible"] = sorted(infeasible)
    entry["certified"] = bool(all(fr[k] == 0 for k in ("diverged", "chattering", "saturated"))
                              and not (failed["tuned"] - infeasible)
                              and entry["tuned"]["counts"]["completed"] > 0)
    entry["timings_s"] = {n: r.timings.get("total_s") for n, r in results.items()}
    if radius_samples and designs["tuned"].uncertainty is not None:
        import time

        t0 = time.perf_counter()
        entry.update(design_radii(designs, samples=radius_samples, seed=seed,
                                  executor=executor, workers=workers))
        entry["timings_s"]["radius"] = time.perf_counter() - t0
    return entry


def _itae_unit(design: Any) -> str:
    """Unit of the ITAE of a design: the plant's own (``metric_units``: ``s^2`` for an FO
    plant's loop, a unit step), else the registry's (the robot's)."""
    return as_plant(design).metric_units.get(mk.ITAE, mk.METRICS[mk.ITAE].unit)


def _starting(entry: dict) -> tuple[str, str]:
    """(short, long) name of the starting design: ``("paper", "paper gains")`` for a built-in
    paper scenario's gains, else ``("starting", "starting gains")``."""
    label = entry.get("starting", "starting gains")
    return label.split()[0], label


def certification_table(entry: dict) -> str:
    """Plain-text table: the starting design (``paper`` for a built-in paper scenario's gains,
    else ``starting``) against the tuned one on the certification samples."""
    rows: list[tuple[str, ...]] = [("plants", str(entry["samples"]), str(entry["samples"]))]
    for k in ("diverged", "chattering", "saturated", "failed"):
        rows.append((f"fraction {k}", *(f"{entry[d]['fractions'][k]:.3f}"
                                        for d in ("paper", "tuned"))))
    for key, label in CERT_METRICS:
        for q in ("q50", "q95", "worst"):
            vals = [entry[d]["metrics"].get(key, {}).get(q) for d in ("paper", "tuned")]
            if all(v is not None for v in vals):
                rows.append((f"{label} {q}", *(f"{v:.4g}" for v in vals)))
    w = max(len(r[0]) for r in rows)
    start = _starting(entry)[0]
    head = f"{'certification (seed ' + str(entry['seed']) + ')':<{w}}  {start:>10}  " \
           f"{'tuned':>10}"
    lines = [head, "-" * len(head)]
    lines += [f"{a:<{w}}  {b:>10}  {c:>10}" for a, b, c in rows]
    if entry.get("infeasible"):
        lines.append(f"infeasible plants (neither design can run them; excluded): "
                     f"{len(entry['infeasible'])} of {entry['samples']}")
    r95 = entry["ratios"].get("itae_q95")
    if r95 is not None:
        lines.append(f"tuned/{start} q95 ITAE = {r95:.3g}; certified (no diverged, chattering, "
                     f"saturated or failed feasible plant): "
                     f"{'yes' if entry['certified'] else 'NO'}")
    rad = entry.get("radius_percent")
    if rad:
        n = entry["radius"]["tuned"]["samples"]
        lines.append(f"robustness radius (largest uniform +-% with no chattering, saturated or "
                     f"diverged plant in {n} fresh plants per level): {start} "
                     f"{rad['paper']:.3g} %, tuned {rad['tuned']:.3g} %")
    return "\n".join(lines)


def certification_figure(entry: dict) -> Any:
    """Empirical CDFs of the ITAE of both designs over the certification plants."""
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FuncFormatter, LogLocator

    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    names = {"paper": _starting(entry)[1], "tuned": "tuned gains"}
    from ..figures._colors import STARTING_COLOR, TUNED_COLOR

    for name, colour in (("paper", STARTING_COLOR), ("tuned", TUNED_COLOR)):
        x = np.sort(np.asarray(entry[name]["itae_values"], dtype=float))
        x = x[np.isfinite(x) & (x > 0)]
        if x.size == 0:
            continue
        y = np.arange(1, x.size + 1) / x.size
        fr = entry[name]["fractions"]
        q95 = entry[name]["metrics"].get(mk.ITAE, {}).get("q95", math.nan)
        ax.step(x, y, where="post", color=colour,
                label=f"{names[name]}: q95 {q95:.3g}; "
                      f"chatter {fr['chattering']:.0%}, saturated {fr['saturated']:.0%}, "
                      f"diverged {fr['diverged']:.0%}")
        ax.axvline(q95, color=colour, ls=":", lw=1)
    ax.set_xscale("log")
    # plain numbers, between decades only as many as fit (:func:`_log_tick`): no overlap; an
    # axis of at most 1.2 decades gets ticks at 1.2, 1.5, 2, 3, 4, 5 and 7 of a decade
    lo, hi = ax.get_xlim()
    if lo > 0 and math.log10(hi / lo) <= 1.2:
        subs = [m for m in _fine(math.log10(hi / lo)) if m != 1.0]
        ax.xaxis.set_minor_locator(LogLocator(base=10.0, subs=subs, numticks=100))
        ax.tick_params(axis="x", which="minor", length=3.5)  # labels level with the decades
    ticks = FuncFormatter(lambda x, _pos: _log_tick(x, ax.get_xlim()))
    ax.xaxis.set_major_formatter(ticks)
    ax.xaxis.set_minor_formatter(ticks)
    ax.set_xlabel(f"ITAE over the run [{entry.get('itae_unit', 'm s^2 or rad s^2')}]")
    ax.set_ylabel("fraction of plants [-]")
    ax.set_title(f"certification: ITAE over {entry['samples']} fresh plants of the "
                 f"scenario's uncertainty\n(seed {entry['seed']}; dotted lines: q95)",
                 fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    fig.tight_layout()
    return fig


def _fine(span: float) -> tuple[float, ...]:
    """Ticks (and labels) of a certification axis of at most 1.2 decades, in multiples of a
    decade (1.2 only up to 0.8 decades, where it has room)."""
    return (1.0, 1.2, 1.5, 2.0, 3.0, 4.0, 5.0, 7.0) if span <= 0.8 else \
        (1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 7.0)


def _log_tick(x: float, limits: tuple[float, float]) -> str:
    """Label of a log-axis tick at ``x``: every decade; also the multiples of :func:`_fine` when
    the axis spans at most 1.2 decades, 2 and 5 up to 3 decades; '' otherwise."""
    if not (x > 0 and math.isfinite(x)):
        return ""
    exponent = math.floor(math.log10(x) + 1e-9)
    mantissa = round(x / 10.0**exponent, 6)
    lo, hi = (max(v, 1e-300) for v in limits)
    span = abs(math.log10(hi / lo))
    shown = _fine(span) if span <= 1.2 else (1.0, 2.0, 5.0) if span <= 3 else (1.0,)
    return f"{x:.6g}" if mantissa in shown else ""

