"""``tune(scenario, ...)``: the search, the final evidence and the files of a tuning run.

Files written to ``out`` (every one atomically, :mod:`fracctl.io`): ``history.jsonl``,
``tuning.json``, ``tuned.toml``, figures and ``summary.md``.

Details: ``docs/methods-tuning.md``.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

from .._support import validate as v
from .._support.io import to_jsonable, write_json, write_text
from .._support.limits import check_budget as budget_limit
from .._support.progress import ProgressReporter
from .._support.validate import positive
from ..errors import ConfigError, TuningError
from ..execution import Executor
from ..problem._objective import Objective, as_objective
from ..problem._plant import Plant, RobustPlant
from ..problem._registry import as_plant
from ..problem._space import as_space
from .certify import DEFAULT_RADIUS_SAMPLES
from .evaluate import BatchEvaluator
from .history import HISTORY_NAME, EvalRecord, History
from .plant_eval import check_plant_set, check_risk
from .result import TuningResult
from .resume import restore_settings, resume_header, resumed_plant
from .robust_setup import DEFAULT_PLANT_SAMPLES, DEFAULT_WORST, robust_problem
from .search import (
    Problem,
    SearchOutcome,
    check_budget,
    check_initial,
    check_popsize,
    check_sigma0,
    num,
    run_search,
)
from .settings import Certification, Gates, RobustSet, Search, check_group, flat_settings

__all__ = [
    "tune",
    "DEFAULT_BUDGET",
    "DEFAULT_ROBUST_BUDGET",
    "DEFAULT_ROBUST_INITIAL",
    "DEFAULT_DELTA",
    "DEFAULT_DELTA_S",
    "DEFAULT_DELTA_FULL",
    "DEFAULT_SCENARIO",
]

#: Default number of candidates of the nominal design (stability-checked; about 40 % pass
#: and are simulated once each).
DEFAULT_BUDGET = 480
#: Default number of candidates of the robust design (each one that passes the robust gate is
#: simulated on its plant set: seven plants by default; about 60 % are rejected by the gate
#: and cost no simulation).  Measured on paper-sim2: the best q95 over the plant set was still
#: improving at 400 (seed 0: 0.0069 at candidate 360; seed 1: 0.0108 at 400, 0.0065 at 600).
DEFAULT_ROBUST_BUDGET = 600
#: Default size of the robust design's Sobol' initial design: the admissible region of the
#: worst plants is small, and CMA-ES started from a poor admissible point stalls there.
DEFAULT_ROBUST_INITIAL = 64
#: Default stability margin delta [rad] of the paper's and the true-loop tests
#: (|arg w| >= pi/(2m) + delta).
DEFAULT_DELTA = 0.05
#: Default s-plane angle margin [rad] of the full-loop (and inner-loop) test.
DEFAULT_DELTA_FULL = 0.03
#: Default floor [rad] of the s-plane margin of the paper's and the true-loop tests.
DEFAULT_DELTA_S = 0.2
#: Scenario tuned when none is given.
DEFAULT_SCENARIO = "paper-sim2"


def _description(plant: Plant) -> Any:
    """What a TuningResult calls its scenario: the Scenario of the paper's robot, else the plant."""
    return plant.description()


