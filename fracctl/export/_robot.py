"""The paper's two-loop controller of a scenario as a discrete controller, and its loop.

The exported step is the controller part of the simulator's sample
(:mod:`fracctl.fjedr.simulation`) with the same laws: the outer FO-PID^gamma in joint space
(21) or task space (50), its
``D^gamma`` at the export rate (:mod:`._memory`), the sliding surface (13), the voltage demand
(20)-(22), (25) and the limiter (23)-(24).  The references and measurements are inputs; the
integrator preset (``theta_d(0) = theta(0)``, docs/paper-notes.md §3) happens at the first
step (a ``started`` flag in the state).

The loop: the exported step and the plant of eqs (6)-(8) (RK4 with the voltage held, sub-steps
no longer than the design's plant step) in one CasADi function over every sample, compiled
once (C) or run on CasADi's virtual machine without a compiler; the metrics are those of
:func:`fracctl.problem.summarize`.
"""

from __future__ import annotations

import math
import shutil
import tempfile
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from ..errors import ConfigError
from ..fjedr import _controllers as ctl  # outer_joint / outer_task: the laws (21), (50)
from ..fjedr import _model as robots
from ..fjedr import _trajectories as trajectories
from ..fjedr import rk4
from ..problem import _metrics as mk
from ._memory import gl_operator, operator_error
from ._spec import ControllerSpec, Signal

__all__ = ["robot_spec", "robot_loop", "mode_rad_s", "minimum_rate", "SAMPLES_PER_PERIOD"]

#: samples per period of the inner loop's electromechanical mode below which export refuses
SAMPLES_PER_PERIOD = 10
#: test-vector rows kept for a robot (the first ones from init)
VECTOR_ROWS = 2000
#: the metrics (fracctl.problem.METRICS keys) compared with the design's
_LOOP_METRICS = (mk.ITAE, mk.TS_ERROR_MAX_SS_M, mk.JS_ERROR_MAX_SS_RAD, mk.U_PEAK_V,
                 mk.U_PEAK_SS_V, mk.CHATTER)


def mode_rad_s(sc: Any) -> float:
    """The fastest electromechanical mode ``sqrt(k_m k_b / (L J_m))`` over the joints
    [rad/s] (docs/paper-notes.md §5: about 581 rad/s for the paper's motors)."""
    m = sc.robot.motors
    return max(math.sqrt(km * kb / (L * J)) for km, kb, L, J in zip(m.k_m, m.k_b, m.L, m.J_m,
                                                                   strict=True))


def minimum_rate(sc: Any) -> float:
    """:data:`SAMPLES_PER_PERIOD` samples per period of :func:`mode_rad_s` [Hz]."""
    return SAMPLES_PER_PERIOD * mode_rad_s(sc) / (2 * math.pi)


def _signals(sc: Any) -> tuple[tuple[Signal, ...], tuple[Signal, ...]]:
    c, n = sc.controller, sc.robot.n
    sig = [Signal(f"X_d[{i}]", "m", f"reference end-effector coordinate {i}") for i in range(2)]
    sig += [Signal(f"X_d_dot[{i}]", "m/s", f"reference velocity {i}") for i in range(2)]
    if c.space == "task" and c.measurement == "external":
        sig += [Signal(f"X[{i}]", "m", f"measured end-effector coordinate {i} (external "
                       "sensor)") for i in range(2)]
        sig += [Signal(f"X_dot[{i}]", "m/s", f"measured end-effector velocity {i}")
                for i in range(2)]
    sig += [Signal(f"q[{i}]", "rad", f"measured link angle of joint {i}") for i in range(n)]
    if not (c.space == "task" and c.measurement == "external"):
        sig += [Signal(f"q_dot[{i}]", "rad/s", f"measured link rate of joint {i}")
                for i in range(n)]
    sig += [Signal(f"theta[{i}]", "rad", f"measured motor angle of joint {i} (motor side)")
            for i in range(n)]
    sig += [Signal(f"I[{i}]", "A", f"measured armature current of motor {i}") for i in range(n)]
    out = tuple(Signal(f"u[{i}]", "V", f"motor voltage of joint {i} after the limiter "
                       f"(23)-(24), |u| <= {c.v_max:g} V") for i in range(n))
    return tuple(sig), out


