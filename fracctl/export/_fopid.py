"""The FO-PID of a transfer-function plant as a discrete controller, and its closed loop.

``C(s) = kp + ki s^-lambda + kd s^mu / (s / omega_f + 1)^ceil(mu)``
(:class:`fracctl.lti.FOPID`) becomes a discrete LTI system ``e -> u`` at step
``h = 1 / rate``: with ``soe`` and ``oustaloup`` each branch is a continuous finite-state
system (:func:`._memory.fractional_power`; the derivative ``s^mu`` written as the rational
``(omega_f s / (s + omega_f))^n`` times ``s^(mu - n)``) and then its zero-order-hold
equivalent, exact for an error held between samples, so the step response of the exported
controller equals the continuous ``C(s)``'s at the samples up to the memory's error; with
``gl-short`` the fractional parts are truncated GL series.  An ideal derivative (no
``omega_f``) cannot be sampled: the export adds the filter at :func:`default_filter`.

The closed loop is the exported controller (its generated Python) against the exact plant:
the plant's output under a held input is ``y(t) = sum_k (u_k - u_{k-1}) s_G(t - t_k)`` with
``s_G`` the exact step response of G (convolution quadrature, :func:`fracctl.fotf.
step_response`) on a grid ``h / 10``; the metrics of :func:`fracctl.lti.loop_metrics` follow on
that grid.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import casadi as ca
import numpy as np

from ._memory import (
    ContinuousLTI,
    DiscreteLTI,
    fractional_power,
    gain,
    gl_operator,
    operator_error,
    parallel,
    series,
    zoh,
)
from ._spec import ControllerSpec, Signal

__all__ = ["default_filter", "fopid_system", "fopid_spec", "fopid_loop", "FINE"]

#: sub-samples per sample of the plant's output grid
FINE = 10
_METRICS = ("itae", "iae", "ise", "itse", "overshoot", "settling_time", "u_peak")


def default_filter(rate_hz: float) -> float:
    """The derivative filter an export adds to an ideal derivative: a fifth of the Nyquist
    frequency, ``omega_f = 0.2 pi rate`` [rad/s]."""
    return 0.2 * math.pi * rate_hz


def _scaled(sys: Any, k: float) -> Any:
    return type(sys)(sys.A, sys.B, sys.C * k, sys.D * k)


def _derivative_rational(omega_f: float, n: int) -> ContinuousLTI:
    """``(omega_f s / (s + omega_f))^n`` as n first-order sections."""
    sec = ContinuousLTI(np.array([[-omega_f]]), np.ones(1), np.array([-omega_f**2]), omega_f)
    sys = gain(1.0)
    for _ in range(n):
        sys = series(sys, sec)
    return sys


def fopid_system(ctrl: Any, method: str, h: float, horizon: float, *,
                 window: int | None = None) -> tuple[DiscreteLTI, list[dict]]:
    """The discrete ``e -> u`` system of the FOPID ``ctrl`` (filter required) and a record
    per fractional operator (``order``, ``states``, ``error``)."""
    n_steps = max(int(round(horizon / h)), 20)
    branches: list[DiscreteLTI] = [gain(ctrl.kp, DiscreteLTI)]
    ops: list[dict] = []
    if ctrl.ki:
        if method == "gl-short":
            integ = gl_operator(-ctrl.lam, method, h, n_steps, window=window)
        else:
            integ = zoh(fractional_power(-ctrl.lam, method, h, horizon), h)
        ops.append({"order": -ctrl.lam, "states": integ.states,
                    "error": operator_error(integ, -ctrl.lam, h, n_steps)})
        branches.append(_scaled(integ, ctrl.ki))
    if ctrl.kd:
        n = math.ceil(ctrl.mu - 1e-12)
        frac = ctrl.mu - n
        if method == "gl-short":
            dop = gl_operator(ctrl.mu, method, h, n_steps, window=window)
            filt = zoh(series(gain(ctrl.omega_f ** -n if n else 1.0),
                              _filter_only(ctrl.omega_f, n)), h)
            deriv = series(dop, filt)
            ops.append({"order": ctrl.mu, "states": dop.states,
                        "error": operator_error(dop, ctrl.mu, h, n_steps)})
        else:
            rat = _derivative_rational(ctrl.omega_f, n)
            if frac:
                part = fractional_power(frac, method, h, horizon)
                pd = zoh(part, h)
                ops.append({"order": frac, "states": pd.states,
                            "error": operator_error(pd, frac, h, n_steps)})
                rat = series(rat, part)
            deriv = zoh(rat, h)
        branches.append(_scaled(deriv, ctrl.kd))
    return parallel(*branches), ops


def _filter_only(omega_f: float, n: int) -> ContinuousLTI:
    """``omega_f^n / (s + omega_f)^n`` (times omega_f^-n by the caller: 1/(s/omega_f+1)^n)."""
    sec = ContinuousLTI(np.array([[-omega_f]]), np.ones(1), np.array([omega_f]), 0.0)
    sys = gain(1.0)
    for _ in range(n):
        sys = series(sys, sec)
    return series(sys, gain(omega_f**n))


def fopid_spec(plant: Any, ctrl: Any, method: str, rate_hz: float, *,
               window: int | None = None) -> ControllerSpec:
    """The :class:`ControllerSpec` of the FO-PID ``ctrl`` of ``plant`` (an LTIPlant)."""
    h = 1.0 / rate_hz
    sysd, ops = fopid_system(ctrl, method, h, plant.horizon, window=window)
    x = ca.SX.sym("x", sysd.states)
    e = ca.SX.sym("in", 1)
    xn, u = sysd.casadi(x, e[0])
    step = ca.Function("fracctl_controller_step", [x, e], [xn, ca.vertcat(u)], ["x", "in"],
                       ["x_next", "out"])
    C = _formula(ctrl)
    notes = (f"Plant G(s) = {plant.G}; controller C(s) = {C} (FO-PID, form {ctrl.form}).",
             "The controller is linear: x' = A x + B e, u = C x + D e, the zero-order-hold "
             "equivalent of C(s) (method soe or oustaloup) or its truncated GL series "
             "(gl-short).  No limiter: add your actuator's saturation (and anti-windup) "
             "around it.")
    return ControllerSpec(
        step=step, x0=np.zeros(sysd.states),
        inputs=(Signal("e", "plant output unit", "error r - y (reference minus measured "
                       "output), sampled"),),
        outputs=(Signal("u", "plant input unit", "control signal, held until the next "
                        "sample"),),
        rate_hz=float(rate_hz), method=method,
        title=f"FO-PID of G(s) = {plant.G}, C(s) = {C}", notes=notes, operators=tuple(ops))


def _formula(ctrl: Any) -> str:
    """``C(s)`` in the FO-PID's own form, ``kp + ki s^-lambda + kd s^mu / (s/w + 1)^n``."""
    text = f"{ctrl.kp:.6g}"
    if ctrl.ki:
        text += f" + {ctrl.ki:.6g} s^-{ctrl.lam:.6g}"
    if ctrl.kd:
        n = math.ceil(ctrl.mu - 1e-12)
        text += f" + {ctrl.kd:.6g} s^{ctrl.mu:.6g}"
        if ctrl.omega_f is not None:
            text += f" / (s/{ctrl.omega_f:.6g} + 1)" + (f"^{n}" if n > 1 else "")
    return text


