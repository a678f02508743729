"""The search engine: seeded CMA-ES or multi-start polish, the stability test in front of
every simulation.

:func:`run_search` takes a :class:`Problem` (space, objective, delta, a margins function and a
batch evaluator, both injectable), evaluates the reference candidate and a seeded Sobol'
design, then follows its ``strategy``:

- ``"cmaes"``: CMA-ES generations from the best record (restarting until the budget is spent);
- ``"multistart"``: restarts from the stability region: the best feasible records of the
  design, each far enough from the others (:func:`~fracctl.tuning.polish.distinct_starts`),
  are polished one after the other by projected quasi-Newton steps
  (:func:`~fracctl.tuning.polish.polish`: the evaluator's gradient, else batched forward
  differences); a budget left when no distinct start remains goes to CMA-ES from the best.

Each candidate is answered by the history, else by the gates (rejected without simulation),
else by one batch call of the evaluator per generation or step. A seed fixes the whole run,
whatever the worker count (the steps depend on the results only).

Details: ``docs/methods-tuning.md``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from .._support import validate as v
from ..errors import ConfigError, FracctlError, SimulationDiverged
from ..execution.tasks import describe_error
from ..problem._objective import TIER_FAILED, Objective, rejected_cost
from ..problem._space import SearchSpace, candidate_key
from .history import EvalRecord, History

__all__ = [
    "Problem",
    "SearchOutcome",
    "run_search",
    "check_budget",
    "check_popsize",
    "check_sigma0",
    "check_initial",
    "check_strategy",
    "STRATEGIES",
    "num",
]

#: Search strategies of :func:`run_search` (module docstring).
STRATEGIES: tuple[str, ...] = ("cmaes", "multistart")
#: Multi-start: starts polished briefly (``SCOUT_STEPS`` accepted quasi-Newton steps each),
#: the steps of the final polish of the best, and the least distance between two starts (unit
#: cube, divided by sqrt(dim)).
STARTS = 5
SCOUT_STEPS = 6
POLISH_STEPS = 100
START_RADIUS = 0.08


def num(x: Any) -> float:
    """A record's number as a float (the JSON files spell non-finite values "nan", "inf")."""
    if isinstance(x, str):
        return {"nan": math.nan, "inf": math.inf, "-inf": -math.inf}.get(x, math.nan)
    if x is None:
        return math.nan
    return float(x)

#: margins(candidate) -> {test name: {"verdict": str, "margin": float, ...}}
MarginsFn = Callable[[Mapping[str, float]], Mapping[str, Mapping[str, Any]]]
#: evaluate(candidates) -> list of metrics dicts (or an exception instance per failed run)
BatchFn = Callable[[Sequence[Mapping[str, float]]], Sequence[Any]]


@dataclass(frozen=True)
class Problem:
    """Everything the engine needs; each callable can be replaced (tests, other plants).

    Parameters
    ----------
    space : SearchSpace
    objective : Objective
    delta : float
        Required stability margin (radians, the margin of
        :func:`fracctl.stability.check_stability`).
    margins : callable
        ``margins(candidate) -> {name: {"verdict": ..., "margin": ...}}``; pure and cheap.
    evaluate : callable
        ``evaluate(candidates) -> [metrics dict | Exception, ...]`` in the same order.
    reference : dict
        The reference candidate (values of every space parameter, the paper's gains).
    """

    space: SearchSpace
    objective: Objective
    delta: float
    margins: MarginsFn
    evaluate: BatchFn
    reference: Mapping[str, float]
    metric_keys: tuple[str, ...] | None = None


@dataclass
class SearchOutcome:
    """What :func:`run_search` found (mutable while the search runs)."""

    reference: EvalRecord | None = None
    best: EvalRecord | None = None
    n_evaluated: int = 0
    n_new: int = 0
    n_simulated: int = 0
    n_rejected: int = 0
    n_from_history: int = 0
    generations: int = 0
    restarts: int = 0
    status: str = "running"
    stop_reason: str = ""
    wall_s: float = 0.0
    records: list[EvalRecord] = field(default_factory=list)


def check_budget(budget: object) -> int:
    """Validate a budget: an integer >= 1 (the number of candidates to evaluate)."""
    v.integer("budget", budget)
    if int(budget) < 1:  # type: ignore[call-overload]
        raise ConfigError(f"budget must be >= 1 (the number of candidates to evaluate); "
                          f"got {int(budget)}")  # type: ignore[call-overload]
    return int(budget)  # type: ignore[call-overload]