def _errors(sc: Any, inp: Any) -> tuple[Any, Any, Any, list]:
    """The outer error, its rate, q and the remaining inputs (theta, I) from ``inp``."""
    c, n = sc.controller, sc.robot.n
    Xd, Xd_dot = inp[0:2], inp[2:4]
    k = 4
    if c.space == "task" and c.measurement == "external":
        X, X_dot = inp[4:6], inp[6:8]
        q = inp[8 : 8 + n]
        k = 8 + n
    else:
        q, qd = inp[4 : 4 + n], inp[4 + n : 4 + 2 * n]
        k = 4 + 2 * n
    th, cur = inp[k : k + n], inp[k + n : k + 2 * n]
    l_hat = c.link_lengths
    if c.space == "joint":
        q_d = robots.inverse_kinematics(l_hat, Xd)
        qd_d = ca.mtimes(ctl.inv2(robots.jacobian(l_hat, q_d)), Xd_dot)
        return q_d - q, qd_d - qd, q, [th, cur]
    if c.measurement == "model":
        X = robots.forward_kinematics(l_hat, q)
        X_dot = ca.mtimes(robots.jacobian(l_hat, q), qd)
    return Xd - X, Xd_dot - X_dot, q, [th, cur]


def _operators(sc: Any, method: str, h: float, n_steps: int, window: int | None):
    gamma = sc.controller.gamma
    if method == "oustaloup":
        op = _oustaloup_derivative(gamma, h, n_steps * h)
    else:
        op = gl_operator(gamma, method, h, n_steps, tol=sc.controller.operator_tol,
                         recent=sc.controller.operator_recent, window=window)
    return op, {"order": gamma, "states": op.states,
                "error": operator_error(op, gamma, h, n_steps)}


def _oustaloup_derivative(gamma: float, h: float, horizon: float):
    """Oustaloup's ``s^gamma`` in second-order IIR sections."""
    from ._memory import oustaloup_sos

    return oustaloup_sos(gamma, h, horizon)


def robot_spec(sc: Any, method: str, rate_hz: float, *,
               window: int | None = None) -> ControllerSpec:
    """The :class:`ControllerSpec` of the scenario's controller at ``rate_hz``."""
    c, n = sc.controller, sc.robot.n
    h = 1.0 / rate_hz
    n_steps = int(round(sc.sim.duration / h))
    op, rec = _operators(sc, method, h, n_steps, window)
    ins, outs = _signals(sc)
    inp = ca.SX.sym("in", len(ins))
    n_err = 2 if c.space == "task" else n
    nx = 1 + 2 * n + n_err + n_err * op.states
    x = ca.SX.sym("x", nx)
    started, zeta, W = x[0], x[1 : 1 + n], x[1 + n : 1 + 2 * n]
    y_prev = x[1 + 2 * n : 1 + 2 * n + n_err]
    err, err_dot, q, (th, cur) = _errors(sc, inp)
    base = 1 + 2 * n + n_err
    ys, op_next = [], []
    for i in range(n_err):
        blk = x[base + i * op.states : base + (i + 1) * op.states]
        s_next, y_i = op.casadi(blk, err[i])
        ys.append(y_i)
        op_next.append(s_next)
    y = ca.vertcat(*ys)
    if c.space == "joint":
        preset = th - c.kd * y - c.kp * err
        z = ca.if_else(started, zeta, preset) if c.integrator_preset else zeta
        theta_d, thd_d, zeta_next = ctl.outer_joint(c, y, y_prev, h, err, err_dot, z)
    else:
        z = ca.if_else(started, zeta, th) if c.integrator_preset else zeta
        J_hat = robots.jacobian(c.link_lengths, q)
        theta_d, thd_d, zeta_next = ctl.outer_task(c, y, y_prev, h, err, err_dot, J_hat, z)
    e = theta_d - th
    S = e + c.c1 * W
    v = ctl.inner_voltage(ca.vertcat(*c.R_hat), ca.vertcat(*c.kb_hat), c.c1, c.rho, c.epsilon,
                          cur, thd_d, e, S)
    u = ctl.voltage_limiter(v, c.v_max)
    xn = ca.vertcat(ca.SX(1), zeta_next, W + h * e, y, *op_next)
    step = ca.Function("fracctl_controller_step", [x, inp], [xn, u], ["x", "in"],
                       ["x_next", "out"])
    space = "task space (50)" if c.space == "task" else "joint space (21)"
    notes = (f"Scenario {sc.name}: outer FO-PID^gamma in {space}, gamma = {c.gamma:g}, "
             f"kd = {c.kd:g}, kp = {c.kp:g}, ki = {c.ki:g}; inner sliding-mode law (13), "
             f"(20)-(22), (25) with c1 = {c.c1:g}, rho = {c.rho:g} V, epsilon = {c.epsilon:g}, "
             f"R_hat = {list(c.R_hat)} Ohm, k_b_hat = {list(c.kb_hat)} V s/rad; limiter "
             f"(23)-(24) at v_max = {c.v_max:g} V.",
             "D^gamma of each error component: " + {
                 "soe": "Grunwald-Letnikov series with sum-of-exponentials memory",
                 "gl-short": "short-memory Grunwald-Letnikov series",
                 "oustaloup": "Oustaloup filter held by the zero-order hold"}[method]
             + f", {op.states} states per component.",
             "The first step presets the outer integrator so that theta_d = theta "
             "(docs/paper-notes.md section 3)." if c.integrator_preset else
             "The outer integrator starts at zero.")
    return ControllerSpec(step=step, x0=np.zeros(nx), inputs=ins, outputs=outs,
                          rate_hz=float(rate_hz), method=method,
                          title=f"two-loop voltage controller of scenario {sc.name}",
                          notes=notes, operators=(rec,) * n_err)


