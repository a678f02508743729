"""The closed-loop sample step as one CasADi function, built in named stages.

``step(xs, p) -> (xs_next, sig, acc_k)`` holds a whole sample k (t_k = k h): the reference and
the measurements, the outer FO-PID^gamma law with the streaming D^gamma operator (21)/(50), the
inner sliding-mode law and the limiter (13), (20)-(25), the in-loop metric accumulators, the
plant over [t_k, t_k + h] by classical RK4 with the voltage held (eqs 6-8), and the divergence
check. Each stage is one function below; :func:`build_step` wires them.
"""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import casadi as ca
import numpy as np

from .. import controllers as ctl
from .. import redundancy, robots, trajectories
from ..integrators import rk4
from .layout import ParamLayout, StateLayout, layouts
from .structure import SimStructure

__all__ = ["build_step"]


def _vec(lst: Any) -> Any:
    return ca.vertcat(*lst)


def _urdf_reference_stage(st: SimStructure, P: SimpleNamespace, g: Any, q: Any, qd: Any,
                          t: Any) -> dict:
    """The reference stage of a URDF arm: q_d from the closed-loop inverse kinematics
    (:mod:`fracctl.redundancy`), the tip measured with the URDF's kinematics."""
    arm, c = st.arm, P.controller
    Xd, Xd_dot = trajectories.evaluate_casadi(P.trajectory.vector, t)
    X_true = arm.forward_kinematics(q)
    q_ref = g("q_ref")
    w_ik = Xd_dot + c.k_ik * (Xd - arm.forward_kinematics(q_ref))
    home = ca.DM(arm.home)
    qd_ref = redundancy.resolved_rate(arm.jacobian(q_ref), w_ik, q_ref, home, c.k_posture,
                                      c.damping)
    if st.space == "joint":
        err, err_dot = q_ref - q, qd_ref - qd
    else:
        err, err_dot = Xd - X_true, Xd_dot - ca.mtimes(arm.jacobian(q), qd)
    return {"Xd": Xd, "X_true": X_true, "q_d": q_ref, "err": err, "err_dot": err_dot,
            "q_ref_next": q_ref + st.h * qd_ref}


def _reference_stage(st: SimStructure, P: SimpleNamespace, q: Any, qd: Any, t: Any) -> dict:
    """X_d(t), the measured error of the controlled space and the desired link angles q_d."""
    Xd, Xd_dot = trajectories.evaluate_casadi(P.trajectory.vector, t)
    l_true = P.robot.links.length
    l_hat = P.controller.link_lengths
    X_true = robots.forward_kinematics(l_true, q)
    if st.space == "joint":
        q_d = robots.inverse_kinematics(l_hat, Xd)
        qd_d = ca.mtimes(ctl.inv2(robots.jacobian(l_hat, q_d)), Xd_dot)
        err, err_dot = q_d - q, qd_d - qd
    else:
        l_meas = l_true if st.measurement == "external" else l_hat
        X_m = robots.forward_kinematics(l_meas, q)
        Xdot_m = ca.mtimes(robots.jacobian(l_meas, q), qd)
        err, err_dot = Xd - X_m, Xd_dot - Xdot_m
        q_d = robots.inverse_kinematics(l_true, Xd)
    return {"Xd": Xd, "X_true": X_true, "q_d": q_d, "err": err, "err_dot": err_dot}


def _outer_stage(st: SimStructure, P: SimpleNamespace, g: Any, op_f: Any, ref: dict,
                 q: Any) -> dict:
    """D^gamma of each error component and the outer law: theta_d, its rate, the integrator."""
    h, c = st.h, P.controller
    err, err_dot = ref["err"], ref["err_dot"]
    ys, op_next = [], []
    theta = ca.vertcat(*P.operator.gamma)  # the runtime parameters of D^gamma
    for i in range(st.n_err):
        s_next, y_i = op_f(g(f"op{i}"), err[i], theta)
        ys.append(y_i)
        op_next.append(s_next)
    y = ca.vertcat(*ys)
    if st.space == "joint":
        theta_d, theta_d_dot, zeta_next = ctl.outer_joint(c, y, g("y_prev"), h, err, err_dot,
                                                          g("zeta"))
    elif st.arm is None:
        J_hat = robots.jacobian(P.controller.link_lengths, q)
        theta_d, theta_d_dot, zeta_next = ctl.outer_task(c, y, g("y_prev"), h, err, err_dot,
                                                         J_hat, g("zeta"))
    else:  # a URDF arm: J_hat from the URDF, DLS and the null-space posture term (motor side)
        J_hat = st.arm.jacobian(q)
        r = _vec(P.robot.motors.r)
        home = ca.DM(st.arm.home)

        def resolve(w: Any) -> Any:
            return redundancy.resolved_rate(J_hat, w, q / r, home / r, c.k_posture, c.damping)

        theta_d, theta_d_dot, zeta_next = ctl.outer_task(c, y, g("y_prev"), h, err, err_dot,
                                                         J_hat, g("zeta"), resolve=resolve)
    return {"y": y, "op_next": op_next, "theta_d": theta_d, "theta_d_dot": theta_d_dot,
            "zeta_next": zeta_next}


