"""Fast closed-loop simulation of the FJEDR under the paper's controllers: ``simulate(scenario)``.

Quick use::

    from fracctl import load_scenario, simulate
    res = simulate(load_scenario("paper-sim1"))
    res.metrics["ts_error_max_ss_m"], res.signals["u"], res.t

Compiled-simulator API (for tuning and Monte-Carlo: one binary, many parameter vectors)
-----------------------------------------------------------------------------------------
::

    sim = CompiledSimulator.for_scenario(scenario)   # build + compile, or load from the cache
    sim.accepts(other_scenario) -> bool   # same structure (n, space, measurement, gamma,
                                          # operator tol/taps, h, n_steps, chunk, substeps)
    x0, p = sim.inputs(scenario)          # initial loop state (sim.n_state,) and parameter
                                          # vector (sim.n_param,); ValueError-derived
                                          # ConfigError if the structure differs
    sim.metrics(scenario) -> dict         # metrics only, no signal arrays (the fast path)
    sim.run_metrics(x0, p) -> dict        # the same from raw inputs
    sim.run_batch(scenarios, threads=1) -> list[dict]       # many scenarios, one call
    sim.run_batch_arrays(X0, P, threads=1) -> list[dict]    # X0 (n_state, B), P (n_param, B)
    sim.run_signals(scenario) -> (t, signals, metrics)      # every sample, for figures
    sim.param_layout.slices["controller.kd"] -> slice       # where a parameter sits in p
    sim.n_state, sim.n_param, sim.structure (SimStructure), sim.compiled (bool),
    sim.info (dict: path of the .so, key, build_s, compile_s, cached)
    pickle.dumps(sim)                     # re-created on unpickle from the structure (the .so
                                          # comes from the cache, or is rebuilt)

Metric dicts (every run path returns the same keys): ``ts_error_{max,rms}[_ss]_m``,
``js_error_{max,rms}[_ss]_rad``, ``itae`` (task-space error for task-space scenarios,
joint-space otherwise), ``itae_ts``, ``itae_js``, ``u_peak_V``, ``u_peak_ss_V``,
``u_peak_per_joint_V``, ``v_demand_peak_V``, ``v_demand_peak_ss_V``, ``saturated_fraction``,
``saturated_fraction_ss``, ``saturated_fraction_per_joint``, ``chatter`` (voltage reversals per
second in steady state, hysteresis ``sim.chatter_threshold``), ``chatter_per_joint``,
``diverged``, ``diverged_at_s`` (None unless diverged), ``v_max_V``, and when diverged
``diverged_state`` (the last good plant state by signal name).

``run_batch*`` evaluates ``Function.map(B, "thread", threads)`` of the compiled run (GIL-free
threads).  What is *structural* (selects the binary): ``controller.space``,
``controller.measurement``, ``controller.gamma``, ``controller.operator_tol``,
``controller.operator_recent``, ``sim.h``, ``sim.duration`` (through N), ``sim.chunk``,
``sim.substeps`` and n; everything else (true plant parameters, the other gains, the estimates,
the reference, the disturbance, ``sim.t_ss``, ``sim.chatter_threshold`` and the runaway bounds)
is a numeric input.  Tuning gamma therefore recompiles once per distinct gamma (about 1.5 s,
then cached on disk).

Divergence: a non-finite state or demand, or |q|, |r theta| > ``sim.q_bound``, |q_dot|,
|r theta_dot| > ``sim.qdot_bound``, |I| > ``sim.current_bound``, checked at every step inside the
loop; the state is frozen at the last good value.  ``metrics["diverged"]`` is then True and
``metrics["diverged_at_s"]`` the time; :func:`simulate` raises
:class:`~fracctl.errors.SimulationDiverged` (``on_divergence="raise"``, default) or returns the
result (``on_divergence="return"``).  The batch API never raises: read ``diverged``.

Cache: compiled binaries live in ``$FRACCTL_CACHE`` (default ``~/.cache/fracctl``), one ``.so``
per structure, named by a hash of the structure, the CasADi version and the source code of the
model; written atomically.  Without a C compiler the CasADi virtual machine runs the same
functions (about 5-10x slower) after a one-line notice on stderr.

The discrete algorithm (one sample k, t_k = k h; the controller of :mod:`fracctl.controllers`):
measure the state, compute the voltage, hold it over [t_k, t_k + h] while classical RK4
(``sim.substeps`` sub-steps) integrates eqs (6)-(8) with the true parameters.  Metrics cover the
N + 1 samples t_0 .. t_N (:mod:`fracctl.metrics` states the rules; the compiled loop accumulates
the same quantities).  :func:`simulate_reference` is an independent plain NumPy loop of the same
algorithm (full-memory GL by default): the tests' and the benchmark's baseline.

Signals (arrays (N + 1, n) unless stated): ``q, q_dot, theta, theta_dot, current`` (state at t_k),
``q_d`` (the controller's desired link angles: inverse kinematics of X_d with the *estimated*
lengths in joint space; with the *true* lengths in task space, where the controller itself has no
q_d), ``theta_d``, ``u`` (applied voltage after the limiter), ``v`` (unclipped demand of eq 25),
``S`` (sliding surface), ``X`` (N + 1, 2: end effector with the true lengths), ``X_d`` (N + 1, 2).
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from . import _compile as cp
from . import controllers as ctl
from . import robots
from .errors import ConfigError, DimensionError, FracctlError, SimulationDiverged
from .integrators import rk4
from .metrics import summarize
from .scenario import Scenario, load_scenario

__all__ = [
    "SimResult",
    "CompiledSimulator",
    "simulate",
    "simulate_reference",
    "initial_conditions",
]


# ----------------------------------------------------------------------------------------------
# result
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SimResult:
    """One closed-loop run.

    Attributes
    ----------
    scenario : Scenario
    t : ndarray (N + 1,)
        Sample times [s].
    signals : dict of str to ndarray
        See the module docstring (empty for a metrics-only run).
    metrics : dict
        See :mod:`fracctl.metrics` and :meth:`CompiledSimulator.metrics_from_acc`.
    stability : dict
        ``{"paper": check_stability(K_d s^(1+gamma) + K_p s + K_I).to_dict()}``.
    timings : dict
        ``compile_s`` (build + C compile, 0 when cached), ``load_s``, ``run_s``, ``total_s``,
        ``compiled`` (bool), ``cached`` (bool).
    """

    scenario: Scenario
    t: np.ndarray
    signals: dict[str, np.ndarray]
    metrics: dict[str, Any]
    stability: dict[str, Any] = field(default_factory=dict)
    timings: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """``{"scenario", "metrics", "stability", "timings"}`` (JSON-ready with fracctl.io)."""
        return {
            "scenario": self.scenario.to_dict(),
            "metrics": dict(self.metrics),
            "stability": dict(self.stability),
            "timings": dict(self.timings),
        }

    def plot(self, **kw):
        """Overview figure (path, error norms, voltages) via :mod:`fracctl.plotting`."""
        from .plotting import plot_overview

        return plot_overview(self, **kw)


# ----------------------------------------------------------------------------------------------
# initial conditions
# ----------------------------------------------------------------------------------------------


def _check_workspace(sc: Scenario) -> None:
    """Every reference point must be reachable with the true and the estimated lengths."""
    tt = np.linspace(0.0, sc.trajectory.period, 721)
    Xd, _, _ = sc.trajectory.evaluate(tt)
    for label, lengths in (
        ("true", sc.robot.links.length),
        ("estimated (controller.link_lengths)", sc.controller.link_lengths),
    ):
        try:
            robots.inverse_kinematics_np(lengths, Xd)
        except ConfigError as exc:
            raise ConfigError(f"trajectory: {exc} ({label} link lengths)") from None


def initial_conditions(sc: Scenario, operator=None) -> dict[str, np.ndarray]:
    """Initial plant state and controller presets (notes section 3).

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
            operator = cp.SimStructure.from_scenario(sc).operator()
        y0 = np.array([operator.step(operator.initial_state(), float(e))[1] for e in E0])
        zeta = th0 - c.kd * y0 - c.kp * E0
    else:
        l_meas = sc.robot.links.length if c.measurement == "external" else c.link_lengths
        E0 = Xd0 - robots.forward_kinematics_np(l_meas, q0)
        zeta = th0.copy()
    if not c.integrator_preset:
        zeta = np.zeros(n)
    return {"plant": plant, "zeta": zeta, "E0": E0, "q0": q0}


