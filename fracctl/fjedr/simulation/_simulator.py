"""The compiled closed-loop simulator: one binary, many parameter vectors.

:class:`CompiledSimulator` loads (or builds and compiles) the binary of a
:class:`~fracctl.simulation.structure.SimStructure`, turns scenarios into its inputs (initial
loop state and parameter vector, :func:`initial_conditions`), runs one or many of them (metrics
only, or every sample's signals), and turns the accumulators into the metric dict. Instances
are shared per structure in this process and pickle by their structure.
"""

from __future__ import annotations

import functools
import math
import time
from typing import Any, cast

import casadi as ca
import numpy as np

from ..._support.limits import check_batch
from ..._support.progress import ProgressReporter
from ...errors import ConfigError, DimensionError
from ...problem import _metrics as mk
from .. import _model as robots
from .._redundancy import solve_ik
from .._scenario import Scenario
from .._urdf import URDFArm
from . import _codegen as codegen
from ._layout import PLANT_SIGNALS, check_dims, layouts, signal_layout
from ._structure import SimStructure

__all__ = ["CompiledSimulator", "initial_conditions", "get_simulator", "urdf_path"]


def _check_workspace(sc: Scenario) -> None:
    """Every reference point must be reachable with the true and the estimated lengths."""
    tt = Xd = None
    for label, lengths in (
        ("true", sc.robot.links.length),
        ("estimated (controller.link_lengths)", sc.controller.link_lengths),
    ):
        if _circle_inside(sc.trajectory, lengths):
            continue
        if Xd is None:
            tt = np.linspace(0.0, sc.trajectory.period, 721)
            Xd, _, _ = sc.trajectory.evaluate(tt)
        try:
            robots.inverse_kinematics_np(lengths, Xd)
        except ConfigError as exc:
            raise ConfigError(f"trajectory: {exc} ({label} link lengths)") from None


def _circle_inside(trajectory: Any, lengths: Any, margin: float = 1e-9) -> bool:
    """True when a planar circle lies inside the open annulus ``|l1 - l2| < |X| < l1 + l2``
    with a relative margin: every point then passes the sampled check, which is skipped (a
    Monte-Carlo study checks every sampled plant).  False means "check the points"."""
    center = getattr(trajectory, "center", None)
    if center is None or len(center) != 2 or len(lengths) != 2:
        return False
    d = math.hypot(*center)
    l1, l2 = float(lengths[0]), float(lengths[1])
    inner, outer = abs(d - trajectory.radius), d + trajectory.radius
    return abs(l1 - l2) * (1 + margin) + margin < inner and outer < (l1 + l2) * (1 - margin)


def initial_conditions(sc: Scenario, operator=None) -> dict[str, np.ndarray]:
    """Initial plant state and controller presets (docs/paper-notes.md §3).

    The robot starts on the path, X(0) = X_d(0), with matched velocity (``sim.initial`` picks
    the lengths of the inverse kinematics), at the quasi-static state of
    :func:`fracctl.robots.equilibrium_state`.  The integrator preset makes theta_d(0) = theta(0):
    joint space ``K_I int E (0) = theta(0) - K_d D^gamma E(0) - K_p E(0)`` in (21), task space
    ``theta_d(0) = theta(0)`` in (50); hence e(0) = 0 and S(0) = 0 (``controller.integrator_preset
    = false`` starts the integrator at zero instead).

    Returns
    -------
    dict
        ``plant`` (5n,), ``zeta`` (n,) (the integrator state incl. preset), ``E0`` (the outer
        error at t = 0), ``q0``.
    """
    c = sc.controller
    if isinstance(sc.robot.links, URDFArm):
        return _urdf_initial_conditions(sc)
    _check_workspace(sc)
    mode = sc.sim.initial
    if mode == "auto":
        mode = "estimated" if c.space == "joint" else "true"
    l_init = c.link_lengths if mode == "estimated" else sc.robot.links.length
    Xd0, Xd_dot0, _ = sc.trajectory.evaluate(0.0)
    q0 = robots.inverse_kinematics_np(l_init, Xd0)
    qd0 = np.linalg.solve(robots.jacobian_np(l_init, q0), Xd_dot0)
    plant = robots.equilibrium_state(sc.robot, q0, qd0)
    n = sc.robot.n
    th0 = plant[2 * n : 3 * n]
    if c.space == "joint":
        E0 = robots.inverse_kinematics_np(c.link_lengths, Xd0) - q0
        if operator is None:
            operator = SimStructure.from_scenario(sc).family().operator(c.gamma)
        y0 = np.array([operator.step(operator.initial_state(), float(e))[1] for e in E0])
        zeta = th0 - c.kd * y0 - c.kp * E0
    else:
        l_meas = sc.robot.links.length if c.measurement == "external" else c.link_lengths
        E0 = Xd0 - robots.forward_kinematics_np(l_meas, q0)
        zeta = th0.copy()
    if not c.integrator_preset:
        zeta = np.zeros(n)
    return {"plant": plant, "zeta": zeta, "E0": E0, "q0": q0}