def tune(
    plant: Any = None,
    space: Any = None,
    objective: Any = None,
    *,
    search: Search | None = None,
    gates: Gates | None = None,
    robust: RobustSet | None = None,
    certification: Certification | None = None,
    executor: str | Executor | None = None,
    out: str | os.PathLike | None = None,
    resume: str | os.PathLike | None = None,
) -> TuningResult:
    """Tune the controller of a plant under its stability gates.

    Every candidate first passes the plant's gates (``plant.gates()``); for the paper's robot
    (:class:`~fracctl.fjedr.StabilityTests`) the commensurate-order test
    ``|arg w| > pi/(2m) + delta`` on the paper's polynomial (eq (33)) and on the true
    per-joint closed-loop polynomial (``docs/paper-notes.md §4``), and the whole linearised
    joint loop with the inner SMC loop (s-plane margin >= ``delta_full``; §5). A candidate
    that fails is rejected without simulation. The others are evaluated and scored by
    ``objective`` (default ``plant.default_objective()``: for the robot, ITAE of the tracking
    error of the controlled space subject to ``u_peak_ss_V <= v_max``, no saturation in
    steady state, no chatter, no divergence). The search is a seeded CMA-ES
    (:mod:`fracctl.tuning.search`; a plant may ask for its own strategy). With a robust design
    (the default for a plant that has one, :meth:`Plant.robust <fracctl.problem.Plant.robust>`)
    every candidate must pass the plant's robust gate and is evaluated on its plant set
    (:class:`RobustSet`); the tuned and the starting design are certified on fresh plants at
    the end (:class:`Certification`).

    Parameters
    ----------
    plant : Plant, Scenario, str or path, optional
        A :class:`~fracctl.problem.Plant`, or whatever a registered plant kind loads
        (:func:`fracctl.problem.as_plant`): a scenario, a built-in name (default
        ``"paper-sim2"``; with ``resume``: the history's plant), a TOML path, a transfer
        function (``"1/(0.8s^2.2+0.5s^0.9+1)"``, tuned as an FO-PID; another form:
        ``fracctl.lti.LTIPlant(G, "pid")``). Its own parameters (the paper's gains, for the
        built-ins) are the reference and the starting point.
    space : None, str, sequence or mapping, or SearchSpace
        Parameters and bounds (:func:`fracctl.problem.as_space`); default the plant's (the
        robot's outer gains ``kd, kp, ki, gamma``; ``"all"`` adds ``c1, rho, epsilon``).
    objective : None, str or Objective
        What to minimise and the constraints (:func:`fracctl.problem.as_objective`).
    search : Search, optional
        Budget, seed, population, initial design, workers, progress, figures
        (:class:`fracctl.tuning.Search`).
    gates : Gates, optional
        The gates' margins (:class:`fracctl.tuning.Gates`).
    robust : RobustSet, optional
        Nominal or robust design and the plant set (:class:`fracctl.tuning.RobustSet`).
    certification : Certification, optional
        The final Monte-Carlo and the robustness radius (:class:`fracctl.tuning.Certification`).
    executor : str or Executor, optional
        Where candidate x plant evaluations and the certification run: ``"local"``
        (default, processes), ``"serial"``, ``"dask"`` or ``"tcp://HOST:PORT"`` (a Dask
        scheduler), or an :class:`~fracctl.execution.Executor`, as in :func:`fracctl.robust`.
    out : path, optional
        Output directory (see the module docstring); ``None`` writes nothing.
    resume : path, optional
        Continue the run in this directory: its history answers without re-simulating, and
        every setting left unset here (``None``) is the history header's
        (:func:`fracctl.tuning.resume.restore_settings`), as ``fracctl tune --resume DIR``.

    Returns
    -------
    TuningResult

    Raises
    ------
    ConfigError
        Bad bounds, unknown parameters, a budget below 1, a history that does not match.
    TuningError
        No candidate met every constraint (the message says why); exit code 1.
    """
    t_start = time.perf_counter()
    search = check_group("search", search, Search)
    g = check_group("gates", gates, Gates)
    rs = check_group("robust", robust, RobustSet)
    cert = check_group("certification", certification, Certification)
    o = _options(resume, plant, {**flat_settings(search, g, rs), "space": space,
                                 "objective": objective})
    workers, progress = search.workers, search.progress
    plant, delta = _plant_of(o["plant"], o["delta"])
    radius_samples = cert.radius_samples
    if radius_samples is None:  # the radius widens the robot's [uncertainty] table
        radius_samples = DEFAULT_RADIUS_SAMPLES if plant.gate_constraints() else 0
    cert_opts = _certify_options(cert.samples, cert.seed, o["seed"], executor, workers,
                                 progress, radius_samples)
    design = _robust_design(plant, o["nominal"])
    robust_run = design is not None
    default_budget = plant.default_budget  # None: the tuner's
    budget = check_budget(((DEFAULT_ROBUST_BUDGET if robust_run else DEFAULT_BUDGET)
                           if default_budget is None else default_budget)
                          if search.budget is None else search.budget)
    budget_limit(budget)
    sp = _space_of(plant, o["space"], design)
    obj: Objective = as_objective(o["objective"], None, base=plant.default_objective())
    plant.check_objective(obj)  # a plant with a closed set of metrics
    obj_full, obj, gate_limits = _gate_constraints(plant, obj, robust_run)
    reference = plant.parameters()
    plant.check_horizon()  # e.g. the starting design's operator memory, up front
    directory = _run_directory(out, resume)
    lam = check_popsize(o["popsize"], sp.dim)
    sigma0 = check_sigma0(o["sigma0"])
    strategy = plant.search_strategy  # "cmaes"; an FO plant: multi-start polish
    n_init = check_initial(DEFAULT_ROBUST_INITIAL if o["initial"] is None and robust_run
                           else plant.search_initial if o["initial"] is None
                           else o["initial"], lam)
    tests = plant.gates(margin=o["margin"], delta=delta, delta_s=o["delta_s"],
                        full=bool(g.full_loop), delta_full=o["delta_full"], searched=sp.names)
    margins, evaluator = search.margins, search.evaluator
    rp = None
    if design is not None:
        rp = _robust(plant, design, sp, reference, obj.metric, o, executor, workers,
                     simulate=evaluator is None, limits=gate_limits)
        margins = rp.margins if margins is None else margins
        evaluator = rp.evaluate if evaluator is None else evaluator
    sim = None if evaluator is not None else BatchEvaluator(plant, workers=workers)
    outcome = SearchOutcome()
    try:  # the worker processes are closed however this ends (a history that cannot be written)
        settings = {
            "budget": budget, "seed": o["seed"], "delta": delta, "margin": o["margin"],
            "delta_s": o["delta_s"], "delta_full": o["delta_full"] if g.full_loop else None,
            "space": sp.to_dict(), "objective": obj_full.to_dict(), "popsize": lam,
            "sigma0": sigma0, "initial": n_init,
            **({"strategy": strategy} if strategy != "cmaes" else {}),
            **_mode_settings(rp, robust_run, cert.samples, executor),
        }
        history = _open_history(directory, plant, settings, resume, budget)
        problem = Problem(
            space=sp, objective=obj, delta=delta,
            margins=margins if margins is not None else _candidate_fn(tests, reference),
            evaluate=evaluator if evaluator is not None else _batch_fn(
                cast(BatchEvaluator, sim), reference),  # built exactly when evaluator is None
            reference={n: reference[n] for n in sp.names},
            metric_keys=_record_keys(plant, robust_run),
        )
        run = _Run(plant, problem, settings, directory, t_start)
        _search(run, budget, o["seed"], history, lam, sigma0, n_init, outcome, progress,
                strategy)
    finally:
        for pool in (sim, rp):
            if pool is not None:
                pool.close()
    return _conclude(run, reference, obj, delta, outcome, budget, search.figures, cert_opts,
                     getattr(getattr(rp, "evaluate", None), "simulations", None))


