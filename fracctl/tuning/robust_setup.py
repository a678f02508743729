"""The robust tuning problem: the plant's robust gate, the plant set and honest output.

:func:`robust_problem` assembles, for :func:`fracctl.tune` without ``nominal``, the margins
function (the plant's robust gate, e.g. :class:`~fracctl.plants.fjedr_plantset.LinearGate`:
the design check on the nominal plant and the worst plants of the uncertainty box, no
simulation) and the batch evaluator (:class:`~fracctl.tuning.plant_eval.PlantEvaluator`:
nominal + worst + sampled plants on an executor of ``fracctl robust``).
:func:`bound_warnings` and :func:`binding_constraint` describe the result honestly.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, cast

from ..errors import ConfigError
from ..problem._plant import Plant
from ..problem._space import SearchSpace, candidate_key
from ..problem._uncertainty import Uncertainty
from .plant_eval import PlantEvaluator, check_plant_set, check_risk

__all__ = ["RobustProblem", "robust_problem", "bound_warnings", "binding_constraint",
           "make_tuning_executor", "constraint_rows", "DEFAULT_PLANT_SAMPLES", "DEFAULT_WORST",
           "BOUND_FRACTION"]

#: Sampled plants simulated per candidate (besides the nominal and the worst plants).
DEFAULT_PLANT_SAMPLES = 4
#: Worst plants of the gate simulated per candidate.
DEFAULT_WORST = 2
#: A tuned value within this fraction of its (log) range of a bound is reported.
BOUND_FRACTION = 0.02


@dataclass
class RobustProblem:
    """What :func:`robust_problem` returns: ``margins(candidate)``, ``evaluate(candidates)``
    (None when an injected evaluator replaces it), the gate and the sampled plants."""

    margins: Any
    evaluate: PlantEvaluator | None
    gate: Any
    samples: list[dict]
    settings: dict
    runnable: Any = None

    def close(self) -> None:
        """Close the executor."""
        if self.evaluate is not None:
            self.evaluate.close()


def make_tuning_executor(scheduler: Any, workers: int | None) -> Any:
    """The executor of candidate x plant runs: ``None``/``"local"`` forked local processes
    (as the nominal tuner's), otherwise :func:`fracctl.execution.make_executor`
    (``"serial"``, ``"dask"``, ``"tcp://HOST:PORT"`` or an Executor)."""
    from ..execution import LocalExecutor, make_executor

    if scheduler is None or scheduler == "local":
        return LocalExecutor(workers, start_method="fork")
    return make_executor(scheduler, workers=workers)


def robust_problem(plant: Plant, reference: Mapping[str, float], *, seed: int, metric: str,
                   risk: str = "q95", plant_set: str = "adversarial",
                   plant_samples: int = DEFAULT_PLANT_SAMPLES, worst: int = DEFAULT_WORST,
                   executor: Any = None, workers: int | None = None,
                   simulate: bool = True,
                   limits: Mapping[str, float] | None = None) -> RobustProblem:
    """The gate and the evaluator of a robust run (module docstring).

    ``plant.robust().robust_gate(reference)`` gives the gate; ``seed`` seeds the sampled plants
    (a plant the scenario cannot run, e.g. outside the workspace, is left out of the set:
    :class:`_Runnable`)
    (sample ``i`` of :func:`fracctl.robustness.sample_parameters` with this seed, from the
    plant's uncertainty); ``executor`` as in :func:`make_tuning_executor`; ``simulate=False``
    builds the gate alone (an injected evaluator does the simulations); ``limits`` are the
    gate constraints' lower limits (``plant.gate_constraints()`` names them).
    """
    from .._support.validate import integer
    from ..robustness.sampling import sample_parameters

    check_risk(risk)
    check_plant_set(plant_set)
    plant_samples = integer("plant_samples", plant_samples, 0)
    worst = integer("worst_plants", worst, 0)
    design = plant.robust()
    if design is None:
        raise ConfigError(f"plant {plant.name!r} has no robust gate (an uncertainty model); "
                          "tune it with nominal=True")
    gate = design.robust_gate(reference, limits) if limits else design.robust_gate(reference)
    nominal_values = plant.nominal()
    # a plant with a robust design has an uncertainty model (Plant.robust)
    samples = [sample_parameters(cast(Uncertainty, plant.uncertainty), nominal_values, seed, i)
               for i in range(plant_samples)]
    nominal = gate.nominal_plant()
    n_worst = worst if plant_set == "adversarial" else 0

    def margins(cand: Mapping[str, float]) -> dict:
        return gate(candidate_key(cand), cand)

    runnable = _Runnable(getattr(plant, "runnable", None) if simulate else None, reference)
    samples = [p for p in samples if runnable(p)]

    def plants(cand: Mapping[str, float]) -> list[tuple[str, dict]]:
        key = candidate_key(cand)
        if key not in gate.worst:
            gate(key, cand)
        out = [("nominal", nominal)]
        out += [("worst", p) for p in [w for w in gate.worst[key] if runnable(w)][:n_worst]]
        out += [("sampled", p) for p in samples]
        return out

    evaluator = None
    if simulate:
        ex = make_tuning_executor(executor, workers)
        evaluator = PlantEvaluator(plant.evaluator(), reference, plants, ex, metric=metric,
                                   measure=risk)
    settings = {"risk": risk, "plant_set": plant_set, "plant_samples": plant_samples,
                "worst_plants": n_worst, "plant_seed": seed, **gate.settings()}
    if runnable.infeasible:  # sampled plants the scenario cannot run: left out
        settings["infeasible_samples"] = plant_samples - len(samples)
    return RobustProblem(margins, evaluator, gate, samples, settings, runnable)


class _Runnable:
    """Whether the scenario can run a plant at all (``plant.runnable``: e.g. a path that
    leaves the workspace of shortened links is not a plant of the problem). Such plants are
    infeasible and left out of the plant set, as ``fracctl robust`` counts and excludes them;
    ``infeasible`` counts the distinct ones met. Without ``check`` every plant is runnable."""

    def __init__(self, check: Any, reference: Mapping[str, float]) -> None:
        from .plant_eval import plant_key

        self.check, self.reference, self.key = check, dict(reference), plant_key
        self.known: dict[str, bool] = {}

    @property
    def infeasible(self) -> int:
        """Distinct infeasible plants met so far."""
        return sum(not ok for ok in self.known.values())

    def __call__(self, p: Mapping[str, Any]) -> bool:
        if self.check is None:
            return True
        k = self.key(p)
        if k not in self.known:
            self.known[k] = bool(self.check({**self.reference, **p}))
        return self.known[k]


def bound_warnings(space: SearchSpace, params: Mapping[str, float],
                   fraction: float = BOUND_FRACTION) -> list[str]:
    """Warnings for tuned values within ``fraction`` of their (log) range of a bound."""
    out = []
    for p in space.parameters:
        if p.name not in params:
            continue
        u = p.encode(params[p.name])
        scale = "log" if p.scale == "log" else "linear"
        if u <= fraction:
            out.append(f"{p.name} = {params[p.name]:.4g} is within {fraction:.0%} of its "
                       f"{scale} range of the lower bound {p.lo:g}")
        elif u >= 1 - fraction:
            out.append(f"{p.name} = {params[p.name]:.4g} is within {fraction:.0%} of its "
                       f"{scale} range of the upper bound {p.hi:g}")
    return out


def _bound_slack(space: SearchSpace | None, params: Mapping[str, Any]) -> dict | None:
    """The parameter closest to a bound of ``space`` (distance as a fraction of its (log)
    range: the relative slack of the bound), as a binding-constraint entry; None when none is
    within :data:`BOUND_FRACTION` of one."""
    best: dict[str, Any] | None = None
    for p in getattr(space, "parameters", ()):
        if p.name not in params:
            continue
        u = float(p.encode(params[p.name]))
        side, slack = ("lower", u) if u <= 0.5 else ("upper", 1.0 - u)
        if slack > BOUND_FRACTION:
            continue  # not at the bound: it does not bind
        if best is None or slack < best["slack"]:
            op, lim = (">=", p.lo) if side == "lower" else ("<=", p.hi)
            best = {"kind": "bound", "name": f"{p.name} {op} {lim:g} ({side} bound of the "
                    "search space)", "value": float(params[p.name]), "limit": float(lim),
                    "slack": slack}
    return best


def binding_constraint(record: Mapping[str, Any], objective: Any,
                       warnings: Sequence[str] = (), space: SearchSpace | None = None) -> dict:
    """The constraint of the result with the least relative slack: a stability criterion
    (on the nominal plant or the plant set), a simulated constraint (at its worst plant) or,
    with ``space``, a parameter bound (slack: distance to it as a fraction of the (log)
    range); ``bounds`` lists the bound warnings."""
    best: dict[str, Any] | None = _bound_slack(space, record.get("params") or {})
    for test, rep in (record.get("margins") or {}).items():
        for c in rep.get("criteria") or []:
            thr, val = float(c["threshold"]), float(c["value"])
            slack = (val - thr) / abs(thr) if thr else val
            if best is None or slack < best["slack"]:
                best = {"kind": "stability", "name": f"{test}: {c.get('name', 'margin')}",
                        "value": val, "limit": thr, "slack": slack}
    metrics = record.get("metrics") or {}
    for con in objective.constraints:
        if isinstance(con.limit, bool) or con.metric not in metrics or con.limit == 0:
            continue  # "no saturation" or "not diverged" holds or not: no slack to compare
        lim, val = float(con.limit), float(metrics[con.metric])
        if not math.isfinite(val):
            continue
        slack = ((lim - val) if con.op == "<=" else (val - lim)) / abs(lim)
        if best is None or slack < best["slack"]:
            best = {"kind": "simulation", "name": str(con), "value": val, "limit": lim,
                    "slack": slack}
    if best is None:
        return {}
    best["bounds"] = list(warnings)
    return best


def _gate_value(record: Mapping[str, Any] | None, name: str) -> float | None:
    """The least value of gate criterion ``name`` over a record's tests (nominal plant and
    plant set), None when the record has none."""
    vals = [float(c["value"]) for rep in ((record or {}).get("margins") or {}).values()
            for c in rep.get("criteria") or [] if c.get("name") == name]
    return min(vals) if vals else None


def constraint_rows(objective: Any, tuned: Mapping[str, Any],
                    reference: Mapping[str, Any] | None, gate_names: Sequence[str] = (),
                    protects: Mapping[str, str] | None = None) -> list[dict]:
    """Every constraint of ``objective`` (the full one, gate constraints included) with its
    value for the tuned and the starting record: ``name`` (``str(constraint)``), ``kind``
    (``"design check"``: decided by the gate on the nominal and the worst plants, before
    any simulation; ``"simulation"``: worst over the plant set), ``tuned``, ``start``,
    ``protects`` (what the default is for, when known)."""
    rows = []
    for c in objective.constraints:
        gate = c.metric in gate_names

        def value(rec: Mapping[str, Any] | None, metric: str = c.metric, gate: bool = gate):
            if gate:
                return _gate_value(rec, metric)
            return ((rec or {}).get("metrics") or {}).get(metric)

        rows.append({"name": str(c), "metric": c.metric, "op": c.op, "limit": c.limit,
                     "kind": "design check" if gate else "simulation",
                     "tuned": value(tuned), "start": value(reference),
                     "protects": (protects or {}).get(c.metric)})
    return rows