def urdf_path(sc: Scenario, points: int = 721) -> tuple[np.ndarray, np.ndarray]:
    """``(t, q)``: the joint angles of a URDF arm along the reference path (one lap or the
    whole run if shorter), by inverse kinematics from the arm's home configuration.

    Raises
    ------
    ConfigError
        Naming the first time at which the path leaves the reachable workspace.
    """
    try:
        tt, q = _path(sc.robot.links, sc.trajectory, min(sc.trajectory.period, sc.sim.duration),
                      int(points))
    except ConfigError as exc:
        raise ConfigError(f"{sc.name}: {exc}") from None
    return tt.copy(), q.copy()


@functools.lru_cache(maxsize=64)
def _path(arm: URDFArm, trajectory: Any, t_end: float, points: int) -> tuple:
    """The path's inverse kinematics, once per (arm, circle, horizon): the samples of a
    Monte-Carlo study or a tuning run vary motors and gains, never the kinematics."""
    num = arm.numeric()
    tt = np.linspace(0.0, t_end, points)
    Xd, _, _ = trajectory.evaluate(tt)
    return tt, solve_ik(num.fk, num.jacobian, Xd, np.array(arm.home), times=tt,
                        fk_jac=num.fk_jacobian)


def _urdf_initial_conditions(sc: Scenario) -> dict[str, np.ndarray]:
    """Initial conditions of a URDF arm: on the path (IK from home), matched velocity (DLS),
    at the quasi-static state; e(0) = 0 (the integrator preset as for the planar arm)."""
    arm, c = cast(URDFArm, sc.robot.links), sc.controller  # called for URDF arms only
    _, q_path = urdf_path(sc)
    q0 = q_path[0]
    Xd0, Xd_dot0, _ = sc.trajectory.evaluate(0.0)
    J = arm.numeric().jacobian(q0)
    qd0 = J.T @ np.linalg.solve(J @ J.T + c.damping**2 * np.eye(J.shape[0]), Xd_dot0)
    plant = robots.equilibrium_state(sc.robot, q0, qd0)
    n = sc.robot.n
    zeta = plant[2 * n : 3 * n].copy() if c.integrator_preset else np.zeros(n)
    E0 = np.zeros(n) if c.space == "joint" else Xd0 - arm.numeric().fk(q0)
    return {"plant": plant, "zeta": zeta, "E0": E0, "q0": q0}


# ----------------------------------------------------------------------------------------------
# compiled simulator
# ----------------------------------------------------------------------------------------------

_SIMULATORS: dict[str, CompiledSimulator] = {}