#: Defaults of the settings a caller may leave unset (``None``; a resumed run takes the
#: history's instead).
_DEFAULTS = {"seed": 0, "delta": DEFAULT_DELTA, "delta_s": DEFAULT_DELTA_S,
             "delta_full": DEFAULT_DELTA_FULL, "margin": "w", "sigma0": 0.25, "risk": "q95",
             "plant_set": "adversarial"}


def _options(resume: Any, plant: Any, given: dict[str, Any]) -> dict[str, Any]:
    """The run's settings: those given, else the history header's (``resume``), else the
    defaults; checked (seed, deltas, risk, plant set). Adds ``plant`` (the history's on a
    resume without one, else the default scenario)."""
    if resume is not None:
        header = resume_header(resume)
        given = restore_settings(header, given, resume)
        if plant is None:
            plant = resumed_plant(header, resume)
    o = {k: (_DEFAULTS.get(k) if val is None else val) for k, val in given.items()}
    o["plant"] = DEFAULT_SCENARIO if plant is None else plant
    check_risk(o["risk"])
    check_plant_set(o["plant_set"])
    o["seed"] = v.seed(o["seed"])
    o["delta"] = _check_delta("delta", o["delta"])
    o["delta_full"] = _check_delta("delta_full", o["delta_full"])
    return o


@dataclass(frozen=True)
class _Run:
    """What the search, its partial files and the final step of one run share."""

    plant: Any
    problem: Problem
    settings: dict
    directory: Path | None
    t_start: float