def _run_loop(controller: Any, s_fine: np.ndarray, n: int) -> tuple[np.ndarray, ...]:
    """Unit reference, the exported controller, the exact plant: ``(e, u)`` per sample."""
    s_samp = s_fine[::FINE]
    du = np.zeros(n)
    e = np.empty(n)
    u = np.empty(n)
    prev = 0.0
    for k in range(n):
        y = float(du[:k][::-1] @ s_samp[1 : k + 1]) if k else 0.0
        e[k] = 1.0 - y
        u[k] = float(controller.step([e[k]])[0])
        du[k] = u[k] - prev
        prev = u[k]
    return e, u, du


def _metrics(t: np.ndarray, y: np.ndarray, u: np.ndarray, final: float) -> dict[str, float]:
    """The time-domain metrics of :func:`fracctl.lti.loop_metrics`."""
    e = 1.0 - y
    ae = np.abs(e)
    scale = abs(final) if final else 1.0
    outside = np.nonzero(np.abs(y - final) > 0.02 * scale)[0]
    settle = (0.0 if outside.size == 0 else math.inf if outside[-1] == t.size - 1
              else float(t[outside[-1] + 1]))
    return {"itae": float(np.trapezoid(t * ae, t)), "iae": float(np.trapezoid(ae, t)),
            "ise": float(np.trapezoid(e * e, t)), "itse": float(np.trapezoid(t * e * e, t)),
            "overshoot": float(max(0.0, (np.max(y) - final) / scale) * 100.0),
            "settling_time": settle,
            "u_peak": float(np.max(np.abs(u))) if np.all(np.isfinite(u)) else math.inf}