# ----------------------------------------------------------------------------------------------
# compiled simulator
# ----------------------------------------------------------------------------------------------

_SIMULATORS: dict[str, CompiledSimulator] = {}


def _get_simulator(structure: cp.SimStructure) -> CompiledSimulator:
    key = structure.key()
    sim = _SIMULATORS.get(key)
    if sim is None:
        sim = CompiledSimulator(structure)
        _SIMULATORS[key] = sim
    return sim


class CompiledSimulator:
    """One compiled closed-loop binary for a :class:`~fracctl._compile.SimStructure`.

    Create with :meth:`for_scenario` (in-process and on-disk caches).  See the module docstring
    for the API.
    """

    def __init__(self, structure: cp.SimStructure):
        self.structure = structure
        t0 = time.perf_counter()
        so_cached = (cp.cache_dir() / f"fracctl_{structure.key()}.so").exists()
        self.operator = structure.operator()
        self.param_layout = cp.ParamLayout(structure.n)
        self.state_layout = cp.StateLayout(structure.n, self.operator.state_size)
        self._fns, info = cp.compile_functions(structure)
        self.info = dict(info)
        self.info["setup_s"] = time.perf_counter() - t0
        self.info["cached"] = so_cached and info["compiled"]
        self.compiled = bool(info["compiled"])
        self._maps: dict[tuple[int, int], ca.Function] = {}
        self._sig = cp.signal_layout(structure.n)

    # -- construction / pickling ---------------------------------------------------------------
    @classmethod
    def for_scenario(cls, scenario: Scenario) -> CompiledSimulator:
        """The simulator for a scenario's structure (reused when already built)."""
        return _get_simulator(cp.SimStructure.from_scenario(scenario))

    def __reduce__(self):
        return (_get_simulator, (self.structure,))

    @property
    def n_state(self) -> int:
        """Length of the loop state x0."""
        return self.state_layout.size

    @property
    def n_param(self) -> int:
        """Length of the parameter vector p."""
        return self.param_layout.size

    def accepts(self, scenario: Scenario) -> bool:
        """True if ``scenario`` runs on this binary (same structure)."""
        return self.structure.runs(cp.SimStructure.from_scenario(scenario))

    # -- inputs ------------------------------------------------------------------------------
    def inputs(self, scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
        """``(x0, p)`` for a scenario of this structure."""
        if not self.accepts(scenario):
            other = cp.SimStructure.from_scenario(scenario)
            diff = {
                k: (getattr(self.structure, k), getattr(other, k))
                for k in self.structure.__dataclass_fields__
                if getattr(self.structure, k) != getattr(other, k)
            }
            raise ConfigError(
                f"scenario {scenario.name!r} needs another compiled simulator: structural "
                f"settings differ (this, given): {diff}"
            )
        ic = initial_conditions(scenario, self.operator)
        sl = self.state_layout
        x0 = np.zeros(sl.size)
        x0[sl.slices["plant"]] = ic["plant"]
        x0[sl.slices["zeta"]] = ic["zeta"]
        x0[sl.slices["hyst_dir"]] = 2.0
        x0[sl.slices["div_time"]] = -1.0
        return x0, self.param_layout.pack(scenario)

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
        x0 = cp.check_dims("x0", x0, self.n_state)
        p = cp.check_dims("p", p, self.n_param)
        use_bar = _want_progress(progress, self.compiled, self.structure.n_steps)
        if self.compiled and not use_bar:
            xs, acc = self._fns["run_metrics"](x0, p)
        else:
            xs, acc, _ = self._python_loop(x0, p, signals=False, progress=use_bar)
        return self.metrics_from_acc(np.asarray(acc).ravel(), np.asarray(xs).ravel(), p)

    def run_signals(self, scenario: Scenario, *, progress: bool | None = None):
        """``(t, signals, metrics)`` with every sample (t_0 .. t_N)."""
        x0, p = self.inputs(scenario)
        use_bar = _want_progress(progress, self.compiled, self.structure.n_steps)
        if self.compiled and not use_bar:
            xs, acc, sig = self._fns["run_signals"](x0, p)
            sig = np.asarray(sig)
        else:
            xs, acc, sig = self._python_loop(x0, p, signals=True, progress=use_bar)
        xs, acc = np.asarray(xs).ravel(), np.asarray(acc).ravel()
        N = self.structure.n_steps
        t = np.arange(N + 1) * self.structure.h
        signals = {name: sig[sl, :].T.copy() for name, sl in self._sig.items()}
        return t, signals, self.metrics_from_acc(acc, xs, p)

    def run_batch_arrays(self, X0: np.ndarray, P: np.ndarray, *, threads: int = 1) -> list[dict]:
        """Metrics of B runs: ``X0`` (n_state, B), ``P`` (n_param, B); one call, ``threads``
        GIL-free worker threads."""
        X0 = cp.check_dims("X0", X0, self.n_state)
        P = cp.check_dims("P", P, self.n_param)
        if X0.shape[1] != P.shape[1]:
            raise DimensionError(f"X0 and P must have the same columns; got {X0.shape[1]} and "
                                 f"{P.shape[1]}")
        B = X0.shape[1]
        threads = max(1, int(threads))
        key = (B, threads)
        if key not in self._maps:
            f = self._fns["run_metrics"]
            self._maps[key] = f.map(B, "thread", threads) if threads > 1 else f.map(B)
        XS, ACC = self._maps[key](X0, P)
        XS, ACC = np.asarray(XS), np.asarray(ACC)
        return [self.metrics_from_acc(ACC[:, j], XS[:, j], P[:, j]) for j in range(B)]

    def run_batch(self, scenarios, *, threads: int = 1) -> list[dict]:
        """Metrics of many scenarios of this structure in one call."""
        scenarios = list(scenarios)
        if not scenarios:
            return []
        pairs = [self.inputs(s) for s in scenarios]
        X0 = np.stack([a for a, _ in pairs], axis=1)
        P = np.stack([b for _, b in pairs], axis=1)
        return self.run_batch_arrays(X0, P, threads=threads)

    # -- internals -----------------------------------------------------------------------------
    def _python_loop(self, x0, p, *, signals: bool, progress: bool):
        """Chunk by chunk from Python (VM fallback, or a progress bar)."""
        st = self.structure
        N, C = st.n_steps, st.chunk
        n_chunks, rem = divmod(N, C)
        step = self._fns["step"]
        chunk = self._fns["chunk_signals" if signals else "chunk_metrics"]
        xs = ca.DM(x0)
        parts = []
        bar = _bar(n_chunks + rem, progress)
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
            "ts_error_max_m": a1("ts_max"),
            "ts_error_max_ss_m": a1("ts_max_ss"),
            "ts_error_rms_m": math.sqrt(a1("ts_sq") / N1),
            "ts_error_rms_ss_m": math.sqrt(a1("ts_sq_ss") / n_ss) if n_ss else float("nan"),
            "js_error_max_rad": a1("js_max"),
            "js_error_max_ss_rad": a1("js_max_ss"),
            "js_error_rms_rad": math.sqrt(a1("js_sq") / N1),
            "js_error_rms_ss_rad": math.sqrt(a1("js_sq_ss") / n_ss) if n_ss else float("nan"),
            "itae": a1("itae_ts") if st.space == "task" else a1("itae_js"),
            "itae_ts": a1("itae_ts"),
            "itae_js": a1("itae_js"),
            "u_peak_V": float(np.max(a("u_peak"))),
            "u_peak_ss_V": float(np.max(a("u_peak_ss"))),
            "u_peak_per_joint_V": a("u_peak").tolist(),
            "v_demand_peak_V": float(np.max(a("v_peak"))),
            "v_demand_peak_ss_V": float(np.max(a("v_peak_ss"))),
            "saturated_fraction": a1("sat_any") / N1,
            "saturated_fraction_ss": a1("sat_any_ss") / n_ss if n_ss else float("nan"),
            "saturated_fraction_per_joint": (a("sat") / N1).tolist(),
            "chatter": float(np.max(chat)),
            "chatter_per_joint": chat.tolist(),
            "diverged": bool(diverged),
            "diverged_at_s": a1("div_time") if diverged else None,
            "v_max_V": v_max,
        }
        if diverged:
            n = st.n
            plant = np.asarray(xs).ravel()[sl.slices["plant"]]
            m["diverged_state"] = {
                name: plant[i * n : (i + 1) * n].tolist()
                for i, name in enumerate(cp.PLANT_SIGNALS)
            }
        return m