def _candidate_fn(tests: Callable, reference: dict) -> Callable:
    """The gates of a candidate: the plant's tests on the reference completed by it."""
    def margins_of(cand: Mapping[str, float]) -> Mapping[str, Any]:
        return tests({**reference, **cand})

    return margins_of


def _batch_fn(sim: BatchEvaluator, reference: dict) -> Callable:
    """The batch evaluation of candidates on the nominal plant (the nominal design)."""
    def batch(cands):
        return sim([{**reference, **c} for c in cands])

    return batch


def _open_history(directory: Path | None, plant: Any, settings: dict, resume: Any,
                  budget: int) -> History:
    """The run's history: a new file with the header, or the resumed one checked against it."""
    header = {"scenario": plant.to_dict(), **{k: val for k, val in settings.items()
                                                if k not in _RUN_ONLY}}
    history = History(None if directory is None else directory / HISTORY_NAME, header,
                      resume=resume is not None)
    _check_no_shrink(directory if resume is not None else None, budget)
    return history


def _conclude(run: _Run, reference: dict, obj: Objective, delta: float,
              outcome: SearchOutcome, budget: int, figures: bool, cert_opts: dict | None,
              plant_sims: int | None) -> TuningResult:
    """The result of a finished search (TuningError when nothing was feasible)."""
    t_search = time.perf_counter() - run.t_start
    if outcome.best is None:
        remedy = run.plant.remedy
        if outcome.records and outcome.n_rejected == len(outcome.records):
            found = run.plant.nearest_stable(run.problem.space)  # an FO plant: where one is
            remedy = f"{remedy}; {found}" if found else remedy
        reason = _infeasible_reason(outcome, delta, budget, remedy)
        _write_partial(run, "infeasible", outcome, reason)
        raise TuningError(reason)
    try:
        return _finish(run, reference, obj, delta, outcome, figures, t_search,
                       certification=cert_opts, plant_sims=plant_sims)
    except KeyboardInterrupt:
        _write_partial(run, "interrupted", outcome,
                       "interrupted (Ctrl-C) during the final simulations; the search is "
                       "complete in the history: resume with --resume DIR")
        raise


def _plant_of(target: Any, delta: float) -> tuple[Plant, float]:
    """The plant tuned (:func:`fracctl.problem.as_plant`) and the threshold its messages and
    table quote."""
    tuned = as_plant(target)
    return tuned, tuned.gate_threshold(delta)


def _space_of(plant: Plant, space: Any, design: RobustPlant | None) -> Any:
    """The search space (the plant's robust space by default in robust mode), its bounds
    checked against the plant's own rules (e.g. gamma in (0, 1))."""
    defaults = dict(plant.search_parameters())
    if design is not None:  # the robust space's scales (gamma continuous) for names given too
        defaults.update({p.name: p for p in design.robust_space().parameters})
        space = design.robust_space() if space is None else space
    sp = as_space(space, tuple(plant.parameters()), defaults=defaults,
                  presets=plant.space_presets())
    for p in sp.parameters:
        plant.with_parameters({p.name: p.lo})
        plant.with_parameters({p.name: p.hi})
    return sp


#: Settings of one run that a resumed run may change (not in the history's header).
_RUN_ONLY = ("budget", "mode", "certify", "scheduler")


def _mode_settings(rp: Any, robust: bool, certify: int, executor: Any) -> dict:
    """The settings of the design mode (``tuning.json`` and the history's header; the
    executor's address under its 0.1 key ``scheduler``)."""
    return {"robust": None if rp is None else rp.settings,
            "mode": "robust" if robust else "nominal", "certify": certify,
            "scheduler": executor if isinstance(executor, str) else None}