def check_popsize(popsize: object, dim: int) -> int:
    """Validate a CMA-ES population (integer >= 2); None gives ``4 + floor(3 ln dim)``."""
    lam = 4 + int(3 * math.log(dim)) if popsize is None else popsize
    return v.integer("popsize", lam, 2)


def check_sigma0(sigma0: object) -> float:
    """Validate the initial CMA-ES step in the unit cube: a number in (0, 1]."""
    if isinstance(sigma0, bool) or not (isinstance(sigma0, int | float) and 0 < sigma0 <= 1):
        raise ConfigError(f"sigma0 must be in (0, 1]; got {sigma0!r}")
    return float(sigma0)


def check_strategy(strategy: object) -> str:
    """Validate a search strategy name (:data:`STRATEGIES`)."""
    if strategy not in STRATEGIES:
        raise ConfigError(f"unknown search strategy {strategy!r}; accepted: "
                          f"{', '.join(STRATEGIES)}")
    return str(strategy)


def check_initial(initial: object, popsize: int) -> int:
    """Size of the initial design: an integer >= 0; None gives ``2 * popsize``."""
    return v.integer("initial", 2 * popsize if initial is None else initial, 0)


def _best_start(outcome: SearchOutcome) -> EvalRecord | None:
    """The record CMA-ES (re)starts from: the best feasible one, else the least-cost one
    (the reference included)."""
    if outcome.best is not None:
        return outcome.best
    pool = list(outcome.records) + ([outcome.reference] if outcome.reference else [])
    return min(pool, key=lambda r: r.cost, default=None)


def _derived_seed(seed: int, restart: int) -> int:
    """A cma seed (uint32, never 0: cma reads 0 as 'seed from the clock')."""
    s = int(np.random.SeedSequence([seed, restart]).generate_state(1)[0])
    return s or 1


class _RandomState:
    """The global NumPy random state cma uses, kept private to one search."""

    def __init__(self, seed: int) -> None:
        rs = np.random.RandomState(seed)
        self._state = rs.get_state()

    @contextmanager
    def active(self):
        # cma draws from the legacy global state: swapping it is the point of this class
        outer = np.random.get_state()  # noqa: NPY002
        np.random.set_state(self._state)  # noqa: NPY002
        try:
            yield
        finally:
            self._state = np.random.get_state()  # noqa: NPY002
            np.random.set_state(outer)  # noqa: NPY002


