"""The tuning problem of a :class:`~fracctl.scenario.Scenario`: its gains, its stability tests
and its simulations.

* :func:`scenario_params` / :func:`apply_params`: read and write the tunable controller
  parameters (``kd, kp, ki, gamma, c1, rho, epsilon``; :mod:`fracctl.controllers`).
* :func:`stability_margins`: the two tests every candidate must pass before it is simulated,
  both with :func:`fracctl.stability.check_stability` (commensurate-order test
  ``|arg w| > pi/(2m)``, eq (32)):

  ``paper``
      the paper's characteristic polynomial ``K_d s^(1+gamma) + K_p s + K_I`` (eq (33)/(55)),
      :func:`fracctl.analysis.paper_polynomial`;
  ``true``
      the true per-joint closed loop with an ideal inner loop and the joint's flexibility,
      ``d s^3 + K r kappa K_d s^(1+gamma) + K (1 + r kappa K_p) s + K r kappa K_I`` (notes
      section 4), :func:`fracctl.analysis.flexible_loop_polynomial`, for every joint (kappa =
      l / l_hat for the task-space law (50), d = d_jj at the centre of the reference circle);
      the reported margin is the smallest over the joints.

* :func:`make_evaluator`: the batch evaluator -- the simulator's compiled batch API, metrics
  accumulated inside the compiled loop, no signal arrays.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

from ..errors import ConfigError, FracctlError
from .space import INNER, OUTER

__all__ = [
    "TUNABLE",
    "scenario_params",
    "apply_params",
    "stability_polynomials",
    "stability_margins",
    "make_evaluator",
    "METRIC_KEYS",
]

#: Controller fields the tuner may change (names of :class:`fracctl.controllers.ControllerConfig`).
TUNABLE: tuple[str, ...] = OUTER + INNER

#: Metrics kept in every history record.
METRIC_KEYS: tuple[str, ...] = (
    "itae",
    "ts_error_max_ss_m",
    "ts_error_rms_ss_m",
    "js_error_max_ss_rad",
    "js_error_rms_ss_rad",
    "u_peak_V",
    "u_peak_ss_V",
    "v_demand_peak_V",
    "saturated_fraction",
    "saturated_fraction_ss",
    "chatter",
    "diverged",
)


def scenario_params(scenario: Any) -> dict[str, float]:
    """The tunable parameters of a scenario's controller, ``{name: value}``."""
    c = scenario.controller
    return {name: float(getattr(c, name)) for name in TUNABLE}


def apply_params(scenario: Any, params: Mapping[str, float], *, name: str | None = None) -> Any:
    """A copy of ``scenario`` with the controller parameters ``params`` (validated)."""
    unknown = [k for k in params if k not in TUNABLE]
    if unknown:
        raise ConfigError(f"unknown controller parameter(s) {unknown}; tunable: {list(TUNABLE)}")
    controller = dataclasses.replace(scenario.controller,
                                     **{k: float(v) for k, v in params.items()})
    changes: dict[str, Any] = {"controller": controller}
    if name is not None:
        changes["name"] = name
    return dataclasses.replace(scenario, **changes)


def stability_polynomials(scenario: Any, params: Mapping[str, float] | None = None) -> dict:
    """``{"paper": FOPolynomial, "true": [FOPolynomial per joint]}`` for the given gains."""
    from .. import analysis

    scen = apply_params(scenario, params) if params else scenario
    c = scen.controller
    paper = analysis.paper_polynomial(
        analysis.OuterGains(kd=c.kd, kp=c.kp, ki=c.ki, gamma=c.gamma)
    )
    true = [analysis.flexible_loop_polynomial(plant, outer)
            for plant, outer in _joint_models(scen)]
    return {"paper": paper, "true": true}


def _joint_models(scen: Any) -> list[tuple[Any, Any]]:
    """(JointPlant, OuterGains) per joint, from :func:`fracctl.analysis.joint_models`."""
    from .. import analysis

    models = analysis.joint_models(scen)
    out = []
    for m in models:
        plant = getattr(m, "plant", None)
        outer = getattr(m, "outer", None)
        if plant is None and isinstance(m, tuple | list):
            plant, outer = m[0], m[-1]
        out.append((plant, outer))
    return out


def _report_entry(report: Any) -> dict[str, Any]:
    margin = float(report.margin) if report.margin is not None else math.nan
    return {
        "verdict": str(report.verdict),
        "margin": margin,
        "sheets": report.sheets,
        "method": getattr(report, "method", None),
    }


def stability_margins(scenario: Any, params: Mapping[str, float] | None = None,
                      **options: Any) -> dict[str, dict[str, Any]]:
    """Both stability tests of a candidate (module docstring).

    Returns
    -------
    dict
        ``{"paper": {...}, "true": {...}}``, each with ``verdict`` (``"stable"`` only when
        every polynomial of the test is stable), ``margin`` (radians; the smallest over the
        joints), ``sheets`` (m), ``method`` and ``polynomial`` (text, the worst joint's).
    """
    from ..stability import check_stability

    polys = stability_polynomials(scenario, params)
    out: dict[str, dict[str, Any]] = {}
    for name, poly in polys.items():
        group = poly if isinstance(poly, list) else [poly]
        entries = []
        for p in group:
            try:
                rep = check_stability(p, **options)
                e = _report_entry(rep)
            except FracctlError as exc:  # e.g. no commensurate form fine enough
                e = {"verdict": "inconclusive", "margin": math.nan, "sheets": None,
                     "method": None, "reason": str(exc)}
            e["polynomial"] = str(p)
            entries.append(e)
        worst = min(entries, key=lambda e: e["margin"] if math.isfinite(e["margin"])
                    else -math.inf)
        verdict = "stable" if all(e["verdict"] == "stable" for e in entries) else next(
            e["verdict"] for e in entries if e["verdict"] != "stable")
        out[name] = {**worst, "verdict": verdict}
        if len(entries) > 1:
            out[name]["joints"] = [e["margin"] for e in entries]
    return out


def make_evaluator(scenario: Any, *, workers: int | None = None):
    """A batch evaluator ``candidates -> [metrics dict | exception]`` for ``scenario``.

    Candidates are dicts of tunable parameters; every one is simulated with the scenario's
    compiled simulator (one binary per gamma, compiled once and reused), metrics only.
    """
    from .evaluate import BatchEvaluator

    return BatchEvaluator(scenario, workers=workers)
