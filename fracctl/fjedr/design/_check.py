"""The design check (``fracctl check``): every joint's inner loop and true loops, with warnings.

:func:`check_joint` judges one joint; :func:`joint_models` reads the per-joint plants and gains
from a scenario; :func:`analyse` runs the check on every joint of a scenario and returns a
:class:`DesignCheck` (text, JSON and a root/pole map).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..._support.validate import in_range, real
from ...errors import ConfigError
from ._inner_loop import InnerLoop, _sample_period, inner_loop
from ._loops import true_loop
from ._models import (
    DEFAULT_INNER_MIN_DAMPING,
    DEFAULT_MIN_DAMPING,
    InnerGains,
    JointPlant,
    OuterGains,
    electromechanical_frequency,
)


@dataclass(frozen=True, eq=False)
class JointCheck:
    """The design check of one joint.

    Attributes
    ----------
    joint : int
        1-based joint number.
    plant, inner_gains, outer_gains : JointPlant, InnerGains, OuterGains
    inner : InnerLoop
        Linearised inner loop, q frozen.
    loops : dict of str to LoopCheck
        ``"paper"``, ``"rigid"``, ``"flexible"``, ``"full"``.
    warnings : tuple of str
    """

    joint: int
    plant: JointPlant
    inner_gains: InnerGains
    outer_gains: OuterGains
    inner: InnerLoop
    loops: dict
    warnings: tuple[str, ...]

    @property
    def passed(self) -> bool:
        """No warning."""
        return not self.warnings


def check_joint(
    plant: JointPlant,
    inner: InnerGains,
    outer: OuterGains,
    *,
    joint: int = 1,
    min_damping: float = DEFAULT_MIN_DAMPING,
    inner_min_damping: float = DEFAULT_INNER_MIN_DAMPING,
    h: float = 0.0,
    margins: bool = True,
    **options: Any,
) -> JointCheck:
    """Run the whole design check of one joint (module docstring (d)).

    Warnings are issued when the paper's test fails; when an inner-loop mode is unstable or its
    damping is below ``inner_min_damping``; when the rigid, flexible or full loop is not stable
    or one of its complex principal-sheet roots has damping below ``min_damping`` (in the full
    loop, roots at or above half the electromechanical frequency are inner-loop modes and are
    judged by ``inner_min_damping``). Each warning says whether the paper's test passes (the
    case the paper cannot see). ``h`` is the controller's sample period [s] for the inner and
    full loops (0: continuous; see :func:`inner_loop`). ``margins=False`` skips the loops'
    gain/phase margins (no warning depends on them; the robust tuner checks many plants).
    """
    zmin = in_range("min_damping", min_damping, -1.0, 1.0, lo_closed=True, hi_closed=True)
    zin = in_range(
        "inner_min_damping", inner_min_damping, -1.0, 1.0, lo_closed=True, hi_closed=True
    )
    il = inner_loop(plant, inner, h=h)
    loops = true_loop(plant, outer, inner, h=h, margins=margins, **options)
    paper = loops["paper"]
    tag = "although the paper's test passes" if paper.stable else "and the paper's test fails"
    warns: list[str] = []
    j = f"joint {joint}"
    if not paper.stable:
        warns.append(
            f"{j}: the paper's test (eq 33) says {paper.report.verdict}: {paper.polynomial}"
        )
    ratio = inner.R_hat / plant.R if plant.R > 0 else math.inf
    for mode in il.modes:
        if mode.value.real >= 0:
            warns.append(
                f"{j}: inner loop UNSTABLE: mode {_c(mode.value)} rad/s "
                f"(damping {mode.damping:.3f}, {mode.frequency_hz:.1f} Hz) with R_hat/R = "
                f"{ratio:.3g}, rho = {inner.rho:g} V, epsilon = {inner.epsilon:g}, c1 = "
                f"{inner.c1:g}, {tag}; expect voltage chatter (docs/paper-notes.md §5)"
            )
        elif mode.value.imag != 0 and mode.damping < zin:
            warns.append(
                f"{j}: inner loop poorly damped: mode {_c(mode.value)} rad/s has damping "
                f"{mode.damping:.3f} < {zin:g} ({mode.frequency_hz:.1f} Hz, R_hat/R = "
                f"{ratio:.3g}), {tag}"
            )
    names = {"rigid": "rigid-joint loop", "flexible": "flexible-joint loop",
             "full": "full loop (real inner loop)"}
    w_fast = 0.5 * electromechanical_frequency(plant)
    for key in ("rigid", "flexible", "full"):
        lc = loops[key]
        if not lc.stable:
            bad = [m for m in lc.roots if m.value.real >= 0]
            where = f" (root {_c(bad[0].value)}, damping {bad[0].damping:.3f})" if bad else ""
            warns.append(f"{j}: {names[key]} is {lc.report.verdict.upper()}{where} {tag}")
            continue
        for root in lc.roots:
            # in the full loop, the electromechanical (inner-loop) modes are judged by the
            # inner-loop threshold, the others by the outer one
            fast = key == "full" and root.natural_frequency >= w_fast
            limit = zin if fast else zmin
            if root.value.imag != 0 and root.damping < limit:
                what = "electromechanical root" if fast else "root"
                warns.append(
                    f"{j}: {names[key]} poorly damped: {what} {_c(root.value)} has damping "
                    f"{root.damping:.3f} < {limit:g}, {tag}"
                )
    return JointCheck(joint, plant, inner, outer, il, loops, tuple(warns))


def _c(z: complex) -> str:
    return f"{z.real:.4g}{'+' if z.imag >= 0 else '-'}{abs(z.imag):.4g}i"


@dataclass(frozen=True, eq=False)
class DesignCheck:
    """The design check of a scenario: one :class:`JointCheck` per joint.

    Attributes
    ----------
    scenario : str
        Scenario name.
    joints : tuple of JointCheck
    configuration : dict
        Where the link inertia and the task-space gain kappa were evaluated.
    min_damping, inner_min_damping : float
        The thresholds used.
    h : float
        Controller sample period [s] used for the inner and full loops (0: continuous).
    """

    scenario: str
    joints: tuple[JointCheck, ...]
    configuration: dict = field(default_factory=dict)
    min_damping: float = DEFAULT_MIN_DAMPING
    inner_min_damping: float = DEFAULT_INNER_MIN_DAMPING
    h: float = 0.0

    @property
    def warnings(self) -> tuple[str, ...]:
        """Every joint's warnings."""
        return tuple(w for jc in self.joints for w in jc.warnings)

    @property
    def passed(self) -> bool:
        """No warning in any joint."""
        return not self.warnings

    def to_dict(self) -> dict:
        """JSON-ready dict with ``inner_loop`` and ``true_loop`` per joint (and more)."""
        per: dict[str, list[Any]] = {
            key: [] for key in ("paper_test", "true_loop", "rigid_loop", "full_loop")}
        inner = []
        for jc in self.joints:
            inner.append({"joint": jc.joint, **jc.inner.to_dict()})
            for key, model in (("paper_test", "paper"), ("true_loop", "flexible"),
                               ("rigid_loop", "rigid"), ("full_loop", "full")):
                per[key].append({"joint": jc.joint, **jc.loops[model].to_dict()})
        return {
            "scenario": self.scenario,
            "configuration": self.configuration,
            "thresholds": {
                "min_damping": self.min_damping,
                "inner_min_damping": self.inner_min_damping,
            },
            "h_s": self.h,
            "inner_loop": inner,
            **per,
            "warnings": list(self.warnings),
            "passed": self.passed,
        }

    def table(self) -> str:
        """A text table per joint followed by the warnings."""
        rows = [
            f"design check of {self.scenario}",
            f"  link inertia and kappa at {self.configuration.get('description', '?')}",
            "  inner and full loops "
            + (f"with the sampled controller's hold (h = {self.h:g} s)" if self.h
               else "with a continuous controller"),
            "",
        ]
        head = (
            f"{'joint':>5}  {'loop':<22} {'verdict':<12} {'least damped root':>22} "
            f"{'damping':>8} {'margin':>8} {'PM deg':>7} {'GM dB':>7}"
        )
        rows += [head, "-" * len(head)]
        for jc in self.joints:
            em = jc.inner.electromechanical
            verdict = "stable" if jc.inner.stable else "UNSTABLE"
            rows.append(
                f"{jc.joint:>5}  {'inner (q frozen)':<22} {verdict:<12} "
                f"{_c(em.value):>22} {em.damping:>8.3f} {'':>8} {'':>7} {'':>7}"
            )
            for model, label in (("paper", "paper test (eq 33)"), ("rigid", "rigid joint"),
                                 ("flexible", "flexible joint"), ("full", "full loop")):
                lc = jc.loops[model]
                dom = lc.dominant
                root = _c(dom.value) if dom is not None else "-"
                zeta = f"{dom.damping:.3f}" if dom is not None else "-"
                pm = gm = ""
                if lc.margins is not None:
                    pm = f"{lc.margins.phase_margin_deg:.1f}"
                    gm = f"{lc.margins.gain_margin_db:.1f}"
                rows.append(
                    f"{'':>5}  {label:<22} {lc.report.verdict:<12} {root:>22} {zeta:>8} "
                    f"{lc.report.margin:>8.4f} {pm:>7} {gm:>7}"
                )
        rows.append("")
        rows.append(
            "margin: the stability report's angle margin [rad] (> 0 stable); PM, GM: phase "
            "and gain margins of the loop\n  from its exact response (GM < 0 dB: unstable if "
            "the loop gain is reduced by that much)"
        )
        if self.warnings:
            rows.append(f"{len(self.warnings)} warning(s):")
            rows += [f"  WARNING {w}" for w in self.warnings]
        else:
            rows.append("all checks passed")
        return "\n".join(rows)

    def plot_root_map(self) -> Any:
        """Figure: s-plane roots of the loops (left) and inner-loop eigenvalues (right)."""
        import matplotlib.pyplot as plt

        fig, (ax_o, ax_i) = plt.subplots(1, 2, figsize=(11, 5))
        styles = {"paper": "o", "rigid": "s", "flexible": "^", "full": "x"}
        colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
        w_max_o, w_max_i = 1.0, 1.0
        for k, jc in enumerate(self.joints):
            col = colours[k % len(colours)]
            for model, mk in styles.items():
                vals = [m.value for m in jc.loops[model].roots]
                vals = [v for v in vals if abs(v) < 300] + [v.conjugate() for v in vals
                                                           if abs(v) < 300]
                if vals:
                    w_max_o = max(w_max_o, max(abs(v) for v in vals))
                    ax_o.plot([v.real for v in vals], [v.imag for v in vals], mk, color=col,
                              mfc="none", label=f"joint {jc.joint}: {model}")
            # the Pade pole of the hold (-4/h) is far out: show up to 3x the 92 Hz mode
            w_cap = 3.0 * electromechanical_frequency(jc.plant)
            ev = jc.inner.eigenvalues[np.abs(jc.inner.eigenvalues) <= w_cap]
            w_max_i = max(w_max_i, float(np.max(np.abs(ev), initial=0.0)))
            ax_i.plot(ev.real, ev.imag, "x", color=col, label=f"joint {jc.joint}: inner loop")
            full = [m.value for m in jc.loops["full"].roots if abs(m.value) <= w_cap]
            full += [v.conjugate() for v in full]
            ax_i.plot([v.real for v in full], [v.imag for v in full], "+", color=col,
                      label=f"joint {jc.joint}: full loop")
        for ax, wmax, zeta, title in (
            (ax_o, w_max_o, self.min_damping, "Joint loops: principal-sheet roots"),
            (ax_i, w_max_i, self.inner_min_damping,
             "Inner loop eigenvalues and full loop, |s| < 3 sqrt(k_m k_b/(L J_m))"),
        ):
            r = 1.1 * wmax
            t = math.acos(max(min(zeta, 1.0), -1.0))
            for sgn in (1, -1):
                ax.plot([0, -r * math.cos(t)], [0, sgn * r * math.sin(t)], ":", color="grey")
            ax.axvline(0.0, color="k", lw=0.8)
            ax.axhline(0.0, color="k", lw=0.5)
            ax.set_xlabel("Re s [rad/s]")
            ax.set_ylabel("Im s [rad/s]")
            ax.set_title(f"{title}\n(dotted: damping {zeta:g})", fontsize=9)
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=7, loc="best")
        fig.suptitle(f"fracctl check: {self.scenario}")
        fig.tight_layout()
        return fig

    def save_root_map(self, path: Any) -> Any:
        """Write :meth:`plot_root_map` as a PNG atomically; return the path."""
        import matplotlib.pyplot as plt

        from ..._support.io import atomic_writer

        fig = self.plot_root_map()
        try:
            with atomic_writer(path, "wb") as fh:
                fig.savefig(fh, format="png", dpi=110)
        finally:
            plt.close(fig)
        return path


