"""The stability gates of the paper's controller: tests every tuning candidate must pass.

:class:`StabilityTests` checks, with :func:`fracctl.stability.check_stability` (commensurate
test ``|arg w| > pi/(2m)``, eq (32)), the paper's polynomial (eq (33)), the true per-joint loop
with the joint's flexibility (``docs/paper-notes.md §4``), the full linearised joint loop with
the inner sliding-mode loop (§5) and, when c1, rho or epsilon are searched, the inner loop
alone; the polynomials come from :mod:`fracctl.design`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from ..errors import ConfigError, FracctlError
from ._params import tunable_values

__all__ = ["StabilityTests", "stability_margins", "MARGIN_KINDS"]

#: Margins the tuner can compare with delta (see :class:`StabilityTests`).
MARGIN_KINDS: tuple[str, ...] = ("w", "s")


class StabilityTests:
    """The stability tests of a scenario's controller, for any gains (module docstring).

    The per-joint plants, link inertias ``d`` and the task-space gain ``kappa`` come from
    :func:`fracctl.design.joint_models` once; each call only builds the candidate's
    polynomials and checks them with :func:`fracctl.stability.check_stability`.

    The tests (polynomial; margin; threshold):

    - ``paper``: ``K_d s^(1+gamma) + K_p s + K_I`` (eq (33)); w and s; ``delta``, ``delta_s``.
    - ``true``: ``d s^3 + K r kappa K_d s^(1+gamma) + K (1 + r kappa K_p) s + K r kappa K_I``
      (docs/paper-notes.md §4); w and s; ``delta``, ``delta_s``.
    - ``full``: inner SMC + motor + spring + link + outer law,
      :func:`fracctl.design.full_loop_polynomial`; s-plane; ``delta_full``.
    - ``inner``: the inner SMC loop alone (integer quartic, m = 1),
      :func:`fracctl.design.inner_loop_polynomial`; s-plane; ``delta_full``.

    ``paper`` and ``true`` are the two tests of the issue: the commensurate-order rule
    ``|arg w| > pi/(2m) + delta``.  ``full`` is what makes the search robust: raising K_d
    (or gamma) feeds the ~92 Hz electromechanical mode of the inner loop (docs/paper-notes.md §5),
    and the simulated voltage starts to chatter between +-v_max when that mode's s-plane
    angle margin falls below about 0.02 rad (paper-sim2: K_d = 440 -> 0.022, smooth; 460 ->
    0.017, 155 reversals/s); its w-plane margin cannot be held to ``delta`` (the inner loop's
    own damping caps it near 0.02 at m = 5 for the paper's gains), so it uses the s-plane
    margin and its own ``delta_full`` (default 0.03 rad).  ``inner`` is on when the space
    holds c1, rho or epsilon.

    Parameters
    ----------
    scenario : Scenario
    margin : {"w", "s"}
        Margin of ``paper`` and ``true`` compared with ``delta``: ``"w"`` (default) the
        paper's rule ``min |arg w| - pi/(2m)`` on the natural commensurate form; ``"s"`` the
        s-plane angle ``min |arg s| - pi/2``, which does not depend on m.
    delta : float
        Threshold of ``paper`` and ``true`` [rad].
    delta_s : float
        A second criterion of ``paper`` and ``true``: their s-plane angle margin must also
        reach ``delta_s`` (default 0.2 rad, damping ratio about 0.2: no less damped than the
        paper's own true loop, 0.209).  The w-plane margin of the paper's rule is the s-plane
        margin divided by m, so a fixed delta is a weaker damping requirement for a gamma with
        few sheets (gamma = 0.5, m = 2: 0.05 rad in w is 0.1 rad in s) and a stricter one for
        many (gamma = 0.55, m = 20: 1.0 rad); without this floor the search drifts to
        gamma = 0.5 with a lightly damped true loop.  0 switches it off.
    full, inner : bool
        Include the ``full`` (default) and ``inner`` tests.
    delta_full : float
        Threshold of ``full`` and ``inner`` (s-plane angle margin) [rad].
    **options
        Passed to :func:`~fracctl.stability.check_stability`.
    """

    def __init__(self, scenario: Any, margin: str = "w", *, delta: float = 0.05,
                 delta_s: float = 0.2, full: bool = True, inner: bool = False,
                 delta_full: float = 0.03, **options: Any) -> None:
        from .._support.validate import positive, real
        from . import design

        if margin not in MARGIN_KINDS:
            raise ConfigError(f"margin must be one of {MARGIN_KINDS}; got {margin!r}")
        self.margin = margin
        self.delta = positive("delta", delta)
        self.delta_s = real("delta_s", delta_s)
        if not 0 <= self.delta_s < math.pi / 2:
            raise ConfigError(f"delta_s must be in [0, pi/2) radians; got {delta_s!r}")
        self.delta_full = positive("delta_full", delta_full)
        self.full = bool(full)
        self.inner = bool(inner)
        from ..errors import UnknownOptionError
        from ..stability import DEFAULTS

        unknown = sorted(set(options) - set(DEFAULTS) - {"sheets", "method"})
        if unknown:  # refused here, not at the first candidate
            raise UnknownOptionError(
                f"StabilityTests got unknown keyword(s) {unknown}; it takes margin, delta, "
                f"delta_s, full, inner, delta_full and the options of check_stability "
                f"({', '.join(sorted(DEFAULTS))}, sheets, method)")
        self.options = options
        models, self.configuration = design.joint_models(scenario)
        self.plants = [plant for plant, _, _ in models]
        self.kappas = [outer.kappa for _, _, outer in models]
        self.estimates = [(g.R_hat, g.kb_hat) for _, g, _ in models]
        self.reference = tunable_values(scenario)

    def kinds(self) -> dict[str, tuple[str, float]]:
        """``{test: (margin kind, threshold)}`` of the tests switched on."""
        out = {"paper": (self.margin, self.delta), "true": (self.margin, self.delta)}
        if self.full:
            out["full"] = ("s", self.delta_full)
        if self.inner:
            out["inner"] = ("s", self.delta_full)
        return out

    def polynomials(self, params: Mapping[str, float] | None = None) -> dict[str, Any]:
        """``{"paper": FOPolynomial, "true": [per joint], "full": [...], "inner": [...]}``
        (the tests switched on) for the gains."""
        from . import design

        g = {**self.reference, **dict(params or {})}
        outer = [design.OuterGains(kd=g["kd"], kp=g["kp"], ki=g["ki"], gamma=g["gamma"],
                                     kappa=k) for k in self.kappas]
        polys: dict[str, Any] = {
            "paper": design.paper_polynomial(design.OuterGains(
                kd=g["kd"], kp=g["kp"], ki=g["ki"], gamma=g["gamma"])),
            "true": [design.flexible_loop_polynomial(p, o)
                     for p, o in zip(self.plants, outer, strict=True)],
        }
        if not (self.full or self.inner):
            return polys
        inner = [design.InnerGains(c1=g["c1"], rho=g["rho"], epsilon=g["epsilon"],
                                     R_hat=r_hat, kb_hat=kb_hat)
                 for r_hat, kb_hat in self.estimates]
        if self.full:
            polys["full"] = [design.full_loop_polynomial(p, i, o)
                             for p, i, o in zip(self.plants, inner, outer, strict=True)]
        if self.inner:
            from ..polynomial import FOPolynomial

            polys["inner"] = []
            for plant, gains in zip(self.plants, inner, strict=True):
                coef = design.inner_loop_polynomial(plant, gains)
                deg = len(coef) - 1
                polys["inner"].append(FOPolynomial.from_terms(
                    [(float(c), float(deg - i)) for i, c in enumerate(coef)]))
        return polys

    def __call__(self, params: Mapping[str, float] | None = None) -> dict[str, dict[str, Any]]:
        """``{test: {...}}`` with ``verdict`` ("stable" only when every joint's polynomial
        is), ``margin`` (the test's kind, radians, smallest over the joints), ``threshold``,
        ``kind``, ``margin_w``, ``margin_s``, ``sheets`` (m) and ``polynomial`` (the worst
        joint's).
        """
        from ..stability import check_stability

        kinds = self.kinds()
        out: dict[str, dict[str, Any]] = {}
        for name, poly in self.polynomials(params).items():
            kind, threshold = kinds[name]
            group = poly if isinstance(poly, list) else [poly]
            entries: list[dict[str, Any]] = []
            for p in group:
                try:
                    rep = check_stability(p, **self.options)
                    e: dict[str, Any] = {"verdict": str(rep.verdict), "margin_w": float(rep.margin),
                         "margin_s": float(rep.margin_s), "sheets": rep.sheets}
                except FracctlError as exc:  # e.g. no commensurate form fine enough
                    e = {"verdict": "inconclusive", "margin_w": math.nan,
                         "margin_s": math.nan, "sheets": None, "reason": str(exc)}
                e["margin"] = e["margin_w"] if kind == "w" else e["margin_s"]
                e["polynomial"] = str(p)
                entries.append(e)
            worst = min(entries, key=lambda e: e["margin"] if math.isfinite(e["margin"])
                        else -math.inf)
            verdict = "stable" if all(e["verdict"] == "stable" for e in entries) else next(
                e["verdict"] for e in entries if e["verdict"] != "stable")
            out[name] = {**worst, "verdict": verdict, "kind": kind, "threshold": threshold}
            # every criterion on the smallest value over the joints
            lowest = {k: min((e[k] for e in entries),
                             key=lambda v: v if math.isfinite(v) else -math.inf)
                      for k in ("margin_w", "margin_s")}
            crit = [{"name": f"margin_{kind}", "value": lowest[f"margin_{kind}"],
                     "threshold": threshold}]
            if name in ("paper", "true") and self.delta_s > 0:
                crit.append({"name": "margin_s", "value": lowest["margin_s"],
                             "threshold": self.delta_s})
            out[name]["criteria"] = crit
            if len(entries) > 1:
                out[name]["joints"] = [e["margin"] for e in entries]
        return out


def stability_margins(scenario: Any, params: Mapping[str, float] | None = None,
                      margin: str = "w", **options: Any) -> dict[str, dict[str, Any]]:
    """The stability tests of ``scenario`` with the gains ``params`` (:class:`StabilityTests`;
    ``options`` go to its constructor)."""
    return StabilityTests(scenario, margin=margin, **options)(params)