def _inner_stage(st: SimStructure, P: SimpleNamespace, g: Any, outer: dict, th: Any,
                 cur: Any) -> dict:
    """The sliding surface (13), the voltage demand (20)-(22) and the limiter (23)-(25)."""
    c = P.controller
    e = outer["theta_d"] - th
    W = g("W")
    S = e + c.c1 * W
    v = ctl.inner_voltage(_vec(c.R_hat), _vec(c.kb_hat), c.c1, c.rho, c.epsilon, cur,
                          outer["theta_d_dot"], e, S)
    return {"S": S, "W_next": W + st.h * e, "v": v, "u": ctl.voltage_limiter(v, c.v_max)}


def _metrics_stage(st: SimStructure, P: SimpleNamespace, acc: dict, t: Any, ref: dict,
                   q: Any, u: Any, v: Any) -> dict:
    """The accumulators after sample k: ITAE (trapezoid), maxima, squares, peaks, saturation
    counts and the voltage-reversal counter (:mod:`fracctl.metrics` states the rules)."""
    h, n = st.h, st.n
    new = dict(acc)
    e_ts = ca.norm_2(ref["Xd"] - ref["X_true"])
    e_js = ca.norm_2(ref["q_d"] - q)
    ss = t >= P.sim.t_ss
    for tag, e in (("ts", e_ts), ("js", e_js)):
        f = t * e
        new[f"itae_{tag}"] = acc[f"itae_{tag}"] + 0.5 * h * (acc[f"f_{tag}"] + f)
        new[f"f_{tag}"] = f
        new[f"{tag}_max"] = ca.fmax(acc[f"{tag}_max"], e)
        new[f"{tag}_sq"] = acc[f"{tag}_sq"] + e**2
        new[f"{tag}_max_ss"] = ca.if_else(ss, ca.fmax(acc[f"{tag}_max_ss"], e),
                                          acc[f"{tag}_max_ss"])
        new[f"{tag}_sq_ss"] = acc[f"{tag}_sq_ss"] + ca.if_else(ss, e**2, 0)
    new["n_ss"] = acc["n_ss"] + ca.if_else(ss, 1, 0)
    for tag, val in (("u", ca.fabs(u)), ("v", ca.fabs(v))):
        new[f"{tag}_peak"] = ca.fmax(acc[f"{tag}_peak"], val)
        new[f"{tag}_peak_ss"] = ca.if_else(ss, ca.fmax(acc[f"{tag}_peak_ss"], val),
                                           acc[f"{tag}_peak_ss"])
    satj = ca.fabs(v) > P.controller.v_max
    any_sat = ca.mmax(satj)
    new["sat"] = acc["sat"] + satj
    new["sat_ss"] = acc["sat_ss"] + ca.if_else(ss, satj, ca.DM.zeros(n))
    new["sat_any"] = acc["sat_any"] + any_sat
    new["sat_any_ss"] = acc["sat_any_ss"] + ca.if_else(ss, any_sat, 0)
    old = tuple(acc[k] for k in ("hyst_lo", "hyst_hi", "hyst_dir", "reversals"))
    nxt = _hysteresis(u, *old, P.sim.chatter_threshold)
    for k, a, b in zip(("hyst_lo", "hyst_hi", "hyst_dir", "reversals"), nxt, old, strict=True):
        new[k] = ca.if_else(ss, a, b)
    return new


def _plant_stage(st: SimStructure, P: SimpleNamespace, t: Any, x: Any, u: Any) -> Any:
    """The plant state at t + h: RK4 (``substeps`` sub-steps) of eqs (6)-(8), u held."""
    dist, n = P.disturbance, st.n

    def phi(tt: Any) -> Any:
        if not st.disturbance:  # no sinusoid: skip the sin() calls of every RK4 stage
            return _vec(dist.bias)
        return ca.vertcat(*[
            dist.bias[i]
            + dist.amplitude[i] * ca.sin(2 * np.pi * dist.frequency[i] * tt + dist.phase[i])
            for i in range(n)
        ])

    robot = P.robot if st.arm is None else SimpleNamespace(links=st.arm, motors=P.robot.motors)

    def f(tt: Any, xx: Any) -> Any:
        return robots.state_derivative(robot, xx, u, phi(tt))

    return rk4(f, t, x, st.h, st.substeps)


