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

from .. import _controllers as ctl
from .. import _model as robots
from .. import _redundancy as redundancy
from .. import _trajectories as trajectories
from .._integrators import rk4
from ._layout import ParamLayout, StateLayout, layouts
from ._structure import SimStructure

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


def _outer_stage(st: SimStructure, P: SimpleNamespace, g: Any, op: Any, ref: dict,
                 q: Any) -> dict:
    """D^gamma of each error component and the outer law: theta_d, its rate, the integrator.

    ``op(i, x)`` is ``(state_next, y)`` of the i-th operator with input ``x`` (state_next None
    when the native driver keeps the operator's memory)."""
    h, c = st.h, P.controller
    err, err_dot = ref["err"], ref["err_dot"]
    ys, op_next = [], []
    for i in range(st.n_err):
        s_next, y_i = op(i, err[i])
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
        # e >= 0 and the maxima start at 0: a sample before t_ss enters as 0
        new[f"{tag}_max_ss"] = ca.fmax(acc[f"{tag}_max_ss"], ca.if_else(ss, e, 0))
        new[f"{tag}_sq_ss"] = acc[f"{tag}_sq_ss"] + ca.if_else(ss, e**2, 0)
    new["n_ss"] = acc["n_ss"] + ca.if_else(ss, 1, 0)
    for tag, val in (("u", ca.fabs(u)), ("v", ca.fabs(v))):
        new[f"{tag}_peak"] = ca.fmax(acc[f"{tag}_peak"], val)
        new[f"{tag}_peak_ss"] = ca.fmax(acc[f"{tag}_peak_ss"], ca.if_else(ss, val, 0))
    satj = ca.fabs(v) > P.controller.v_max
    any_sat = ca.mmax(satj)
    new["sat"] = acc["sat"] + satj
    new["sat_ss"] = acc["sat_ss"] + ca.if_else(ss, satj, ca.DM.zeros(n))
    new["sat_any"] = acc["sat_any"] + any_sat
    new["sat_any_ss"] = acc["sat_any_ss"] + ca.if_else(ss, any_sat, 0)
    old: tuple[Any, Any, Any, Any] = tuple(acc[k] for k in ("hyst_lo", "hyst_hi", "hyst_dir",
                                                          "reversals"))
    lo, hi, dr, rev = _hysteresis(u, *old, P.sim.chatter_threshold)
    # before t_ss the counter stays "not started" (dir = 2): then it neither counts nor needs
    # its extremes, which its start resets, so only the direction is held
    new.update(hyst_lo=lo, hyst_hi=hi, hyst_dir=ca.if_else(ss, dr, 2), reversals=rev)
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

    def f(tt: Any, xx: Any, trig: Any = None) -> Any:
        return robots.state_derivative(robot, xx, u, phi(tt), trig=trig)

    if st.arm is not None or n == 2:  # the closed forms of eq (52), or a URDF arm
        return _rk4_shared_trig(f, t, x, st.h, st.substeps, n)
    return rk4(f, t, x, st.h, st.substeps)


def _rotate(trig: list, b: list) -> list:
    """``(cos, sin)`` of each angle plus ``b_i`` from those of the angle, for ``|b_i|`` small:
    the series of ``sin b`` to ``b^5`` and of ``1 - cos b`` to ``b^6`` (truncation below
    ``|b|^7 / 5040``, under 1e-18 for ``|b| <= 0.01``)."""
    out = []
    for (c, s), bi in zip(trig, b, strict=True):
        z = bi * bi
        sb = bi * (1 - z * (1 / 6) * (1 - z * (1 / 20)))
        cm = z * 0.5 * (1 - z * (1 / 12) * (1 - z * (1 / 30)))
        out.append((c - (c * cm + s * sb), s + (c * sb - s * cm)))
    return out


def _rk4_shared_trig(f: Any, t: Any, x: Any, h: float, substeps: int, n: int) -> Any:
    """:func:`fracctl.integrators.rk4` with two sin/cos pairs per joint and sub-step instead of
    four (arms whose dynamics take them): those of q and of the second stage's angle
    ``q2 = q + hs/2 q_dot``.

    In exact arithmetic the third stage's angle is ``q2 + (hs^2/4) q_ddot_1`` and the fourth's
    ``2 q2 - q + (hs^2/2) q_ddot_2``; ``trig(2 q2 - q) = 2 cos(q2 - q) trig(q2) - trig(q)``, and
    the small increments (``hs^2 q_ddot / 2``, about 1e-6 rad here) enter by :func:`_rotate`.
    The numbers differ from the plain stages by rounding; the truncation of the series stays
    far below RK4's own error for any increment under 1 rad.
    """
    hs = h / substeps
    for j in range(substeps):
        t0 = t + j * hs
        tr1 = [(ca.cos(x[i]), ca.sin(x[i])) for i in range(n)]
        k1 = f(t0, x, tr1)
        x2 = x + hs / 2 * k1
        tr2 = [(ca.cos(x2[i]), ca.sin(x2[i])) for i in range(n)]  # x2[:n] = q + hs/2 q_dot
        k2 = f(t0 + hs / 2, x2, tr2)
        x3 = x + hs / 2 * k2
        tr3 = _rotate(tr2, [hs * hs / 4 * k1[n + i] for i in range(n)])
        k3 = f(t0 + hs / 2, x3, tr3)
        x4 = x + hs * k3
        base = []
        for (ca_, sa), (cb, sb) in zip(tr1, tr2, strict=True):
            two_cos_d = 2 * (cb * ca_ + sb * sa)
            base.append((two_cos_d * cb - ca_, two_cos_d * sb - sa))
        tr4 = _rotate(base, [hs * hs / 2 * k2[n + i] for i in range(n)])
        k4 = f(t0 + hs, x4, tr4)
        x = x + hs / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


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


