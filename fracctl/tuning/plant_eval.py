"""Candidate x plant evaluations of the robust tuner, on the executors of ``fracctl robust``.

Each candidate that passes the plant's robust gate is evaluated on its plant set: the nominal
plant, its worst plants from the gate (at most ``worst``) and ``samples`` plants drawn from the
plant's uncertainty (the same draws for every candidate, common random numbers, seeded from the
search's seed).  Every (candidate, plant) pair is one entry of the plant's own evaluator spec
(``plant.evaluator()``: candidate values and sampled plant values together), sent in
:class:`~fracctl.execution.Batch` tasks to an :class:`~fracctl.execution.Executor` (local
processes, or Dask with ``tcp://HOST:PORT``); each result depends only on its inputs, so the
executor cannot change the outcome.  :func:`aggregate` turns one candidate's plant outcomes
into one metrics dict: the objective through the risk measure (:data:`RISK_MEASURES`), every
other metric at its worst over the plants, so that an
:class:`~fracctl.tuning.objective.Objective` constrains every plant of the set.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..errors import ConfigError
from ..problem import _metrics as mk

__all__ = ["RISK_MEASURES", "PLANT_SETS", "risk", "aggregate", "PlantEvaluator",
           "check_risk", "check_plant_set"]

#: Risk measures of the objective over a candidate's plant set.
RISK_MEASURES: tuple[str, ...] = ("q95", "q90", "max", "mean")
#: Plant sets: ``adversarial`` = nominal + the gate's worst plants + sampled plants;
#: ``sampled`` = nominal + sampled plants (the gate still checks the whole box).
PLANT_SETS: tuple[str, ...] = ("adversarial", "sampled")
#: Metrics where larger is worse (the worst over the plants is the largest).
_WORST_MAX = (mk.TS_ERROR_MAX_SS_M, mk.TS_ERROR_RMS_SS_M, mk.JS_ERROR_MAX_SS_RAD,
              mk.JS_ERROR_RMS_SS_RAD, mk.U_PEAK_V, mk.U_PEAK_SS_V, mk.V_DEMAND_PEAK_V,
              mk.SATURATED_FRACTION, mk.SATURATED_FRACTION_SS, mk.CHATTER,
              # an FO plant's loop (fracctl.lti._loop)
              "iae", "ise", "itse", "overshoot", "settling_time", "ss_error", "u_peak", "ms")
#: Metrics where smaller is worse (the worst over the plants is the smallest).
_WORST_MIN = ("pm", "gm")


def check_risk(measure: object) -> str:
    """Validate a risk measure name."""
    if measure not in RISK_MEASURES:
        raise ConfigError(f"unknown risk measure {measure!r}; accepted: "
                          f"{', '.join(RISK_MEASURES)}")
    return str(measure)


def check_plant_set(kind: object) -> str:
    """Validate a plant-set name."""
    if kind not in PLANT_SETS:
        raise ConfigError(f"unknown plant set {kind!r}; accepted: {', '.join(PLANT_SETS)}")
    return str(kind)


def risk(values: Sequence[float], measure: str) -> float:
    """The risk measure of ``values``: ``q95``/``q90`` (linear-interpolated quantile),
    ``max`` or ``mean``; nan when a value is not finite."""
    x = np.asarray(values, dtype=float)
    if x.size == 0 or not np.all(np.isfinite(x)):
        return float("nan")
    if measure == "max":
        return float(x.max())
    if measure == "mean":
        return float(x.mean())
    return float(np.quantile(x, {"q95": 0.95, "q90": 0.90}[check_risk(measure)]))


def aggregate(outcomes: Sequence[Mapping[str, Any]], kinds: Sequence[str], metric: str,
              measure: str) -> dict[str, Any] | BaseException:
    """One candidate's metrics over its plant set (module docstring).

    ``outcomes`` are the executor's records (``status``, ``metrics``, ``error``) in plant
    order, ``kinds`` the plants' roles.  A failed plant makes the candidate fail (the
    exception is returned, as the batch evaluator of the search expects).
    """
    failed = [o for o in outcomes if o["status"] == "failed"]
    if failed:
        return RuntimeError(f"a plant simulation failed: {failed[0].get('error')}")
    ms = [o.get("metrics") or {} for o in outcomes]
    out: dict[str, Any] = {}
    for keys, pick in ((_WORST_MAX, max), (_WORST_MIN, min)):
        for key in keys:
            vals = [float(m[key]) for m in ms if key in m]
            if vals:
                out[key] = float(pick(vals))
    out[mk.DIVERGED] = any(o["status"] == "diverged" or bool(m.get(mk.DIVERGED)) for o, m in
                          zip(outcomes, ms, strict=True))
    j = [float(m.get(metric, float("nan"))) for m in ms]
    out[metric] = risk(j, measure) if not out[mk.DIVERGED] else float("nan")
    if metric != mk.ITAE and mk.ITAE in ms[0]:
        out[mk.ITAE] = risk([float(m.get(mk.ITAE, float("nan"))) for m in ms], measure)
    out["risk"] = {"measure": measure, "metric": metric, "nominal": j[0],
                   "worst": float(np.max(j)) if np.all(np.isfinite(j)) else float("nan")}
    out["plants"] = [{"kind": k, "status": o["status"], metric: m.get(metric),
                      mk.CHATTER: m.get(mk.CHATTER),
                      mk.SATURATED_FRACTION_SS: m.get(mk.SATURATED_FRACTION_SS),
                      mk.U_PEAK_SS_V: m.get(mk.U_PEAK_SS_V)}
                     for k, o, m in zip(kinds, outcomes, ms, strict=True)]
    return out


class PlantEvaluator:
    """The robust tuner's batch evaluator: candidates -> aggregated metrics (module docstring).

    Parameters
    ----------
    spec : EvaluatorSpec
        The plant's evaluator (``plant.evaluator()``); entries are candidate and plant values.
    reference : dict
        Values of every tunable parameter the candidates do not set.
    plants : callable
        ``plants(candidate) -> [(kind, plant sample)]``, the nominal first.
    executor : Executor
        Opened here with ``spec``; :meth:`close` closes it.
    metric, measure : str
        Objective metric and risk measure.
    """

    def __init__(self, spec: Any, reference: Mapping[str, float], plants: Any, executor: Any,
                 *, metric: str = mk.ITAE, measure: str = "q95") -> None:
        self.spec = spec
        self.reference = dict(reference)
        self.plants = plants
        self.metric = metric
        self.measure = check_risk(measure)
        self.executor = executor
        self.simulations = 0
        executor.connect()
        executor.open(spec)

    def __call__(self, cands: Sequence[Mapping[str, float]]) -> list[Any]:
        from ..execution import Batch
        from ..robustness.study import default_batch_size

        entries, owners, kinds = [], [], []
        for k, cand in enumerate(cands):
            for kind, plant in self.plants(cand):
                entries.append({**self.reference, **cand, **plant})
                owners.append(k)
                kinds.append(kind)
        prepare = getattr(self.spec, "prepare", None)  # compiles new binaries here, once
        errors = prepare(entries) if prepare is not None else [None] * len(entries)
        results: dict[int, dict] = {}
        todo = []
        for i, err in enumerate(errors):
            if err is None:
                todo.append(i)
            else:
                results[i] = {"status": "failed", "metrics": {}, "error": str(err)}
        size = default_batch_size(len(todo), self.executor.slots)
        batches = [Batch(b, tuple(todo[s:s + size]), tuple(entries[i] for i in todo[s:s + size]))
                   for b, s in enumerate(range(0, len(todo), size))]
        for recs in self.executor.run(batches):
            for r in recs:
                results[int(r["index"])] = r
        self.simulations += len(todo)
        out = []
        for k in range(len(cands)):
            idx = [i for i, o in enumerate(owners) if o == k]
            out.append(aggregate([results[i] for i in idx], [kinds[i] for i in idx],
                                 self.metric, self.measure))
        return out

    def close(self) -> None:
        """Close the executor (its worker processes or the Dask client)."""
        self.executor.close()


def plant_key(plant: Mapping[str, Any]) -> str:
    """Canonical text of a plant sample (for de-duplication)."""
    return json.dumps({k: np.asarray(v, dtype=float).round(12).tolist()
                       for k, v in sorted(plant.items())})