# =========================================================================== scenarios


def joint_models(
    scenario: Any, q: Sequence[float] | None = None
) -> tuple[tuple[tuple[JointPlant, InnerGains, OuterGains], ...], dict]:
    """Per-joint plant and gains of a :class:`fracctl.scenario.Scenario`.

    Parameters
    ----------
    scenario : Scenario
    q : sequence of float, optional
        Link angles [rad] of the representative configuration. Default: the inverse kinematics
        (true link lengths, elbow q2 in (0, pi)) of the reference circle's centre.

    Returns
    -------
    models : tuple of (JointPlant, InnerGains, OuterGains), one per joint
    configuration : dict
        ``q``, ``X``, link inertias ``d`` (the diagonal of D(q), eq 52), ``kappa`` and, in task
        space, the matrix ``J_hat^-1 J`` whose diagonal gives kappa, and a description.
    """
    from .._urdf import URDFArm

    robot, ctrl = scenario.robot, scenario.controller
    n = robot.n
    if isinstance(robot.links, URDFArm):
        config = _urdf_configuration(scenario, q)
    else:
        config = _planar_configuration(scenario, q)
    d, kappa = config["link_inertia_d"], config["kappa"]
    m = robot.motors
    out = []
    for j in range(n):
        plant = JointPlant(
            R=m.R[j], L=m.L[j], k_m=m.k_m[j], k_b=m.k_b[j], J_m=m.J_m[j], B_m=m.B_m[j],
            K=m.K[j], r=m.r[j], d=float(d[j]),
        )
        gains = InnerGains(
            c1=ctrl.c1, rho=ctrl.rho, epsilon=ctrl.epsilon, R_hat=ctrl.R_hat[j],
            kb_hat=ctrl.kb_hat[j],
        )
        outer = OuterGains(
            kd=ctrl.kd, kp=ctrl.kp, ki=ctrl.ki, gamma=ctrl.gamma, kappa=float(kappa[j])
        )
        out.append((plant, gains, outer))
    return tuple(out), config


