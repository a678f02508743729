"""An FO transfer function under an FO-PID controller, as a :class:`~fracctl.plants.Plant`.

:class:`LTIPlant` holds the plant G(s) (any proper FO transfer function, delay allowed, open-loop
unstable allowed: feedback is there to stabilise it), the controller (:class:`FOPID`, one of
four forms) and the evaluation horizon. Its tunable parameters are the form's free ones
(``kp, ki, lambda, kd, mu``); its gate is :func:`~fracctl.lti._loop.loop_gate` (stability
of the characteristic pseudo-polynomial, or the argument principle with a delay, before any
time response); its evaluator scores candidates on the exact closed-loop step response
(:func:`~fracctl.lti._loop.loop_metrics`); its file is a small TOML (``[plant]``,
``[controller]``, ``[evaluation]``) that :func:`load_lti` and ``fracctl tune --plant FILE``
read back. Robust tuning samples :attr:`LTIPlant.uncertainty` (:mod:`fracctl.lti._uncertainty`).
"""

from __future__ import annotations

import dataclasses
import math
import os
import tomllib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._support.validate import real
from ..errors import ConfigError, FracctlError, ParseError
from ..execution import outcome_failed, outcome_ok
from ..execution.tasks import describe_error
from ._fopid import FOPID, FORMS, check_form
from ._loop import METRICS, UNITS, loop_gate, loop_metrics, loop_responses

if TYPE_CHECKING:
    from ..problem._plant import Plant

__all__ = ["LTIPlant", "LTIEvaluator", "LTIRun", "load_lti", "DEFAULT_HORIZON",
           "DEFAULT_SAMPLES", "DEFAULT_MARGIN", "as_transfer_function"]

#: Default evaluation horizon [s] and samples of the exact step responses.
DEFAULT_HORIZON = 20.0
DEFAULT_SAMPLES = 2000
#: Default s-plane angle margin [rad] of the closed-loop poles (damping ratio >= sin 0.1).
DEFAULT_MARGIN = 0.1
#: Resolution omega_gc h of the search's evaluations (:func:`~fracctl.lti._loop.
#: loop_metrics`; the reported metrics use the default 0.05): ITAE within 3e-4 (relative) of
#: the reported value on FOMCON's plants, at a quarter of the samples for a fast loop.
SEARCH_RESOLUTION = 0.2
#: Starting controller of each form.
_START = {"kp": 1.0, "ki": 1.0, "lambda": 1.0, "kd": 0.5, "mu": 0.5}


def as_transfer_function(plant: Any) -> Any:
    """A proper FO transfer function from text (:func:`fracctl.fotf.parse.parse_tf`), an
    FOTransferFunction or a python-control system; ConfigError if improper."""
    from .._support.limits import check_plant_size
    from ..fotf import as_fotf
    from ..fotf.parse import parse_tf

    G = parse_tf(plant) if isinstance(plant, str) else as_fotf(plant)
    if not G.is_proper:
        raise ConfigError(f"the plant must be a proper transfer function (deg N <= deg D); "
                          f"got {G} (deg N = {G.num.degree:g} > deg D = {G.den.degree:g})")
    if G.num.is_zero:
        raise ConfigError("the plant must not be 0")
    check_plant_size(G)
    return G


def _default_parameters(G: Any) -> dict[str, Any]:
    from ..problem._space import Parameter

    rel = G.den.degree - G.num.degree  # C G must stay proper: mu <= relative degree
    mu_hi = min(1.5, rel - 0.05) if G.delay else min(1.5, rel)
    out = {
        "kp": Parameter("kp", 1e-2, 1e2, "log"),
        "ki": Parameter("ki", 1e-2, 1e2, "log"),
        "lambda": Parameter("lambda", 0.5, 1.5, "linear", digits=4, domain=(0.0, 2.0001)),
        "kd": Parameter("kd", 1e-2, 1e2, "log"),
    }
    if mu_hi > 0.06:
        out["mu"] = Parameter("mu", 0.05, round(mu_hi, 2), "linear", digits=4,
                              domain=(0.0, 2.0001))
    return out