def _want_progress(progress: bool | None, compiled: bool, n_steps: int) -> bool:
    if progress is not None:
        return bool(progress)
    # the compiled loop runs 1e5 steps in about 0.1 s: a bar only for the slow VM path
    return (not compiled) and n_steps >= 20_000 and sys.stderr.isatty()


def _bar(total: int, enabled: bool):
    from tqdm import tqdm

    return tqdm(total=total, disable=not enabled, file=sys.stderr, unit="chunk", leave=False)


# ----------------------------------------------------------------------------------------------
# public entry points
# ----------------------------------------------------------------------------------------------


def _stability(sc: Scenario) -> dict[str, Any]:
    from .stability import check_stability

    try:
        rep = check_stability(sc.controller.polynomial_terms())
        return {"paper": rep.to_dict()}
    except FracctlError as exc:  # e.g. all gains zero: nothing to test
        return {"paper": {"verdict": "inconclusive", "stable": False, "reason": str(exc)}}


def _raise_diverged(sc: Scenario, m: dict) -> None:
    t = m["diverged_at_s"]
    state = m.get("diverged_state", {})
    shown = ", ".join(f"{k} = {np.round(v, 4).tolist()}" for k, v in state.items())
    raise SimulationDiverged(
        f"scenario {sc.name!r} diverged at t = {t:.4f} s (state non-finite or beyond the runaway "
        f"bounds sim.q_bound/qdot_bound/current_bound); last good state: {shown}",
        time=t,
        state=state,
    )