def _planar_configuration(scenario: Any, q: Sequence[float] | None) -> dict:
    """The representative configuration of the planar arm (eq 52): q, X, d, kappa."""
    from .._model import forward_kinematics_np, inverse_kinematics_np, jacobian_np, rigid_terms_np

    robot, ctrl = scenario.robot, scenario.controller
    n = robot.n
    lengths = robot.links.length
    if q is None:
        if n != 2:
            raise ConfigError(
                f"give the configuration q explicitly for a {n}-link robot (the default, the "
                "inverse kinematics of the reference centre, needs 2 links)"
            )
        centre = np.asarray(scenario.trajectory.center, dtype=float)
        qv = np.asarray(inverse_kinematics_np(lengths, centre), dtype=float)
        desc = (
            f"the reference centre X = ({centre[0]:g}, {centre[1]:g}) m, q = "
            f"({', '.join(f'{v:.4f}' for v in qv)}) rad (elbow q2 in (0, pi))"
        )
    else:
        qv = np.asarray([real(f"q[{i}]", v) for i, v in enumerate(q)], dtype=float)
        if qv.size != n:
            raise ConfigError(f"q must have {n} values (one per joint); got {qv.size}")
        desc = f"q = ({', '.join(f'{v:.4f}' for v in qv)}) rad"
    D, _, _ = rigid_terms_np(robot.links, qv, np.zeros(n))
    d = np.diag(np.asarray(D, dtype=float))
    config: dict[str, Any] = {
        "description": desc,
        "q_rad": qv,
        "X_m": np.asarray(forward_kinematics_np(lengths, qv), dtype=float),
        "link_inertia_d": d,
    }
    if ctrl.space == "task":
        J = np.asarray(jacobian_np(lengths, qv), dtype=float)
        J_hat = np.asarray(jacobian_np(ctrl.link_lengths, qv), dtype=float)
        if not np.linalg.cond(J_hat) < 1e10:
            raise ConfigError(
                f"the task-space loop has no linearisation at q = {np.round(qv, 6).tolist()}: "
                "the Jacobian is singular there (arm stretched or folded, q2 = 0 or pi); "
                "choose another configuration (--q)"
            )
        M = np.linalg.solve(J_hat, J)
        kappa = np.diag(M)
        config["J_hat_inv_J"] = M
    else:
        kappa = np.ones(n)
    config["kappa"] = kappa
    return config