class _Engine:
    """Answers candidates from the history, the stability test or the batch evaluator."""

    def __init__(self, problem: Problem, history: History, outcome: SearchOutcome,
                 on_record: Callable[[EvalRecord], None] | None) -> None:
        self.p = problem
        self.h = history
        self.out = outcome
        self.on_record = on_record
        self.scale = 1.0
        self.counted: set[str] = set()

    def _stability(self, cand: Mapping[str, float]) -> tuple[bool, dict, float]:
        """(passed, per-test report, shortfall) of one candidate.

        A test passes when its verdict is "stable" and each of its ``criteria`` (value,
        threshold) holds -- by default one criterion, its ``margin`` against its ``threshold``
        (``delta`` when the test gives none).  The shortfall, the sum over all criteria of
        ``max(0, (threshold - value) / threshold)``, is the smooth penalty of a rejection.
        """
        margins: dict[str, dict] = {}
        shortfall = 0.0
        ok = True
        for name, rep in self.p.margins(cand).items():
            verdict = str(rep.get("verdict"))
            criteria = rep.get("criteria") or [
                {"value": rep.get("margin", math.nan),
                 "threshold": rep.get("threshold", self.p.delta)}]
            passed = verdict == "stable"
            for c in criteria:
                value, threshold = num(c["value"]), num(c["threshold"])
                passed = passed and math.isfinite(value) and value >= threshold
                m = value if math.isfinite(value) else -math.inf
                if verdict != "stable":
                    m = min(m, 0.0)
                if threshold > 0:
                    shortfall += max(0.0, (threshold - m) / threshold)
                elif m < 0:
                    shortfall += 1.0
            margins[name] = {**dict(rep), "passed": passed}
            ok = ok and passed
        return ok, margins, shortfall

    def _metrics_subset(self, metrics: Mapping[str, Any]) -> dict:
        keys = self.p.metric_keys
        if keys is None:
            return dict(metrics)
        return {k: metrics[k] for k in keys if k in metrics}

    def evaluate(self, cands: Sequence[Mapping[str, float]], generation: int,
                 limit: int | None, role: str = "search") -> list[EvalRecord | None]:
        """Records for ``cands``; new candidates beyond ``limit`` get None (not evaluated).

        ``limit`` counts the candidates this call adds to the budget: the new ones and the
        records of a resumed history counted here for the first time."""
        out: list[EvalRecord | None] = [None] * len(cands)
        keys = [candidate_key(c) for c in cands]
        pending: list[tuple[dict, dict, str, float]] = []
        new_keys: set[str] = set()
        resumed = 0  # records of the history first counted in this call
        for i, (cand, key) in enumerate(zip(cands, keys, strict=True)):
            rec = self.h.get(key)
            if rec is not None:
                out[i] = rec
                if key not in self.counted:
                    self._count(rec, from_history=True)
                    resumed += role != "reference"
                continue
            if key in new_keys or (limit is not None and len(new_keys) + resumed >= limit):
                continue
            new_keys.add(key)
            ok, margins, shortfall = self._stability(cand)
            if ok or role == "reference":
                pending.append((dict(cand), margins, key, shortfall))
                continue
            self._store(EvalRecord(
                key=key, role=role, generation=generation, params=dict(cand),
                status="rejected", cost=rejected_cost(shortfall), objective=None,
                margins=margins, metrics=None, violations=None,
                reason=_rejection_reason(margins, self.p.delta),
            ))
        if pending:
            results = list(self.p.evaluate([c for c, _, _, _ in pending]))
            if len(results) != len(pending):
                raise FracctlError(
                    f"the evaluator returned {len(results)} results for {len(pending)} candidates"
                )
            for (cand, margins, key, shortfall), res in zip(pending, results, strict=True):
                rec = self._score(key, cand, margins, res, generation, role)
                if not all(m["passed"] for m in margins.values()):
                    rec = replace(rec, status="rejected", cost=rejected_cost(shortfall),
                                  reason=_rejection_reason(margins, self.p.delta))
                self._store(rec, simulated=True)
        for i, key in enumerate(keys):
            if out[i] is None:
                out[i] = self.h.get(key)
        return out

    def _score(self, key: str, cand: dict, margins: dict, res: Any, generation: int,
               role: str) -> EvalRecord:
        where: dict[str, Any] = {"key": key, "role": role, "generation": generation, "params": cand,
                 "margins": margins}
        if isinstance(res, BaseException):
            status = "diverged" if isinstance(res, SimulationDiverged) else "failed"
            return EvalRecord(**where, status=status, cost=TIER_FAILED, objective=None,
                              metrics=None, violations=None,
                              reason=str(res) if isinstance(res, FracctlError)
                              else describe_error(res))
        status, cost, viol = self.p.objective.score(res, self.scale)
        return EvalRecord(
            **where, status=status, cost=cost, objective=self.p.objective.value(res),
            metrics=self._metrics_subset(res), violations=viol,
            reason="violates " + ", ".join(k for k, v in viol.items() if v > 0)
            if status == "infeasible" else None)

    def _store(self, rec: EvalRecord, simulated: bool = False) -> EvalRecord:
        stored = self.h.add(rec)
        self.out.n_new += 1
        if simulated:
            self.out.n_simulated += 1
        self._count(stored, from_history=False)
        return stored

    def _count(self, rec: EvalRecord, from_history: bool) -> None:
        self.counted.add(rec.key)
        if rec.role == "reference":
            self.out.reference = rec
            # the reference competes for the best when it is feasible and inside the bounds
            if rec.status == "feasible" and self.p.space.contains(rec.params):
                self._consider(rec)
            return
        self.out.n_evaluated += 1
        if from_history:
            self.out.n_from_history += 1
        if rec.status == "rejected":
            self.out.n_rejected += 1
        self.out.records.append(rec)
        if rec.status == "feasible":
            self._consider(rec)
        if self.on_record is not None:
            self.on_record(rec)

    def _consider(self, rec: EvalRecord) -> None:
        b = self.out.best
        if b is None or rec.cost < b.cost:
            self.out.best = rec


def _rejection_reason(margins: Mapping[str, Mapping[str, Any]], delta: float) -> str:
    bad = []
    for name, m in margins.items():
        if m.get("passed"):
            continue
        crit = m.get("criteria") or [{"name": "margin", "value": m.get("margin", math.nan),
                                      "threshold": m.get("threshold", delta)}]
        short = [f"{c.get('name', 'margin')} {num(c['value']):.4g} < {num(c['threshold']):g}"
                 for c in crit if not num(c["value"]) >= num(c["threshold"])]
        bad.append(f"{name}: {m.get('verdict')}" + (f", {', '.join(short)}" if short else ""))
    return f"stability test failed ({'; '.join(bad)})"


