"""The unity-feedback loop of an FO plant under an FO-PID: stability gate and metrics.

``L = C G`` (G may carry a delay), ``T = L / (1 + L)`` from the reference r to the output y,
``C / (1 + L)`` from r to the control effort u. The gate (:func:`loop_gate`) decides stability
before anything is computed in time: without delay ``check_stability`` on the characteristic
pseudo-polynomial ``D_C D_G + N_C N_G`` (its s-plane angle margin ``min |arg s| - pi/2`` against
the threshold), with a delay the argument principle on ``D_C D_G + N_C N_G exp(-L s)``
(:func:`fracctl.fotf.loop.rhp_zero_count`). :func:`loop_metrics` scores a stable loop from the
exact unit-step responses (convolution quadrature, :mod:`fracctl.fotf.timeresp`) and the exact
frequency response: ``itae = int t |e| dt``, ``iae``, ``ise``, ``itse`` (e = r - y on the
horizon, trapezoidal rule), ``overshoot`` [%] and ``settling_time`` [s] (2 % band) against the
final value T(0), ``ss_error`` = |1 - T(0)|, ``u_peak`` = max |u| (``inf`` for an ideal
derivative, whose effort is unbounded at t = 0+), ``pm`` [deg], ``gm`` [dB], ``ms`` = max |S|.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..errors import FracctlError

__all__ = ["METRICS", "loop_gate", "loop_metrics", "loop_responses", "UNITS"]

#: Metric keys of a loop evaluation, with their units.
UNITS: dict[str, str] = {
    "itae": "s^2", "iae": "s", "ise": "s", "itse": "s^2", "overshoot": "%",
    "settling_time": "s", "ss_error": "-", "u_peak": "u", "pm": "deg", "gm": "dB",
    "ms": "-", "diverged": "-",
}
METRICS: tuple[str, ...] = tuple(UNITS)


def loop_gate(G: Any, C: Any, threshold: float) -> dict[str, Any]:
    """Stability report of the loop ``C G`` with unity negative feedback (module docstring).

    Returns ``{"verdict", "margin", "threshold", "criteria", "polynomial", ...}`` in the form the
    tuner's gates use; ``margin`` is the s-plane angle margin [rad] without delay and the
    relative distance ``min |chi(j w)| / (|A| + |B|)`` with one.
    """
    from ..fotf.loop import rhp_zero_count
    from ..stability import check_stability

    L = C * G.undelayed()
    a, b = C.den * G.den, C.num * G.num
    if G.delay:
        if not L.is_strictly_proper:
            return _gate("improper", -math.inf, threshold, str(a),
                         reason="a delayed loop needs a strictly proper C G")
        rep = rhp_zero_count(a, b, G.delay)
        poly = f"{a} + ({b}) exp(-{G.delay:g}s)"
        if not rep.resolved:
            return _gate("inconclusive", -math.inf, threshold, poly, reason=rep.reason)
        return _gate(rep.verdict, rep.distance if rep.stable else -float(rep.unstable_zeros),
                     threshold, poly, unstable_zeros=rep.unstable_zeros)
    if not L.is_proper:
        return _gate("improper", -math.inf, threshold, str(a + b),
                     reason="C G is improper (mu above the plant's relative degree)")
    chi = a + b
    try:  # beyond degree 100 in w, zero tracking is ~100x cheaper than rooting (same verdict)
        srep = check_stability(chi, max_degree=100)
    except FracctlError as exc:
        return _gate("inconclusive", -math.inf, threshold, str(chi), reason=str(exc))
    margin = float(getattr(srep, "margin_s", srep.margin))
    return _gate(srep.verdict, margin, threshold, str(chi), sheets=srep.sheets,
                 margin_w=float(srep.margin), margin_s=margin, method=srep.method)


def _gate(verdict: str, margin: float, threshold: float, polynomial: str, **extra: Any) -> dict:
    return {"verdict": verdict, "margin": margin, "threshold": threshold,
            "criteria": [{"name": "margin", "value": margin, "threshold": threshold}],
            "polynomial": polynomial, **extra}


def loop_responses(G: Any, C: Any, t: np.ndarray, order: int = 4) -> dict[str, np.ndarray]:
    """Exact unit-step responses ``y`` (output) and ``u`` (control effort) on the grid ``t``."""
    from ..fotf import step_response

    y = np.asarray(step_response((C * G).feedback(), t, order=order).outputs, dtype=float)
    if C.is_proper:
        u = np.asarray(step_response(C.feedback(G), t, order=order).outputs, dtype=float)
    else:  # an ideal derivative: D^mu of the error's jump at t = 0 is unbounded at 0+
        u = np.full_like(t, np.nan)
    return {"t": t, "y": y, "u": u}


#: Largest omega_gc h accepted before the grid is refined (BDF4 error ~ (omega h)^4).
RESOLUTION = 0.05
#: Largest refinement of the grid (beyond it the loop is too fast for the horizon: "diverged").
MAX_REFINE = 64


def loop_metrics(G: Any, C: Any, t: np.ndarray, order: int = 4,
                 margins_grid: int = 1500, controller: Any = None,
                 resolution: float = RESOLUTION) -> dict[str, Any]:
    """The metrics of the module docstring for the stable loop ``C G``.

    The grid is refined until the gain crossover omega_gc satisfies omega_gc h <=
    ``resolution`` (default :data:`RESOLUTION`), so that a fast loop is never scored on an
    under-resolved response; a loop with omega_gc h > ``MAX_REFINE * RESOLUTION`` on the
    given grid (the same limit at every resolution) is marked ``diverged``. With
    ``controller`` (the :class:`~fracctl.lti._fopid.FOPID` of ``C``) the result also holds
    ``gradients``, the exact derivatives of itae, iae, ise and itse with respect to its free
    parameters (:func:`fracctl.lti._gradient.integral_gradients`; None where they do
    not apply).
    """
    L = C * G
    m = L.margins(n=margins_grid)
    h = float(t[1] - t[0])
    wgc = max((w for w in m.gain_crossovers if math.isfinite(w)), default=0.0)
    refine = max(1, math.ceil(wgc * h / resolution))
    if wgc * h > MAX_REFINE * RESOLUTION:  # the same limit at every resolution
        return {**{k: math.nan for k in METRICS}, "pm": float(m.phase_margin_deg),
                "gm": float(m.gain_margin_db), "diverged": True}
    if refine > 1:
        t = np.linspace(t[0], t[-1], (t.size - 1) * refine + 1)
    r = loop_responses(G, C, t, order)
    y, u = r["y"], r["u"]
    final = float(L.feedback().dcgain())
    e = 1.0 - y
    ae = np.abs(e)
    out: dict[str, Any] = {
        "itae": float(np.trapezoid(t * ae, t)),
        "iae": float(np.trapezoid(ae, t)),
        "ise": float(np.trapezoid(e * e, t)),
        "itse": float(np.trapezoid(t * e * e, t)),
    }
    scale = abs(final) if final else 1.0
    out["overshoot"] = float(max(0.0, (np.max(y) - final) / scale) * 100.0)
    outside = np.nonzero(np.abs(y - final) > 0.02 * scale)[0]
    out["settling_time"] = (0.0 if outside.size == 0 else
                            math.inf if outside[-1] == t.size - 1 else float(t[outside[-1] + 1]))
    out["ss_error"] = abs(1.0 - final)
    out["u_peak"] = float(np.max(np.abs(u))) if np.all(np.isfinite(u)) else math.inf
    out["pm"] = float(m.phase_margin_deg)
    out["gm"] = float(m.gain_margin_db)
    out["ms"] = 1.0 / m.stability_margin if m.stability_margin > 0 else math.inf
    out["diverged"] = bool(not np.all(np.isfinite(y)) or np.max(np.abs(y)) > 1e6)
    if controller is not None:
        from ._gradient import integral_gradients

        out["gradients"] = None if out["diverged"] else \
            integral_gradients(G, controller, t, y, order)
    return out