@dataclasses.dataclass(frozen=True)
class LTIEvaluator:
    """Evaluator spec (picklable): ``build()`` returns ``evaluate([values, ...])``.

    Each entry holds controller parameters (and, for robust runs, the plant's uncertain
    values, :meth:`LTIPlant.with_parameters`); the result is :func:`loop_metrics` of that loop
    at the search's resolution :data:`SEARCH_RESOLUTION`.
    """

    plant: LTIPlant
    key: str = ""

    def __post_init__(self) -> None:
        if not self.key:
            object.__setattr__(self, "key", f"lti:{self.plant.to_json()}")

    def build(self) -> Any:
        """``evaluate(entries) -> [outcome, ...]``."""
        base = self.plant

        def one(values: Mapping[str, Any]) -> dict[str, Any]:
            try:
                return outcome_ok(base.with_parameters(values).metrics(SEARCH_RESOLUTION))
            except FracctlError as exc:  # this candidate only
                return outcome_failed(str(exc))
            except ArithmeticError as exc:
                return outcome_failed(describe_error(exc))

        def evaluate(entries: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
            return [one(v) for v in entries]

        return evaluate


@dataclasses.dataclass(frozen=True, eq=False)
class LTIRun:
    """One evaluation with signals: ``metrics``, time ``t``, output ``y``, effort ``u``."""

    metrics: dict
    t: np.ndarray
    y: np.ndarray
    u: np.ndarray
    plant: LTIPlant


class LTIPlant:
    """An FO plant G(s) under an FO-PID controller (module docstring).

    Parameters
    ----------
    plant : str, FOTransferFunction or control system
        G(s), e.g. ``"1/(0.8s^2.2+0.5s^0.9+1)"`` or ``"exp(-0.1s)/(s+1)"``.
    controller : str, FOPID or mapping
        A form name (:data:`~fracctl.lti._fopid.FORMS`; starting values kp = ki = 1,
        lambda = 1, kd = mu = 0.5), an :class:`FOPID`, or its dict.
    horizon : float
        Horizon [s] of the step responses that the metrics integrate (default 20 s).
    samples : int
        Samples of the responses (default 2000).
    margin : float
        Required s-plane angle margin [rad] of the gate (no delay; default 0.1).
    name : str
        Shown in reports and directory names.
    uncertainty : LTIUncertainty, optional
        Plant uncertainty (:mod:`fracctl.lti._uncertainty`). With it, ``fracctl.tune``
        designs robustly by default (:mod:`fracctl.lti._robust`: the gate over the
        box, the risk over a plant set, the certification), and ``fracctl.robust`` samples it.
    """

    record_metrics: tuple[str, ...] | None = (*METRICS, "gradients")
    #: The search of :func:`fracctl.tune` for this plant (:mod:`fracctl.tuning.search`):
    #: restarts from the stability region polished with the loop's exact gradients, after a
    #: Sobol' design of ``search_initial`` points.
    search_strategy: str = "multistart"
    search_initial: int | None = 64
    #: Candidates of a run by default (``fracctl tune --plant`` and ``fracctl.tune``).
    default_budget: int | None = 400
    #: Unit of each metric of the loop's unit-step response (the reports read it).
    metric_units: Mapping[str, str] = UNITS

    def __init__(self, plant: Any, controller: Any = "fopid", *, horizon: float = DEFAULT_HORIZON,
                 samples: int = DEFAULT_SAMPLES, margin: float = DEFAULT_MARGIN,
                 name: str = "plant", uncertainty: Any = None) -> None:
        from .._support.validate import integer

        self.G = as_transfer_function(plant)
        if isinstance(controller, str):
            form = check_form(controller)
            controller = FOPID(form, **{("lam" if k == "lambda" else k): v
                                        for k, v in _START.items()})
        elif isinstance(controller, Mapping):
            controller = FOPID.from_dict(dict(controller))
        if not isinstance(controller, FOPID):
            raise ConfigError(f"controller must be a form name ({', '.join(FORMS)}), an FOPID "
                              f"or its dict; got {controller!r}")
        self.controller = controller
        self.horizon = real("horizon", horizon)
        if not 0 < self.horizon < math.inf:
            raise ConfigError(f"horizon must be a time > 0 s; got {horizon!r}")
        self.samples = integer("samples", samples, 16)
        if self.samples > 1_000_000:
            raise ConfigError(f"samples must be <= 1000000 per response; got {self.samples}")
        self.margin = real("margin", margin)
        if not 0 <= self.margin < math.pi / 2:
            raise ConfigError(f"margin must be in [0, pi/2) radians; got {margin!r}")
        self.name = str(name)
        from ._uncertainty import LTIUncertainty

        if uncertainty is not None and not isinstance(uncertainty, LTIUncertainty):
            raise ConfigError(f"uncertainty must be an LTIUncertainty; got {uncertainty!r}")
        self.lti_uncertainty = uncertainty

    def __repr__(self) -> str:
        return f"LTIPlant({str(self.G)!r}, {self.controller.form!r})"

    @property
    def time(self) -> np.ndarray:
        """The sample times of the step responses."""
        return np.linspace(0.0, self.horizon, self.samples)

    @property
    def open_loop_stable(self) -> bool | None:
        """Whether G itself is stable (None when the test cannot tell or G has a delay's
        irrational denominator only)."""
        if self.G.den.degree == 0:
            return True
        try:
            return bool(self.G.stability().stable)
        except Exception:  # noqa: BLE001 - a report, not a gate
            return None

    @property
    def threshold(self) -> float:
        """The gate's threshold: ``margin`` [rad], or with a delay 1e-3 (the relative distance
        of the characteristic function from 0 on the imaginary axis)."""
        return 1e-3 if self.G.delay else (self.margin or 1e-9)

    # -- tuning -------------------------------------------------------------------------------
    def parameters(self) -> dict[str, float]:
        """The controller form's free parameters and their values."""
        return self.controller.params

    def search_parameters(self) -> Mapping[str, Any]:
        """Default bounds: gains log-scaled on [1e-2, 1e2], orders continuous, 4 digits (lambda in
        [0.5, 1.5], mu in [0.05, 1.5] and below the plant's relative degree)."""
        return _default_parameters(self.G)

    def space_presets(self) -> dict[str, tuple[str, ...]]:
        """``default``: the form's free parameters."""
        names = tuple(n for n in FORMS[self.controller.form] if n in self.search_parameters())
        return {"default": names, self.controller.form: names}

    def default_objective(self) -> Any:
        """ITAE with the loop not diverged."""
        from ..problem._objective import Constraint, Objective

        return Objective("itae", (Constraint("diverged", "==", False),))

    def with_parameters(self, values: Mapping[str, Any], *,
                        name: str | None = None) -> LTIPlant:
        """A copy with controller parameters (and uncertain plant values) set."""
        ctrl_vals = {k: v for k, v in values.items() if k in ("kp", "ki", "lambda", "kd", "mu")}
        rest = {k: v for k, v in values.items() if k not in ctrl_vals}
        G = self.G
        if rest:
            from ._uncertainty import apply_values

            G = apply_values(self.G, rest)
        out = object.__new__(LTIPlant)
        out.__dict__.update(self.__dict__)
        out.G = G
        out.controller = self.controller.with_params(ctrl_vals)
        out.name = self.name if name is None else str(name)
        return out

    def gates(self, **options: Any) -> Any:
        """``gate(candidate) -> {"closed loop": report}`` (:func:`loop_gate`).

        The threshold is :attr:`threshold` (this plant's ``margin``; ``fracctl tune --plant
        --delta-s RAD`` sets it); the tuner's settings (:data:`fracctl.plants.GATE_OPTIONS`)
        are accepted and unused, any other keyword is a TypeError.
        """
        from ..problem._plant import check_gate_options

        check_gate_options(options)
        threshold = self.threshold

        def gate(candidate: Mapping[str, float]) -> dict[str, dict]:
            plant = self.with_parameters(candidate)
            return {"closed loop": loop_gate(plant.G, plant.controller.transfer_function(),
                                             threshold)}

        return gate

    def gate_threshold(self, delta: float) -> float:
        """The gate's own :attr:`threshold` (the tuner's ``delta`` does not apply)."""
        return self.threshold

    def check_horizon(self) -> None:
        """Nothing to refuse up front: every horizon can be evaluated."""

    def evaluator(self) -> LTIEvaluator:
        """The evaluator spec (this plant; nothing to compile)."""
        return LTIEvaluator(self)

    def metrics(self, resolution: float | None = None) -> dict[str, Any]:
        """:func:`loop_metrics` of this plant and controller on :attr:`time` (with the exact
        gradients of the integrals), at ``resolution`` (default that of loop_metrics)."""
        from ._loop import RESOLUTION

        return loop_metrics(self.G, self.controller.transfer_function(), self.time,
                            controller=self.controller,
                            resolution=RESOLUTION if resolution is None else resolution)

    @property
    def remedy(self) -> str:
        """What to change when no candidate passes the gate (the tuner's exit-1 message)."""
        delay = " (with a delay: the relative distance 1e-3 is fixed)" if self.G.delay else ""
        text = f"widen the bounds (--space) or lower --delta-s (now {self.margin:g} rad){delay}"
        unc = self.lti_uncertainty
        if unc is not None:
            parts = [f"{k} +-{100 * v:g} %" for k, v in (("coefficients", unc.coefficients),
                                                        ("orders", unc.orders)) if v]
            if unc.delay is not None:
                parts.append(f"delay in [{unc.delay[0]:g}, {unc.delay[1]:g}] s")
            text += f", or narrow --plant-uncertainty ({', '.join(parts)})"
        return text

    def nearest_stable(self, space: Any, samples: int = 256) -> str:
        """Where a stabilising controller is, when none lies inside the bounds of ``space``:
        the gate on ``samples`` scrambled Sobol' points of a box widened 1000-fold (log
        scales) or to the orders' domain (0, 2] (linear), the stable point nearest to the
        bounds (in decades and order units outside them) reported as text; "" when none of
        them is stable either."""
        from scipy.stats import qmc

        gate, wide = self.gates(), []
        for p in space.parameters:
            lo, hi = (p.lo / 1e3, p.hi * 1e3) if p.scale == "log" else (0.01, 2.0)
            wide.append((p, lo, hi))
        best: tuple[float, dict] | None = None
        for u in qmc.Sobol(len(wide), scramble=True, seed=12345).random(samples):
            cand = {p.name: (math.exp(math.log(lo) + x * (math.log(hi) - math.log(lo)))
                             if p.scale == "log" else lo + x * (hi - lo))
                    for (p, lo, hi), x in zip(wide, u, strict=True)}
            if gate(cand)["closed loop"]["verdict"] != "stable":
                continue
            dist = sum(_outside(p, cand[p.name]) for p, _, _ in wide)
            if best is None or dist < best[0]:
                best = (dist, cand)
        if best is None:
            return ""
        text = ", ".join(f"{k} = {v:.4g}" for k, v in best[1].items())
        return f"the nearest stabilising controller found outside the bounds: {text}"

    # -- Monte-Carlo --------------------------------------------------------------------------
    @property
    def uncertainty(self) -> Any:
        """The uncertainty as ``fracctl robust`` samples it (None when not given)."""
        if self.lti_uncertainty is None:
            return None
        from ._robust import uncertainty_table

        return uncertainty_table(self.G, self.lti_uncertainty)

    def robust(self) -> LTIPlant | None:
        """This plant when it has an uncertainty (its robust design), else None (nominal)."""
        return None if self.lti_uncertainty is None else self

    def gate_constraints(self) -> dict[str, float]:
        """``{}``: the gate of a transfer function has no named constraints."""
        return {}

    def gate_protects(self) -> dict[str, str]:
        """``{}``: no named gate constraints."""
        return {}

    def robust_gate(self, reference: Mapping[str, float],
                    limits: Mapping[str, float] | None = None) -> Any:
        """The gate over the uncertainty box (:class:`~fracctl.lti.LTIRobustGate`); it has
        no named constraints (``limits`` must be empty)."""
        if limits:
            raise ConfigError(f"an LTI plant's gate has no named constraints; got {dict(limits)}")
        from ._robust import LTIRobustGate

        return LTIRobustGate(self, reference)

    def robust_space(self) -> Any:
        """The default space of the form."""
        from ..problem._space import as_space

        return as_space(None, tuple(self.parameters()), defaults=self.search_parameters(),
                        presets=self.space_presets())

    def check_uncertainty(self, space: Any, reference: Mapping[str, float],
                          limits: Mapping[str, float] | None = None) -> dict[str, Any]:
        """Every box is admissible here (a relative spread below 100 % keeps each
        coefficient's sign); returns the box."""
        from ._robust import box_ranges

        return {"box": box_ranges(self.G, self.lti_uncertainty)}

    def study_model(self) -> Any:
        """This plant as the model of a Monte-Carlo study (a generic PlantModel)."""
        from ..robustness.models import PlantModel

        return PlantModel(self)

    def nominal(self) -> dict[str, np.ndarray]:
        """Nominal values of the uncertain plant parameters (coefficients, orders, delay)."""
        from ._uncertainty import nominal_values

        return nominal_values(self.G)

    # -- evidence -----------------------------------------------------------------------------
    def simulate(self) -> LTIRun:
        """Metrics and the signals y(t), u(t) of the unit-step response."""
        C = self.controller.transfer_function()
        r = loop_responses(self.G, C, self.time)
        return LTIRun(self.metrics(), r["t"], r["y"], r["u"], self)

    def description(self) -> LTIPlant:
        """This plant (what a TuningResult shows as its ``scenario``)."""
        return self

    def to_dict(self) -> dict[str, Any]:
        """``plant`` (the transfer function as text), ``controller``, ``evaluation``."""
        return {
            "plant": {"transfer_function": str(self.G), "name": self.name},
            "controller": self.controller.to_dict(),
            "evaluation": {"horizon": self.horizon, "samples": self.samples,
                           "margin": self.margin},
            "uncertainty": None if self.lti_uncertainty is None
            else self.lti_uncertainty.to_dict(),
        }

    def to_json(self) -> str:
        """:meth:`to_dict` as canonical JSON."""
        import json

        return json.dumps(self.to_dict(), sort_keys=True, default=str)

    def write(self, path: str | os.PathLike) -> LTIPlant:
        """Write the TOML file :func:`load_lti` reads; return the plant read back."""
        from .._support.io import write_text

        d = self.to_dict()
        lines = ["# fracctl plant: an FO transfer function under an FO-PID controller", "",
                 "[plant]", f"transfer_function = {_toml_str(d['plant']['transfer_function'])}",
                 f"name = {_toml_str(self.name)}", "", "[controller]",
                 f"form = {_toml_str(self.controller.form)}"]
        for k, v in self.controller.values.items():
            lines.append(f"{k} = {v!r}")
        if self.controller.omega_f is not None:
            lines.append(f"omega_f = {self.controller.omega_f!r}")
        lines += ["", "[evaluation]", f"horizon = {self.horizon!r}",
                  f"samples = {self.samples}", f"margin = {self.margin!r}", ""]
        write_text(path, "\n".join(lines))
        return load_lti(path, uncertainty=self.lti_uncertainty)

    def write_figures(self, runs: Mapping[str, Any], directory: Path) -> dict[str, str]:
        """Step, control effort, Bode and Nyquist figures of labelled runs."""
        from ._figures import write_figures

        return write_figures(runs, Path(directory))

    # -- reporting hooks of the tuner --------------------------------------------------------
    def check_objective(self, objective: Any) -> None:
        """ConfigError when the objective or a constraint names no metric of this plant, or
        when a constraint can never be met (:func:`~fracctl.lti._report.
        impossible_constraint`: a bound on peak |u| with an unfiltered derivative, a negative
        bound on a non-negative quantity, ms < 1)."""
        from ._report import impossible_constraint

        names = [objective.metric, *(c.metric for c in objective.constraints)]
        unknown = [n for n in names if n not in METRICS]
        if unknown:
            raise ConfigError(f"unknown quantity {unknown[0]!r} in the objective or a "
                              f"constraint; known: {', '.join(METRICS)}")
        for con in objective.constraints:
            why = impossible_constraint(con, self.controller, self.G)
            if why:
                raise ConfigError(f"constraint {con} can never be met: {why}")

    def certify_design(self, tuned: Plant, objective: Any, *, samples: int,
                       seed: int, starting: str = "starting gains") -> dict:
        """The certification of ``tuned`` against this (starting) design on fresh plants of
        the uncertainty, by the run's own constraints
        (:func:`fracctl.lti._certify.certify_design`)."""
        from ._certify import certify_design

        return certify_design(tuned, self, objective, samples=samples, seed=seed,
                              starting_label=starting)

    def certification_figure(self, entry: Mapping[str, Any]) -> Any:
        """:func:`fracctl.lti._certify.certification_figure`."""
        from ._certify import certification_figure

        return certification_figure(entry)

    def binding_constraints(self, record: Any, objective: Any, space: Any,
                            warnings: Sequence[str] = ()) -> dict:
        """What binds at the tuned design, parameter bounds included
        (:func:`fracctl.lti._report.binding_constraints`)."""
        from ._report import binding_constraints

        return binding_constraints(record, objective, space, warnings)

    def tuning_figure(self, kind: str, runs: Mapping[str, Any]) -> Any:
        """``"error"``: the step responses of the runs; ``"voltage"``: their control efforts."""
        from ._figures import plot_effort, plot_step

        return plot_step(runs) if kind == "error" else plot_effort(runs)

    def starting_label(self) -> str:
        """``"starting gains"`` (a transfer function has no paper gains)."""
        return "starting gains"

    def tuning_table(self, result: Any) -> str:
        """:meth:`table`: the plant's own table of a tuning."""
        return self.table(result)

    def table(self, result: Any) -> str:
        """The starting-vs-tuned table (:func:`fracctl.lti._report.table`)."""
        from ._report import table

        return table(result)

    def tuning_entries(self, result: Any) -> dict[str, Any]:
        """Extra tuning.json entries (:func:`fracctl.lti._report.tuning_entries`)."""
        from ._report import tuning_entries

        return tuning_entries(result, self)

    def summary_markdown(self, result: Any, figures: Mapping[str, str]) -> str:
        """The summary page (:func:`fracctl.lti._report.summary_markdown`)."""
        from ._report import summary_markdown

        return summary_markdown(result, figures, self)


def _outside(p: Any, value: float) -> float:
    """How far ``value`` lies outside the bounds of ``p`` (decades on a log scale)."""
    if p.scale == "log":
        return max(0.0, math.log10(p.lo / value), math.log10(value / p.hi))
    return max(0.0, p.lo - value, value - p.hi)


def _toml_str(text: str) -> str:
    """``text`` as a TOML basic string: quotes, backslashes and every control character
    escaped (a newline in a plant's name made the run's own tuned.toml invalid)."""
    import json

    return json.dumps(str(text), ensure_ascii=False).replace("\x7f", "\\u007f")


def load_lti(path: str | os.PathLike, *, uncertainty: Any = None) -> LTIPlant:
    """Read the TOML file :meth:`LTIPlant.write` writes (``[plant]`` with ``transfer_function``)."""
    from .._support.io import read_text

    p = Path(path)
    text = read_text(p, "plant file")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParseError(f"plant file {os.fspath(p)!r} is not valid TOML: {exc}") from None
    except RecursionError:
        raise ParseError(f"plant file {os.fspath(p)!r} nests arrays or tables too deeply "
                         "to read") from None
    plant = data.get("plant")
    if not isinstance(plant, dict) or "transfer_function" not in plant:
        raise ConfigError(f"{os.fspath(p)!r} has no [plant] table with transfer_function")
    ev = data.get("evaluation", {})
    unknown = sorted(set(ev) - {"horizon", "samples", "margin"})
    if unknown:
        raise ConfigError(f"unknown [evaluation] key(s) in {os.fspath(p)!r}: {unknown}")
    return LTIPlant(plant["transfer_function"], data.get("controller", "fopid"),
                    name=plant.get("name", p.stem), uncertainty=uncertainty, **ev)
