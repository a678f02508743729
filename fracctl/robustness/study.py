"""``robust()``: a Monte-Carlo study of one design over sampled plants, streamed to a directory.

Flow: validate everything (sample count, seed, uncertainty against the plant's parameter
names, executor address), open the executor (an unreachable scheduler fails here, before any
file exists), then create the output directory, write ``study.json``, sample the missing
indices (:mod:`.sampling`: parameters depend on (seed, index) alone), cut them into batches,
append each finished sample to ``samples.jsonl`` as its batch arrives, and at the end write
``robust.json`` (the summary of :mod:`.aggregate`) atomically, the figures and ``summary.md``.

Details: ``docs/methods-robustness.md``.
"""

from __future__ import annotations

import json
import math
import os
import time
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from .._support import validate as v
from .._support.io import append_jsonl, read_jsonl, read_text, to_jsonable, write_json
from .._support.limits import check_samples as check_samples_limit
from .._support.progress import ProgressReporter
from .._support.records import JsonRecord
from ..errors import ConfigError
from ..execution import Batch, Executor, make_executor
from ..problem._registry import as_plant, find_kind
from ..problem._uncertainty import Uncertainty, as_uncertainty
from .aggregate import latest_records, summarize
from .models import Model, PlantModel
from .sampling import sample_parameters

__all__ = ["RobustResult", "SampleRecord", "robust", "check_samples", "make_batches",
           "default_batch_size"]

STUDY_FILE = "study.json"
SAMPLES_FILE = "samples.jsonl"
RESULT_FILE = "robust.json"
MAX_BATCH = 64


def check_samples(samples: object) -> int:
    """Return ``samples`` as a positive int, or raise ConfigError naming it."""
    return v.integer("samples", samples, 1)


#: batch sizes are rounded up to a multiple of this: the widest SIMD kernel of the batched
#: closed loop runs 8 plants per step (:mod:`fracctl.simulation.lanes`), and a lane left idle
#: costs as much as a busy one
LANE_MULTIPLE = 8


def default_batch_size(n: int, slots: int) -> int:
    """About four batches per slot (load balance), a multiple of :data:`LANE_MULTIPLE` (the
    SIMD lanes of the batched loop), at most ``MAX_BATCH`` samples each."""
    size = math.ceil(n / (4 * max(1, slots)))
    size = LANE_MULTIPLE * math.ceil(size / LANE_MULTIPLE)
    return max(1, min(MAX_BATCH, size, n))


def make_batches(
    indices: Sequence[int], parameters: Sequence[dict[str, np.ndarray]], size: int
) -> list[Batch]:
    """Cut (index, parameters) pairs into batches of ``size`` in index order."""
    out = []
    for k, start in enumerate(range(0, len(indices), size)):
        out.append(
            Batch(
                batch_id=k,
                indices=tuple(int(i) for i in indices[start : start + size]),
                parameters=tuple(parameters[start : start + size]),
            )
        )
    return out


@dataclass(frozen=True)
class SampleRecord(JsonRecord):
    """One sampled plant's outcome: a line of ``samples.jsonl``.

    Attributes
    ----------
    index : int
        The sample's index (its parameters depend on (seed, index) alone).
    status : {"ok", "diverged", "failed"}
    parameters : dict
        The sampled values of the uncertain parameters.
    metrics : dict
        The simulation's metrics (empty when the sample failed).
    error : str or None
        Why the sample failed.
    """

    index: int
    status: str
    parameters: dict
    metrics: dict
    error: str | None


