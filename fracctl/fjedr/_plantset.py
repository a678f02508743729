"""The adversarial plant set of a robust tuning run, found by the linearised design check.

:class:`UncertaintyBox` turns a scenario's ``[uncertainty]`` table into scalar coordinates
(one per uncertain parameter and joint or link) with the bounds of their support: ``+-p %``
for ``uniform``, ``+-3 sigma`` for the truncated ``normal``, ``[low, high]`` for ``range``.

:class:`LinearGate` answers, for every candidate and before any simulation, "does the design
check hold on every plant of the box?", with the same criteria as ``fracctl check``
(:func:`fracctl.design.check_joint` with the sampled hold): per joint, the least damping of
the slow loop roots (rigid, flexible, full loop) against ``min_damping`` and of the inner-loop
modes (q frozen, and the full loop's electromechanical roots) against ``inner_min_damping``.
The worst plants are found in three cheap steps: (1) sensitivities -- every coordinate moved
by a quarter of its half-width, the roots moved to first order (``ds = -dP(s)/P'(s)``, no
root finding); (2) the vertex of the box that the first-order model predicts worst for each
joint and each criterion, checked exactly; (3) a local search that flips, one at a time, the
coordinates whose sensitivity is weakest (where the sign is least certain), kept when exactly
worse (skipped when a vertex of (2) already fails).  A candidate fails when the nominal plant
or any of these plants fails the check.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import TuningError

__all__ = ["Coordinate", "UncertaintyBox", "LinearGate", "design_margins", "check_possible",
           "CRITERIA", "LINEAR_PREFIXES", "GATE_CONSTRAINTS", "DEFAULT_GATE_LIMITS",
           "GATE_PROTECTS"]

#: Uncertain parameters the linearised joint model sees (the disturbance does not enter it).
LINEAR_PREFIXES: tuple[str, ...] = ("links.", "motors.")
#: The two criteria of the design check, as (name, which damping limit).
CRITERIA: tuple[str, ...] = ("outer", "inner")
#: The design check's criteria as named tuning constraints (``--constraint "damping>=0.3"``):
#: constraint name -> criterion of :func:`design_margins`.
GATE_CONSTRAINTS: dict[str, str] = {"damping": "outer", "inner_damping": "inner"}
#: Default limits of the robust tuner (``docs/methods-robust-tuning.md``, "The constraints"):
#: ``damping >= 0.02``: the slow loops stable on the nominal plant and on every worst plant of
#: the box, with a small margin (``fracctl check``'s 0.4 is a choice of robustness margin, not
#: a requirement of the objective: raise it with ``--constraint`` to buy a larger radius);
#: ``inner_damping >= 0.1`` (``fracctl check``'s own): the margin over the plants the
#: worst-plant search misses -- a design with 0.078 on the plants it found chattered on 3 of
#: 200 fresh plants, whose inner damping was 0.002 to 0.016 (a full-loop root exchange).
DEFAULT_GATE_LIMITS: dict[str, float] = {"damping": 0.02, "inner_damping": 0.1}
#: What each gate constraint protects (``--help``, summary.md).
GATE_PROTECTS: dict[str, str] = {
    "damping": "least damping of the slow complex roots (rigid, flexible, full loop) on the "
               "nominal plant and the worst plants of the box: overshoot, slow ringing, "
               "robustness margin of the outer loop",
    "inner_damping": "least damping of the inner-loop modes (q frozen) and of the full loop's "
                     "electromechanical roots: the ~85 Hz chatter of the inner SMC loop",
}
_SENS_STEP = 0.25  # sensitivity step, in half-widths of a coordinate
_FLIPS = 2  # coordinates flipped by the local search


@dataclass(frozen=True)
class Coordinate:
    """One scalar uncertain value: ``name`` (uncertainty key), ``index`` (joint or link),
    ``nominal`` (the centre of the search), ``lo``, ``hi`` (the support's bounds)."""

    name: str
    index: int
    nominal: float
    lo: float
    hi: float

    def value(self, u: float) -> float:
        """The value at ``u`` in [-1, 1] (-1: lo, 0: nominal, 1: hi)."""
        return self.nominal + (u * (self.hi - self.nominal) if u >= 0
                               else u * (self.nominal - self.lo))

    @property
    def label(self) -> str:
        """``motors.R[1]`` style label (0-based index)."""
        return f"{self.name}[{self.index}]"


def _support(spec: Any, nominal: float) -> tuple[float, float]:
    if spec.distribution == "range":
        return float(spec.low), float(spec.high)
    width = spec.percent / 100.0 * (3.0 if spec.distribution == "normal" else 1.0)
    a, b = nominal * (1 - width), nominal * (1 + width)
    return (min(a, b), max(a, b))


class UncertaintyBox:
    """The support of a scenario's uncertainty as a box of :class:`Coordinate`.

    Parameters
    ----------
    scenario : Scenario
        The nominal plant (``scenario.robot``) and its ``[uncertainty]`` table.
    uncertainty : Uncertainty, optional
        Replaces the scenario's table.
    """

    def __init__(self, scenario: Any, uncertainty: Any = None) -> None:
        from ._params import uncertain_values

        self.scenario = scenario
        self.uncertainty = scenario.uncertainty if uncertainty is None else uncertainty
        self.nominal = {k: np.asarray(v, dtype=float)
                        for k, v in uncertain_values(scenario).items()}
        coords: list[Coordinate] = []
        other: list[Coordinate] = []
        for spec in self.uncertainty.parameters:
            nom = np.atleast_1d(self.nominal[spec.name])
            for i, x in enumerate(nom):
                lo, hi = _support(spec, float(x))
                if hi <= lo:
                    continue
                centre = float(x) if lo <= x <= hi else 0.5 * (lo + hi)
                c = Coordinate(spec.name, i, centre, lo, hi)
                (coords if spec.name.startswith(LINEAR_PREFIXES) else other).append(c)
        self.coordinates: tuple[Coordinate, ...] = tuple(coords)
        self.others: tuple[Coordinate, ...] = tuple(other)

    @property
    def dim(self) -> int:
        """Number of coordinates the linearised model sees."""
        return len(self.coordinates)

    def plant(self, u: Sequence[float] | np.ndarray | None = None, *, others: float = 0.0) -> dict:
        """The plant at ``u`` (one value in [-1, 1] per coordinate; None: the centre), as a
        ``{uncertainty name: array}`` sample like :func:`fracctl.robustness.sample_parameters`
        gives; the coordinates the linear model does not see sit at ``others``."""
        out = {spec.name: np.array(np.atleast_1d(self.nominal[spec.name]), dtype=float)
               for spec in self.uncertainty.parameters}
        u = np.zeros(self.dim) if u is None else np.asarray(u, dtype=float)
        for c, ui in zip(self.coordinates, u, strict=True):
            out[c.name][c.index] = c.value(float(ui))
        for c in self.others:
            out[c.name][c.index] = c.value(others)
        return out

    def describe(self, u: Sequence[float]) -> dict[str, str]:
        """``{label: "lo" | "hi" | "nominal" | fraction}`` of the coordinates of ``u``."""
        names = {-1.0: "lo", 1.0: "hi", 0.0: "nominal"}
        return {c.label: names.get(float(x), f"{float(x):+.2f}")
                for c, x in zip(self.coordinates, u, strict=True)}


def design_margins(check: Any) -> dict[str, Any]:
    """The design check's criteria of one joint: :func:`fracctl.fjedr.design.design_margins`
    (``{"stable", "outer", "inner"}``)."""
    from .design._check import design_margins as margins

    return margins(check)


def _derivative(poly: Any, s: np.ndarray) -> np.ndarray:
    out = np.zeros_like(s)
    for c, a in poly.terms:
        if a != 0:
            out += c * a * s ** (a - 1)
    return out


def _values(poly: Any, s: np.ndarray) -> np.ndarray:
    out = np.zeros_like(s)
    for c, a in poly.terms:
        out += c * s**a
    return out


class LinearGate:
    """The robust stability gate of a tuning run (module docstring).

    Parameters
    ----------
    scenario : Scenario
        The nominal scenario (its controller supplies every parameter the candidate does not).
    box : UncertaintyBox
    apply : callable
        ``apply(candidate) -> Scenario``: the nominal scenario with the candidate's controller
        (:func:`~fracctl.plants.fjedr_params.with_values` with the reference filled in).
    min_damping, inner_min_damping : float
        The design check's limits (defaults of ``fracctl check``).
    h : float, optional
        Controller sample period [s] (default the scenario's ``sim.h``: the sampled hold).
    """

    def __init__(self, scenario: Any, box: UncertaintyBox, apply: Any, *,
                 min_damping: float | None = None, inner_min_damping: float | None = None,
                 h: float | None = None) -> None:
        from . import design

        self.scenario = scenario
        self.box = box
        self.apply = apply
        self.zmin = design.DEFAULT_MIN_DAMPING if min_damping is None else float(min_damping)
        self.zin = (design.DEFAULT_INNER_MIN_DAMPING if inner_min_damping is None
                    else float(inner_min_damping))
        self.h = float(scenario.sim.h if h is None else h)
        self.limits = {"outer": self.zmin, "inner": self.zin}
        self._models: dict[tuple, Any] = {}
        self.worst: dict[str, list[dict]] = {}  # candidate key -> worst plants (samples)

    # -- plants ------------------------------------------------------------------------------
    def nominal_plant(self) -> dict:
        """The centre of the box as a plant sample."""
        return self.box.plant(None)

    def settings(self) -> dict:
        """The gate's limits, sample period and box (for ``tuning.json``)."""
        return {"min_damping": self.zmin, "inner_min_damping": self.zin,
                "constraints": {"damping": self.zmin, "inner_damping": self.zin}, "h": self.h,
                "box": [{"parameter": c.label, "lo": c.lo, "hi": c.hi}
                        for c in self.box.coordinates]}

    def joint_plants(self, u: Sequence[float] | np.ndarray) -> tuple[list[Any], list[float]]:
        """(JointPlant per joint, kappa per joint) of the plant at ``u`` (cached)."""
        from . import design
        from ._params import with_values

        key = tuple(float(x) for x in u)
        hit = self._models.get(key)
        if hit is None:
            scen = with_values(self.scenario, self.box.plant(u))
            models, _ = design.joint_models(scen)
            hit = ([p for p, _, _ in models], [o.kappa for _, _, o in models])
            self._models[key] = hit
        return hit

    def _gains(self, scen: Any, kappas: Sequence[float]) -> tuple[list[Any], list[Any]]:
        from . import design

        c = scen.controller
        inner = [design.InnerGains(c1=c.c1, rho=c.rho, epsilon=c.epsilon, R_hat=c.R_hat[j],
                                     kb_hat=c.kb_hat[j]) for j in range(len(kappas))]
        outer = [design.OuterGains(kd=c.kd, kp=c.kp, ki=c.ki, gamma=c.gamma, kappa=k)
                 for k in kappas]
        return inner, outer

    def exact(self, scen: Any, u: Sequence[float] | np.ndarray) -> list[tuple[Any, dict]]:
        """``[(JointCheck, design_margins)]`` per joint of ``scen``'s controller on plant ``u``."""
        from . import design

        plants, kappas = self.joint_plants(u)
        inner, outer = self._gains(scen, kappas)
        out = []
        for j, (p, i, o) in enumerate(zip(plants, inner, outer, strict=True)):
            jc = design.check_joint(p, i, o, joint=j + 1, min_damping=self.zmin,
                                      inner_min_damping=self.zin, h=self.h, margins=False)
            out.append((jc, design_margins(jc)))
        return out

    def _slack(self, m: Mapping[str, Any]) -> dict[str, float]:
        if not m["stable"]:
            return {k: -math.inf for k in CRITERIA}
        return {k: m[k] - self.limits[k] for k in CRITERIA}

    # -- first-order sensitivities --------------------------------------------------------------
    def _approx(self, jc: Any, plant: Any, inner: Any, outer: Any) -> dict[str, float]:
        """Design margins of one joint on a perturbed plant, roots moved to first order."""
        from . import design

        builders = {
            "rigid": lambda: design.rigid_loop_polynomial(plant, outer),
            "flexible": lambda: design.flexible_loop_polynomial(plant, outer),
            "full": lambda: design.full_loop_polynomial(plant, inner, outer, self.h),
        }
        res = {"outer": [1.0], "inner": [1.0]}
        coef = design.inner_loop_polynomial(plant, inner, self.h)
        for m in design.modes_of(np.roots(coef)):
            if m.value.imag != 0 or m.value.real >= 0:
                res["inner"].append(m.damping if m.value.imag != 0 else -1.0)
        w_fast = 0.5 * design.electromechanical_frequency(jc.plant)
        for key, build in builders.items():
            lc = jc.loops[key]
            s0 = np.array([m.value for m in lc.roots if m.value.imag != 0], dtype=complex)
            if s0.size == 0:
                continue
            new = build()
            ds = -(_values(new, s0) - _values(lc.polynomial, s0)) / _derivative(lc.polynomial, s0)
            s1 = s0 + ds
            for z0, z1 in zip(s0, s1, strict=True):
                zeta = float(-z1.real / abs(z1))
                fast = key == "full" and abs(z0) >= w_fast
                res["inner" if fast else "outer"].append(zeta)
        return {k: min(v) for k, v in res.items()}

    def sensitivities(self, scen: Any, nominal: list[tuple[Any, dict]]) -> np.ndarray:
        """``g[j, c, i]``: change of joint j's criterion c per unit of coordinate i (first
        order, from a step of a quarter half-width)."""
        n_j, n_c = len(nominal), self.box.dim
        g = np.zeros((n_j, len(CRITERIA), n_c))
        base = self.joint_plants(np.zeros(n_c))
        for i in range(n_c):
            u = np.zeros(n_c)
            u[i] = _SENS_STEP
            plants, kappas = self.joint_plants(u)
            inner, outer = self._gains(scen, kappas)
            for j, (jc, m0) in enumerate(nominal):
                if plants[j] == base[0][j] and kappas[j] == base[1][j]:
                    continue  # another joint's motor: this joint's loops do not move
                m1 = self._approx(jc, plants[j], inner[j], outer[j])
                for k, c in enumerate(CRITERIA):
                    g[j, k, i] = (m1[c] - m0[c]) / _SENS_STEP
        return g

    # -- the gate ---------------------------------------------------------------------------
    def vertices(self, g: np.ndarray) -> list[np.ndarray]:
        """The predicted worst vertex of every (joint, criterion), joint-specific coordinates
        of the other joints at their own worst for the same criterion."""
        out: list[np.ndarray] = []
        n_j = g.shape[0]
        for k in range(len(CRITERIA)):
            own = [np.where(g[j, k] > 0, -1.0, 1.0) for j in range(n_j)]
            for j in range(n_j):
                v = own[j].copy()
                for jj in range(n_j):
                    if jj == j:
                        continue
                    mask = (g[jj, k] != 0) & (g[j, k] == 0)  # only joint jj's coordinates
                    v[mask] = own[jj][mask]
                if not any(np.array_equal(v, w) for w in out):
                    out.append(v)
        return out

    def __call__(self, key: str, candidate: Mapping[str, float]) -> dict[str, dict[str, Any]]:
        """The gate's report of one candidate: tests ``"nominal"`` and ``"plant set"``, each
        with ``verdict`` and ``criteria`` (outer / inner damping against their limits), as
        :class:`~fracctl.tuning.search.Problem` expects; the worst plants go to
        ``self.worst[key]``."""
        scen = self.apply(candidate)
        zero = np.zeros(self.box.dim)
        nominal = self.exact(scen, zero)
        report = {"nominal": self._entry(nominal, None)}
        worst: list[tuple[float, np.ndarray, list]] = []
        if self._least(nominal) >= 0 and self.box.dim:
            worst = self._worst_plants(scen, nominal)
        set_checks = [nominal] + [t[2] for t in worst]
        report["plant set"] = self._entry([c for checks in set_checks for c in checks],
                                          [t[1] for t in worst])
        self.worst[key] = [self.box.plant(t[1], others=1.0) for t in worst]
        return report

    def _worst_plants(self, scen: Any, nominal: list[tuple[Any, dict]]
                      ) -> list[tuple[float, np.ndarray, list]]:
        """``[(least slack, vertex, checks)]`` of the plants steps (2) and (3) of the module
        docstring check exactly, worst first; when a predicted vertex fails, the local search
        is skipped (the candidate is rejected whatever it would find)."""
        g = self.sensitivities(scen, nominal)
        worst: list[tuple[float, np.ndarray, list]] = []
        for v in self.vertices(g):
            checks = self.exact(scen, v)
            worst.append((self._least(checks), v, checks))
        worst.sort(key=lambda t: t[0])
        if worst[0][0] < 0:
            return worst
        base = worst[0][1]
        strength = np.abs(g).max(axis=(0, 1))
        for i in np.argsort(strength)[:_FLIPS]:
            if strength[i] == 0:
                continue
            v = base.copy()
            v[i] = -v[i]
            checks = self.exact(scen, v)
            if self._least(checks) < worst[0][0]:
                worst.insert(0, (self._least(checks), v, checks))
        return worst

    def _least(self, checks: list[tuple[Any, dict]]) -> float:
        return min(min(self._slack(m).values()) for _, m in checks)

    def _entry(self, checks: list[tuple[Any, dict]], vertices: list | None) -> dict[str, Any]:
        stable = all(m["stable"] for _, m in checks)
        crit = []
        for name, c in GATE_CONSTRAINTS.items():
            vals = [(m[c], jc.joint) for jc, m in checks]
            value, joint = min(vals)
            crit.append({"name": name, "value": value, "threshold": self.limits[c],
                         "joint": joint})
        margin = min(cr["value"] - cr["threshold"] for cr in crit)
        entry = {"verdict": "stable" if stable else "unstable", "margin": margin,
                 "threshold": 0.0, "kind": "damping", "criteria": crit}
        if vertices is not None:
            entry["plants"] = len(vertices) + 1
            if vertices:
                entry["worst_vertex"] = {k: v for k, v in self.box.describe(vertices[0]).items()
                                         if v != "nominal"}
        return entry


#: Motor parameters of the box (the inner loop's coordinates).
_MOTOR = ("motors.R", "motors.L", "motors.k_m", "motors.k_b", "motors.J_m", "motors.B_m",
          "motors.K", "motors.r")


def _inner_damping(box: UncertaintyBox, gate: LinearGate, scen: Any,
                   fractions: Sequence[tuple[float, float]]) -> np.ndarray:
    """Least inner-loop damping (q frozen, eq (20)) over the vertices of every joint's motor
    coordinates, per (R_hat, kb_hat) fraction pair.

    The characteristic polynomial is affine in (R_hat, kb_hat) (:func:`fracctl.design.
    inner_loop_polynomial`), so three evaluations give it for every pair, and the roots of all
    pairs come from one batched companion-matrix eigenvalue call.
    """
    from . import design

    plants, _ = gate.joint_plants(np.zeros(box.dim))
    ctrl = scen.controller
    motors = scen.robot.motors
    fr = np.array([f[0] for f in fractions])
    fk = np.array([f[1] for f in fractions])
    least = np.full(len(fractions), np.inf)
    for j, nominal in enumerate(plants):
        coords = [c for c in box.coordinates if c.name in _MOTOR and c.index == j]
        r_nom, kb_nom = motors.R[j], motors.k_b[j]

        def coef(plant, r_hat, kb_hat):
            gains = design.InnerGains(c1=ctrl.c1, rho=ctrl.rho, epsilon=ctrl.epsilon,
                                        R_hat=r_hat, kb_hat=kb_hat)
            return design.inner_loop_polynomial(plant, gains, gate.h)

        for signs in itertools.product((-1.0, 1.0), repeat=len(coords)):
            plant = dataclasses.replace(nominal, **{c.name.split(".")[1]: c.value(x)
                                                    for c, x in zip(coords, signs,
                                                                    strict=True)})
            c00 = coef(plant, 0.0, 0.0)
            dr = coef(plant, r_nom, 0.0) - c00
            dk = coef(plant, 0.0, kb_nom) - c00
            polys = c00[None, :] + fr[:, None] * dr[None, :] + fk[:, None] * dk[None, :]
            deg = polys.shape[1] - 1
            comp = np.zeros((len(fractions), deg, deg))
            comp[:, 0, :] = -polys[:, 1:] / polys[:, :1]
            comp[:, np.arange(1, deg), np.arange(deg - 1)] = 1.0
            roots = np.linalg.eigvals(comp)
            zeta = np.where((roots.imag != 0) | (roots.real >= 0),
                            -roots.real / np.abs(roots), 1.0)
            least = np.minimum(least, zeta.min(axis=1))
    return least


def check_possible(scen: Any, space: Any, reference: Mapping[str, float], *,
                   inner_min_damping: float | None = None) -> dict:
    """Refuse an uncertainty under which no estimate in ``space`` keeps the inner loop's
    damping >= ``inner_min_damping`` (default the design check's limit) on every motor vertex
    of the box (TuningError, exit 1, naming the parameter range responsible); return the
    least-bad estimate found."""
    from ._params import with_values

    def grid(name: str, n: int) -> list[float]:
        if name in space.names:
            p = space[name]
            return [p.decode(u) for u in np.linspace(0.0, 1.0, n)]
        return [float(reference[name])]

    fractions = list(itertools.product(grid("R_hat_frac", 15), grid("kb_hat_frac", 5)))
    box = UncertaintyBox(scen)
    gate = LinearGate(scen, box, lambda c: with_values(scen, c),
                      inner_min_damping=inner_min_damping)
    motor = [c for c in box.coordinates if c.name in _MOTOR]
    if len(motor) > 10 * len(scen.robot.motors.R):  # 2^10 vertices per joint at most
        return {}
    least = _inner_damping(box, gate, scen, fractions)
    best = int(np.argmax(least))
    if least[best] >= gate.zin:
        return {"R_hat_frac": fractions[best][0], "kb_hat_frac": fractions[best][1],
                "inner_damping": float(least[best])}
    culprits = []
    for name in sorted({c.name for c in motor}):
        narrowed = dataclasses.replace(
            scen.uncertainty,
            parameters=tuple(p for p in scen.uncertainty.parameters if p.name != name))
        sub = UncertaintyBox(scen, narrowed)
        g2 = LinearGate(scen, sub, gate.apply, inner_min_damping=inner_min_damping)
        if float(np.max(_inner_damping(sub, g2, scen, fractions))) >= gate.zin:
            spec = scen.uncertainty[name]
            culprits.append(spec.describe())
    what = " or ".join(culprits) if culprits else "the combined motor uncertainty"
    span = ", ".join(f"{n} in [{space[n].lo:g}, {space[n].hi:g}]" for n in
                     ("R_hat_frac", "kb_hat_frac") if n in space.names) or \
        "the scenario's estimates"
    raise TuningError(
        f"no design can hold on every plant of the uncertainty: with {what} the inner loop "
        f"(eq (20), q frozen, sampled hold) has damping < {gate.zin:g} on a vertex of the box "
        f"for every estimate with {span} (best {least[best]:.3g} at R_hat_frac = "
        f"{fractions[best][0]:g}, kb_hat_frac = {fractions[best][1]:g}); narrow that range")
