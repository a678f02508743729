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
           "CERT_METRICS", "certification_seed"]

#: Default number of fresh samples.
DEFAULT_CERTIFY = 200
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


def certify(tuned: Any, reference: Any, *, samples: int = DEFAULT_CERTIFY, seed: int,
            executor: Any = None, workers: int | None = None,
            out: str | os.PathLike | None = None, progress: bool | None = False,
            starting: str = "starting gains") -> dict:
    """Monte-Carlo of ``tuned`` and ``reference`` (plants or scenarios) on the same fresh
    plants (module docstring).

    ``out`` receives ``certification/tuned`` and ``certification/paper`` (the two studies,
    resumable with ``fracctl robust --resume``); ``executor`` as in :func:`fracctl.robust`;
    ``starting`` names the reference design in the table
    (:func:`fracctl.tuning.result.starting_label`).
    """
    from ..robustness import robust

    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise ConfigError(f"certification samples must be an integer >= 1; got {samples!r}")
    designs = {"paper": as_plant(reference), "tuned": as_plant(tuned)}
    results = {}
    for name, scen in designs.items():
        sub = None if out is None else Path(out) / "certification" / name
        kw = {"samples": samples, "seed": seed, "executor": executor, "workers": workers,
              "out": sub, "figures": False, "progress": progress}
        if sub is not None and (sub / "study.json").exists():
            try:  # a resumed tuning run: the same study continues, nothing is re-simulated
                results[name] = robust(scen, resume=sub, **kw)
                continue
            except ConfigError:  # another design or seed: this run's study replaces it
                shutil.rmtree(sub)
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
    entry["certified"] = bool(all(fr[k] == 0 for k in ("diverged", "chattering", "saturated"))
                              and fr["failed"] == 0)
    entry["timings_s"] = {n: r.timings.get("total_s") for n, r in results.items()}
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
    rows = [("plants", str(entry["samples"]), str(entry["samples"]))]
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
    r95 = entry["ratios"].get("itae_q95")
    if r95 is not None:
        lines.append(f"tuned/{start} q95 ITAE = {r95:.3g}; certified (no diverged, chattering, "
                     f"saturated or failed plant): {'yes' if entry['certified'] else 'NO'}")
    return "\n".join(lines)


def certification_figure(entry: dict) -> Any:
    """Empirical CDFs of the ITAE of both designs over the certification plants."""
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FuncFormatter, LogLocator

    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    names = {"paper": _starting(entry)[1], "tuned": "tuned gains"}
    for name, colour in (("paper", "tab:red"), ("tuned", "tab:blue")):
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

