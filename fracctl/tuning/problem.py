"""The tuning problem of a :class:`~fracctl.scenario.Scenario`: its gains, its stability tests
and its simulations.

* :func:`scenario_params` / :func:`apply_params`: read and write the tunable controller
  parameters (``kd, kp, ki, gamma, c1, rho, epsilon``; :mod:`fracctl.controllers`).
* :class:`StabilityTests` / :func:`stability_margins`: the two tests every candidate must pass
  before it is simulated, both with :func:`fracctl.stability.check_stability`
  (commensurate-order test ``|arg w| > pi/(2m)``, eq (32)):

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
    "StabilityTests",
    "stability_margins",
    "MARGIN_KINDS",
    "make_evaluator",
    "METRIC_KEYS",
]

#: Controller fields the tuner may change (names of :class:`fracctl.controllers.ControllerConfig`).
TUNABLE: tuple[str, ...] = OUTER + INNER

#: Margins the tuner can compare with delta (see :class:`StabilityTests`).
MARGIN_KINDS: tuple[str, ...] = ("w", "s")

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


class StabilityTests:
    """Both stability tests of a scenario's controller, for any gains (module docstring).

    The per-joint plants, link inertias ``d`` and the task-space gain ``kappa`` come from
    :func:`fracctl.analysis.joint_models` once; each call only builds the two polynomials of
    the candidate's gains and checks them with :func:`fracctl.stability.check_stability`.

    Parameters
    ----------
    scenario : Scenario
    margin : {"w", "s"}
        Which margin of the report is compared with delta: ``"w"`` (default) the paper's rule,
        ``min |arg w| - pi/(2m)`` on the natural commensurate form; ``"s"`` the s-plane angle
        margin ``min |arg s| - pi/2``, which does not depend on m.
    inner : bool
        Add a third test, ``"inner"``: the linearised inner sliding-mode loop of every joint
        (motor, current feedback, SMC law inside its boundary layer; the quartic of
        :func:`fracctl.analysis.inner_loop_polynomial`, an integer-order polynomial, m = 1, so
        both margins are the s-plane angle ``min |arg s| - pi/2``).  It catches the inner-loop
        trap of notes section 5 (the ~92 Hz electromechanical mode pushed unstable by a large
        rho/epsilon or c1) before simulation.  The tuner switches it on when the space holds
        an inner-loop parameter (c1, rho, epsilon).
    """

    def __init__(self, scenario: Any, margin: str = "w", inner: bool = False,
                 **options: Any) -> None:
        from .. import analysis

        if margin not in MARGIN_KINDS:
            raise ConfigError(f"margin must be one of {MARGIN_KINDS}; got {margin!r}")
        self.margin = margin
        self.inner = bool(inner)
        self.options = options
        models, self.configuration = analysis.joint_models(scenario)
        self.plants = [plant for plant, _, _ in models]
        self.kappas = [outer.kappa for _, _, outer in models]
        self.estimates = [(g.R_hat, g.k_b_hat) for _, g, _ in models]
        self.reference = scenario_params(scenario)

    def polynomials(self, params: Mapping[str, float] | None = None) -> dict[str, Any]:
        """``{"paper": FOPolynomial, "true": [per joint], "inner": [per joint]}`` (inner only
        when switched on) for the gains."""
        from .. import analysis

        g = {**self.reference, **dict(params or {})}
        outer = [analysis.OuterGains(kd=g["kd"], kp=g["kp"], ki=g["ki"], gamma=g["gamma"],
                                     kappa=k) for k in self.kappas]
        polys: dict[str, Any] = {
            "paper": analysis.paper_polynomial(analysis.OuterGains(
                kd=g["kd"], kp=g["kp"], ki=g["ki"], gamma=g["gamma"])),
            "true": [analysis.flexible_loop_polynomial(p, o)
                     for p, o in zip(self.plants, outer, strict=True)],
        }
        if self.inner:
            from ..polynomial import FOPolynomial

            polys["inner"] = []
            for plant, (r_hat, kb_hat) in zip(self.plants, self.estimates, strict=True):
                gains = analysis.InnerGains(c1=g["c1"], rho=g["rho"], epsilon=g["epsilon"],
                                            R_hat=r_hat, k_b_hat=kb_hat)
                coef = analysis.inner_loop_polynomial(plant, gains)
                deg = len(coef) - 1
                polys["inner"].append(FOPolynomial.from_terms(
                    [(float(c), float(deg - i)) for i, c in enumerate(coef)]))
        return polys

    def __call__(self, params: Mapping[str, float] | None = None) -> dict[str, dict[str, Any]]:
        """``{"paper": {...}, "true": {...}}``: ``verdict`` ("stable" only when every
        polynomial of the test is), ``margin`` (the chosen kind, radians, smallest over the
        joints), ``margin_w``, ``margin_s``, ``sheets`` (m), ``polynomial`` (the worst joint's).
        """
        from ..stability import check_stability

        out: dict[str, dict[str, Any]] = {}
        for name, poly in self.polynomials(params).items():
            group = poly if isinstance(poly, list) else [poly]
            entries = []
            for p in group:
                try:
                    rep = check_stability(p, **self.options)
                    e = {"verdict": str(rep.verdict), "margin_w": float(rep.margin),
                         "margin_s": float(rep.margin_s), "sheets": rep.sheets}
                except FracctlError as exc:  # e.g. no commensurate form fine enough
                    e = {"verdict": "inconclusive", "margin_w": math.nan,
                         "margin_s": math.nan, "sheets": None, "reason": str(exc)}
                e["margin"] = e["margin_w"] if self.margin == "w" else e["margin_s"]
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


def stability_margins(scenario: Any, params: Mapping[str, float] | None = None,
                      margin: str = "w", **options: Any) -> dict[str, dict[str, Any]]:
    """Both stability tests of ``scenario`` with the gains ``params`` (:class:`StabilityTests`)."""
    return StabilityTests(scenario, margin=margin, **options)(params)


def make_evaluator(scenario: Any, *, workers: int | None = None):
    """A batch evaluator ``candidates -> [metrics dict | exception]`` for ``scenario``.

    Candidates are dicts of tunable parameters; every one is simulated with the scenario's
    compiled simulator (one binary per gamma, compiled once and reused), metrics only.
    """
    from .evaluate import BatchEvaluator

    return BatchEvaluator(scenario, workers=workers)