def fopid_loop(plant: Any, ctrl: Any, controller: Any, rate_hz: float) -> dict[str, Any]:
    """The exported controller (an object with ``reset``/``step``) in the loop with the exact
    plant, beside the continuous design: ``rows`` (e, u per sample), ``closed_loop``
    (metric -> continuous, discrete, rel_diff), ``step_check`` (controller alone against the
    exact step response of C(s))."""
    from ..fotf import step_response
    from ..lti import loop_metrics

    h = 1.0 / rate_hz
    n = int(round(plant.horizon / h)) + 1
    t_fine = np.arange((n - 1) * FINE + 1) * (h / FINE)
    G, C = plant.G, ctrl.transfer_function()
    s_fine = np.asarray(step_response(G, t_fine).outputs, dtype=float)
    controller.reset()
    e, u, du = _run_loop(controller, s_fine, n)
    up = np.zeros(t_fine.size)
    up[::FINE] = du
    from scipy.signal import fftconvolve

    y_fine = fftconvolve(up, s_fine)[: t_fine.size]
    final = float((C * G).feedback().dcgain())
    u_fine = np.repeat(u, FINE)[: t_fine.size]
    disc = _metrics(t_fine, y_fine, u_fine, final)
    cont = loop_metrics(G, C, plant.time)
    closed = {}
    for k in _METRICS:
        c, d = float(cont[k]), float(disc[k])
        rel = (d - c) / abs(c) if c and math.isfinite(c) and math.isfinite(d) else (
            0.0 if c == d else math.inf)
        closed[k] = {"continuous": c, "discrete": d, "rel_diff": rel}
    unstable = not np.all(np.isfinite(y_fine)) or np.max(np.abs(y_fine)) > 1e6
    return {"rows": np.column_stack([e, u]), "closed_loop": closed, "diverged": bool(unstable),
            "step_check": _step_check(controller, C, h, min(n, 1000))}


def _step_check(controller: Any, C: Any, h: float, n: int, first: int = 10) -> dict:
    """The controller's response to a unit step of the error against C(s)'s exact one."""
    from ..fotf import step_response

    t = np.arange((n - 1) * FINE + 1) * (h / FINE)
    exact = np.asarray(step_response(C, t).outputs, dtype=float)[::FINE]
    controller.reset()
    u = np.array([controller.step([1.0])[0] for _ in range(n)])
    controller.reset()
    scale = np.maximum(np.abs(exact[first:]), 1e-9 * np.max(np.abs(exact)))
    rel = np.abs(u[first:] - exact[first:]) / scale
    return {"samples": int(n), "first": first, "max_rel_error": float(np.max(rel)),
            "first_sample_rel_error": float(abs(u[0] - exact[0]) / max(abs(exact[0]), 1e-300))}


def with_filter(ctrl: Any, rate_hz: float, omega_f: float | None) -> tuple[Any, str | None]:
    """``ctrl`` with a derivative filter (``omega_f`` given, the design's, or the default);
    a note when the export added one."""
    if omega_f is not None:
        return replace(ctrl, omega_f=float(omega_f)), (
            f"derivative filter omega_f = {omega_f:g} rad/s (given)")
    if ctrl.kd and ctrl.omega_f is None:
        w = default_filter(rate_hz)
        return replace(ctrl, omega_f=w), (
            f"the design has an ideal derivative, which cannot be sampled: the export adds the "
            f"filter 1/(s/omega_f + 1)^ceil(mu) with omega_f = {w:.6g} rad/s (0.2 pi rate; "
            f"--filter sets it); the continuous design compared is C(s) with this filter")
    return ctrl, None