def _gate_constraints(plant: Plant, obj: Objective, robust: bool
                      ) -> tuple[Objective, Objective, dict[str, float] | None]:
    """(objective with every constraint, objective of the simulations, limits of the robust
    gate's named constraints or None): the design check's ``damping`` and ``inner_damping``
    of the robot are constraints like the simulated ones, decided by the gate before any
    simulation (:func:`fracctl.problem.split_gate_constraints`)."""
    from ..problem._objective import split_gate_constraints

    defaults = plant.gate_constraints()
    if not defaults:  # a plant without named gate constraints (fracctl.lti)
        return obj, obj, None
    if robust:
        return split_gate_constraints(obj, defaults)
    given = [str(c) for c in obj.constraints if c.metric in defaults]
    if given:
        raise ConfigError(f"constraint {given[0]} is a criterion of the robust design check; "
                          "the nominal design (--nominal) is gated by --delta, --delta-s and "
                          "--delta-full instead")
    return obj, obj, None


def _robust(plant: Plant, design: RobustPlant, sp: Any, reference: dict, metric: str,
            o: Mapping[str, Any], executor: Any, workers: int | None, *, simulate: bool,
            limits: Mapping[str, float] | None = None) -> Any:
    """The robust problem of a run (:func:`fracctl.tuning.robust_setup.robust_problem`),
    after refusing an uncertainty no design in ``sp`` can hold."""
    design.check_uncertainty(sp, reference, limits)
    return robust_problem(
        plant, reference, seed=o["seed"], metric=metric, risk=o["risk"], limits=limits,
        plant_set=o["plant_set"],
        plant_samples=DEFAULT_PLANT_SAMPLES if o["plant_samples"] is None
        else o["plant_samples"],
        worst=DEFAULT_WORST if o["worst_plants"] is None else o["worst_plants"],
        executor=executor, workers=workers, simulate=simulate)


def _robust_design(plant: Plant, nominal: bool | None) -> RobustPlant | None:
    """The plant's robust design when the run is a robust design (see ``nominal`` of
    :class:`RobustSet`), else None."""
    design = None if nominal else plant.robust()
    if nominal is False and design is None:
        raise ConfigError(f"plant {plant.name!r} has no robust gate (an uncertainty model for "
                          "the linearised design check); tune it with nominal=True")
    return design


def _record_keys(plant: Plant, robust: bool) -> tuple[str, ...] | None:
    keys = plant.record_metrics
    if keys is None or not robust:
        return keys
    return tuple(keys) + ("risk", "plants")


def _certify_options(certify: Any, certify_seed: Any, seed: int, scheduler: Any,
                     workers: int | None, progress: bool | None,
                     radius_samples: Any = None) -> dict | None:
    """Validated options of the final certification (None: no certification)."""
    from .._support.validate import integer
    from .certify import certification_seed

    if integer("certify", certify, 0) == 0:
        return None
    radius_samples = integer("radius_samples", radius_samples or 0, 0)
    cs = certification_seed(seed) if certify_seed is None else v.seed(certify_seed, "certify_seed")
    return {"samples": int(certify), "seed": cs,
            "executor": None if scheduler in (None, "local") else scheduler,
            "workers": workers, "progress": progress, "radius_samples": radius_samples}


def _check_no_shrink(directory: Path | None, budget: int) -> None:
    """Refuse to resume a run with a smaller budget than the one it already finished with: its
    result would be replaced by the best of fewer candidates."""
    if directory is None or not (directory / "tuning.json").is_file():
        return
    from .._support.io import read_text
    from ..errors import FracctlError

    try:  # size-limited: tuning.json may be a link to /dev/zero, or nest 10^5 deep
        done = json.loads(read_text(directory / "tuning.json", "tuning.json"))
        previous = done["settings"]["budget"]
    except (FracctlError, ValueError, KeyError, TypeError, RecursionError):
        return  # no finished settings to protect (a partial or damaged file)
    if isinstance(previous, int) and not isinstance(previous, bool) and budget < previous:
        raise ConfigError(
            f"--resume {os.fspath(directory)}: the run there finished with budget {previous}; "
            f"a budget of {budget} would replace its result with the best of fewer candidates; "
            f"give --budget >= {previous}"
        )


def _check_delta(name: str, value: object) -> float:
    out = positive(name, value)
    if not math.isfinite(out) or out >= math.pi / 2:
        raise ConfigError(f"{name} must be in (0, pi/2) radians; got {value!r}")
    return out