def _operators(st: SimStructure, P: SimpleNamespace, g: Any, native_operator: bool):
    """The operator stage's ``op(i, x)`` and, for the native driver, its extra input ``hist``.

    Both forms evaluate ``y = (w_0 x + sum_j w_j x_{k-j}) + sum_i c_i m_i`` (eq 2 with the
    recent taps and the modes, :class:`fracctl.operators.SOEFamily`) in the same order, so the
    native loop and the virtual machine give the same numbers."""
    theta = ca.vertcat(*P.operator.gamma)  # the runtime parameters of D^gamma
    if not native_operator:
        op_f = st.family().casadi_function("fo_step")

        def op(i: int, x: Any) -> tuple:
            s_next, y = op_f(g(f"op{i}"), x, theta)
            return s_next, y

        return op, None
    hist = ca.SX.sym("hist", 2 * st.n_err)  # [recent-tap sums | mode sums], from the driver

    def op_native(i: int, x: Any) -> tuple:
        return None, (theta[0] * x + hist[i]) + hist[st.n_err + i]

    return op_native, hist


def build_step(st: SimStructure, *, native_operator: bool = False
               ) -> tuple[ca.Function, ParamLayout, StateLayout]:
    """The closed-loop sample step as an SX Function ``(xs, p) -> (xs_next, sig, acc_k)``.

    ``acc_k`` is the accumulator part of the state after the metrics of sample k (before the
    divergence check of the step to k + 1): used for the final sample t_N.

    With ``native_operator`` (the step of :mod:`fracctl.simulation.native`) the memory of
    D^gamma lives in the C driver: ``(xs, p, hist) -> (xs_next, sig, acc_k, err)``, where
    ``xs`` is the loop state without the operator blocks ``op0 ..``, ``hist`` the operators'
    sums over their past inputs and ``err`` their inputs of sample k.
    """
    n, h = st.n, st.h
    fam = st.family()
    pl, sl = layouts(st, fam)
    p = ca.SX.sym("p", pl.size)
    P = pl.unpack(p)
    n_op = st.n_err * fam.state_size
    a0 = sl.slices["op0"].start
    if native_operator:
        xs_in = ca.SX.sym("xs", sl.size - n_op)
        xs = ca.vertcat(xs_in[:a0], ca.SX.zeros(n_op), xs_in[a0:])  # op blocks are not read
    else:
        xs_in = xs = ca.SX.sym("xs", sl.size)

    def g(name: str) -> Any:
        return sl.get(xs, name)

    op, hist = _operators(st, P, g, native_operator)

    x = g("plant")
    q, qd, th, thd, cur = (x[i * n : (i + 1) * n] for i in range(5))
    k = g("k")
    t = k * h
    if st.arm is None:
        ref = _reference_stage(st, P, q, qd, t)
    else:
        ref = _urdf_reference_stage(st, P, g, q, qd, t)
    outer = _outer_stage(st, P, g, op, ref, q)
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
    op_next = [] if native_operator else outer["op_next"]
    ctrl_next = ca.vertcat(outer["zeta_next"], inner["W_next"], outer["y"], *op_next,
                           *([ref["q_ref_next"]] if st.arm is not None else []))
    # the native driver freezes the plant itself when the flag is set (no select in the step)
    keep_plant = xn if native_operator else ca.if_else(bad, x, xn)
    names = sl.SCALAR_ACC + sl.VECTOR_ACC
    xs_next = ca.vertcat(keep_plant, ctrl_next, ca.vertcat(*[new[a] for a in names]))
    acc_k_vec = ca.vertcat(*[acc_k[a] for a in names])
    sig = ca.vertcat(q, qd, th, thd, cur, ref["q_d"], outer["theta_d"], inner["u"], inner["v"],
                     inner["S"], ref["X_true"], ref["Xd"])
    if native_operator:
        outs = ca.cse([xs_next, sig, acc_k_vec, ref["err"]])
        step = ca.Function("fracctl_step", [xs_in, p, hist], outs, ["xs", "p", "hist"],
                           ["xs_next", "sig", "acc_k", "err"])
        return step, pl, sl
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
