"""An independent plain NumPy loop of the compiled simulator's algorithm (slow; for tests).

:func:`simulate_reference` runs the same closed loop sample by sample in Python, with the
full-memory GL operator by default: the baseline of the tests and the benchmarks. It is not
part of the public API of :mod:`fracctl.simulation`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..._support.progress import ProgressReporter
from ...errors import ConfigError
from ...problem import _metrics as mk
from ...problem._metrics import summarize
from .. import _controllers as ctl
from .. import _model as robots
from .._integrators import rk4
from .._scenario import Scenario, as_scenario
from ._layout import PLANT_SIGNALS, SIGNALS
from ._result import SimResult
from ._run import _raise_diverged, _stability
from ._simulator import _want_progress, initial_conditions
from ._structure import SimStructure

__all__ = ["simulate_reference"]

_NAMES = PLANT_SIGNALS + SIGNALS


@dataclass(frozen=True)
class _Loop:
    """The constants of one reference run: scenario, step, operators and estimates."""

    sc: Scenario
    n: int
    h: float
    N: int
    substeps: int
    ops: list
    l_true: np.ndarray
    l_hat: np.ndarray
    l_meas: np.ndarray
    R_hat: np.ndarray
    kb_hat: np.ndarray
    r: np.ndarray
    dist: tuple[np.ndarray, ...]
    traj: tuple[float, ...]

    def phi(self, tt: float) -> np.ndarray:
        """The disturbance torque at time ``tt``."""
        amp, freq, ph, bias = self.dist
        return bias + amp * np.sin(2 * np.pi * freq * tt + ph)

    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """The circle's point and velocity at time ``t``."""
        cx, cy, rad, w, ph0 = self.traj
        a = ph0 + w * t
        Xd = np.array([cx + rad * math.cos(a), cy + rad * math.sin(a)])
        Xd_dot = np.array([-rad * w * math.sin(a), rad * w * math.cos(a)])
        return Xd, Xd_dot


def _setup(sc: Scenario, operator: str) -> tuple[_Loop, Any]:
    """The run's constants and the initial conditions (plant state, integrator state)."""
    from ...operators import FullMemoryGL

    st = SimStructure.from_scenario(sc)
    n, h, N = sc.robot.n, st.h, st.n_steps
    c = sc.controller
    soe = st.family().operator(c.gamma)
    ops = [soe if operator == "soe" else FullMemoryGL(c.gamma, h, N + 1) for _ in range(n)]
    l_true = np.array(sc.robot.links.length)
    l_hat = np.array(c.link_lengths)
    dist = tuple(np.array(getattr(sc.disturbance, f))
                 for f in ("amplitude", "frequency", "phase", "bias"))
    loop = _Loop(sc=sc, n=n, h=h, N=N, substeps=st.substeps, ops=ops, l_true=l_true,
                 l_hat=l_hat, l_meas=l_true if c.measurement == "external" else l_hat,
                 R_hat=np.array(c.R_hat), kb_hat=np.array(c.kb_hat),
                 r=np.array(sc.robot.motors.r), dist=dist, traj=tuple(sc.trajectory.vector()))
    return loop, initial_conditions(sc, soe)


def _tracking_error(lp: _Loop, t: float, q: np.ndarray, qd: np.ndarray):
    """Outer-loop error and its rate (joint or task space), the joint target and ``X_d``."""
    c = lp.sc.controller
    Xd, Xd_dot = lp.reference(t)
    if c.space == "joint":
        q_d = robots.inverse_kinematics_np(lp.l_hat, Xd)
        qd_d = np.linalg.solve(robots.jacobian_np(lp.l_hat, q_d), Xd_dot)
        return q_d - q, qd_d - qd, q_d, Xd
    Xm = robots.forward_kinematics_np(lp.l_meas, q)
    Xm_dot = robots.jacobian_np(lp.l_meas, q) @ qd
    q_d = robots.inverse_kinematics_np(lp.l_true, Xd)
    return Xd - Xm, Xd_dot - Xm_dot, q_d, Xd


def _outer_law(lp: _Loop, q, err, err_dot, y, d1, zeta):
    """FO-PID outer loop: motor-angle target, its rate and the updated integral state."""
    c, h = lp.sc.controller, lp.h
    if c.space == "joint":
        theta_d = c.kd * y + c.kp * err + zeta
        thd_d = c.kd * d1 + c.kp * err_dot + c.ki * err
        return theta_d, thd_d, zeta + h * c.ki * err
    J_hat = robots.jacobian_np(lp.l_hat, q)
    thd_d = np.linalg.solve(J_hat, c.kd * d1 + c.kp * err_dot + c.ki * err)
    return zeta, thd_d, zeta + h * thd_d