def run_search(
    problem: Problem,
    *,
    budget: int,
    seed: int,
    history: History,
    popsize: int | None = None,
    sigma0: float = 0.25,
    on_record: Callable[[EvalRecord], None] | None = None,
    max_restarts: int = 20,
    outcome: SearchOutcome | None = None,
    initial: int | None = None,
    strategy: str = "cmaes",
) -> SearchOutcome:
    """Run the seeded search described in the module docstring.

    Parameters
    ----------
    problem : Problem
    budget : int
        Number of distinct candidates to evaluate (stability test, then simulation if it
        passes); the reference is extra.
    seed : int
        Seed of the search (>= 0).
    history : History
        Where records go; records already in it answer the search without evaluation.
    popsize : int, optional
        CMA-ES population (default ``4 + floor(3 ln n)``).
    sigma0 : float
        Initial step in the unit cube.
    on_record : callable, optional
        Called with every record counted towards the budget (progress bars).
    max_restarts : int
        Cap on CMA-ES restarts.
    outcome : SearchOutcome, optional
        Filled in place as the search goes (so that a caller still holds the partial result
        when the search is interrupted).
    initial : int, optional
        Size of the initial design (scrambled Sobol' points, seeded; default ``2 * popsize``)
        evaluated before CMA-ES, which starts from the best record found so far.
    strategy : {"cmaes", "multistart"}
        What follows the initial design (module docstring); default CMA-ES.

    Returns
    -------
    SearchOutcome
        ``best`` is the best *feasible* record (None when there is none); ``status`` is
        ``"completed"`` or ``"exhausted"`` (no new candidates could be proposed).
    """
    cma = _import_cma()
    budget = check_budget(budget)
    seed = v.seed(seed)
    space: SearchSpace = problem.space
    outcome = SearchOutcome() if outcome is None else outcome
    engine = _Engine(problem, history, outcome, on_record)
    lam = check_popsize(popsize, space.dim)
    sigma0 = check_sigma0(sigma0)
    n_init = check_initial(initial, lam)
    strategy = check_strategy(strategy)

    ref = _evaluate_reference(engine, problem)
    started = time.perf_counter()
    # initial design: a scrambled Sobol' set (seeded) around which nothing is assumed; CMA-ES
    # then starts from the best record so far (the reference included), not blindly from the
    # reference, which may well be infeasible (the paper's gains fail delta on the true loop)
    generation = _initial_design(engine, seed, min(n_init, budget), budget)
    if strategy == "multistart":
        generation = _multistart(engine, budget, generation)
    start_rec = _best_start(outcome)
    x0 = space.encode(ref if start_rec is None else start_rec.params)
    # keep x0 off the faces of the cube so that the first population is not half clipped
    x0 = np.clip(x0, 0.05, 0.95)

    restart = outcome.restarts  # the polishes of a multi-start count as restarts
    stale_total = 0
    while outcome.n_evaluated < budget:
        es, rng = _new_strategy(cma, x0, sigma0, lam, seed, restart, space.dim)
        generation, stale_total = _generations(engine, es, rng, budget, generation, stale_total)
        if outcome.n_evaluated >= budget:
            break
        if stale_total >= 30 or restart >= max_restarts:
            outcome.status = "exhausted"
            outcome.stop_reason = (
                f"the search proposed no new candidate after {restart} restarts; "
                f"{outcome.n_evaluated} of {budget} evaluated"
            )
            break
        restart += 1
        outcome.restarts = restart
        base = _best_start(outcome)
        if base is not None:
            x0 = np.clip(space.encode(base.params), 0.05, 0.95)
    if outcome.status == "running":
        outcome.status = "completed"
    outcome.stop_reason = outcome.stop_reason or f"budget of {budget} candidates evaluated"
    outcome.wall_s = time.perf_counter() - started
    return outcome


def _import_cma() -> Any:
    """The cma module (CMA-ES), or a ConfigError saying how to install it."""
    try:
        import cma
    except ImportError:  # pragma: no cover - cma is a dependency of the "tune" extra
        raise ConfigError(
            "tuning needs the cma package (CMA-ES): pip install cma (a dependency of fracctl)"
        ) from None
    return cma


def _evaluate_reference(engine: _Engine, problem: Problem) -> dict[str, float]:
    """Evaluate the reference candidate; its objective becomes the cost scale when positive."""
    ref = {name: float(problem.reference[name]) for name in problem.space.names}
    ref_rec = engine.evaluate([ref], generation=-1, limit=None, role="reference")[0]
    engine.out.reference = ref_rec
    j_ref = num(ref_rec.objective) if ref_rec else math.nan
    if math.isfinite(j_ref) and j_ref > 0:
        engine.scale = j_ref
    return ref