@dataclass(frozen=True)
class RobustResult:
    """The outcome of a Monte-Carlo study.

    Attributes
    ----------
    scenario : str
        The model's (scenario's) name.
    seed, samples : int
    uncertainty : Uncertainty
    nominal : dict
        Nominal value of every uncertain parameter.
    records : tuple of SampleRecord
        One record per sample index (sorted), as stored in ``samples.jsonl``.
    summary : dict
        :func:`fracctl.robustness.aggregate.summarize`: per-metric statistics and worst cases,
        fractions diverged / saturated / chattering, failed samples.
    executor : dict
    timings : dict
        Seconds per stage: ``executor_open_s`` (reaching the scheduler), ``sampling_s`` (the
        parameter draws), ``prepare_s`` (the evaluator: compile or load the simulator and its
        lane kernels), ``executor_start_s`` (workers ready), ``run_s`` (the simulations, with
        ``simulated`` and ``sims_per_s``), ``summary_s`` (statistics), ``report_s`` (figures
        and the summary page; only with an output directory) and ``total_s``.
    out : Path or None
        The study directory, when one was written.
    """

    scenario: str
    seed: int
    samples: int
    uncertainty: Uncertainty
    nominal: dict[str, list[float]]
    records: tuple[SampleRecord, ...]
    summary: dict[str, Any]
    executor: dict[str, Any] = field(default_factory=dict)
    timings: dict[str, float] = field(default_factory=dict)
    out: Path | None = None

    @property
    def metrics(self) -> dict[str, Any]:
        """Per-metric statistics (``summary["metrics"]``)."""
        return self.summary["metrics"]

    @property
    def fractions(self) -> dict[str, float]:
        """Fractions of completed samples that diverge, saturate or chatter (and failed)."""
        return self.summary["fractions"]

    @property
    def failed(self) -> list[dict[str, Any]]:
        """``[{"index", "error"}]`` of the samples that failed."""
        return self.summary["failed"]

    def record(self, index: int) -> SampleRecord:
        """The record of sample ``index``."""
        for r in self.records:
            if r.index == index:
                return r
        raise KeyError(index)

    def worst(self, metric: str) -> SampleRecord:
        """The record of the worst sample for ``metric``."""
        if metric not in self.metrics:
            raise ConfigError(f"unknown metric {metric!r}; known: {sorted(self.metrics)}")
        return self.record(self.metrics[metric]["worst_index"])

    def values(self, metric: str) -> np.ndarray:
        """The metric over the ``ok`` samples, in index order."""
        return np.array(
            [float(r.metrics[metric]) for r in self.records
             if r.status == "ok" and metric in r.metrics]
        )

    def __repr__(self) -> str:
        from .._support.display import robust_repr

        return robust_repr(self)

    def _repr_html_(self) -> str:
        from .._support.display import robust_html

        return robust_html(self)

    def plot(self, kind: str = "box") -> Any:
        """A figure of the metrics over the sampled plants: ``"box"`` or ``"hist"``."""
        from .report import box_figure, hist_figure

        if kind not in ("box", "hist"):
            raise ConfigError(f"kind must be 'box' or 'hist'; got {kind!r}")
        return box_figure(self) if kind == "box" else hist_figure(self)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready study: what was asked, the statistics and the records (robust.json)."""
        return to_jsonable(
            {
                "scenario": self.scenario,
                "seed": self.seed,
                "samples": self.samples,
                "uncertainty": self.uncertainty.to_dict(),
                "nominal": self.nominal,
                "summary": self.summary,
                "executor": self.executor,
                "timings": self.timings,
            }
        )


def _manifest(model: Model, unc: Uncertainty, seed: int, samples: int) -> dict[str, Any]:
    return to_jsonable(
        {
            "fracctl_version": __version__,
            "model": model.to_dict(),
            "uncertainty": unc.to_dict(),
            "seed": seed,
            "samples": samples,
        }
    )


def _load_manifest(out: Path) -> dict[str, Any]:
    """``study.json`` of ``out`` as a dict with an integer ``samples`` (ConfigError if not)."""
    path = Path(out) / STUDY_FILE
    if not path.is_file():
        raise ConfigError(f"--resume {out}: no {STUDY_FILE} there; not a fracctl robust study")
    try:
        old = json.loads(read_text(path, STUDY_FILE))
    except ValueError as exc:
        raise ConfigError(f"--resume {out}: {STUDY_FILE} is not valid JSON ({exc})") from None
    except RecursionError:
        raise ConfigError(f"--resume {out}: {STUDY_FILE} nests too deeply to be a study "
                          "manifest") from None
    samples = old.get("samples") if isinstance(old, dict) else None
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 0 \
            or not isinstance(old.get("model", {}), dict):
        raise ConfigError(f"--resume {out}: {STUDY_FILE} is damaged (not a study manifest "
                          f"with a number of samples and a model table)")
    return old


def _check_resume(out: Path, manifest: dict[str, Any]) -> dict[str, Any]:
    old = _load_manifest(out)
    for key in ("model", "uncertainty", "seed"):
        if old.get(key) != manifest.get(key):
            raise ConfigError(
                f"--resume {out}: {key} differs from the study's ({STUDY_FILE}); "
                f"resume with the same {key}, or start a new study in another directory"
            )
    if manifest["samples"] < old["samples"]:
        raise ConfigError(
            f"--resume {out}: samples must be >= the study's {old['samples']}; "
            f"got {manifest['samples']}"
        )
    return old


def _check_support(model: Model, unc: Uncertainty, nominal: Mapping[str, Any]) -> None:
    """Refuse, before any sample runs, an uncertainty whose bounds give invalid plants (e.g. a
    range of negative resistances): each parameter at each end of its range."""
    for spec in unc.parameters:
        if spec.distribution != "range" or spec.name not in nominal:
            continue
        for end in (spec.low, spec.high):
            try:
                # the Model protocol does not declare apply (only plant models have it): a
                # FunctionModel with a 'range' uncertainty raises AttributeError here (known
                # bug, left for a behaviour fix; this change is typing only)
                model.apply(  # type: ignore[attr-defined]
                    {spec.name: np.full_like(np.asarray(nominal[spec.name], float), end)})
            except ConfigError as exc:
                raise ConfigError(f"uncertainty of {spec.name}: its range [{spec.low:g}, "
                                  f"{spec.high:g}] reaches invalid plants ({exc})") from None


def robust(
    scenario: Any = None,
    uncertainty: Any = None,
    samples: int | None = None,
    seed: int | None = None,
    executor: Any = None,
    *,
    out: str | os.PathLike | None = None,
    resume: bool | str | os.PathLike = False,
    batch_size: int | None = None,
    workers: int | None = None,
    progress: bool | None = None,
    figures: bool = True,
) -> RobustResult:
    """Monte-Carlo study of a closed loop over sampled true-plant parameters.

    Parameters
    ----------
    scenario : Scenario, str or Model
        A scenario (or its name / TOML path: the paper's closed loop, simulated by the compiled
        simulator) or any :class:`~fracctl.robustness.models.Model`; with ``resume=DIR`` and
        None, the study's own scenario (``study.json``).
    uncertainty : Uncertainty, mapping, float or None
        Which plant parameters vary and how (:mod:`fracctl.uncertainty`); a number means every
        default parameter uniform +-that percent; ``None`` takes the study's (``resume``), else
        the scenario's own ``[uncertainty]`` table (``Scenario.uncertainty``), or for another
        model every default parameter uniform +-10 %.
    samples : int, optional
        Number of sampled plants (> 0; default 100, with ``resume`` the study's: a larger
        number extends it).
    seed : int, optional
        Study seed (>= 0, default 0, with ``resume`` the study's); sample ``i`` depends on
        (seed, i) only.
    executor : str or Executor, optional
        ``"local"`` (default: processes over the cores), ``"serial"``, ``"dask"`` (a Dask
        LocalCluster), ``"tcp://HOST:PORT"`` (an existing Dask scheduler) or an Executor.
    out : path, optional
        Study directory (created once the executor is up; must not hold another study).
    resume : path or bool
        ``resume=DIR`` continues the study in DIR (the signature of :func:`fracctl.tune`):
        the scenario, uncertainty, sample count and seed left unset are the study's.
        ``resume=True`` with ``out=DIR`` still works for this release and warns
        (DeprecationWarning).
    batch_size : int, optional
        Simulations per task (default: about four tasks per worker, at most 64).
    workers : int, optional
        Processes of the local executor / a Dask LocalCluster (default: the usable cores).
    progress : bool, optional
        Progress on stderr (:class:`fracctl.progress.ProgressReporter`): a bar on a terminal,
        else a plain line every few seconds (default); False: silent.
    figures : bool
        Draw the figures into ``out`` (``summary.md`` is always written when ``out`` is given).

    Returns
    -------
    RobustResult

    Notes
    -----
    The local executor and a Dask LocalCluster start fresh worker processes (``spawn``), so a
    script that calls ``robust`` must guard its top level with ``if __name__ == "__main__":``
    (as for any multiprocessing or Dask LocalCluster code); notebooks and the CLI need nothing.
    """
    t0 = time.perf_counter()
    out_path = _study_dir(out, resume)
    if resume and out_path is not None:
        scenario, uncertainty, samples, seed = _restored(out_path, scenario, uncertainty,
                                                         samples, seed)
    samples = check_samples(100 if samples is None else samples)
    seed = v.seed(0 if seed is None else seed)
    if batch_size is not None:
        batch_size = v.integer("batch_size", batch_size, 1)
    model, unc, nominal = _prepare(scenario, uncertainty, samples)
    manifest = _manifest(model, unc, seed, samples)
    previous = _open_study(out_path, bool(resume), manifest, samples)
    done = {
        i: r for i, r in latest_records(previous).items() if r.get("status") != "failed"
    }
    todo = [i for i in range(samples) if i not in done]
    t_sample = time.perf_counter()
    params = [sample_parameters(unc, nominal, seed, i) for i in todo]
    sampling_s = time.perf_counter() - t_sample
    run = _run_samples(make_executor(executor, workers=workers), model, manifest, out_path,
                       todo, params, samples, batch_size, progress)
    all_records = latest_records([*done.values(), *run.records])
    missing = [i for i in range(samples) if i not in all_records]
    if missing:  # an executor bug, never silently: every sample must be accounted for
        raise RuntimeError(f"robust: no record for samples {missing[:10]}")
    records = tuple(all_records[i] for i in range(samples))
    nominal_list = {k: np.asarray(nominal[k]).tolist() for k in unc.names}
    t_summary = time.perf_counter()
    summary = summarize(records, unc, samples=samples, nominal=nominal_list)
    timings = run.timings(len(todo), t0)
    timings.update(sampling_s=sampling_s, summary_s=time.perf_counter() - t_summary)
    result = RobustResult(
        scenario=model.name,
        seed=seed,
        samples=samples,
        uncertainty=unc,
        nominal=nominal_list,
        records=records,
        summary=summary,
        executor=run.executor,
        timings=timings,
        out=out_path,
    )
    if out_path is not None:
        from .report import write_report

        t_report = time.perf_counter()
        write_report(result, model, out_path, figures=figures)
        timings.update(report_s=time.perf_counter() - t_report, total_s=time.perf_counter() - t0)
        write_json(out_path / RESULT_FILE, result.to_dict())
    return result


def _restored(out_path: Path, scenario: Any, uncertainty: Any, samples: Any,
              seed: Any) -> tuple[Any, Any, Any, Any]:
    """The study's model, uncertainty, sample count and seed where the caller gives none (a
    resumed study, as ``fracctl robust --resume DIR``)."""
    old = _load_manifest(out_path)
    if scenario is None:
        scenario = _manifest_model(old.get("model"))
    if uncertainty is None and isinstance(old.get("uncertainty"), dict):
        scenario = _as_model(scenario)
        uncertainty = Uncertainty.from_dict(old["uncertainty"], scenario.known)
    samples = old["samples"] if samples is None else samples
    seed = old.get("seed", 0) if seed is None else seed
    return scenario, uncertainty, samples, seed


def _prepare(scenario: Any, uncertainty: Any, samples: int) -> tuple[Model, Uncertainty, dict]:
    """The model, its uncertainty and nominal parameters, checked before anything runs."""
    model = _as_model(scenario)
    if uncertainty is None:
        uncertainty = _scenario_uncertainty(model)
    unc = as_uncertainty(uncertainty, model.known, getattr(model, "default_parameters", None))
    if not unc.parameters:
        raise ConfigError("uncertainty lists no parameters; nothing to sample")
    if isinstance(model, PlantModel):  # e.g. the operator's memory over the horizon, up front
        model.plant.check_horizon()
    nominal = model.nominal()
    check_samples_limit(samples, sum(int(np.size(nominal[p.name])) for p in unc.parameters
                                     if p.name in nominal))
    _check_support(model, unc, nominal)
    return model, unc, nominal


def _study_dir(out: Any, resume: Any) -> Path | None:
    """The study directory from ``out`` and ``resume`` (``resume=DIR``, or the deprecated
    ``resume=True`` with ``out=DIR``)."""
    if resume is True:
        warnings.warn("robust(resume=True, out=DIR) is deprecated and will be removed in the "
                      "next release; pass resume=DIR (as fracctl.tune takes it)",
                      DeprecationWarning, stacklevel=3)
    elif resume is not None and resume is not False:  # resume=DIR, as tune takes it
        if out is not None and Path(out) != Path(resume):
            raise ConfigError("give either out=DIR or resume=DIR (the study continues in DIR)")
        out = resume
    return Path(out) if out is not None else None


def _open_study(out_path: Path | None, resume: bool, manifest: dict,
                samples: int) -> list[SampleRecord]:
    """Check the study directory (a resumed study must match ``manifest``; a new one must not
    overwrite a study) and return the records already there."""
    if resume:
        if out_path is None:
            raise ConfigError("resume needs the study directory (resume=DIR / --resume DIR)")
        _check_resume(out_path, manifest)
        return _read_log(out_path / SAMPLES_FILE, samples)
    if out_path is not None and (
        (out_path / STUDY_FILE).exists() or (out_path / SAMPLES_FILE).exists()
    ):
        raise ConfigError(
            f"{out_path} already holds a robust study; use --resume {out_path} to continue it "
            "or choose another --out"
        )
    if out_path is not None and out_path.exists() and not out_path.is_dir():
        raise ConfigError(f"--out {out_path} exists and is not a directory")
    return []


@dataclass
class _Run:
    """What one pass of the executor produced: new records, clock marks, executor info."""

    records: list[SampleRecord] = field(default_factory=list)
    marks: dict[str, float] = field(default_factory=dict)
    executor: dict[str, Any] = field(default_factory=dict)

    def timings(self, ran: int, t0: float) -> dict[str, float]:
        """The study's ``timings`` entry (robust.json)."""
        m = self.marks
        run_s = m["end"] - m["run"]
        return {
            "prepare_s": m["spec"] - m["open"],
            "executor_start_s": m["run"] - m["spec"],
            "run_s": run_s,
            "simulated": ran,
            "sims_per_s": ran / run_s if ran and run_s > 0 else math.nan,
            "total_s": time.perf_counter() - t0,
            "executor_open_s": m["open"] - t0,
        }