def _run_directory(out: Any, resume: Any) -> Path | None:
    """The run's directory: ``resume`` (which must hold a history) or ``out``, or None."""
    if resume is not None:
        directory = Path(resume)
        if out is not None and Path(out) != directory:
            raise ConfigError("give either --out DIR or --resume DIR (the run continues in DIR)")
        if not (directory / HISTORY_NAME).is_file():
            raise ConfigError(f"cannot resume: no {HISTORY_NAME} in {os.fspath(directory)!r}")
        return directory
    if out is None:
        return None
    directory = Path(out)
    if directory.exists() and not directory.is_dir():
        raise ConfigError(f"--out must be a directory; {os.fspath(directory)!r} is a file")
    return directory


def _search(run: _Run, budget: int, seed: int, history: History, lam: int, sigma0: float,
            n_init: int, outcome: SearchOutcome, progress: bool | None,
            strategy: str = "cmaes") -> None:
    """Run the search with a progress bar; write tuning.json when it is interrupted or fails."""
    obj = run.problem.objective
    bar = ProgressReporter(budget, f"tune {run.plant.name}", unit="cand", enabled=progress)

    def on_record(rec: EvalRecord) -> None:
        best = outcome.best
        text = f"{best.objective:.4g}" if best else "-"
        if outcome.reference and outcome.reference.objective is not None:
            text += f" (start {num(outcome.reference.objective):.4g})"
        bar.set_best(f"{text}, {outcome.n_rejected} rejected", label=f"best {obj.metric}")
        bar.update(1)

    try:
        run_search(run.problem, budget=budget, seed=seed, history=history, popsize=lam,
                   sigma0=sigma0, on_record=on_record, outcome=outcome, initial=n_init,
                   strategy=strategy)
    except KeyboardInterrupt:
        bar.close()
        _write_partial(run, "interrupted", outcome,
                       "interrupted (Ctrl-C); resume with --resume DIR")
        raise
    except BaseException as exc:
        bar.close()
        _write_partial(run, "failed", outcome, f"{type(exc).__name__}: {exc}")
        raise
    bar.close()


def _finish(run: _Run, reference: dict, obj: Objective, delta: float, outcome: SearchOutcome,
            figures: bool, t_search: float, certification: dict | None = None,
            plant_sims: int | None = None) -> TuningResult:
    """Full runs of the reference and the tuned parameters, the result and its files."""
    plant, problem, settings, directory = run.plant, run.problem, run.settings, run.directory
    t0 = time.perf_counter()
    pool = [r for r in outcome.records if r.status == "feasible"]
    if outcome.best is not None and outcome.best not in pool:  # the reference itself
        pool.append(outcome.best)
    feasible = sorted(pool, key=lambda r: r.cost)
    tuned_name = f"{plant.name}-tuned"
    chosen = None
    for rec in feasible[:3]:
        cand = plant.with_parameters({**reference, **rec.params}, name=tuned_name)
        if directory is not None:  # the reported metrics come from the very file written
            cand = cand.write(directory / "tuned.toml")
        res = cand.simulate()
        status, _, _ = obj.score(res.metrics, 1.0)
        if status == "feasible":
            chosen = (rec, cand, res)
            break
    if chosen is None:
        reason = ("the best candidates of the search broke a constraint when simulated again "
                  "with full signals; no feasible gains to report")
        _write_partial(run, "infeasible", outcome, reason)
        raise TuningError(reason)
    rec, tuned, tuned_res = chosen
    paper_res = plant.simulate()
    t_final = time.perf_counter() - t0
    comparison = {
        "paper": _row(plant, paper_res, problem.margins(reference), obj, delta),
        "tuned": _row(tuned, tuned_res, problem.margins({**reference, **rec.params}),
                      obj, delta),
    }
    _objective_rows(comparison, rec, outcome.reference, settings)
    j_paper = comparison["paper"]["metrics"].get(obj.metric)
    j_tuned = comparison["tuned"]["metrics"].get(obj.metric)
    ratio = (float(j_tuned) / float(j_paper)) if j_paper and j_tuned is not None \
        and float(j_paper) > 0 else math.nan
    counts = _counts(outcome)
    if plant_sims is not None:
        counts["plant_simulations"] = plant_sims
    extra = _evidence(problem, obj, rec, tuned, plant, certification, directory)
    if "certification" in extra:
        counts["certification_simulations"] = 2 * extra["certification"]["samples"]
    timings = {"search_s": t_search, "final_s": t_final,
               "certify_s": extra.pop("certify_s", 0.0),
               "total_s": time.perf_counter() - run.t_start}
    result = TuningResult(
        scenario=_description(tuned), reference_scenario=_description(plant),
        params=dict(rec.params), gains=tuned.parameters(),
        comparison=comparison, ratio=ratio, status=outcome.status, counts=counts,
        settings=settings, timings=timings,
        out=None if directory is None else os.fspath(directory),
        results={"paper": paper_res, "tuned": tuned_res}, plant=tuned, reference_plant=plant,
        certification=extra.get("certification"), warnings=extra["warnings"],
        binding=extra["binding"], constraints=_constraint_rows(plant, settings, rec,
                                                                outcome.reference),
        history=tuple(([outcome.reference] if outcome.reference else []) + outcome.records),
    )
    if directory is not None:
        _write_outputs(directory, result, tuned, figures)
    return result