def _loop_function(sc: Any, spec: ControllerSpec, n: int) -> ca.Function:
    """One sample of the closed loop ``(z, k) -> (z_next, row)``: the exported step, then
    the plant held for ``1 / rate``."""
    c, nj = sc.controller, sc.robot.n
    h = 1.0 / spec.rate_hz
    h_plant = sc.sim.h / sc.sim.substeps
    sub = max(1, math.ceil(h / h_plant - 1e-9))
    nx = spec.n_states
    z = ca.SX.sym("z", 5 * nj + nx)
    k = ca.SX.sym("k")
    xp, xc = z[: 5 * nj], z[5 * nj :]
    t = k * h
    q, qd, th, cur = xp[:nj], xp[nj : 2 * nj], xp[2 * nj : 3 * nj], xp[4 * nj :]
    Xd, Xd_dot = trajectories.evaluate_casadi(ca.DM(sc.trajectory.vector()), t)
    l_true = sc.robot.links.length
    X = robots.forward_kinematics(l_true, q)
    X_dot = ca.mtimes(robots.jacobian(l_true, q), qd)
    if c.space == "task" and c.measurement == "external":
        inp = ca.vertcat(Xd, Xd_dot, X, X_dot, q, th, cur)
    else:
        inp = ca.vertcat(Xd, Xd_dot, q, qd, th, cur)
    xc_next, u = spec.step(xc, inp)
    phi = ca.DM(sc.disturbance.bias)
    if any(a != 0 for a in sc.disturbance.amplitude):
        raise ConfigError("export's closed-loop check has no sinusoidal disturbance; set "
                          "disturbance.amplitude = 0")

    def f(tt: Any, xx: Any) -> Any:
        return robots.state_derivative(sc.robot, xx, u, phi)

    xp_next = rk4(f, t, xp, h, sub)
    q_d = (robots.inverse_kinematics(c.link_lengths, Xd) if c.space == "joint"
           else robots.inverse_kinematics(l_true, Xd))
    row = ca.vertcat(inp, u, X, Xd, q, q_d)
    return ca.Function("fracctl_export_loop", [z, k], [ca.vertcat(xp_next, xc_next), row])


_DRIVER = r"""
#include <stdlib.h>
#include <string.h>
int fracctl_export_run(const double *z0, long long nz, long long n, long long nrow,
                       double *rows) {
  casadi_int sz_arg, sz_res, sz_iw, sz_w;
  const casadi_real **arg;
  casadi_real **res, *w, *z, *zn, *tmp, k;
  casadi_int *iw;
  long long i;
  fracctl_export_loop_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  arg = malloc(sizeof(*arg) * (sz_arg + 2));
  res = malloc(sizeof(*res) * (sz_res + 2));
  iw = malloc(sizeof(*iw) * (sz_iw + 1));
  w = malloc(sizeof(*w) * (sz_w + 1));
  z = malloc(sizeof(*z) * nz);
  zn = malloc(sizeof(*zn) * nz);
  if (!arg || !res || !iw || !w || !z || !zn) return 1;
  memcpy(z, z0, sizeof(*z) * nz);
  for (i = 0; i < n; ++i) {
    k = (double)i;
    arg[0] = z; arg[1] = &k; res[0] = zn; res[1] = rows + i * nrow;
    fracctl_export_loop(arg, res, iw, w, 0);
    tmp = z; z = zn; zn = tmp;
  }
  free(arg); free(res); free(iw); free(w); free(z); free(zn);
  return 0;
}
"""