def _run_samples(ex: Executor, model: Model, manifest: dict, out_path: Path | None,
                 todo: list[int], params: list, samples: int, batch_size: int | None,
                 progress: bool | None) -> _Run:
    """Open the executor, write ``study.json``, run the missing samples and stream each record
    to ``samples.jsonl`` as its batch arrives."""
    run = _Run()
    with ex:
        ex.connect()  # fails fast (unreachable scheduler) before anything is built or written
        run.marks["open"] = time.perf_counter()
        spec = model.evaluator_spec()  # compiles the simulator once, here
        run.marks["spec"] = time.perf_counter()
        ex.open(spec)  # ships the spec and builds it on every worker
        run.marks["run"] = time.perf_counter()
        if out_path is not None:
            out_path.mkdir(parents=True, exist_ok=True)
            write_json(out_path / STUDY_FILE, manifest)
        if todo:
            size = batch_size or default_batch_size(len(todo), ex.slots)
            by_index = dict(zip(todo, params, strict=True))
            bar = ProgressReporter(samples, "robust", unit="sim", initial=samples - len(todo),
                                   enabled=progress)
            try:
                for recs in ex.run(make_batches(todo, params, size)):
                    for r in sorted(recs, key=lambda r: r["index"]):
                        rec = _sample_record(r, by_index[r["index"]])
                        if out_path is not None:
                            append_jsonl(out_path / SAMPLES_FILE, rec.to_json())
                        run.records.append(rec)
                    bar.update(len(recs))
            finally:
                bar.close()
        run.marks["end"] = time.perf_counter()
        run.executor = ex.describe()
    return run


