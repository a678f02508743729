"""``identify(t, u, y, model=...)``: the time-domain identification of one record.

Data (:mod:`._data`) -> for each template (:mod:`._templates`) a multi-start bounded fit
(:mod:`._fit`) of the held-input response (:mod:`._simulate`) -> the candidate the named
information criterion prefers -> its standard errors, intervals, fit figures, validation on the
held-out part and the ``--plant-uncertainty`` box (:mod:`._uncertainty`).
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Mapping
from typing import Any

import numpy as np

from .._support.validate import choice, in_range, integer
from ..errors import ConfigError
from ._data import IdentificationData, prepare
from ._fit import Fit, fit_template
from ._result import IdentificationResult
from ._simulate import Simulator
from ._starts import step_features
from ._templates import BUILTIN, Template, template
from ._uncertainty import (
    bootstrap,
    covariance,
    criteria,
    fit_percent,
    intervals,
    plant_uncertainty,
    rmse,
)

__all__ = ["identify", "DEFAULT_TEMPLATES", "ConvergenceWarning", "SAMPLES_PER_PARAMETER"]

#: Templates fitted when none is named (the criterion picks one).
DEFAULT_TEMPLATES = ("fopdt", "fo1", "fo2")
#: A fit needs at least this many samples per free parameter.
SAMPLES_PER_PARAMETER = 10


class ConvergenceWarning(UserWarning):
    """The chosen fit stopped on its evaluation budget; the result holds its best point."""


def _templates(model: Any, free: Any, bounds: Any, start: Any) -> list[Template]:
    if model is None:
        if free is not None:
            raise ConfigError("free parameters need a model template text (model=...)")
        return [template(m, bounds=_only(bounds, m), start=_only(start, m))
                for m in DEFAULT_TEMPLATES]
    if not isinstance(model, str):
        raise ConfigError(f"model must be fopdt, fo1, fo2 or transfer-function text; got "
                          f"{model!r}")
    return [template(model.strip(), free, bounds, start)]


def _only(values: Mapping | None, name: str) -> dict:
    """Bounds or starts meant for the default run: those of the template's parameters."""
    return {k: v for k, v in (values or {}).items() if k in BUILTIN[name][1]}


def _check_samples(tmpl: Template, n: int) -> str | None:
    need = SAMPLES_PER_PARAMETER * len(tmpl.params)
    if n < need:
        return (f"{n} samples for the {len(tmpl.params)} parameters of {tmpl.name} (at least "
                f"{SAMPLES_PER_PARAMETER} per parameter: {need})")
    return None


def _candidate(tmpl: Template, fit: Fit, n: int) -> dict[str, Any]:
    return {"template": tmpl.name, "model": tmpl.model_text(fit.x),
            "params": dict(zip(tmpl.params, fit.x.tolist(), strict=True)),
            "rmse": rmse(fit.residual), **criteria(fit.residual, len(tmpl.params)),
            "converged": fit.converged, "evaluations": fit.nfev}


def _fit_all(tmpls: list[Template], data: IdentificationData, sim: Any,
             max_evaluations: int | None, features: dict[str, float] | None = None,
             ) -> tuple[list[dict], list[tuple[Template, Fit]]]:
    """Fit every template (fo2 starting from fo1's optimum); templates with too few samples
    are skipped with the reason (an error when none is left)."""
    feats = step_features(data.t, data.u, data.y) if features is None else features
    candidates: list[dict] = []
    fits: list[tuple[Template, Fit]] = []
    fo1_x = None
    for tmpl in tmpls:
        why = _check_samples(tmpl, data.n)
        if why is not None:
            if len(tmpls) == 1:
                raise ConfigError(f"too few samples to identify: {why}")
            candidates.append({"template": tmpl.name, "skipped": why})
            continue
        t0 = time.perf_counter()
        fit = fit_template(tmpl, sim, data.y, feats, base=fo1_x if tmpl.name == "fo2" else None,
                           max_evaluations=max_evaluations)
        if tmpl.name == "fo1":
            fo1_x = fit.x
        candidates.append({**_candidate(tmpl, fit, data.n),
                           "seconds": round(time.perf_counter() - t0, 3)})
        fits.append((tmpl, fit))
    if not fits:
        raise ConfigError("too few samples to identify: " + "; ".join(
            c["skipped"] for c in candidates))
    return candidates, fits


def _validation(tmpl: Template, x: np.ndarray, full: IdentificationData,
                stop: int) -> tuple[dict, dict]:
    """Figures on the held-out samples: the model simulated over the whole record (its state
    carries over from the estimation part), compared after ``stop``."""
    y_all = Simulator(full.t, full.u, full.uniform).response(tmpl.build(x))
    y, ym = full.y[stop:], y_all[stop:]
    return ({"rmse": rmse(ym - y), "fit_percent": fit_percent(y, ym),
             "samples": int(full.n - stop), "from_time": float(full.t[stop])},
            {"t_validation": full.t[stop:], "y_validation": ym, "y_held_out": y})