def _initial_design(engine: _Engine, seed: int, n_init: int, budget: int) -> int:
    """Evaluate ``n_init`` scrambled Sobol' points (seeded); return the next generation."""
    if not n_init:
        return 0
    from scipy.stats import qmc

    space = engine.p.space
    sobol = qmc.Sobol(d=space.dim, scramble=True, seed=_derived_seed(seed, 10_000))
    pts = sobol.random_base2(max(0, math.ceil(math.log2(n_init))))[:n_init]
    engine.evaluate([space.decode(u) for u in pts], 0,
                    limit=budget - engine.out.n_evaluated, role="search")
    engine.out.generations = 1
    return 1


def _multistart(engine: _Engine, budget: int, generation: int) -> int:
    """Polish distinct feasible records one after the other (module docstring) until the
    budget is spent or no distinct start remains; return the next generation."""
    from .polish import distinct_starts, polish

    space, outcome = engine.p.space, engine.out
    counter = [generation]

    def evaluate(points: Sequence[np.ndarray]) -> list[EvalRecord | None]:
        recs = engine.evaluate([space.decode(u) for u in points], counter[0],
                               limit=budget - outcome.n_evaluated)
        counter[0] += 1
        outcome.generations = counter[0]
        return recs

    avoid: list[np.ndarray] = []
    metric = engine.p.objective.metric
    while outcome.n_evaluated < budget:
        # a short polish of each distinct start, so that several parts of the stability
        # region are seen; then each one's result, the best first, is polished until it
        # stops improving
        scouts = []
        for start in distinct_starts(outcome.records, space.encode, avoid, START_RADIUS,
                                     STARTS):
            if outcome.n_evaluated >= budget:
                break
            res = polish(start, evaluate, space.encode, space, metric, SCOUT_STEPS)
            avoid += [space.encode(start.params), res.end]
            outcome.restarts += 1
            scouts.append(res)
        if not scouts:
            break
        for res in sorted(scouts, key=lambda r: r.best.cost):
            while outcome.n_evaluated < budget and res.reason == "steps":
                res = polish(res.best, evaluate, space.encode, space, metric, POLISH_STEPS)
                avoid.append(res.end)
    return counter[0]


def _new_strategy(cma: Any, x0: np.ndarray, sigma0: float, lam: int, seed: int, restart: int,
                  n: int) -> tuple[Any, _RandomState]:
    """A seeded CMA-ES instance of one (re)start and the private random state it draws from."""
    derived = _derived_seed(seed, restart)
    rng = _RandomState(derived)
    opts = {
        "seed": derived,
        "popsize": int(lam),
        "bounds": [0.0, 1.0],
        "verbose": -9,
        "verb_log": 0,
        "verb_disp": 0,
        "tolx": 1e-4,
        "tolfun": 1e-12,
        "tolflatfitness": 3,
    }
    # cma needs n >= 2: a 1-D space gets a dummy coordinate that nothing reads
    start = x0.tolist() if n > 1 else [float(x0[0]), 0.5]
    with rng.active():
        es = cma.CMAEvolutionStrategy(start, sigma0, opts)
    return es, rng


def _generations(engine: _Engine, es: Any, rng: _RandomState, budget: int, generation: int,
                 stale_total: int) -> tuple[int, int]:
    """Ask/evaluate/tell generations of one CMA-ES start until it stops, goes stale (three
    generations without a new candidate) or the budget is spent; (generation, stale_total)."""
    outcome, space = engine.out, engine.p.space
    stale = 0
    while outcome.n_evaluated < budget:
        with rng.active():
            X = es.ask()
        cands = [space.decode(np.asarray(x)[: space.dim]) for x in X]
        before = outcome.n_evaluated
        recs = engine.evaluate(cands, generation, limit=budget - outcome.n_evaluated)
        generation += 1
        outcome.generations = generation
        if any(r is None for r in recs):
            break  # budget reached inside this generation
        costs = [float(r.cost) for r in recs if r is not None]  # none is None here
        with rng.active():
            es.tell(X, costs)
            stop = es.stop()
        stale = stale + 1 if outcome.n_evaluated == before else 0
        stale_total = stale_total + 1 if outcome.n_evaluated == before else 0
        if stop or stale >= 3:
            break
    return generation, stale_total