def _sample_record(r: Mapping[str, Any], parameters: Any) -> SampleRecord:
    """One line of ``samples.jsonl`` from an executor's result and the sample's parameters
    (its values as the file holds them: lists, "nan")."""
    return SampleRecord.from_json(to_jsonable(
        {"index": r["index"], "status": r["status"], "parameters": parameters,
         "metrics": r.get("metrics", {}), "error": r.get("error")}))


def _read_log(path: Path, samples: int) -> list[SampleRecord]:
    """Records of ``samples.jsonl``; a torn last line (an interrupted write) is cut off so that
    appending continues on a line boundary; a line that is not a sample record of this study
    (its keys, an index in [0, samples)) is damage (ConfigError naming the line)."""
    if not path.exists():
        return []
    data = path.read_bytes()
    if data and not data.endswith(b"\n"):
        with open(path, "r+b") as fh:
            fh.truncate(data.rfind(b"\n") + 1)
    try:
        lines = read_jsonl(path, numbered=True)
    except ValueError as exc:
        raise ConfigError(f"--resume: {exc}; the study log is damaged") from exc
    records: list[SampleRecord] = []
    for line, obj in lines:
        index = obj.get("index") if isinstance(obj, dict) else None
        if isinstance(index, bool) or not isinstance(index, int) or not 0 <= index < samples:
            raise ConfigError(f"--resume: record {len(records) + 1} of {path} (line {line}) is "
                              f"not a sample of this study (index in [0, {samples})); the "
                              "study log is damaged")
        records.append(SampleRecord.from_json(obj, f"--resume: {path}, line {line}"))
    return records