def _native_runner(F: ca.Function, cc: str | None):
    """``run(z0, n) -> rows (n, nrow)``: ``F`` stepped ``n`` times, compiled with a small C
    driver (one shared object, called through ctypes), or on CasADi's virtual machine."""
    nz, nrow = F.size1_in(0), F.size1_out(1)
    if cc is not None:
        import ctypes
        import subprocess

        tmp = Path(tempfile.mkdtemp(prefix="fracctl-export-loop-"))
        try:
            src = F.generate(f"{F.name()}.c", {"with_header": False})
            Path(src).replace(tmp / "loop.c")
            with open(tmp / "loop.c", "a") as fh:
                fh.write(_DRIVER)
            so = tmp / "loop.so"
            res = subprocess.run([cc, "-O1", "-fno-math-errno", "-shared", "-fPIC",
                                  str(tmp / "loop.c"), "-o", str(so), "-lm"],
                                 capture_output=True, text=True, timeout=600)
            if res.returncode == 0:
                lib = ctypes.CDLL(str(so))
                fn = lib.fracctl_export_run
                dp = ctypes.POINTER(ctypes.c_double)
                fn.argtypes = [dp, ctypes.c_longlong, ctypes.c_longlong, ctypes.c_longlong, dp]

                def run(z0: np.ndarray, n: int) -> np.ndarray:
                    z = np.ascontiguousarray(z0, dtype=float)
                    rows = np.zeros((n, nrow))
                    if fn(z.ctypes.data_as(dp), nz, n, nrow, rows.ctypes.data_as(dp)):
                        raise MemoryError("the closed-loop driver could not allocate")
                    return rows

                return run
        finally:
            shutil.rmtree(tmp, ignore_errors=True)

    def run_vm(z0: np.ndarray, n: int) -> np.ndarray:
        rows = np.zeros((n, nrow))
        z = ca.DM(z0)
        for i in range(n):
            z, r = F(z, float(i))
            rows[i] = np.asarray(r).ravel()
        return rows

    return run_vm


def robot_loop(sc: Any, spec: ControllerSpec, cc: str | None) -> dict[str, Any]:
    """The exported controller in the loop with the plant, beside the design's simulation."""
    from ..fjedr.simulation import initial_conditions, simulate

    h = 1.0 / spec.rate_hz
    n = int(round(sc.sim.duration / h))
    nj = sc.robot.n
    run = _native_runner(_loop_function(sc, spec, n), cc)
    z0 = np.concatenate([initial_conditions(sc)["plant"], spec.x0])
    rows = run(z0, n + 1)
    n_in = len(spec.inputs)
    t = np.arange(n + 1) * h
    u = rows[:, n_in : n_in + nj]
    k = n_in + nj
    sig = {"X": rows[:, k : k + 2], "X_d": rows[:, k + 2 : k + 4],
           "q": rows[:, k + 4 : k + 4 + nj], "q_d": rows[:, k + 4 + nj : k + 4 + 2 * nj],
           "u": u, "v": u}
    disc = mk.summarize(t, sig, v_max=sc.controller.v_max, t_ss=sc.sim.t_ss,
                        chatter_threshold=sc.sim.chatter_threshold, space=sc.controller.space)
    cont = simulate(sc, signals=False, progress=False, on_divergence="return").metrics
    closed = {}
    for key in _LOOP_METRICS:
        cv, dv = float(cont[key]), float(disc[key])
        rel = (dv - cv) / abs(cv) if cv else (0.0 if dv == cv else math.inf)
        closed[key] = {"continuous": cv, "discrete": dv, "rel_diff": rel}
    diverged = bool(disc[mk.DIVERGED]) or not np.all(np.isfinite(rows))
    return {"rows": rows[:VECTOR_ROWS, : n_in + nj], "closed_loop": closed,
            "diverged": diverged, "chatter": float(disc[mk.CHATTER])}