def simulate(
    scenario: Scenario | str,
    *,
    signals: bool = True,
    progress: bool | None = None,
    on_divergence: str = "raise",
    simulator: CompiledSimulator | None = None,
) -> SimResult:
    """Simulate a scenario with the compiled closed loop.

    Parameters
    ----------
    scenario : Scenario or str
        A scenario, a built-in name or a TOML path.
    signals : bool
        Return every sample's signals (default); False runs the metrics-only path.
    progress : bool, optional
        Progress bar on stderr; default: only for slow (virtual-machine) runs on a terminal.
    on_divergence : {"raise", "return"}
        Raise :class:`~fracctl.errors.SimulationDiverged`, or return with
        ``metrics["diverged"] = True``.
    simulator : CompiledSimulator, optional
        Reuse this binary (must accept the scenario).

    Returns
    -------
    SimResult
    """
    if on_divergence not in ("raise", "return"):
        raise ConfigError(f"on_divergence must be 'raise' or 'return'; got {on_divergence!r}")
    sc = load_scenario(scenario) if isinstance(scenario, str) else scenario
    if not isinstance(sc, Scenario):
        raise ConfigError(f"scenario must be a Scenario or a name/path; got {type(sc).__name__}")
    t0 = time.perf_counter()
    structure = cp.SimStructure.from_scenario(sc)
    fresh = simulator is None and structure.key() not in _SIMULATORS
    sim = simulator or _get_simulator(structure)
    t1 = time.perf_counter()
    if signals:
        t, sig, m = sim.run_signals(sc, progress=progress)
    else:
        x0, p = sim.inputs(sc)
        m = sim.run_metrics(x0, p, progress=progress)
        t, sig = np.arange(sim.structure.n_steps + 1) * sim.structure.h, {}
    t2 = time.perf_counter()
    if m["diverged"] and on_divergence == "raise":
        _raise_diverged(sc, m)
    timings = {
        # graph construction + C compilation in this call (0 when cached or already loaded)
        "compile_s": sim.info["build_s"] + sim.info["compile_s"] if fresh else 0.0,
        "load_s": t1 - t0,
        "run_s": t2 - t1,
        "total_s": time.perf_counter() - t0,
        "compiled": sim.compiled,
        "cached": bool(sim.info["cached"]) or not fresh,
    }
    return SimResult(sc, t, sig, m, _stability(sc), timings)