def _as_model(scenario: Any) -> Model:
    """A Model as is; else the study model of the plant it is or names
    (:meth:`Plant.study_model <fracctl.problem.Plant.study_model>`: for the paper's robot its
    scenario's closed loop)."""
    if isinstance(scenario, Model):
        return scenario
    return as_plant(scenario).study_model()


def _manifest_model(entry: Any) -> Model:
    """The model of the ``model`` entry of ``study.json`` (for ``--resume``): the study model
    of the plant a registered plant kind loads from it."""
    if not isinstance(entry, Mapping):
        raise ConfigError(f"study.json has no model table (got {type(entry).__name__}); "
                          "resume the study from Python with the same model")
    try:
        kind = find_kind(entry)
    except ConfigError:
        raise ConfigError(f"study.json does not describe a study fracctl can rebuild (kind "
                          f"{entry.get('kind')!r}); resume it from Python with the same "
                          "model") from None
    return kind.load(entry).study_model()


def _scenario_uncertainty(model: Model) -> Any:
    own = getattr(model, "scenario_uncertainty", None)
    return own() if callable(own) else None


def read_study(out: str | os.PathLike) -> Mapping[str, Any]:
    """``study.json`` of a study directory (ConfigError when missing or damaged)."""
    return _load_manifest(Path(out))
