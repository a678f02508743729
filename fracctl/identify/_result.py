"""The result of an identification: the model, what the fit leaves uncertain, the candidates,
and the files of ``fracctl identify`` (identification.json, model.toml, figures, summary.md)."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["IdentificationResult", "MODEL_FILE", "RESULT_FILE", "fitted_uncertainty"]

#: File names of a run (DESIGN.md: fixed).
RESULT_FILE = "identification.json"
MODEL_FILE = "model.toml"
SUMMARY_FILE = "summary.md"


@dataclass(frozen=True, eq=False)
class IdentificationResult:
    """A fitted model and its uncertainty (:func:`fracctl.identify`).

    Attributes
    ----------
    model : str
        The transfer function as text (:func:`fracctl.fotf.parse_tf` and ``tune --plant``
        read it).
    template : str
        ``fopdt``, ``fo1``, ``fo2`` or ``text``.
    params, stderr : dict
        Estimates and their standard errors by name.
    ci95 : dict
        95 % intervals ``[low, high]`` by name.
    rmse, fit_percent : float
        Residual RMSE (units of the output) and MATLAB ``compare``'s NRMSE fit [%] on the
        estimation data.
    aic, bic : float
        Information criteria of the chosen model; ``criterion`` names the one that chose.
    validation : dict or None
        ``rmse`` and ``fit_percent`` on the held-out part (``split``), with its sample count.
    candidates : tuple of dict
        Every template tried: ``template``, ``model``, ``rmse``, ``aic``, ``bic``,
        ``converged`` (or ``skipped`` with the reason).
    plant_uncertainty : str or None
        The 95 % box as a ``fracctl tune --plant-uncertainty`` text.
    converged : bool
        Whether the chosen fit met its tolerances.
    domain : str
        ``time`` or ``frequency``.
    info : dict
        Everything else worth keeping: the sample treatment, baselines, evaluations, timings,
        the bootstrap.
    series : dict
        Arrays for the figures: ``t, u, y, y_model`` (time) or ``omega, response, model``.
    """

    model: str
    template: str
    params: dict
    stderr: dict
    ci95: dict
    rmse: float
    fit_percent: float
    aic: float
    bic: float
    criterion: str
    validation: dict | None
    candidates: tuple
    plant_uncertainty: str | None
    converged: bool
    domain: str = "time"
    info: dict = field(default_factory=dict)
    series: dict = field(default_factory=dict, repr=False)

    @property
    def transfer_function(self) -> Any:
        """The model as an :class:`~fracctl.fotf.FOTransferFunction`."""
        from ..fotf import parse_tf

        return parse_tf(self.model)

    def lti_uncertainty(self) -> Any:
        """The fitted 95 % box as an :class:`~fracctl.lti.LTIUncertainty`
        (what ``--plant-uncertainty from-fit`` reads); None when an interval is unbounded."""
        if self.plant_uncertainty is None:
            return None
        from ..lti import LTIUncertainty

        kw: dict[str, Any] = {}
        for part in self.plant_uncertainty.split(","):
            name, _, value = part.partition("=")
            if name == "delay":
                lo, hi = value.split(":")
                kw["delay"] = (float(lo), float(hi))
            else:
                kw[name] = float(value) / 100.0
        return LTIUncertainty(**kw)

    def to_plant(self, controller: Any = "fopid", *, uncertain: bool = True,
                 horizon: float | None = None, samples: int | None = None,
                 name: str = "identified") -> Any:
        """The model as an :class:`~fracctl.lti.LTIPlant` under ``controller`` with the
        fitted uncertainty (``uncertain=False``: nominal); ``horizon`` and ``samples`` of its
        step responses (LTIPlant's defaults when None)."""
        from ..lti import LTIPlant

        given = {k: v for k, v in (("horizon", horizon), ("samples", samples)) if v is not None}
        return LTIPlant(self.model, controller, name=name, uncertainty=self.lti_uncertainty()
                        if uncertain else None, **given)

    def to_dict(self) -> dict[str, Any]:
        """identification.json (keys fixed by DESIGN.md; arrays left out)."""
        return {
            "model": self.model, "template": self.template, "domain": self.domain,
            "params": self.params, "stderr": self.stderr, "ci95": self.ci95,
            "rmse": self.rmse, "fit_percent": self.fit_percent, "aic": self.aic,
            "bic": self.bic, "criterion": self.criterion, "validation": self.validation,
            "candidates": list(self.candidates), "plant_uncertainty": self.plant_uncertainty,
            "converged": self.converged, **self.info,
        }

    def plot(self, kind: str = "fit") -> Any:
        """A matplotlib Figure: ``fit`` (data and model response), ``residuals`` (with their
        autocorrelation) or ``bode`` (the model with its 95 % band)."""
        from .._support.validate import choice
        from ._figures import FIGURES

        return FIGURES[choice("kind", kind, tuple(FIGURES))](self)

    def write(self, out: str | os.PathLike, *, figures: bool = True) -> dict[str, str]:
        """Write identification.json, model.toml, summary.md and the figures into ``out``
        (each file atomically); return ``{what: file name}``."""
        from .._support.io import write_json, write_text
        from ._figures import write_figures

        d = Path(out)
        files = {"model": MODEL_FILE}
        write_text(d / MODEL_FILE, model_toml(self))
        figs = write_figures(self, d) if figures else {}
        files.update(figs)
        write_text(d / SUMMARY_FILE, summary_markdown(self, figs))
        files["summary"] = SUMMARY_FILE
        write_json(d / RESULT_FILE, {**self.to_dict(), "files": {**files, "result": RESULT_FILE}})
        files["result"] = RESULT_FILE
        return files


def _toml_str(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def model_toml(r: IdentificationResult) -> str:
    """model.toml: ``[plant]`` as ``fracctl tune --plant`` reads it, ``[identification]``
    (template, criterion, fit figures) and ``[uncertainty]`` (the ``from-fit`` box)."""
    lines = ["# fracctl plant identified from data (fracctl identify)", "", "[plant]",
             f"transfer_function = {_toml_str(r.model)}", 'name = "identified"', "",
             "[identification]", f"template = {_toml_str(r.template)}",
             f"domain = {_toml_str(r.domain)}", f"criterion = {_toml_str(r.criterion)}",
             f"rmse = {r.rmse!r}", f"fit_percent = {r.fit_percent!r}",
             f"converged = {'true' if r.converged else 'false'}", ""]
    if r.plant_uncertainty is not None:
        lines += ["[uncertainty]", "# the 95 % intervals of the fit as a --plant-uncertainty box",
                  f"spec = {_toml_str(r.plant_uncertainty)}", ""]
    return "\n".join(lines)


def _fmt(v: float) -> str:
    return f"{v:.4g}" if np.isfinite(v) else str(v)


def summary_markdown(r: IdentificationResult, figures: dict[str, str]) -> str:
    """summary.md: the model, the parameter table, the fit figures and the candidates."""
    lines = ["# Identification", "", f"Model ({r.template}, chosen by {r.criterion.upper()}):",
             "", f"    {r.model}", ""]
    if not r.converged:
        lines += ["**The fit did not converge**: the best point is shown.", ""]
    lines += ["| parameter | estimate | std. error | 95 % interval |", "|---|---:|---:|---|"]
    for k, v in r.params.items():
        lo, hi = r.ci95[k]
        lines.append(f"| {k} | {_fmt(v)} | {_fmt(r.stderr[k])} | [{_fmt(lo)}, {_fmt(hi)}] |")
    lines += ["", f"RMSE {_fmt(r.rmse)}, fit {r.fit_percent:.2f} % (NRMSE, as MATLAB compare)"]
    if r.validation:
        v = r.validation
        lines.append(f"; on the held-out {v['samples']} samples: RMSE {_fmt(v['rmse'])}, fit "
                     f"{v['fit_percent']:.2f} %")
    if r.plant_uncertainty:
        lines += ["", f"Plant uncertainty for tuning: `--plant-uncertainty {r.plant_uncertainty}`"
                  " (`fracctl tune --plant model.toml --plant-uncertainty from-fit`)"]
    if r.info.get("treatment"):
        lines += ["", f"Samples: {r.info['treatment']}."]
    lines += ["", "| template | model | RMSE | AIC | BIC |", "|---|---|---:|---:|---:|"]
    for c in r.candidates:
        if "skipped" in c:
            lines.append(f"| {c['template']} | skipped: {c['skipped']} | | | |")
        else:
            lines.append(f"| {c['template']} | `{c['model']}` | {_fmt(c['rmse'])} | "
                         f"{c['aic']:.1f} | {c['bic']:.1f} |")
    for name, file in figures.items():
        lines += ["", f"![{name}]({file})"]
    return "\n".join(lines) + "\n"


def fitted_uncertainty(path: str | os.PathLike | None) -> str:
    """The ``[uncertainty] spec`` of a model.toml written by ``fracctl identify``: what
    ``fracctl tune --plant DIR/model.toml --plant-uncertainty from-fit`` designs for.

    Raises
    ------
    ConfigError
        No plant file, or one without that table (not written by identify, or a fit whose
        intervals were unbounded).
    """
    import tomllib

    from .._support.io import read_text
    from ..errors import ConfigError

    if path is None or not str(path).endswith(".toml") or not Path(path).is_file():
        raise ConfigError("--plant-uncertainty from-fit needs --plant DIR/model.toml, the "
                          f"model file of fracctl identify; got --plant {path!r}")
    try:
        data = tomllib.loads(read_text(path, "plant file"))
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"plant file {os.fspath(path)!r} is not valid TOML: {exc}") from None
    spec = data.get("uncertainty", {}).get("spec") if isinstance(
        data.get("uncertainty"), dict) else None
    if not isinstance(spec, str):
        raise ConfigError(f"{os.fspath(path)!r} has no [uncertainty] spec: it was not written "
                          "by fracctl identify, or the fit left an interval unbounded; give "
                          "--plant-uncertainty coefficients=PCT,orders=PCT,delay=LO:HI")
    return spec