def get_simulator(structure: SimStructure) -> CompiledSimulator:
    """The compiled simulator of ``structure``, built once per process and reused."""
    key = structure.key()
    sim = _SIMULATORS.get(key)
    if sim is None:
        sim = CompiledSimulator(structure)
        _SIMULATORS[key] = sim
    return sim


class CompiledSimulator:
    """One compiled closed-loop binary for a :class:`~fracctl.simulation.structure.SimStructure`.

    Create with :meth:`for_scenario` (in-process and on-disk caches); the whole API is listed
    in ``docs/methods-simulation.md``.
    """

    def __init__(self, structure: SimStructure):
        self.structure = structure
        t0 = time.perf_counter()
        so_cached = codegen.binary_path(structure).exists()
        self.family = structure.family()
        self.param_layout, self.state_layout = layouts(structure, self.family)
        self._fns, info = codegen.compile_functions(structure)
        self._native = self._fns.get("native")
        self.info = dict(info)
        self.info["setup_s"] = time.perf_counter() - t0
        self.info["cached"] = so_cached and info["compiled"]
        self.compiled = bool(info["compiled"])
        self._maps: dict[tuple[int, int], ca.Function] = {}
        self._lanes_tried = False
        self._ops: dict[float, Any] = {}
        self._sig = signal_layout(structure.n, structure.m)

    # -- construction / pickling ---------------------------------------------------------------
    @classmethod
    def for_scenario(cls, scenario: Scenario) -> CompiledSimulator:
        """The simulator for a scenario's structure (reused when already built)."""
        return get_simulator(SimStructure.from_scenario(scenario))

    def __reduce__(self):
        return (get_simulator, (self.structure,))

    @property
    def n_state(self) -> int:
        """Length of the loop state x0."""
        return self.state_layout.size

    @property
    def n_param(self) -> int:
        """Length of the parameter vector p."""
        return self.param_layout.size

    @property
    def batch_values(self) -> int:
        """Numbers held per plant of a batch (initial and final state, parameters,
        accumulators): the memory estimate of :func:`fracctl._support.limits.check_batch`."""
        n_acc = self.state_layout.size - self.state_layout.acc_start
        return 2 * self.n_state + self.n_param + n_acc

    @property
    def lane_width(self) -> int:
        """Plants per SIMD step of the widest batch kernel on this CPU (1: no lane kernels,
        the batch runs plant after plant); builds the kernels if needed."""
        return self._native.lane_width() if self.lane_library() else 1

    def lane_library(self) -> str | None:
        """Path of the batch's lane kernels
        (:func:`fracctl.fjedr.simulation._codegen.compile_lanes`), built on first use; None
        without them (virtual machine, or a build that failed)."""
        nat = self._native
        if nat is None:
            return None
        if not nat.vectorised and not self._lanes_tried:
            self._lanes_tried = True
            path = codegen.compile_lanes(self.structure)
            if path is not None:
                try:
                    nat.attach_lanes(path)
                except RuntimeError as exc:
                    codegen.notice(f"batch lane kernels not loaded ({exc}); batches run plant "
                                   "after plant")
        return nat.lanes_path

    def accepts(self, scenario: Scenario) -> bool:
        """True if ``scenario`` runs on this binary (same structure)."""
        return self.structure.runs(SimStructure.from_scenario(scenario))

    # -- inputs ------------------------------------------------------------------------------
    def inputs(self, scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
        """``(x0, p)`` for a scenario of this structure."""
        if not self.accepts(scenario):
            other = SimStructure.from_scenario(scenario)
            diff = {
                k: (getattr(self.structure, k), getattr(other, k))
                for k in self.structure.__dataclass_fields__
                if getattr(self.structure, k) != getattr(other, k)
            }
            raise ConfigError(
                f"scenario {scenario.name!r} needs another compiled simulator: structural "
                f"settings differ (this, given): {diff}"
            )
        ic = initial_conditions(scenario, self._operator(scenario.controller.gamma))
        sl = self.state_layout
        x0 = np.zeros(sl.size)
        x0[sl.slices["plant"]] = ic["plant"]
        x0[sl.slices["zeta"]] = ic["zeta"]
        if "q_ref" in sl.slices:
            x0[sl.slices["q_ref"]] = ic["q0"]
        x0[sl.slices["hyst_dir"]] = 2.0
        x0[sl.slices["div_time"]] = -1.0
        return x0, self.param_layout.pack(scenario)

    def _operator(self, gamma: float) -> Any:
        """The family's streaming operator of order ``gamma`` (built once per order: a batch of
        plants under one design asks for the same order every time)."""
        key = float(gamma)
        op = self._ops.get(key)
        if op is None:
            if len(self._ops) >= 64:
                self._ops.clear()
            op = self._ops[key] = self.family.operator(gamma)
        return op

    # -- runs --------------------------------------------------------------------------------
    def metrics(self, scenario: Scenario) -> dict[str, Any]:
        """Metrics of one scenario (no signal arrays)."""
        x0, p = self.inputs(scenario)
        return self.run_metrics(x0, p)

    def run_metrics(
        self, x0: np.ndarray, p: np.ndarray, *, progress: bool | None = None
    ) -> dict:
        """Metrics from raw inputs (see :meth:`inputs`).  ``progress=None``: a bar only for a
        long virtual-machine run on a terminal."""
        x0 = check_dims("x0", x0, self.n_state)
        p = check_dims("p", p, self.n_param)
        use_bar = _want_progress(progress, self.compiled, self.structure.n_steps)
        if self._native is not None and not use_bar:
            xs, acc, _ = self._native.run(x0, p, self.structure.n_steps)
        elif self._native is not None:
            xs, acc, _ = self._native_pieces(x0, p, signals=False)
        else:
            xs, acc, _ = self._python_loop(x0, p, signals=False, progress=use_bar)
        return self.metrics_from_acc(np.asarray(acc).ravel(), np.asarray(xs).ravel(), p)

    def run_signals(self, scenario: Scenario, *, progress: bool | None = None):
        """``(t, signals, metrics)`` with every sample (t_0 .. t_N)."""
        x0, p = self.inputs(scenario)
        use_bar = _want_progress(progress, self.compiled, self.structure.n_steps)
        if self._native is not None and not use_bar:
            xs, acc, sig = self._native.run(x0, p, self.structure.n_steps, every=1)
        elif self._native is not None:
            xs, acc, sig = self._native_pieces(x0, p, signals=True)
        else:
            xs, acc, sig = self._python_loop(x0, p, signals=True, progress=use_bar)
            sig = np.asarray(sig).T
        xs, acc = np.asarray(xs).ravel(), np.asarray(acc).ravel()
        N = self.structure.n_steps
        t = np.arange(N + 1) * self.structure.h
        signals = {name: sig[:, sl] for name, sl in self._sig.items()}  # views, no copy
        return t, signals, self.metrics_from_acc(acc, xs, p)

    def run_batch_arrays(self, X0: np.ndarray, P: np.ndarray, *, threads: int = 1,
                         lanes: bool = True) -> list[dict]:
        """Metrics of B runs: ``X0`` (n_state, B), ``P`` (n_param, B); one call, ``threads``
        GIL-free worker threads.

        Compiled, the B closed loops advance in lockstep, one per SIMD lane
        (:mod:`fracctl.fjedr.simulation._lanes`; ``lanes=False``: one after the other): the same
        numbers as :meth:`run_metrics` of each column to the last bit, whatever B, the lane
        width or ``threads``.  A plant that diverges (or meets a NaN) stops at that step and is
        flagged ``diverged``; it never changes another plant's numbers.  A batch above
        :data:`fracctl._support.limits.MAX_BATCH_BYTES` is refused before it starts.
        """
        X0 = check_dims("X0", X0, self.n_state)
        P = check_dims("P", P, self.n_param)
        if X0.shape[1] != P.shape[1]:
            raise DimensionError(f"X0 and P must have the same columns; got {X0.shape[1]} and "
                                 f"{P.shape[1]}")
        B = X0.shape[1]
        check_batch(B, self.batch_values)
        threads = max(1, int(threads))
        if self._native is not None:  # several plants per call; threads share the columns
            if lanes and B > 1:
                self.lane_library()
            XS, ACC = self._native.run_batch(X0.T, P.T, self.structure.n_steps, threads=threads,
                                             lanes=lanes)
            return [self.metrics_from_acc(ACC[j], XS[j], P[:, j]) for j in range(B)]
        key = (B, threads)
        if key not in self._maps:
            f = self._fns["run_metrics"]
            self._maps[key] = f.map(B, "thread", threads) if threads > 1 else f.map(B)
        XS, ACC = self._maps[key](X0, P)
        XS, ACC = np.asarray(XS), np.asarray(ACC)
        return [self.metrics_from_acc(ACC[:, j], XS[:, j], P[:, j]) for j in range(B)]

    def run_batch(self, scenarios, *, threads: int = 1, lanes: bool = True) -> list[dict]:
        """Metrics of many scenarios of this structure in one call (:meth:`run_batch_arrays`;
        :func:`fracctl.fjedr.simulation.simulate_batch` takes any mix of structures)."""
        scenarios = list(scenarios)
        if not scenarios:
            return []
        check_batch(len(scenarios), self.batch_values)
        pairs = [self.inputs(s) for s in scenarios]
        X0 = np.stack([a for a, _ in pairs], axis=1)
        P = np.stack([b for _, b in pairs], axis=1)
        return self.run_batch_arrays(X0, P, threads=threads, lanes=lanes)

    # -- internals -----------------------------------------------------------------------------
    def _native_pieces(self, x0, p, *, signals: bool, pieces: int = 50):
        """The native loop in ``pieces`` runs with a progress report (the same numbers: each
        run continues from the state the previous one ended in)."""
        N = self.structure.n_steps
        bounds = np.linspace(0, N, min(pieces, N) + 1).astype(int)
        xs, parts, acc = np.asarray(x0, dtype=float).ravel(), [], None
        with ProgressReporter(N, "simulate", unit="step", enabled=True) as bar:
            for lo, hi in zip(bounds[:-1], bounds[1:], strict=True):
                xs, acc, sig = self._native.run(xs, p, int(hi - lo), every=1 if signals else 0)
                if signals:
                    parts.append(sig if hi == N else sig[:-1])
                bar.update(int(hi - lo))
        return xs, acc, (np.concatenate(parts) if signals else None)

    def _python_loop(self, x0, p, *, signals: bool, progress: bool):
        """Chunk by chunk from Python (VM fallback, or a progress bar)."""
        st = self.structure
        N, C = st.n_steps, st.chunk
        n_chunks, rem = divmod(N, C)
        step = self._fns["step"]
        chunk = self._fns["chunk_signals" if signals else "chunk_metrics"]
        xs = ca.DM(x0)
        parts = []
        bar = ProgressReporter(n_chunks + rem, "simulate", unit="chunk", enabled=progress)
        div = self.state_layout.slices["diverged"].start
        try:
            for _ in range(n_chunks):
                if signals:
                    xs, sig = chunk(xs, p)
                    parts.append(np.asarray(sig))
                else:
                    xs = chunk(xs, p)
                bar.update(1)
                if not signals and float(xs[div]) > 0:  # diverged: stop early (flagged)
                    rem = 0
                    break
            for _ in range(rem):
                xs, sig, _ = step(xs, p)
                if signals:
                    parts.append(np.asarray(sig))
                bar.update(1)
        finally:
            bar.close()
        _, sig_last, acc = step(xs, p)
        sig = np.hstack(parts + [np.asarray(sig_last)]) if signals else None
        return xs, acc, sig

    def metrics_from_acc(self, acc: np.ndarray, xs: np.ndarray, p: np.ndarray) -> dict[str, Any]:
        """Turn the accumulator vector (and final loop state) into the metric dict."""
        sl, st = self.state_layout, self.structure
        p = np.asarray(p).ravel()
        off = sl.acc_start

        def a(name):
            s = sl.slices[name]
            return np.asarray(acc[s.start - off : s.stop - off])

        def a1(name):
            return float(a(name)[0])

        N1 = st.n_steps + 1
        h = st.h
        n_ss = a1("n_ss")
        v_max = float(p[self.param_layout.slices["controller.v_max"]][0])
        rev = a("reversals")
        chat = rev / (n_ss * h) if n_ss > 0 else np.zeros_like(rev)
        diverged = a1("diverged") > 0
        m = {
            mk.TS_ERROR_MAX_M: a1("ts_max"),
            mk.TS_ERROR_MAX_SS_M: a1("ts_max_ss"),
            mk.TS_ERROR_RMS_M: math.sqrt(a1("ts_sq") / N1),
            mk.TS_ERROR_RMS_SS_M: math.sqrt(a1("ts_sq_ss") / n_ss) if n_ss else float("nan"),
            mk.JS_ERROR_MAX_RAD: a1("js_max"),
            mk.JS_ERROR_MAX_SS_RAD: a1("js_max_ss"),
            mk.JS_ERROR_RMS_RAD: math.sqrt(a1("js_sq") / N1),
            mk.JS_ERROR_RMS_SS_RAD: math.sqrt(a1("js_sq_ss") / n_ss) if n_ss else float("nan"),
            mk.ITAE: a1("itae_ts") if st.space == "task" else a1("itae_js"),
            mk.ITAE_TS: a1("itae_ts"),
            mk.ITAE_JS: a1("itae_js"),
            mk.U_PEAK_V: float(np.max(a("u_peak"))),
            mk.U_PEAK_SS_V: float(np.max(a("u_peak_ss"))),
            mk.U_PEAK_PER_JOINT_V: a("u_peak").tolist(),
            mk.V_DEMAND_PEAK_V: float(np.max(a("v_peak"))),
            mk.V_DEMAND_PEAK_SS_V: float(np.max(a("v_peak_ss"))),
            mk.SATURATED_FRACTION: a1("sat_any") / N1,
            mk.SATURATED_FRACTION_SS: a1("sat_any_ss") / n_ss if n_ss else float("nan"),
            mk.SATURATED_FRACTION_PER_JOINT: (a("sat") / N1).tolist(),
            mk.CHATTER: float(np.max(chat)),
            mk.CHATTER_PER_JOINT: chat.tolist(),
            mk.DIVERGED: bool(diverged),
            mk.DIVERGED_AT_S: a1("div_time") if diverged else None,
            mk.V_MAX_V: v_max,
        }
        if diverged:
            n = st.n
            plant = np.asarray(xs).ravel()[sl.slices["plant"]]
            m["diverged_state"] = {
                name: plant[i * n : (i + 1) * n].tolist()
                for i, name in enumerate(PLANT_SIGNALS)
            }
        return m


def _want_progress(progress: bool | None, compiled: bool, n_steps: int) -> bool:
    if progress is not None:
        return bool(progress)
    # the compiled loop runs 1e5 steps in well under 0.1 s: a report for the slow VM path
    # from 2e4 steps, for the compiled one from 2e6 (a run of seconds; a bar on a terminal,
    # plain lines otherwise: fracctl.progress)
    return n_steps >= (COMPILED_PROGRESS_STEPS if compiled else 20_000)


#: Steps of a compiled run from which ``progress=None`` reports (about 2 s of stepping).
COMPILED_PROGRESS_STEPS = 2_000_000