def _urdf_configuration(scenario: Any, q: Sequence[float] | None) -> dict:
    """The representative configuration of a URDF arm: by default the inverse kinematics of
    the reference circle's centre from the arm's home; the controller's J_hat is the URDF's,
    so kappa = 1 for every joint."""
    from .._redundancy import solve_ik

    arm = scenario.robot.links
    num = arm.numeric()
    n = arm.n
    if q is None:
        centre = np.asarray(scenario.trajectory.center, dtype=float)
        qv = solve_ik(num.fk, num.jacobian, centre[None, :], np.array(arm.home))[0]
        desc = (f"the reference centre X = ({', '.join(f'{v:g}' for v in centre)}) m, q = "
                f"({', '.join(f'{v:.4f}' for v in qv)}) rad (inverse kinematics from home)")
    else:
        qv = np.asarray([real(f"q[{i}]", v) for i, v in enumerate(q)], dtype=float)
        if qv.size != n:
            raise ConfigError(f"q must have {n} values (one per joint); got {qv.size}")
        desc = f"q = ({', '.join(f'{v:.4f}' for v in qv)}) rad"
    D, _, _ = num.rigid_terms(qv, np.zeros(n))
    return {"description": desc, "q_rad": qv, "X_m": num.fk(qv),
            "link_inertia_d": np.diag(D).copy(), "kappa": np.ones(n)}