# ----------------------------------------------------------------------------------------------
# plain NumPy reference
# ----------------------------------------------------------------------------------------------


def simulate_reference(
    scenario: Scenario | str,
    *,
    operator: str = "full",
    progress: bool | None = None,
    on_divergence: str = "raise",
) -> SimResult:
    """The same closed loop as a plain Python/NumPy loop (independent code; slow).

    Parameters
    ----------
    operator : {"full", "soe"}
        ``"full"``: :class:`~fracctl.operators.FullMemoryGL` (the exact GL sum, O(N) per step);
        ``"soe"``: the sum-of-exponentials operator's NumPy step (the compiled simulator's).
    """
    from .operators import FullMemoryGL

    sc = load_scenario(scenario) if isinstance(scenario, str) else scenario
    if operator not in ("full", "soe"):
        raise ConfigError(f"operator must be 'full' or 'soe'; got {operator!r}")
    t_start = time.perf_counter()
    st = cp.SimStructure.from_scenario(sc)
    n, h, N = sc.robot.n, st.h, st.n_steps
    c = sc.controller
    ops = [st.operator() if operator == "soe" else FullMemoryGL(c.gamma, h, N + 1)
           for _ in range(n)]
    ic = initial_conditions(sc, st.operator())
    x = ic["plant"].copy()
    zeta = ic["zeta"].copy()
    W = np.zeros(n)
    y_prev = np.zeros(n)
    op_state = [o.initial_state() for o in ops]
    l_true = np.array(sc.robot.links.length)
    l_hat = np.array(c.link_lengths)
    l_meas = l_true if c.measurement == "external" else l_hat
    R_hat, kb_hat = np.array(c.R_hat), np.array(c.kb_hat)
    dist = sc.disturbance
    amp, freq, ph, bias = (np.array(getattr(dist, f)) for f in ("amplitude", "frequency",
                                                                 "phase", "bias"))
    traj = sc.trajectory.vector()
    cx, cy, rad, w, ph0 = traj
    names = cp.PLANT_SIGNALS + cp.SIGNALS
    out = {k: np.zeros((N + 1, 2 if k in ("X", "X_d") else n)) for k in names}
    bar = _bar(N + 1, _want_progress(progress, False, N) if progress is None else progress)
    diverged_at = None
    sim_s = sc.sim
    r = np.array(sc.robot.motors.r)

    def phi(tt):
        return bias + amp * np.sin(2 * np.pi * freq * tt + ph)

    try:
        for k in range(N + 1):
            t = k * h
            a = ph0 + w * t
            Xd = np.array([cx + rad * math.cos(a), cy + rad * math.sin(a)])
            Xd_dot = np.array([-rad * w * math.sin(a), rad * w * math.cos(a)])
            q, qd, th = x[:n], x[n : 2 * n], x[2 * n : 3 * n]
            cur = x[4 * n :]
            X_true = robots.forward_kinematics_np(l_true, q)
            if c.space == "joint":
                q_d = robots.inverse_kinematics_np(l_hat, Xd)
                qd_d = np.linalg.solve(robots.jacobian_np(l_hat, q_d), Xd_dot)
                err, err_dot = q_d - q, qd_d - qd
            else:
                Xm = robots.forward_kinematics_np(l_meas, q)
                Xm_dot = robots.jacobian_np(l_meas, q) @ qd
                err, err_dot = Xd - Xm, Xd_dot - Xm_dot
                q_d = robots.inverse_kinematics_np(l_true, Xd)
            y = np.empty(n)
            for i in range(n):
                op_state[i], y[i] = ops[i].step(op_state[i], float(err[i]))
            d1 = (y - y_prev) / h
            y_prev = y
            if c.space == "joint":
                theta_d = c.kd * y + c.kp * err + zeta
                thd_d = c.kd * d1 + c.kp * err_dot + c.ki * err
                zeta = zeta + h * c.ki * err
            else:
                theta_d = zeta
                J_hat = robots.jacobian_np(l_hat, q)
                thd_d = np.linalg.solve(J_hat, c.kd * d1 + c.kp * err_dot + c.ki * err)
                zeta = zeta + h * thd_d
            e = theta_d - th
            S = e + c.c1 * W
            W = W + h * e
            v = R_hat * cur + kb_hat * thd_d + kb_hat * c.c1 * e + c.rho * ctl.sat_np(S / c.epsilon)
            u = ctl.voltage_limiter_np(v, c.v_max)
            for name, val in zip(
                names,
                (q, qd, th, x[3 * n : 4 * n], cur, q_d, theta_d, u, v, S, X_true, Xd),
                strict=True,
            ):
                out[name][k] = val
            bar.update(1)
            if k == N:
                break

            def f(tt, xx, u=u):
                return robots.state_derivative_np(sc.robot, xx, u, phi(tt))

            xn = rk4(f, t, x, h, st.substeps)
            nb = np.split(xn, 5)
            ok = (
                np.all(np.abs(nb[0]) <= sim_s.q_bound)
                and np.all(np.abs(r * nb[2]) <= sim_s.q_bound)
                and np.all(np.abs(nb[1]) <= sim_s.qdot_bound)
                and np.all(np.abs(r * nb[3]) <= sim_s.qdot_bound)
                and np.all(np.abs(nb[4]) <= sim_s.current_bound)
                and np.all(np.abs(v) <= 1e300)
            )
            if not ok:
                diverged_at = t + h
                for arr in out.values():
                    arr[k + 1 :] = np.nan
                break
            x = xn
    finally:
        bar.close()
    tgrid = np.arange(N + 1) * h
    if diverged_at is not None:
        m = {"diverged": True, "diverged_at_s": diverged_at,
             "diverged_state": {nm: np.split(x, 5)[i].tolist()
                                for i, nm in enumerate(cp.PLANT_SIGNALS)}}
        if on_divergence == "raise":
            _raise_diverged(sc, m)
    else:
        m = summarize(tgrid, out, v_max=c.v_max, t_ss=sc.sim.t_ss,
                      chatter_threshold=sc.sim.chatter_threshold, space=c.space)
        m["diverged_at_s"] = None
        m["v_max_V"] = c.v_max
    run_s = time.perf_counter() - t_start
    timings = {"compile_s": 0.0, "load_s": 0.0, "run_s": run_s, "total_s": run_s,
               "compiled": False, "cached": False, "reference": operator}
    return SimResult(sc, tgrid, out, m, _stability(sc), timings)
