"""An independent plain NumPy loop of the compiled simulator's algorithm (slow; for tests).

:func:`simulate_reference` runs the same closed loop sample by sample in Python, with the
full-memory GL operator by default: the baseline of the tests and the benchmarks. It is not
part of the public API of :mod:`fracctl.simulation`.
"""

from __future__ import annotations

import math
import time

import numpy as np

from .. import controllers as ctl
from .. import robots
from ..errors import ConfigError
from ..integrators import rk4
from ..metrics import summarize
from ..progress import ProgressReporter
from ..scenario import Scenario, as_scenario
from .layout import PLANT_SIGNALS, SIGNALS
from .result import SimResult
from .run import _raise_diverged, _stability
from .simulator import _want_progress, initial_conditions
from .structure import SimStructure

__all__ = ["simulate_reference"]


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
    from ..operators import FullMemoryGL

    sc = as_scenario(scenario)
    if operator not in ("full", "soe"):
        raise ConfigError(f"operator must be 'full' or 'soe'; got {operator!r}")
    t_start = time.perf_counter()
    st = SimStructure.from_scenario(sc)
    n, h, N = sc.robot.n, st.h, st.n_steps
    c = sc.controller
    soe = st.family().operator(c.gamma)
    ops = [soe if operator == "soe" else FullMemoryGL(c.gamma, h, N + 1) for _ in range(n)]
    ic = initial_conditions(sc, soe)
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
    names = PLANT_SIGNALS + SIGNALS
    out = {k: np.zeros((N + 1, 2 if k in ("X", "X_d") else n)) for k in names}
    bar = ProgressReporter(N + 1, "simulate_reference", unit="step",
                           enabled=_want_progress(progress, False, N) if progress is None
                           else progress)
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
                                for i, nm in enumerate(PLANT_SIGNALS)}}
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
    report, note = _stability(sc)
    return SimResult(sc, tgrid, out, m, report, timings, note)