def analyse(
    scenario: Any,
    *,
    q: Sequence[float] | None = None,
    min_damping: float = DEFAULT_MIN_DAMPING,
    inner_min_damping: float = DEFAULT_INNER_MIN_DAMPING,
    h: float | None = None,
    **options: Any,
) -> DesignCheck:
    """The design check of every joint of a scenario (:func:`check_joint`, :func:`joint_models`).

    Parameters
    ----------
    scenario : Scenario or str
        A scenario, or a name/path for :func:`fracctl.scenario.load_scenario`.
    q : sequence of float, optional
        Representative configuration (default: the reference circle's centre).
    min_damping, inner_min_damping : float
        Thresholds of "poorly damped" (defaults 0.4 and 0.1).
    h : float, optional
        Controller sample period [s]; default the scenario's ``sim.h`` (the simulated
        controller holds its voltage over each step); 0 for a continuous controller.
    **options
        Passed to :func:`fracctl.stability.check_stability`.
    """
    from .._scenario import as_scenario

    scenario = as_scenario(scenario)
    models, config = joint_models(scenario, q)
    hh = _sample_period(scenario.sim.h if h is None else h)
    try:
        joints = tuple(
            check_joint(
                plant, inner, outer, joint=j + 1, min_damping=min_damping,
                inner_min_damping=inner_min_damping, h=hh, **options,
            )
            for j, (plant, inner, outer) in enumerate(models)
        )
    except (OverflowError, ZeroDivisionError, np.linalg.LinAlgError) as exc:
        c = scenario.controller
        raise ConfigError(
            f"the design check of {scenario.name!r} leaves the float range ({exc}): gains "
            f"kd = {c.kd:g}, kp = {c.kp:g}, ki = {c.ki:g} or plant values out of a physical "
            "range"
        ) from None
    return DesignCheck(
        scenario.name, joints, config, float(min_damping), float(inner_min_damping), hh
    )


def design_margins(check: Any) -> dict[str, Any]:
    """The design check's criteria of one joint (:class:`~fracctl.fjedr.design.JointCheck`).

    Returns ``{"stable": bool, "outer": float, "inner": float}``: ``stable`` is False when the
    paper's test or a loop is not stable or an inner-loop mode has Re >= 0; ``outer`` is the
    least damping of the complex slow roots of the rigid, flexible and full loops; ``inner`` the
    least damping of the complex inner-loop modes and of the full loop's roots at or above half
    the electromechanical frequency -- the split and the limits of ``check_joint``, so that
    ``stable and outer >= min_damping and inner >= inner_min_damping`` exactly when the joint
    has no warning (tests/test_tune_robust.py checks it).
    """
    stable = bool(check.loops["paper"].stable)
    inner = [m.damping for m in check.inner.modes if m.value.imag != 0]
    stable = stable and all(m.value.real < 0 for m in check.inner.modes)
    outer: list[float] = []
    w_fast = 0.5 * electromechanical_frequency(check.plant)
    for key in ("rigid", "flexible", "full"):
        lc = check.loops[key]
        stable = stable and lc.stable
        for root in lc.roots:
            if root.value.imag == 0:
                continue
            fast = key == "full" and root.natural_frequency >= w_fast
            (inner if fast else outer).append(root.damping)
    return {"stable": stable, "outer": min(outer, default=1.0),
            "inner": min(inner, default=1.0)}
