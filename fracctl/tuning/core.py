"""``tune(scenario, ...)``: the search, the final evidence and the files of a tuning run.

Files written to ``out`` (every one atomically, :mod:`fracctl.io`):

``history.jsonl``
    a header line, then one line per evaluated candidate, written as the search goes
    (:mod:`fracctl.tuning.history`); ``resume=DIR`` continues from it.
``tuning.json``
    :meth:`TuningResult.to_dict`: paper gains against tuned gains with their metrics and both
    stability margins, counts, settings and timings.  Written also when the run is interrupted
    (``"status": "interrupted"``), fails, or finds nothing feasible (``"status":
    "infeasible"``), with the best record so far.
``tuned.toml``
    the input scenario with the tuned gains: ``fracctl simulate DIR/tuned.toml`` reproduces the
    reported metrics exactly (they come from simulating that very file).
``error_norm.png``, ``voltages.png``
    paper vs tuned: the error norm of the controlled space and the motor voltages.
``summary.md``
    the one-page summary: settings, the comparison table, counts, timings and figures.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from .._validate import positive
from ..errors import ConfigError, TuningError
from ..io import to_jsonable, write_json, write_text
from ..plants import as_plant
from ..polynomial import FOPolynomial
from ..progress import ProgressReporter
from .evaluate import BatchEvaluator
from .history import HISTORY_NAME, History
from .objective import Objective, as_objective
from .result import TuningResult, comparison_table
from .search import (
    Problem,
    SearchOutcome,
    check_budget,
    check_initial,
    check_popsize,
    check_seed,
    check_sigma0,
    num,
    run_search,
)
from .space import as_space

__all__ = [
    "tune",
    "DEFAULT_BUDGET",
    "DEFAULT_DELTA",
    "DEFAULT_DELTA_S",
    "DEFAULT_DELTA_FULL",
    "DEFAULT_SCENARIO",
]

#: Default number of candidates (stability-checked; about 40 % pass and are simulated).
#: About 1 min on 2 cores from an empty compile cache, final simulations included.
DEFAULT_BUDGET = 480
#: Default stability margin delta [rad] of the paper's and the true-loop tests
#: (|arg w| >= pi/(2m) + delta).
DEFAULT_DELTA = 0.05
#: Default s-plane angle margin [rad] of the full-loop (and inner-loop) test.
DEFAULT_DELTA_FULL = 0.03
#: Default floor [rad] of the s-plane margin of the paper's and the true-loop tests.
DEFAULT_DELTA_S = 0.2
#: Scenario tuned when none is given.
DEFAULT_SCENARIO = "paper-sim2"


def _description(plant: Any) -> Any:
    """What a TuningResult calls its scenario: the Scenario of the paper's robot, else the plant."""
    return getattr(plant, "scenario", plant)