def _objective_rows(comparison: dict, rec: Any, ref: Any, settings: Mapping[str, Any]) -> None:
    """Add to each comparison row the objective the search minimised (``objective``: the
    risk measure over the plant set in a robust run) beside the nominal plant's metric."""
    if not settings.get("robust"):
        return
    for key, r in (("tuned", rec), ("paper", ref)):
        if r is not None and r.objective is not None:
            comparison[key]["objective"] = num(r.objective)


def _constraint_rows(plant: Plant, settings: Mapping[str, Any], rec: Any, ref: Any) -> list:
    """Every constraint with its values (:func:`fracctl.tuning.robust_setup.constraint_rows`)."""
    from .robust_setup import constraint_rows

    names = plant.gate_constraints() if settings.get("robust") else {}
    protects = plant.gate_protects() if names else None
    return constraint_rows(Objective.from_dict(settings["objective"]), rec, ref, tuple(names),
                           protects)


def _evidence(problem: Problem, obj: Objective, rec: EvalRecord, tuned: Any, plant: Any,
              certification: dict | None, directory: Path | None) -> dict:
    """Bound warnings, the binding constraint and (optionally) the certification."""
    from .robust_setup import binding_constraint, bound_warnings

    warns = bound_warnings(problem.space, rec.params)
    own = plant.binding_constraints(rec, obj, problem.space, warns)  # an FO plant: bounds too
    out: dict[str, Any] = {"warnings": warns, "binding": own if own is not None
                           else binding_constraint(rec, obj, warns, problem.space)}
    if certification is not None and plant.uncertainty is not None:
        from .certify import certify

        t0 = time.perf_counter()
        mine = plant.certify_design(tuned, obj, samples=certification["samples"],
                                    seed=certification["seed"])  # an FO plant: its constraints
        out["certification"] = mine if mine is not None else \
            certify(tuned, plant, out=directory, starting=plant.starting_label(), **certification)
        out["certify_s"] = time.perf_counter() - t0
    return out


def _row(plant: Any, res: Any, margins: Mapping[str, Any], obj: Objective,
         delta: float) -> dict:
    status, _, viol = obj.score(res.metrics, 1.0)
    stable = all(
        m["verdict"] == "stable" and all(
            num(c["value"]) >= num(c["threshold"]) for c in (m.get("criteria") or [
                {"value": m["margin"], "threshold": m.get("threshold", delta)}]))
        for m in margins.values())
    return {
        "gains": plant.parameters(),
        "metrics": {k: to_jsonable(v) for k, v in res.metrics.items()},
        "margins": {k: m["margin"] for k, m in margins.items()},
        "margins_w": {k: m.get("margin_w") for k, m in margins.items()},
        "margins_s": {k: m.get("margin_s") for k, m in margins.items()},
        "verdicts": {k: m["verdict"] for k, m in margins.items()},
        "thresholds": {k: m.get("threshold", delta) for k, m in margins.items()},
        "polynomials": {k: m.get("polynomial") for k, m in margins.items()
                        if m.get("polynomial") is not None},
        "criteria": {k: m.get("criteria") for k, m in margins.items()},
        "sheets": {k: m.get("sheets") for k, m in margins.items()},
        "violations": viol,
        "stable_with_margin": stable,
        "feasible": status == "feasible" and stable,
    }