def _diverged(st: SimStructure, P: SimpleNamespace, xn: Any, v: Any) -> Any:
    """1 when the new state (or the demand) is non-finite or beyond the runaway bounds."""
    n = st.n
    r = _vec(P.robot.motors.r)
    qn, qdn, thn, thdn, curn = (xn[i * n : (i + 1) * n] for i in range(5))
    ok = ca.DM.ones(1)
    for expr, bound in (
        (qn, P.sim.q_bound),
        (r * thn, P.sim.q_bound),
        (qdn, P.sim.qdot_bound),
        (r * thdn, P.sim.qdot_bound),
        (curn, P.sim.current_bound),
        (v, 1e300),
    ):
        for i in range(n):
            ok = ca.logic_and(ok, ca.fabs(expr[i]) <= bound)
    return ca.logic_not(ok)  # NaN fails every comparison


def build_step(st: SimStructure) -> tuple[ca.Function, ParamLayout, StateLayout]:
    """The closed-loop sample step as an SX Function ``(xs, p) -> (xs_next, sig, acc_k)``.

    ``acc_k`` is the accumulator part of the state after the metrics of sample k (before the
    divergence check of the step to k + 1): used for the final sample t_N.
    """
    n, h = st.n, st.h
    fam = st.family()
    op_f = fam.casadi_function("fo_step")
    pl, sl = layouts(st, fam)
    xs = ca.SX.sym("xs", sl.size)
    p = ca.SX.sym("p", pl.size)
    P = pl.unpack(p)

    def g(name: str) -> Any:
        return sl.get(xs, name)

    x = g("plant")
    q, qd, th, thd, cur = (x[i * n : (i + 1) * n] for i in range(5))
    k = g("k")
    t = k * h
    if st.arm is None:
        ref = _reference_stage(st, P, q, qd, t)
    else:
        ref = _urdf_reference_stage(st, P, g, q, qd, t)
    outer = _outer_stage(st, P, g, op_f, ref, q)
    inner = _inner_stage(st, P, g, outer, th, cur)
    acc = {name: g(name) for name in sl.SCALAR_ACC + sl.VECTOR_ACC}
    new = _metrics_stage(st, P, acc, t, ref, q, inner["u"], inner["v"])
    xn = _plant_stage(st, P, t, x, inner["u"])
    was = acc["diverged"]
    bad = ca.logic_or(was, _diverged(st, P, xn, inner["v"]))
    acc_k = dict(new)
    new["diverged"] = ca.if_else(bad, 1, 0)
    new["div_time"] = ca.if_else(ca.logic_and(bad, ca.logic_not(was)), t + h, acc["div_time"])
    new["k"] = k + 1
    # after divergence only the plant is frozen (at its last good value, reported to the user);
    # the controller keeps running on it, and the metrics are flagged by "diverged"
    ctrl_next = ca.vertcat(outer["zeta_next"], inner["W_next"], outer["y"], *outer["op_next"],
                           *([ref["q_ref_next"]] if st.arm is not None else []))
    keep_plant = ca.if_else(bad, x, xn)
    names = sl.SCALAR_ACC + sl.VECTOR_ACC
    xs_next = ca.vertcat(keep_plant, ctrl_next, ca.vertcat(*[new[a] for a in names]))
    acc_k_vec = ca.vertcat(*[acc_k[a] for a in names])
    sig = ca.vertcat(q, qd, th, thd, cur, ref["q_d"], outer["theta_d"], inner["u"], inner["v"],
                     inner["S"], ref["X_true"], ref["Xd"])
    outs = ca.cse([xs_next, sig, acc_k_vec])  # common subexpressions (fewer instructions)
    step = ca.Function("fracctl_step", [xs, p], outs, ["xs", "p"], ["xs_next", "sig", "acc_k"])
    return step, pl, sl


def _hysteresis(u: Any, lo: Any, hi: Any, dr: Any, rev: Any, delta: Any) -> tuple:
    """Voltage-reversal counter with hysteresis ``delta`` (same count as
    :func:`fracctl.metrics.reversal_count`).

    dir = 2: not started; 0: started, direction unknown; +1 rising; -1 falling.  Both running
    extremes are updated in every state: the one a state does not test is reset when that
    state is left (a fall sets lo = u, a rise hi = u), so its value in between never matters.
    """
    start = dr == 2
    hi_up = ca.fmax(hi, u)
    lo_dn = ca.fmin(lo, u)
    fall = ca.logic_and(dr >= 0, u < hi_up - delta)  # states 0 and +1 test a fall (0: first)
    rise = ca.logic_and(ca.logic_and(dr <= 0, ca.logic_not(fall)), u > lo_dn + delta)
    new_dir = ca.if_else(fall, -1, ca.if_else(rise, 1, dr))
    new_rev = rev + ca.logic_and(fall, dr > 0) + ca.logic_and(rise, dr < 0)
    new_lo = ca.if_else(start, u, ca.if_else(fall, u, lo_dn))
    new_hi = ca.if_else(start, u, ca.if_else(rise, u, hi_up))
    new_dir = ca.if_else(start, ca.DM.zeros(u.shape[0]), new_dir)
    new_rev = ca.if_else(start, rev, new_rev)
    return new_lo, new_hi, new_dir, new_rev
