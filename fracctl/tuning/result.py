"""The result of a tuning run: the starting gains against the tuned gains, with the evidence.

The starting gains are the scenario's own; they are called "paper gains" only when they are
those of a built-in paper scenario (:func:`starting_label`). The JSON keys stay ``"paper"`` and
``"tuned"``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from ..errors import FracctlError
from ..problem import _metrics as mk
from ..problem._plant import Plant
from ..problem._registry import as_plant

__all__ = ["TuningResult", "comparison_table", "constraints_table", "starting_label",
           "TABLE_METRICS", "PLOT_KINDS"]

#: What :meth:`TuningResult.plot` draws.
PLOT_KINDS = ("error", "voltage", "history")

#: Rows of the comparison table: (key, label, format).
TABLE_METRICS: tuple[tuple[str, str, str], ...] = (
    (mk.ITAE, "ITAE (objective)", ".5g"),
    (mk.TS_ERROR_MAX_SS_M, "max steady-state task error [m]", ".4g"),
    (mk.JS_ERROR_MAX_SS_RAD, "max steady-state joint error [rad]", ".4g"),
    (mk.U_PEAK_SS_V, "peak |u| in steady state [V]", ".4g"),
    (mk.SATURATED_FRACTION_SS, "saturated fraction (steady state)", ".4g"),
    (mk.CHATTER, "chatter", ".4g"),
    (mk.DIVERGED, "diverged", ""),
)


@dataclass(frozen=True)
class TuningResult:
    """What :func:`fracctl.tune` returns.

    Attributes
    ----------
    scenario : Scenario
        The input scenario with the tuned gains (written as ``DIR/tuned.toml``).
    reference_scenario : Scenario
        The input scenario (the paper's gains for the built-in ones).
    params : dict
        The tuned values of the searched parameters.
    gains : dict
        Every controller gain of the tuned scenario (kd, kp, ki, gamma, c1, rho, epsilon).
    comparison : dict
        ``{"paper": row, "tuned": row}``; a row has ``gains``, ``metrics`` (from a full
        :func:`fracctl.simulate` run, the same as ``fracctl simulate`` reports), ``margins``
        (``{"paper": .., "true": ..}`` in radians), ``verdicts``, ``feasible`` and
        ``violations``.
    ratio : float
        Tuned objective divided by the paper's (acceptance: <= 0.5).
    status : str
        ``"completed"``, ``"exhausted"`` (the optimiser stopped proposing new candidates) or
        ``"interrupted"``.
    counts : dict
        ``evaluated`` (towards the budget), ``simulated`` (new simulations in this call),
        ``rejected`` (by the stability test, never simulated), ``from_history``, ``generations``,
        ``restarts``.
    settings : dict
        ``budget``, ``seed``, ``delta``, ``space``, ``objective``, ``popsize``, ``sigma0``.
    timings : dict
        ``search_s``, ``final_s`` (the two full simulations), ``total_s``.
    out : str or None
        Output directory.
    results : dict
        ``{"paper": SimResult, "tuned": SimResult}`` with full signals (not serialised).
    certification : dict or None
        The fresh Monte-Carlo of both designs (:func:`fracctl.tuning.certify.certify`).
    warnings : list of str
        Tuned values within 2 % of their (log) range of a bound.
    binding : dict
        The constraint with the least relative slack (``name``, ``value``, ``limit``), a
        parameter bound when one is within 2 % of its range.
    constraints : list of dict
        Every constraint (the design check's included) with its value for both designs
        (:func:`fracctl.tuning.robust_setup.constraint_rows`).
    history : tuple of EvalRecord
        The evaluation records in the order evaluated, the starting gains' first (as in
        ``history.jsonl``; not serialised): what :meth:`plot` draws with ``"history"``.
    plant, reference_plant : Plant or None
        The tuned and the starting plant (not serialised): what :meth:`plot` asks for the
        figures of its kind.
    """

    scenario: Any
    reference_scenario: Any
    params: dict
    gains: dict
    comparison: dict
    ratio: float
    status: str
    counts: dict
    settings: dict
    timings: dict
    out: str | None = None
    results: dict = field(default_factory=dict, repr=False, compare=False)
    certification: dict | None = None
    warnings: list = field(default_factory=list)
    binding: dict = field(default_factory=dict)
    constraints: list = field(default_factory=list)
    history: tuple = field(default_factory=tuple, repr=False, compare=False)
    plant: Plant | None = field(default=None, repr=False, compare=False)
    reference_plant: Plant | None = field(default=None, repr=False, compare=False)

    @property
    def starting_label(self) -> str:
        """``"paper gains"`` when the run started from a paper scenario's gains, else
        ``"starting gains"``."""
        return starting_label(self.reference_plant if self.reference_plant is not None
                              else self.reference_scenario)

    def to_dict(self) -> dict:
        """JSON-able summary (the content of ``DIR/tuning.json``)."""
        return {
            "status": self.status,
            "scenario": getattr(self.reference_scenario, "name", None),
            "params": self.params,
            "gains": self.gains,
            "ratio": self.ratio,
            "comparison": self.comparison,
            "counts": self.counts,
            "settings": self.settings,
            "timings": self.timings,
            "out": self.out,
            "tuned_scenario": self.scenario.to_dict() if self.scenario is not None else None,
            "certification": _without_values(self.certification),
            "warnings": list(self.warnings),
            "binding": self.binding,
            "constraints": list(self.constraints),
        }

    def table(self) -> str:
        """The comparison table (starting gains against tuned gains), the warnings, the
        binding constraint and the certification table."""
        from .certify import certification_table

        parts = [comparison_table(self.comparison, self.settings, starting=self.starting_label)]
        parts += [f"WARNING {w}" for w in self.warnings]
        if self.binding:
            b = self.binding
            parts.append(f"binding constraint: {b['name']} = {b['value']:.4g} (limit "
                         f"{b['limit']:g})")
        if self.constraints:
            parts += ["", constraints_table(self.constraints, self.starting_label)]
        if self.certification is not None:
            own = None if self.reference_plant is None else \
                self.reference_plant.tuning_table(self)  # an FO plant: its own
            if self.certification.get("kind") == "fo-plant" and own is not None:
                return own
            parts += ["", certification_table(self.certification)]
        return "\n".join(parts)

    def __str__(self) -> str:
        return self.table()

    def __repr__(self) -> str:
        from .._support.display import tuning_repr

        return tuning_repr(self)

    def _repr_html_(self) -> str:
        from .._support.display import tuning_html

        return tuning_html(self, {"paper": self.starting_label, "tuned": "tuned gains"})

    def plot(self, kind: str = "error"):
        """A figure of the run: ``kind`` is one of :data:`PLOT_KINDS`.

        ``"error"``: the error norms of the starting and the tuned gains (log scale);
        ``"voltage"``: their voltages, whole run, start-up and difference
        (:func:`fracctl.comparison.plot_voltage_comparison`); ``"history"``: the convergence
        figure (:func:`fracctl.tuning.figures.plot_history`), as ``history.png``.
        """
        from ..errors import ConfigError

        if kind not in PLOT_KINDS:
            raise ConfigError(f"kind must be one of {PLOT_KINDS}; got {kind!r}")
        if kind == "history":
            from .figures import plot_history

            robust = self.settings.get("robust") or {}
            metric = self.settings["objective"]["metric"]
            units = {} if self.reference_plant is None else self.reference_plant.metric_units
            return plot_history(self.history, objective=metric, unit=units.get(metric),
                                starting_label=self.starting_label, risk=robust.get("risk"))
        runs = {self.starting_label: self.results["paper"], "tuned gains": self.results["tuned"]}
        if self.reference_plant is None:
            raise ConfigError(f"plot({kind!r}) needs the plant of the run; this result has none")
        return self.reference_plant.tuning_figure(kind, runs)


def starting_label(reference: Any) -> str:
    """What the starting point of a tuning run is called in tables and figures.

    ``reference`` is a plant (or what :func:`fracctl.problem.as_plant` makes one of); its
    :meth:`~fracctl.problem.Plant.starting_label`: ``"paper gains"`` for a built-in paper
    scenario with the paper's gains, ``"starting gains"`` for anything else.
    """
    if not isinstance(reference, Plant):
        try:
            reference = as_plant(reference)
        except (FracctlError, TypeError):
            return "starting gains"
    return reference.starting_label()


def _without_values(cert: dict | None) -> dict | None:
    """The certification entry without the per-plant ITAE lists (they live in the studies'
    samples.jsonl)."""
    if cert is None:
        return None
    return {k: ({kk: vv for kk, vv in v.items() if kk != "itae_values"}
                if isinstance(v, dict) and "itae_values" in v else v) for k, v in cert.items()}


def _fmt(value: Any, spec: str) -> str:
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int | float):
        if isinstance(value, float) and not math.isfinite(value):
            return str(value)
        return format(value, spec or "g")
    return str(value)


def _threshold(comparison: Mapping[str, Mapping[str, Any]], cols: list[str], test: str,
               k: str, kind: str, settings: Mapping[str, Any]) -> float | None:
    """The threshold a margin row is judged against (None: not judged)."""
    if test in ("full", "inner"):
        return next((comparison[c].get("thresholds", {}).get(test) for c in cols
                     if comparison[c].get("thresholds", {}).get(test) is not None), None)
    delta = settings.get("delta")
    if k == "w":
        return delta if kind == "w" else None
    floor = settings.get("delta_s") or 0.0
    return max(floor, delta if (kind == "s" and delta) else 0.0) or None


def comparison_table(comparison: Mapping[str, Mapping[str, Any]],
                     settings: Mapping[str, Any] | None = None, *,
                     starting: str = "starting gains") -> str:
    """Plain-text table of the starting (key ``"paper"``) and tuned rows of a comparison."""
    cols = [c for c in ("paper", "tuned") if c in comparison]
    header = ["", *[starting if c == "paper" else f"{c} gains" for c in cols]]
    rows: list[list[str]] = []
    names = ("kd", "kp", "ki", "gamma", "c1", "rho", "epsilon", "R_hat_frac", "kb_hat_frac")
    for n in names:
        vals = [comparison[c].get("gains", {}).get(n) for c in cols]
        if any(v is not None for v in vals):
            rows.append([n, *[_fmt(v, ".5g") for v in vals]])
    robust = (settings or {}).get("robust") or {}
    objective = [comparison[c].get("objective") for c in cols]
    metric = ((settings or {}).get("objective") or {}).get("metric", mk.ITAE)
    if robust and any(v is not None for v in objective):
        rows.append([f"objective: {robust.get('risk', 'q95')} {metric} over the plant set",
                     *[_fmt(v, ".5g") for v in objective]])
    for key, label, spec in TABLE_METRICS:
        vals = [comparison[c].get("metrics", {}).get(key) for c in cols]
        if key == mk.ITAE and robust:
            label = "ITAE, nominal plant"
        if any(v is not None for v in vals):
            rows.append([label, *[_fmt(v, spec) for v in vals]])
    kind = (settings or {}).get("margin", "w")
    for test, label in (("paper", "paper's eq (33)"), ("true", "true loop"),
                        ("full", "full loop"), ("inner", "inner SMC loop")):
        for k, key, desc in (("w", "margins_w", "|arg w|-pi/2m"), ("s", "margins_s",
                                                                    "|arg s|-pi/2")):
            vals = [comparison[c].get(key, {}).get(test) for c in cols]
            if not any(v is not None for v in vals):
                continue
            if test in ("full", "inner") and k == "w":
                continue  # judged in the s-plane (see fracctl.plants.fjedr_gates)
            lab = f"margin {desc}, {label} [rad]"
            thr = _threshold(comparison, cols, test, k, kind, settings or {})
            if thr:
                lab += f" (>= {thr:g})"
            rows.append([lab, *[_fmt(v, ".4f") for v in vals]])
    for test in ("nominal", "plant set"):
        crit = [comparison[c].get("criteria", {}).get(test) or [] for c in cols]
        for i, cr in enumerate(crit[0] if crit else []):
            vals = [cc[i]["value"] if len(cc) > i else None for cc in crit]
            rows.append([f"design check, {test}: {cr['name']} (>= {cr['threshold']:g})",
                         *[_fmt(v, ".4f") for v in vals]])
    rows.append(["meets every constraint",
                 *[_fmt(bool(comparison[c].get("feasible")), "") for c in cols]])
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(len(header))]
    lines = ["  ".join(h.ljust(w) if i == 0 else h.rjust(w)
                       for i, (h, w) in enumerate(zip(header, widths, strict=True)))]
    lines.append("  ".join("-" * w for w in widths))
    for r in rows:
        lines.append("  ".join(c.ljust(w) if i == 0 else c.rjust(w)
                               for i, (c, w) in enumerate(zip(r, widths, strict=True))))
    return "\n".join(lines)


def constraints_table(rows: list, starting: str = "starting gains") -> str:
    """Plain-text table of every constraint (:attr:`TuningResult.constraints`): its kind, its
    limit and its value for the starting and the tuned design."""
    head = ["constraint", "decided by", starting, "tuned gains", "met"]
    body = []
    for r in rows:
        t = r.get("tuned")
        met = "-"
        if isinstance(t, int | float) and not isinstance(r["limit"], bool):
            met = "yes" if (t >= r["limit"] if r["op"] == ">=" else t <= r["limit"]) else "no"
        elif isinstance(r["limit"], bool) and t is not None:
            met = "yes" if bool(t) == r["limit"] else "no"
        body.append([r["name"], "design check" if r["kind"] == "design check"
                     else "simulation", _fmt(r.get("start"), ".4g"), _fmt(t, ".4g"), met])
    widths = [max(len(x[i]) for x in [head, *body]) for i in range(len(head))]
    lines = ["  ".join(h.ljust(w) for h, w in zip(head, widths, strict=True))]
    lines.append("  ".join("-" * w for w in widths))
    lines += ["  ".join(c.ljust(w) for c, w in zip(b, widths, strict=True)) for b in body]
    return "\n".join(lines)