def _counts(outcome: SearchOutcome) -> dict:
    return {
        "evaluated": outcome.n_evaluated,
        "simulated": outcome.n_simulated,
        "rejected": outcome.n_rejected,
        "from_history": outcome.n_from_history,
        "generations": outcome.generations,
        "restarts": outcome.restarts,
    }


def _infeasible_reason(outcome: SearchOutcome, delta: float, budget: int,
                       remedy: str | None = None) -> str:
    """Why no candidate was found, and what to change (``remedy``: the plant's own advice
    when every candidate failed the stability test)."""
    recs = outcome.records
    n = len(recs)
    if n and outcome.n_rejected == n:
        def worst(r: EvalRecord) -> float:
            vals = [num(m.get("margin")) for m in r.margins.values()]
            return min((v if math.isfinite(v) else -math.inf) for v in vals)

        best = max(recs, key=worst)
        worst_margin = worst(best)
        failing = [k for k, m in best.margins.items() if not m.get("passed", True)]
        vertex = next((m["worst_vertex"] for m in best.margins.values()
                       if m.get("worst_vertex") and not m.get("passed", True)), None)
        where = (f"; worst plant of the best: {', '.join(f'{k} {v}' for k, v in vertex.items())}"
                 if vertex else "")
        return (f"no stable candidate: all {n} candidates failed the stability test "
                f"({', '.join(failing)}; largest margin found {worst_margin:.4g} at "
                f"{best.params}){where}; "
                + (remedy or "widen the bounds, lower --delta or narrow the uncertainty"))
    counts: dict[str, int] = {}
    for r in recs:
        if r.status == "infeasible":
            for k, val in (r.violations or {}).items():
                if num(val) > 0:
                    counts[k] = counts.get(k, 0) + 1
    by = ", ".join(f"{k} ({v}x)" for k, v in sorted(counts.items(), key=lambda kv: -kv[1]))
    n_div = sum(r.status in ("diverged", "failed") for r in recs)
    first = next((r.reason for r in recs if r.status == "failed" and r.reason), None)
    return (f"no feasible candidate in {n} evaluations (budget {budget}): "
            f"{outcome.n_rejected} rejected by the stability test (margin < {delta:g} rad), "
            f"{n_div} diverged or failed"
            + (f" (first failure: {first})" if first else "")
            + (f", the others broke {by}" if by else "")
            + "; raise --budget, widen the bounds or relax the constraints")


def _write_partial(run: _Run, status: str, outcome: SearchOutcome, reason: str) -> None:
    """A partial tuning.json (interrupted, failed or infeasible run) beside the history."""
    if run.directory is None:
        return
    best = outcome.best
    data = {
        "status": status,
        "reason": reason,
        "scenario": run.plant.name,
        "best_so_far": best,
        "reference": outcome.reference,
        "counts": _counts(outcome),
        "settings": run.settings,
        "timings": {"total_s": time.perf_counter() - run.t_start},
        "history": HISTORY_NAME,
    }
    try:
        write_json(run.directory / "tuning.json", data)
    except OSError:  # pragma: no cover - a full disk must not hide the original error
        pass


def _write_outputs(directory: Path, result: TuningResult, plant: Plant, figures: bool) -> None:
    from ..figures import save_figure

    fig_files: dict[str, str] = {}
    if figures:
        start = result.starting_label
        runs = {start: result.results["paper"], "tuned gains": result.results["tuned"]}
        fig_files = plant.write_figures(runs, directory)
        if result.certification is not None:
            from .certify import certification_figure

            own = plant.certification_figure(result.certification)  # an FO plant's own
            save_figure(own if own is not None else certification_figure(result.certification),
                        directory / "certification.png")
            fig_files["certification"] = "certification.png"
        from .figures import HISTORY_FIGURE

        save_figure(result.plot("history"), directory / HISTORY_FIGURE)
        fig_files["history"] = HISTORY_FIGURE
    # the plant writes the summary and may add tuning.json entries (fracctl.lti does)
    write_text(directory / "summary.md", plant.summary_markdown(result, fig_files))
    write_json(directory / "tuning.json", {**result.to_dict(), **plant.tuning_entries(result)})
