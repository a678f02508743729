"""Build, generate, compile and cache the closed-loop sample step (internal to simulate.py).

One CasADi step ``step(xs, p) -> (xs_next, sig, acc_k)`` holds the whole sample: controller
(with the streaming fractional operators), zero-order-hold voltage, classical RK4 plant
integration, in-loop metrics and divergence detection.  ``xs`` is the loop state (plant,
controller, metric accumulators), ``p`` every numeric parameter (true plant, gains and
estimates, reference, disturbance, metric settings): see :class:`ParamLayout`.  What is baked
into the binary (the :class:`SimStructure`) is only what changes the shape of the computation:
n, controller space, measurement, gamma and the operator's tolerance/taps (which fix its modes),
h, the number of steps, the chunk size and the RK4 sub-steps.

Loops (no Python per step): ``run_metrics`` = mapaccum over chunks of a mapaccum of ``chunk``
steps that returns only its last state, plus the remainder steps, plus one final evaluation of
the sample at t_N (so metrics cover the N + 1 samples t_0 .. t_N).  ``run_signals`` does the same
and also returns every sample's signals.  Both are generated as C, compiled with ``cc -O3`` and
loaded with ``casadi.external``; the shared object is cached under ``$FRACCTL_CACHE`` (default
``~/.cache/fracctl``), named by a hash of the structure, the CasADi version and the source of
the modules that build the step, and written atomically (temp file + rename) so that parallel
processes never see half a file.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from types import SimpleNamespace

import casadi as ca
import numpy as np

from . import controllers as ctl
from . import robots, trajectories
from .errors import DimensionError
from .integrators import rk4

__all__ = [
    "SimStructure",
    "ParamLayout",
    "StateLayout",
    "build_step",
    "build_loops",
    "compile_functions",
    "cache_dir",
    "c_compiler",
    "signal_layout",
    "check_dims",
]

BUILD_VERSION = "1"

ROBOT_LINK_FIELDS = ("mass", "length", "com", "inertia")
ROBOT_MOTOR_FIELDS = ("K", "r", "J_m", "B_m", "k_m", "L", "R", "k_b")
CTRL_SCALARS = ("c1", "kd", "kp", "ki", "epsilon", "rho", "v_max")
CTRL_VECTORS = ("R_hat", "kb_hat", "link_lengths")
DIST_FIELDS = ("amplitude", "frequency", "phase", "bias")
SIM_SCALARS = ("t_ss", "chatter_threshold", "q_bound", "qdot_bound", "current_bound")


@dataclass(frozen=True)
class SimStructure:
    """Everything that is baked into a compiled simulator (the cache key).

    Parameters
    ----------
    n : int
        Joints.
    space : {"joint", "task"}
    measurement : {"external", "model"}
    gamma : float
        Order of D^gamma (fixes the operator's modes).
    op_tol : float
        Weight tolerance of the sum-of-exponentials operator.
    op_recent : int
        Exact recent taps of the operator.
    h : float
        Step [s].
    n_steps : int
        Steps N per run (the operator is accurate over this horizon).
    chunk : int
        Steps per inner mapaccum.
    substeps : int
        RK4 sub-steps per sample.
    disturbance : bool
        Whether the sinusoidal part of phi(t) is built in (any nonzero amplitude); a binary with
        it also runs scenarios without (amplitude 0), not the other way round.
    """

    n: int
    space: str
    measurement: str
    gamma: float
    op_tol: float
    op_recent: int
    h: float
    n_steps: int
    chunk: int
    substeps: int
    disturbance: bool = False

    @classmethod
    def from_scenario(cls, sc) -> SimStructure:
        c, s = sc.controller, sc.sim
        return cls(
            n=sc.robot.n,
            space=c.space,
            measurement=c.measurement,
            gamma=float(c.gamma),
            op_tol=float(c.operator_tol),
            op_recent=int(c.operator_recent),
            h=float(s.h),
            n_steps=int(s.n_steps),
            chunk=int(min(s.chunk, s.n_steps)),
            substeps=int(s.substeps),
            disturbance=any(a != 0 for a in sc.disturbance.amplitude),
        )

    def runs(self, other: SimStructure) -> bool:
        """True if a binary of this structure can run scenarios of structure ``other``."""
        if self == other:
            return True
        return self.disturbance and not other.disturbance and (
            replace(other, disturbance=True) == self
        )

    def key(self) -> str:
        """Hash naming the cached binary (structure + CasADi version + builder sources)."""
        text = repr(sorted(asdict(self).items())) + ca.__version__ + BUILD_VERSION + _source_hash()
        return hashlib.sha256(text.encode()).hexdigest()[:20]

    def operator(self):
        """The streaming D^gamma operator used by this structure."""
        from .operators import SumOfExponentialsGL

        return SumOfExponentialsGL(
            self.gamma, self.h, tol=self.op_tol, n_steps=self.n_steps + 1, recent=self.op_recent
        )


_SOURCE_HASH: str | None = None


def _source_hash() -> str:
    global _SOURCE_HASH
    if _SOURCE_HASH is None:
        here = Path(__file__).parent
        names = ("_compile.py", "integrators.py", "robots.py", "controllers.py", "trajectories.py")
        files = [here / f for f in names]
        files += sorted((here / "operators").glob("*.py"))
        h = hashlib.sha256()
        for f in files:
            if f.exists():
                h.update(f.read_bytes())
        _SOURCE_HASH = h.hexdigest()[:16]
    return _SOURCE_HASH


# ----------------------------------------------------------------------------------------------
# parameter vector
# ----------------------------------------------------------------------------------------------


def _contiguous(blocks: list[tuple[str, int]]) -> tuple[dict[str, slice], int]:
    """Slices of consecutive named blocks of the given sizes in one flat vector, and its size."""
    slices: dict[str, slice] = {}
    i = 0
    for name, size in blocks:
        slices[name] = slice(i, i + size)
        i += size
    return slices, i


class ParamLayout:
    """Order and sizes of the numeric parameter vector ``p`` for ``n`` joints.

    Names are dotted scenario keys (``"robot.motors.R"``, ``"controller.kd"``,
    ``"trajectory.omega"``, ``"disturbance.amplitude"``, ``"sim.t_ss"``, ...).
    """

    def __init__(self, n: int):
        self.n = n
        ent: list[tuple[str, int]] = []
        ent += [(f"robot.links.{f}", n) for f in ROBOT_LINK_FIELDS]
        ent += [("robot.links.gravity", 1)]
        ent += [(f"robot.motors.{f}", n) for f in ROBOT_MOTOR_FIELDS]
        ent += [(f"controller.{f}", 1) for f in CTRL_SCALARS]
        ent += [(f"controller.{f}", n) for f in CTRL_VECTORS]
        ent += [("trajectory.vector", 5)]
        ent += [(f"disturbance.{f}", n) for f in DIST_FIELDS]
        ent += [(f"sim.{f}", 1) for f in SIM_SCALARS]
        self.entries = ent
        self.slices, self.size = _contiguous(ent)

    def pack(self, sc) -> np.ndarray:
        """The parameter vector of a scenario."""
        p = np.empty(self.size)
        r, c = sc.robot, sc.controller
        for f in ROBOT_LINK_FIELDS:
            p[self.slices[f"robot.links.{f}"]] = getattr(r.links, f)
        p[self.slices["robot.links.gravity"]] = r.links.gravity
        for f in ROBOT_MOTOR_FIELDS:
            p[self.slices[f"robot.motors.{f}"]] = getattr(r.motors, f)
        for f in CTRL_SCALARS:
            p[self.slices[f"controller.{f}"]] = getattr(c, f)
        for f in CTRL_VECTORS:
            p[self.slices[f"controller.{f}"]] = getattr(c, f)
        p[self.slices["trajectory.vector"]] = sc.trajectory.vector()
        for f in DIST_FIELDS:
            p[self.slices[f"disturbance.{f}"]] = getattr(sc.disturbance, f)
        for f in SIM_SCALARS:
            p[self.slices[f"sim.{f}"]] = getattr(sc.sim, f)
        return p

    def unpack(self, p) -> SimpleNamespace:
        """Symbolic (or numeric) views of ``p`` grouped like the scenario."""

        def get(name):
            sl = self.slices[name]
            return [p[i] for i in range(sl.start, sl.stop)]

        links = SimpleNamespace(**{f: get(f"robot.links.{f}") for f in ROBOT_LINK_FIELDS})
        links.gravity = get("robot.links.gravity")[0]
        motors = SimpleNamespace(**{f: get(f"robot.motors.{f}") for f in ROBOT_MOTOR_FIELDS})
        ctrl = SimpleNamespace(**{f: get(f"controller.{f}")[0] for f in CTRL_SCALARS})
        for f in CTRL_VECTORS:
            setattr(ctrl, f, get(f"controller.{f}"))
        dist = SimpleNamespace(**{f: get(f"disturbance.{f}") for f in DIST_FIELDS})
        sim = SimpleNamespace(**{f: get(f"sim.{f}")[0] for f in SIM_SCALARS})
        return SimpleNamespace(
            robot=SimpleNamespace(links=links, motors=motors),
            ctrl=ctrl,
            traj=get("trajectory.vector"),
            dist=dist,
            sim=sim,
        )


# ----------------------------------------------------------------------------------------------
# loop state
# ----------------------------------------------------------------------------------------------


class StateLayout:
    """Layout of the loop state ``xs`` = [plant | controller | accumulators]."""

    SCALAR_ACC = (
        "k",
        "f_ts",
        "itae_ts",
        "f_js",
        "itae_js",
        "ts_max",
        "ts_max_ss",
        "ts_sq",
        "ts_sq_ss",
        "js_max",
        "js_max_ss",
        "js_sq",
        "js_sq_ss",
        "n_ss",
        "sat_any",
        "sat_any_ss",
        "diverged",
        "div_time",
    )
    VECTOR_ACC = (
        "u_peak",
        "u_peak_ss",
        "v_peak",
        "v_peak_ss",
        "sat",
        "sat_ss",
        "hyst_lo",
        "hyst_hi",
        "hyst_dir",
        "reversals",
    )

    def __init__(self, n: int, op_size: int):
        self.n = n
        self.op_size = op_size
        blocks: list[tuple[str, int]] = [("plant", 5 * n), ("zeta", n), ("W", n), ("y_prev", n)]
        blocks += [(f"op{i}", op_size) for i in range(n)]
        blocks += [(a, 1) for a in self.SCALAR_ACC]
        blocks += [(a, n) for a in self.VECTOR_ACC]
        self.slices, self.size = _contiguous(blocks)
        self.acc_start = self.slices["k"].start

    def get(self, xs, name):
        return xs[self.slices[name]]


SIGNALS = ("q_d", "theta_d", "u", "v", "S", "X", "X_d")
PLANT_SIGNALS = ("q", "q_dot", "theta", "theta_dot", "current")


def signal_layout(n: int) -> dict[str, slice]:
    """Rows of the per-sample signal output: the plant state, then :data:`SIGNALS`."""
    out: dict[str, slice] = {}
    i = 0
    for name in PLANT_SIGNALS:
        out[name] = slice(i, i + n)
        i += n
    for name in SIGNALS:
        size = 2 if name in ("X", "X_d") else n
        out[name] = slice(i, i + size)
        i += size
    return out


# ----------------------------------------------------------------------------------------------
# the step
# ----------------------------------------------------------------------------------------------


def build_step(st: SimStructure) -> tuple[ca.Function, ParamLayout, StateLayout]:
    """The closed-loop sample step as an SX Function ``(xs, p) -> (xs_next, sig, acc_k)``.

    ``acc_k`` is the accumulator part of the state after the metrics of sample k (before the
    divergence check of the step to k + 1): used for the final sample t_N.
    """
    n, h = st.n, st.h
    op = st.operator()
    op_f = op.casadi_function("fo_step")
    pl = ParamLayout(n)
    sl = StateLayout(n, op.state_size)
    xs = ca.SX.sym("xs", sl.size)
    p = ca.SX.sym("p", pl.size)
    P = pl.unpack(p)
    g = lambda name: sl.get(xs, name)  # noqa: E731
    vec = lambda lst: ca.vertcat(*lst)  # noqa: E731

    x = g("plant")
    q, qd, th, thd, cur = (x[i * n : (i + 1) * n] for i in range(5))
    k = g("k")
    t = k * h

    # ---- reference and measurements
    Xd, Xd_dot = trajectories.evaluate_casadi(P.traj, t)
    l_true = P.robot.links.length
    l_hat = P.ctrl.link_lengths
    X_true = robots.forward_kinematics(l_true, q)
    c = P.ctrl
    if st.space == "joint":
        q_d = robots.inverse_kinematics(l_hat, Xd)
        qd_d = ca.mtimes(ctl.inv2(robots.jacobian(l_hat, q_d)), Xd_dot)
        err = q_d - q
        err_dot = qd_d - qd
    else:
        l_meas = l_true if st.measurement == "external" else l_hat
        X_m = robots.forward_kinematics(l_meas, q)
        Xdot_m = ca.mtimes(robots.jacobian(l_meas, q), qd)
        err = Xd - X_m
        err_dot = Xd_dot - Xdot_m
        q_d = robots.inverse_kinematics(l_true, Xd)

    # ---- fractional operator D^gamma on each error component
    ys = []
    op_next = []
    for i in range(n):
        s_next, y_i = op_f(g(f"op{i}"), err[i])
        ys.append(y_i)
        op_next.append(s_next)
    y = ca.vertcat(*ys)
    zeta = g("zeta")
    if st.space == "joint":
        theta_d, theta_d_dot, zeta_next = ctl.outer_joint(c, y, g("y_prev"), h, err, err_dot, zeta)
    else:
        J_hat = robots.jacobian(l_hat, q)
        theta_d, theta_d_dot, zeta_next = ctl.outer_task(
            c, y, g("y_prev"), h, err, err_dot, J_hat, zeta
        )

    # ---- inner sliding-mode loop and limiter
    e = theta_d - th
    W = g("W")
    S = e + c.c1 * W
    W_next = W + h * e
    v = ctl.inner_voltage(
        vec(c.R_hat), vec(c.kb_hat), c.c1, c.rho, c.epsilon, cur, theta_d_dot, e, S
    )
    u = ctl.voltage_limiter(v, c.v_max)

    # ---- in-loop metrics of sample k
    acc = {name: g(name) for name in sl.SCALAR_ACC + sl.VECTOR_ACC}
    new = dict(acc)
    e_ts = ca.norm_2(Xd - X_true)
    e_js = ca.norm_2(q_d - q)
    ss = t >= P.sim.t_ss
    f_ts = t * e_ts
    f_js = t * e_js
    new["itae_ts"] = acc["itae_ts"] + 0.5 * h * (acc["f_ts"] + f_ts)
    new["itae_js"] = acc["itae_js"] + 0.5 * h * (acc["f_js"] + f_js)
    new["f_ts"] = f_ts
    new["f_js"] = f_js
    new["ts_max"] = ca.fmax(acc["ts_max"], e_ts)
    new["js_max"] = ca.fmax(acc["js_max"], e_js)
    new["ts_sq"] = acc["ts_sq"] + e_ts**2
    new["js_sq"] = acc["js_sq"] + e_js**2
    new["ts_max_ss"] = ca.if_else(ss, ca.fmax(acc["ts_max_ss"], e_ts), acc["ts_max_ss"])
    new["js_max_ss"] = ca.if_else(ss, ca.fmax(acc["js_max_ss"], e_js), acc["js_max_ss"])
    new["ts_sq_ss"] = acc["ts_sq_ss"] + ca.if_else(ss, e_ts**2, 0)
    new["js_sq_ss"] = acc["js_sq_ss"] + ca.if_else(ss, e_js**2, 0)
    new["n_ss"] = acc["n_ss"] + ca.if_else(ss, 1, 0)
    au, av = ca.fabs(u), ca.fabs(v)
    new["u_peak"] = ca.fmax(acc["u_peak"], au)
    new["v_peak"] = ca.fmax(acc["v_peak"], av)
    new["u_peak_ss"] = ca.if_else(ss, ca.fmax(acc["u_peak_ss"], au), acc["u_peak_ss"])
    new["v_peak_ss"] = ca.if_else(ss, ca.fmax(acc["v_peak_ss"], av), acc["v_peak_ss"])
    satj = av > c.v_max
    any_sat = ca.mmax(satj)
    new["sat"] = acc["sat"] + satj
    new["sat_ss"] = acc["sat_ss"] + ca.if_else(ss, satj, ca.DM.zeros(n))
    new["sat_any"] = acc["sat_any"] + any_sat
    new["sat_any_ss"] = acc["sat_any_ss"] + ca.if_else(ss, any_sat, 0)
    lo, hi, dr, rev = acc["hyst_lo"], acc["hyst_hi"], acc["hyst_dir"], acc["reversals"]
    lo2, hi2, dr2, rev2 = _hysteresis(u, lo, hi, dr, rev, P.sim.chatter_threshold)
    new["hyst_lo"] = ca.if_else(ss, lo2, lo)
    new["hyst_hi"] = ca.if_else(ss, hi2, hi)
    new["hyst_dir"] = ca.if_else(ss, dr2, dr)
    new["reversals"] = ca.if_else(ss, rev2, rev)

    # ---- plant: RK4 over [t, t + h] with the voltage held
    dist = P.dist

    def phi(tt):
        if not st.disturbance:  # no sinusoid: skip the sin() calls of every RK4 stage
            return vec(dist.bias)
        return ca.vertcat(
            *[
                dist.bias[i]
                + dist.amplitude[i] * ca.sin(2 * np.pi * dist.frequency[i] * tt + dist.phase[i])
                for i in range(n)
            ]
        )

    def f(tt, xx):
        return robots.state_derivative(P.robot, xx, u, phi(tt))

    xn = rk4(f, t, x, h, st.substeps)

    # ---- divergence (non-finite or runaway), checked on the new state; NaN fails every test
    r = vec(P.robot.motors.r)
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
    was = acc["diverged"]
    bad = ca.logic_or(was, ca.logic_not(ok))
    acc_k = dict(new)
    new["diverged"] = ca.if_else(bad, 1, 0)
    new["div_time"] = ca.if_else(ca.logic_and(bad, ca.logic_not(was)), t + h, acc["div_time"])
    new["k"] = k + 1

    # after divergence only the plant is frozen (at its last good value, reported to the user);
    # the controller keeps running on it, and the metrics are flagged by "diverged"
    ctrl_next = ca.vertcat(zeta_next, W_next, y, *op_next)
    keep_plant = ca.if_else(bad, x, xn)
    acc_vec = ca.vertcat(*[new[a] for a in sl.SCALAR_ACC + sl.VECTOR_ACC])
    acc_k_vec = ca.vertcat(*[acc_k[a] for a in sl.SCALAR_ACC + sl.VECTOR_ACC])
    xs_next = ca.vertcat(keep_plant, ctrl_next, acc_vec)
    sig = ca.vertcat(q, qd, th, thd, cur, q_d, theta_d, u, v, S, X_true, Xd)
    outs = ca.cse([xs_next, sig, acc_k_vec])  # common subexpressions (fewer instructions)
    step = ca.Function("fracctl_step", [xs, p], outs, ["xs", "p"], ["xs_next", "sig", "acc_k"])
    return step, pl, sl


def _hysteresis(u, lo, hi, dr, rev, delta):
    """Voltage-reversal counter with hysteresis ``delta`` (same rule as
    :func:`fracctl.metrics.reversal_count`).

    dir = 2: not started; 0: started, direction unknown; +1 rising; -1 falling.
    """
    start = dr == 2
    hi_up = ca.fmax(hi, u)
    lo_dn = ca.fmin(lo, u)
    # dir 0
    fall0 = u < hi_up - delta
    rise0 = ca.logic_and(ca.logic_not(fall0), u > lo_dn + delta)
    d0_dir = ca.if_else(fall0, -1, ca.if_else(rise0, 1, 0))
    d0_lo = ca.if_else(fall0, u, lo_dn)
    d0_hi = ca.if_else(rise0, u, hi_up)
    # dir +1
    fall1 = u < hi_up - delta
    p_dir = ca.if_else(fall1, -1, 1)
    p_lo = ca.if_else(fall1, u, lo)
    p_hi = hi_up
    p_rev = rev + ca.if_else(fall1, 1, 0)
    # dir -1
    rise1 = u > lo_dn + delta
    m_dir = ca.if_else(rise1, 1, -1)
    m_hi = ca.if_else(rise1, u, hi)
    m_lo = lo_dn
    m_rev = rev + ca.if_else(rise1, 1, 0)

    def pick(a_start, a0, ap, am):
        return ca.if_else(start, a_start, ca.if_else(dr == 0, a0, ca.if_else(dr > 0, ap, am)))

    new_lo = pick(u, d0_lo, p_lo, m_lo)
    new_hi = pick(u, d0_hi, p_hi, m_hi)
    new_dir = pick(ca.DM.zeros(u.shape[0]), d0_dir, p_dir, m_dir)
    new_rev = pick(rev, rev, p_rev, m_rev)
    return new_lo, new_hi, new_dir, new_rev


# ----------------------------------------------------------------------------------------------
# loops
# ----------------------------------------------------------------------------------------------


def _last_col(F: ca.Function, name: str, with_sig: bool) -> ca.Function:
    """Wrap a mapaccum: return only the last accumulated state (and the signals)."""
    xs = ca.MX.sym("xs", F.size1_in(0))
    p = ca.MX.sym("p", F.size1_in(1))
    res = F.call([xs, p])
    last = res[0][:, -1]
    outs = [last, res[1]] if with_sig else [last]
    return ca.Function(name, [xs, p], outs)


def build_loops(st: SimStructure):
    """``run_metrics(xs0, p) -> (xs_N, acc_N)`` and ``run_signals(xs0, p) -> (xs_N, acc_N,
    sig (nsig, N + 1))`` and ``chunk(xs, p) -> xs`` (one inner chunk, for the VM path)."""
    step, pl, sl = build_step(st)
    N, C = st.n_steps, st.chunk
    n_chunks, rem = divmod(N, C)
    xs_s, p_s = ca.MX.sym("xs", sl.size), ca.MX.sym("p", pl.size)
    res_s = step.call([xs_s, p_s])
    two = ca.Function("fracctl_step2", [xs_s, p_s], res_s[:2])
    one = ca.Function("fracctl_step1", [xs_s, p_s], [res_s[0]])
    funcs = {}
    for with_sig in (False, True):
        base = two if with_sig else one
        tag = "sig" if with_sig else "met"
        inner = _last_col(base.mapaccum(f"inner_{tag}", C), f"chunk_{tag}", with_sig)
        xs = ca.MX.sym("xs0", sl.size)
        p = ca.MX.sym("p", pl.size)
        cur = xs
        sig_parts = []
        if n_chunks:
            outer = inner.mapaccum(f"outer_{tag}", n_chunks, {"base": 2} if with_sig else {})
            res = outer.call([cur, p])
            cur = res[0][:, -1]
            if with_sig:
                sig_parts.append(res[1])
        if rem:
            tail = _last_col(base.mapaccum(f"tail_{tag}", rem), f"tail1_{tag}", with_sig)
            res = tail.call([cur, p])
            cur = res[0]
            if with_sig:
                sig_parts.append(res[1])
        _, sig_last, acc_last = step.call([cur, p])
        outs = [cur, acc_last]
        names = ["xs_N", "acc_N"]
        if with_sig:
            outs.append(ca.horzcat(*sig_parts, sig_last))
            names.append("sig")
        funcs[f"run_{'signals' if with_sig else 'metrics'}"] = ca.Function(
            f"fracctl_run_{'signals' if with_sig else 'metrics'}", [xs, p], outs, ["xs0", "p"],
            names,
        )
        xs_c = ca.MX.sym("xs", sl.size)
        p_c = ca.MX.sym("p", pl.size)
        funcs[f"chunk_{'signals' if with_sig else 'metrics'}"] = ca.Function(
            f"fracctl_chunk_{'signals' if with_sig else 'metrics'}", [xs_c, p_c],
            inner.call([xs_c, p_c]),
        )
    funcs["step"] = step
    return funcs, pl, sl


# ----------------------------------------------------------------------------------------------
# code generation, compilation, cache
# ----------------------------------------------------------------------------------------------


def cache_dir() -> Path:
    """``$FRACCTL_CACHE`` or ``~/.cache/fracctl`` (created on demand)."""
    env = os.environ.get("FRACCTL_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "fracctl"


def c_compiler() -> str | None:
    """The C compiler used (``$CC``, else ``cc``/``gcc``/``clang`` on PATH), or None."""
    for cand in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if cand and shutil.which(cand):
            return shutil.which(cand)
    return None


#: -fno-math-errno lets gcc inline sqrt and fuse sin/cos pairs (about 2x here); no -ffast-math:
#: NaN must propagate so that divergence is detected.
CFLAGS = ("-O3", "-fno-math-errno", "-shared", "-fPIC")

FUNCTION_NAMES = ("run_metrics", "run_signals", "chunk_metrics", "chunk_signals", "step")


def compile_functions(st: SimStructure, funcs: dict[str, ca.Function] | None = None):
    """Return ``(functions, info)``: compiled externals (from the cache if present) or, without a
    C compiler, the CasADi virtual-machine functions.

    ``info`` has ``compiled`` (bool), ``cached`` (bool), ``path``, ``build_s``, ``compile_s``.
    """
    key = st.key()
    so = cache_dir() / f"fracctl_{key}.so"
    info = {"compiled": True, "cached": so.exists(), "path": str(so), "build_s": 0.0,
            "compile_s": 0.0, "key": key}
    if so.exists():
        try:
            return _load(so), info
        except RuntimeError:  # a corrupt or foreign file: rebuild
            info["cached"] = False
    t0 = time.perf_counter()
    if funcs is None:
        funcs, _, _ = build_loops(st)
    info["build_s"] = time.perf_counter() - t0
    cc = c_compiler()
    if cc is None:
        print("fracctl: no C compiler found; simulating with the CasADi virtual machine "
              "(slower)", file=sys.stderr)
        info["compiled"] = False
        info["path"] = None
        return {k: funcs[k] for k in FUNCTION_NAMES}, info
    t1 = time.perf_counter()
    try:
        so.parent.mkdir(parents=True, exist_ok=True)
        if not os.access(so.parent, os.W_OK):
            raise PermissionError(so.parent)
    except OSError:
        uid = os.getuid() if hasattr(os, "getuid") else "user"
        fallback = Path(tempfile.gettempdir()) / f"fracctl-cache-{uid}"
        print(f"fracctl: cache directory {so.parent} is not writable; using {fallback} "
              "(set FRACCTL_CACHE)", file=sys.stderr)
        fallback.mkdir(parents=True, exist_ok=True)
        so = fallback / so.name
        info["path"] = str(so)
    with tempfile.TemporaryDirectory(dir=so.parent, prefix=".build_") as tmp:
        cname = f"fracctl_{key}.c"
        gen = ca.CodeGenerator(cname, {"with_header": False})
        for name in FUNCTION_NAMES:
            gen.add(funcs[name])
        gen.generate(tmp + os.sep)
        out = Path(tmp) / f"fracctl_{key}.so"
        cmd = [cc, *CFLAGS, "-o", str(out), str(Path(tmp) / cname), "-lm"]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            print(f"fracctl: C compilation failed ({proc.stderr.strip()[:200]}); simulating with "
                  "the CasADi virtual machine", file=sys.stderr)
            info["compiled"] = False
            info["path"] = None
            return {k: funcs[k] for k in FUNCTION_NAMES}, info
        os.replace(out, so)  # atomic: parallel builders race harmlessly
    info["compile_s"] = time.perf_counter() - t1
    return _load(so), info


def _load(so: Path) -> dict[str, ca.Function]:
    return {k: ca.external(f"fracctl_{k}", str(so)) for k in FUNCTION_NAMES}


def check_dims(name: str, arr: np.ndarray, size: int) -> np.ndarray:
    """``arr`` as a float (size, B) array, or DimensionError naming ``name``."""
    arr = np.asarray(arr, dtype=float)
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.shape[0] != size:
        raise DimensionError(f"{name} must have {size} rows; got {arr.shape[0]}")
    return arr