def tune(
    scenario: Any = DEFAULT_SCENARIO,
    space: Any = None,
    objective: Any = None,
    budget: int = DEFAULT_BUDGET,
    seed: int = 0,
    *,
    delta: float = DEFAULT_DELTA,
    delta_s: float = DEFAULT_DELTA_S,
    delta_full: float = DEFAULT_DELTA_FULL,
    full_loop: bool = True,
    out: str | os.PathLike | None = None,
    resume: str | os.PathLike | None = None,
    progress: bool | None = None,
    popsize: int | None = None,
    sigma0: float = 0.25,
    initial: int | None = None,
    workers: int | None = None,
    margin: str = "w",
    figures: bool = True,
    evaluator: Callable | None = None,
    margins: Callable | None = None,
) -> TuningResult:
    """Tune the controller of a plant under its stability gates.

    Every candidate first passes the plant's gates (``plant.gates()``); for the paper's robot
    (:class:`~fracctl.plants.fjedr_gates.StabilityTests`) the commensurate-order test
    ``|arg w| > pi/(2m) + delta`` on the paper's polynomial (eq (33)) and on the true
    per-joint closed-loop polynomial (``docs/paper-notes.md §4``), and the whole linearised
    joint loop with the inner SMC loop (s-plane margin >= ``delta_full``; §5). A candidate
    that fails is rejected without simulation. The others are evaluated and scored by
    ``objective`` (default ``plant.default_objective()``: for the robot, ITAE of the tracking
    error of the controlled space subject to ``u_peak_ss_V <= v_max``, no saturation in
    steady state, no chatter, no divergence; :mod:`fracctl.tuning.objective`). The search is a
    seeded CMA-ES (:mod:`fracctl.tuning.search`).

    Parameters
    ----------
    scenario : Plant, Scenario, str or path
        A :class:`~fracctl.plants.Plant`, or a scenario, a built-in name (default
        ``"paper-sim2"``) or a TOML path (the paper's robot). Its own parameters (the paper's
        gains, for the built-ins) are the reference and the starting point.
    space : None, str, sequence or mapping, or SearchSpace
        Parameters and bounds (:func:`fracctl.tuning.space.as_space`); default the outer gains
        ``kd, kp, ki, gamma``; ``"all"`` adds ``c1, rho, epsilon``.
    objective : None, str or Objective
        What to minimise and the constraints (:func:`fracctl.tuning.objective.as_objective`).
    budget : int
        Distinct candidates to evaluate (>= 1; default 480), the initial design included.
    seed : int
        Seed (>= 0): a seed fixes the whole run (history included), however many workers run.
    delta : float
        Required margin [rad] of the paper's and the true-loop tests (default 0.05).
    delta_s : float
        Also required of the paper's and the true-loop tests: s-plane angle margin >=
        ``delta_s`` (default 0.2 rad; 0 switches it off).  The w-plane margin is the s-plane
        one divided by m, so delta alone asks for less damping at a gamma with few sheets
        (:class:`~fracctl.plants.fjedr_gates.StabilityTests`).
    delta_full : float
        Required s-plane angle margin [rad] of the full-loop test (and of the inner-loop test
        when c1, rho or epsilon are searched); default 0.03.
    full_loop : bool
        Include the full-loop test (default True).
    out : path, optional
        Output directory (see the module docstring); ``None`` writes nothing.
    resume : path, optional
        Continue the run in this directory (its history answers without re-simulating).
    progress : bool, optional
        Progress on stderr (:class:`fracctl.progress.ProgressReporter`): a bar on a terminal,
        else a plain line every few seconds (default); False: silent.
    popsize, sigma0 : optional
        CMA-ES population and initial step in the unit cube.
    initial : int, optional
        Size of the seeded Sobol' initial design evaluated before CMA-ES (default
        ``2 * popsize``); CMA-ES starts from the best record so far.
    workers : int, optional
        Parallel simulations (default: the available cores).
    margin : {"w", "s"}
        The margin compared with ``delta``: ``"w"`` (default) the paper's rule
        ``min |arg w| - pi/(2m)`` on the natural commensurate form (what ``fracctl stability``
        prints); ``"s"`` the s-plane angle margin ``min |arg s| - pi/2``, independent of m.
        Both are reported.
    figures : bool
        Draw the comparison figures when ``out`` is given.
    evaluator, margins : callable, optional
        Replace the batch simulator or the stability tests (see
        :class:`fracctl.tuning.search.Problem`).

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
    budget = check_budget(budget)
    seed = check_seed(seed)
    delta = _check_delta("delta", delta)
    delta_full = _check_delta("delta_full", delta_full)
    plant = as_plant(scenario)
    sp = as_space(space, tuple(plant.parameters()), defaults=plant.search_parameters(),
                  presets=plant.space_presets())
    obj: Objective = as_objective(objective, None, base=plant.default_objective())
    reference = plant.parameters()
    for p in sp.parameters:  # the plant's own rules on the bounds (e.g. gamma in (0, 1))
        plant.with_parameters({p.name: p.lo})
        plant.with_parameters({p.name: p.hi})
    directory = _run_directory(out, resume)
    lam = check_popsize(popsize, sp.dim)
    sigma0 = check_sigma0(sigma0)
    n_init = check_initial(initial, lam)
    tests = plant.gates(margin=margin, delta=delta, delta_s=delta_s, full=bool(full_loop),
                        delta_full=delta_full, searched=sp.names)
    batch = evaluator
    sim = None
    if batch is None:
        sim = BatchEvaluator(plant, workers=workers)

        def batch(cands):
            return sim([{**reference, **c} for c in cands])

    settings = {
        "budget": budget, "seed": seed, "delta": delta, "margin": margin,
        "delta_s": delta_s, "delta_full": delta_full if full_loop else None,
        "space": sp.to_dict(),
        "objective": obj.to_dict(), "popsize": lam, "sigma0": sigma0, "initial": n_init,
    }
    header = {"scenario": plant.to_dict(),
              **{k: v for k, v in settings.items() if k != "budget"}}
    history = History(None if directory is None else directory / HISTORY_NAME, header,
                      resume=resume is not None)

    def margins_of(cand: Mapping[str, float]) -> Mapping[str, Any]:
        return tests({**reference, **cand})

    problem = Problem(
        space=sp, objective=obj, delta=delta,
        margins=margins if margins is not None else margins_of,
        evaluate=batch, reference={n: reference[n] for n in sp.names},
        metric_keys=getattr(plant, "record_metrics", None),
    )
    outcome = SearchOutcome()
    try:
        _search(problem, plant, budget, seed, history, lam, sigma0, n_init, outcome, progress,
                directory, settings, t_start)
    finally:
        if sim is not None:
            sim.close()  # the worker processes
    t_search = time.perf_counter() - t_start
    if outcome.best is None:
        reason = _infeasible_reason(outcome, delta, budget)
        _write_partial(directory, "infeasible", plant, outcome, settings, t_start, reason)
        raise TuningError(reason)
    try:
        return _finish(plant, reference, obj, delta, problem, outcome, settings, directory,
                       figures, t_start, t_search)
    except KeyboardInterrupt:
        _write_partial(directory, "interrupted", plant, outcome, settings, t_start,
                       "interrupted (Ctrl-C) during the final simulations; the search is "
                       "complete in the history: resume with --resume DIR")
        raise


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


def _search(problem: Problem, plant: Any, budget: int, seed: int, history: History, lam: int,
            sigma0: float, n_init: int, outcome: SearchOutcome, progress: bool | None,
            directory: Path | None, settings: dict, t_start: float) -> None:
    """Run the search with a progress bar; write tuning.json when it is interrupted or fails."""
    obj = problem.objective
    bar = ProgressReporter(budget, f"tune {plant.name}", unit="cand", enabled=progress)

    def on_record(rec: dict) -> None:
        best = outcome.best
        text = f"{best['objective']:.4g}" if best else "-"
        if outcome.reference and outcome.reference.get("objective") is not None:
            text += f" (paper {num(outcome.reference['objective']):.4g})"
        bar.set_best(f"{text}, {outcome.n_rejected} rejected", label=f"best {obj.metric}")
        bar.update(1)

    try:
        run_search(problem, budget=budget, seed=seed, history=history, popsize=lam,
                   sigma0=sigma0, on_record=on_record, outcome=outcome, initial=n_init)
    except KeyboardInterrupt:
        bar.close()
        _write_partial(directory, "interrupted", plant, outcome, settings, t_start,
                       "interrupted (Ctrl-C); resume with --resume DIR")
        raise
    except BaseException as exc:
        bar.close()
        _write_partial(directory, "failed", plant, outcome, settings, t_start,
                       f"{type(exc).__name__}: {exc}")
        raise
    bar.close()


def _finish(plant: Any, reference: dict, obj: Objective, delta: float, problem: Problem,
            outcome: SearchOutcome, settings: dict, directory: Path | None, figures: bool,
            t_start: float, t_search: float) -> TuningResult:
    """Full runs of the reference and the tuned parameters, the result and its files."""
    t0 = time.perf_counter()
    pool = [r for r in outcome.records if r["status"] == "feasible"]
    if outcome.best is not None and outcome.best not in pool:  # the reference itself
        pool.append(outcome.best)
    feasible = sorted(pool, key=lambda r: r["cost"])
    tuned_name = f"{plant.name}-tuned"
    chosen = None
    for rec in feasible[:3]:
        cand = plant.with_parameters({**reference, **rec["params"]}, name=tuned_name)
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
        _write_partial(directory, "infeasible", plant, outcome, settings, t_start, reason)
        raise TuningError(reason)
    rec, tuned, tuned_res = chosen
    paper_res = plant.simulate()
    t_final = time.perf_counter() - t0
    comparison = {
        "paper": _row(plant, paper_res, problem.margins(reference), obj, delta),
        "tuned": _row(tuned, tuned_res, problem.margins({**reference, **rec["params"]}),
                      obj, delta),
    }
    j_paper = comparison["paper"]["metrics"].get(obj.metric)
    j_tuned = comparison["tuned"]["metrics"].get(obj.metric)
    ratio = (float(j_tuned) / float(j_paper)) if j_paper and j_tuned is not None \
        and float(j_paper) > 0 else math.nan
    timings = {"search_s": t_search, "final_s": t_final,
               "total_s": time.perf_counter() - t_start}
    result = TuningResult(
        scenario=_description(tuned), reference_scenario=_description(plant),
        params=dict(rec["params"]), gains=tuned.parameters(),
        comparison=comparison, ratio=ratio, status=outcome.status, counts=_counts(outcome),
        settings=settings, timings=timings,
        out=None if directory is None else os.fspath(directory),
        results={"paper": paper_res, "tuned": tuned_res},
    )
    if directory is not None:
        _write_outputs(directory, result, tuned, figures)
    return result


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
        "polynomials": {k: m.get("polynomial") for k, m in margins.items()},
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


def _infeasible_reason(outcome: SearchOutcome, delta: float, budget: int) -> str:
    recs = outcome.records
    n = len(recs)
    if n and outcome.n_rejected == n:
        def worst(r: dict) -> float:
            vals = [num(m.get("margin")) for m in r["margins"].values()]
            return min((v if math.isfinite(v) else -math.inf) for v in vals)

        best = max(recs, key=worst)
        worst_margin = worst(best)
        return (f"no stable candidate: all {n} candidates failed the stability test with "
                f"margin >= delta = {delta:g} rad (largest margin found {worst_margin:.4g} at "
                f"{best['params']}); widen the bounds or lower --delta")
    counts: dict[str, int] = {}
    for r in recs:
        if r["status"] == "infeasible":
            for k, v in (r.get("violations") or {}).items():
                if v > 0:
                    counts[k] = counts.get(k, 0) + 1
    by = ", ".join(f"{k} ({v}x)" for k, v in sorted(counts.items(), key=lambda kv: -kv[1]))
    n_div = sum(r["status"] in ("diverged", "failed") for r in recs)
    return (f"no feasible candidate in {n} evaluations (budget {budget}): "
            f"{outcome.n_rejected} rejected by the stability test (margin < {delta:g} rad), "
            f"{n_div} diverged or failed"
            + (f", the others broke {by}" if by else "")
            + "; raise --budget, widen the bounds or relax the constraints")


def _write_partial(directory: Path | None, status: str, plant: Any, outcome: SearchOutcome,
                   settings: dict, t_start: float, reason: str) -> None:
    if directory is None:
        return
    best = outcome.best
    data = {
        "status": status,
        "reason": reason,
        "scenario": plant.name,
        "best_so_far": best,
        "reference": outcome.reference,
        "counts": _counts(outcome),
        "settings": settings,
        "timings": {"total_s": time.perf_counter() - t_start},
        "history": HISTORY_NAME,
    }
    try:
        write_json(directory / "tuning.json", data)
    except OSError:  # pragma: no cover - a full disk must not hide the original error
        pass


def _write_outputs(directory: Path, result: TuningResult, plant: Any, figures: bool) -> None:
    fig_files: dict[str, str] = {}
    if figures:
        runs = {"paper gains": result.results["paper"], "tuned gains": result.results["tuned"]}
        fig_files = plant.write_figures(runs, directory)
    write_text(directory / "summary.md", summary_markdown(result, fig_files))
    write_json(directory / "tuning.json", result.to_dict())


def summary_markdown(result: TuningResult, figures: Mapping[str, str]) -> str:
    """The one-page summary of a tuning run (Markdown)."""
    s = result.settings
    c = result.counts
    ref = result.reference_scenario
    obj = s["objective"]
    cons = ", ".join(f"{k['metric']} {k['op']} {k['limit']}" for k in obj["constraints"])
    lines = [
        f"# fracctl tune: {ref.name}",
        "",
        f"Objective: minimise **{obj['metric']}** subject to {cons}; stability margins "
        f"(paper's eq (33) and the true per-joint loop, notes section 4) >= delta = "
        f"{s['delta']:g} rad"
        + (f" and s-plane margins >= {s['delta_s']:g} rad" if s.get("delta_s") else "")
        + (f", and the full linearised loop with the inner SMC loop (notes section 5) >= "
           f"{s['delta_full']:g} rad in the s-plane" if s.get("delta_full") else "")
        + ", all checked before any simulation.",
        "",
        f"Search: {s['initial']} seeded Sobol' points, then CMA-ES from the best; seed "
        f"{s['seed']}, population {s['popsize']}, budget {s['budget']} candidates; space: "
        + ", ".join(f"{p['name']} in [{p['lo']:g}, {p['hi']:g}] ({p['scale']}"
                    + (f", step {p['step']:g}" if p.get("step") else "") + ")"
                    for p in s["space"]["parameters"]),
        "",
        f"Status: **{result.status}**. Tuned/paper {obj['metric']}: **{result.ratio:.3g}**.",
        "",
        "## Paper gains against tuned gains",
        "",
        "```",
        comparison_table(result.comparison, s),
        "```",
        "",
        "Stability polynomials of the tuned gains:",
        "",
    ]
    for test, poly in result.comparison["tuned"]["polynomials"].items():
        shown = format(FOPolynomial.parse(poly), ".6g") if isinstance(poly, str) else poly
        lines.append(f"- {test}: `{shown}` (m = {result.comparison['tuned']['sheets'][test]}"
                     + ("; the worst joint" if test != "paper" else "") + ")")
    paper = result.comparison["paper"]
    if not paper["feasible"]:
        why = [f"{k} margin {num(v):.4g} < delta" for k, v in paper["margins"].items()
               if not num(v) >= s["delta"]]
        why += [k for k, v in (paper.get("violations") or {}).items() if v > 0]
        lines += ["", "The paper's gains do not meet every requirement: " + "; ".join(why)
                  + "."]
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
    if figures:
        lines += ["## Figures", ""]
        for name, path in figures.items():
            lines += [f"![{name}]({path})", ""]
    return "\n".join(lines)