def identify(t: Any, u: Any, y: Any, model: str | None = None, *, free: Any = None,
             bounds: Mapping[str, tuple[float, float]] | None = None,
             start: Mapping[str, float] | None = None, criterion: str = "aic",
             split: float | None = None, input_baseline: float | None = None,
             output_baseline: float | None = None, dropna: bool = False,
             bootstrap_samples: int = 0, seed: int = 0, max_evaluations: int | None = None,
             names: dict | None = None) -> IdentificationResult:
    """Identify an FO model from a record of input ``u`` and output ``y`` at times ``t``.

    Parameters
    ----------
    t, u, y : array_like
        Times [s] (strictly increasing; non-uniform allowed), input and output. The first
        samples are the operating point unless the baselines are given.
    model : str, optional
        ``fopdt``, ``fo1``, ``fo2`` or transfer-function text with the names of ``free``.
        Default: all three templates, the one ``criterion`` prefers kept.
    free : str or sequence of str, optional
        Free parameters of a text template, with optional bounds: ``"K,a,alpha=0.1:2,L"``.
    bounds, start : mapping, optional
        Bounds ``{name: (low, high)}`` and starting values ``{name: value}``.
    criterion : {"aic", "bic"}
        The information criterion that chooses among templates.
    split : float, optional
        Fraction of the record (from its start) to fit; the rest validates.
    input_baseline, output_baseline : float, optional
        The operating point (default: the first samples).
    dropna : bool
        Drop rows with NaN or infinite samples instead of refusing them.
    bootstrap_samples : int
        Parametric-bootstrap refits (0: none); ``seed`` seeds them.
    max_evaluations : int, optional
        Model evaluations per start (default :data:`fracctl.identify._fit.DEFAULT_MAX_EVALUATIONS`).
    names : dict, optional
        Column names for messages and reports (``time``, ``input``, ``output``).

    Returns
    -------
    IdentificationResult
        ``converged`` is False (and a :class:`ConvergenceWarning` issued) when the chosen
        fit stopped on its budget; the result then holds its best point.
    """
    t_start = time.perf_counter()
    criterion = choice("criterion", criterion, ("aic", "bic"))
    full = prepare(t, u, y, input_baseline=input_baseline, output_baseline=output_baseline,
                   dropna=dropna, names=names)
    stop = full.n
    if split is not None:
        frac = in_range("split", split, 0.0, 1.0)
        stop = int(np.floor(frac * full.n))
    data = full.part(stop) if stop < full.n else full
    if stop < full.n and data.n < 3:
        raise ConfigError(f"split {split:g} leaves {data.n} samples to fit")
    tmpls = _templates(model, free, bounds, start)
    sim = Simulator(data.t, data.u, data.uniform)
    candidates, fits = _fit_all(tmpls, data, sim, max_evaluations)
    tmpl, fit = min(fits, key=lambda tf: criteria(tf[1].residual, len(tf[0].params))[criterion])
    cov = covariance(fit.residual, fit.jac)
    se, ci = intervals(fit.x, cov, data.n, tmpl.lower, tmpl.upper)
    crit = criteria(fit.residual, len(tmpl.params))
    y_model = data.y + fit.residual
    info: dict[str, Any] = {
        "samples": data.n, "treatment": sim.treatment,
        "input_baseline": full.input_baseline, "output_baseline": full.output_baseline,
        "dropped_rows": full.dropped, "columns": full.names, "evaluations": fit.nfev,
        "starts": fit.starts, "solver": fit.message,
    }
    if bootstrap_samples:
        n_boot = integer("bootstrap samples", bootstrap_samples, 2)
        sigma = float(np.sqrt(fit.residual @ fit.residual / max(data.n - fit.x.size, 1)))
        feats = step_features(data.t, data.u, data.y)

        def refit(yb: np.ndarray, x0: np.ndarray) -> np.ndarray:
            return fit_template(tmpl, sim, yb, feats, x0=x0, max_evaluations=max_evaluations).x

        boot = bootstrap(refit, y_model, sigma, fit.x, n_boot, seed)
        info["bootstrap"] = {**boot, "stderr": dict(zip(tmpl.params, boot["stderr"],
                                                        strict=True)),
                             "ci95": dict(zip(tmpl.params, boot["ci95"], strict=True))}
    validation, extra = _validation(tmpl, fit.x, full, stop) if stop < full.n else (None, {})
    info["seconds"] = round(time.perf_counter() - t_start, 3)
    result = IdentificationResult(
        model=tmpl.model_text(fit.x), template=tmpl.name,
        params=dict(zip(tmpl.params, fit.x.tolist(), strict=True)),
        stderr=dict(zip(tmpl.params, se.tolist(), strict=True)),
        ci95={k: list(v) for k, v in zip(tmpl.params, ci.tolist(), strict=True)},
        rmse=rmse(fit.residual), fit_percent=fit_percent(data.y, y_model), aic=crit["aic"],
        bic=crit["bic"], criterion=criterion,
        validation=validation,
        candidates=tuple(candidates), plant_uncertainty=plant_uncertainty(tmpl, fit.x, ci),
        converged=fit.converged, domain="time", info=info,
        series={"t": data.t, "u": data.u, "y": data.y, "y_model": y_model,
                "baseline": full.output_baseline, **extra},
    )
    if not fit.converged:
        warnings.warn(f"the {tmpl.name} fit did not converge ({fit.message}); the result holds "
                      "its best point", ConvergenceWarning, stacklevel=2)
    return result