def _inner_law(lp: _Loop, theta_d, thd_d, th, cur, W):
    """Sliding-mode inner loop: error, surface, updated ``W``, requested and applied voltage."""
    c = lp.sc.controller
    e = theta_d - th
    S = e + c.c1 * W
    v = (lp.R_hat * cur + lp.kb_hat * thd_d + lp.kb_hat * c.c1 * e
         + c.rho * ctl.sat_np(S / c.epsilon))
    return S, W + lp.h * e, v, ctl.voltage_limiter_np(v, c.v_max)


def _in_bounds(lp: _Loop, xn: np.ndarray, v: np.ndarray) -> bool:
    """Whether the next state and the voltage stay inside the scenario's divergence bounds."""
    s, r = lp.sc.sim, lp.r
    nb = np.split(xn, 5)
    return bool(
        np.all(np.abs(nb[0]) <= s.q_bound)
        and np.all(np.abs(r * nb[2]) <= s.q_bound)
        and np.all(np.abs(nb[1]) <= s.qdot_bound)
        and np.all(np.abs(r * nb[3]) <= s.qdot_bound)
        and np.all(np.abs(nb[4]) <= s.current_bound)
        and np.all(np.abs(v) <= 1e300)
    )


def _run_loop(lp: _Loop, ic: dict, out: dict, bar: ProgressReporter):
    """Step the closed loop over the horizon into ``out``; (last state, divergence time)."""
    n, h = lp.n, lp.h
    x, zeta = ic["plant"].copy(), ic["zeta"].copy()
    W, y_prev = np.zeros(n), np.zeros(n)
    op_state = [o.initial_state() for o in lp.ops]
    for k in range(lp.N + 1):
        t = k * h
        q, qd, th, cur = x[:n], x[n : 2 * n], x[2 * n : 3 * n], x[4 * n :]
        err, err_dot, q_d, Xd = _tracking_error(lp, t, q, qd)
        y = np.empty(n)
        for i in range(n):
            op_state[i], y[i] = lp.ops[i].step(op_state[i], float(err[i]))
        d1 = (y - y_prev) / h
        y_prev = y
        theta_d, thd_d, zeta = _outer_law(lp, q, err, err_dot, y, d1, zeta)
        S, W, v, u = _inner_law(lp, theta_d, thd_d, th, cur, W)
        X_true = robots.forward_kinematics_np(lp.l_true, q)
        for name, val in zip(
            _NAMES, (q, qd, th, x[3 * n : 4 * n], cur, q_d, theta_d, u, v, S, X_true, Xd),
            strict=True,
        ):
            out[name][k] = val
        bar.update(1)
        if k == lp.N:
            break

        def f(tt, xx, u=u):
            return robots.state_derivative_np(lp.sc.robot, xx, u, lp.phi(tt))

        xn = rk4(f, t, x, h, lp.substeps)
        if not _in_bounds(lp, xn, v):
            for arr in out.values():
                arr[k + 1 :] = np.nan
            return x, t + h
        x = xn
    return x, None


def _loop_metrics(sc: Scenario, tgrid, out, x, diverged_at, on_divergence: str) -> dict:
    """The metrics of a finished run, or the divergence record (raised when asked)."""
    c = sc.controller
    if diverged_at is not None:
        m = {mk.DIVERGED: True, mk.DIVERGED_AT_S: diverged_at,
             "diverged_state": {nm: np.split(x, 5)[i].tolist()
                                for i, nm in enumerate(PLANT_SIGNALS)}}
        if on_divergence == "raise":
            _raise_diverged(sc, m)
        return m
    m = summarize(tgrid, out, v_max=c.v_max, t_ss=sc.sim.t_ss,
                  chatter_threshold=sc.sim.chatter_threshold, space=c.space)
    m[mk.DIVERGED_AT_S] = None
    m[mk.V_MAX_V] = c.v_max
    return m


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
    sc = as_scenario(scenario)
    if operator not in ("full", "soe"):
        raise ConfigError(f"operator must be 'full' or 'soe'; got {operator!r}")
    t_start = time.perf_counter()
    lp, ic = _setup(sc, operator)
    N, n = lp.N, lp.n
    out = {k: np.zeros((N + 1, 2 if k in ("X", "X_d") else n)) for k in _NAMES}
    bar = ProgressReporter(N + 1, "simulate_reference", unit="step",
                           enabled=_want_progress(progress, False, N) if progress is None
                           else progress)
    try:
        x, diverged_at = _run_loop(lp, ic, out, bar)
    finally:
        bar.close()
    tgrid = np.arange(N + 1) * lp.h
    m = _loop_metrics(sc, tgrid, out, x, diverged_at, on_divergence)
    run_s = time.perf_counter() - t_start
    timings = {"compile_s": 0.0, "load_s": 0.0, "run_s": run_s, "total_s": run_s,
               "compiled": False, "cached": False, "reference": operator}
    report, note = _stability(sc)
    return SimResult(sc, tgrid, out, m, report, timings, note)
