"""Exact gradients of the step-response integrals of an FO-PID loop, by convolution quadrature.

For the loop ``T = L / (1 + L)``, ``L = C G``, the derivative of the closed loop with respect
to a controller parameter theta is ``dT/dtheta = (dC/dtheta) G / (1 + L)^2`` with

=============  ====================================
``kp``         ``1``
``ki``         ``s^-lambda``
``lambda``     ``-ki ln(s) s^-lambda``
``kd``         ``s^mu F(s)``
``mu``         ``kd ln(s) s^mu F(s)``
=============  ====================================

(``F`` the derivative filter ``(s/omega_f + 1)^-ceil(mu)``, or 1).  ``ln(s)`` makes these
operators irrational, which convolution quadrature takes as they are (the weights are the
Taylor coefficients of ``K(delta(zeta)/h)``, :func:`fracctl.fotf.cq.cq_weights`): the step
response of ``dT/dtheta`` on the grid of the loop's own step response is then the derivative of
that response, sample by sample, of the same quadrature (same contour, same order). The
derivatives of ``itae = int t |e| dt``, ``iae``, ``ise`` and ``itse`` follow by the
trapezoidal rule the metrics use (``e = 1 - y``; ``d|e| = sign(e) de``).

The gradient costs one FFT of the contour per parameter, a few percent of one evaluation, and
lets the tuner's local polish take quasi-Newton steps (:mod:`fracctl.tuning.search`).
Checked against central differences of the metrics in ``tests/test_fopid_search.py``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["GRADIENT_METRICS", "integral_gradients"]

#: Metrics whose gradient is given (``metrics["gradients"][metric][parameter]``).
GRADIENT_METRICS: tuple[str, ...] = ("itae", "iae", "ise", "itse")


def _derivatives(ctrl: Any, s: np.ndarray) -> dict[str, np.ndarray]:
    """dC/dtheta on the contour ``s`` for the free parameters of the controller's form."""
    filt = 1.0 if ctrl.omega_f is None else \
        (s / ctrl.omega_f + 1.0) ** -math.ceil(ctrl.mu - 1e-12)
    log_s = np.log(s)
    s_lam = np.exp(-ctrl.lam * log_s)
    s_mu = np.exp(ctrl.mu * log_s) * filt
    every = {"kp": np.ones_like(s), "ki": s_lam, "lambda": -ctrl.ki * log_s * s_lam,
             "kd": s_mu, "mu": ctrl.kd * log_s * s_mu}
    return {name: every[name] for name in ctrl.params}


def integral_gradients(G: Any, ctrl: Any, t: np.ndarray, y: np.ndarray,
                       order: int) -> dict[str, dict[str, float]] | None:
    """``{metric: {parameter: d metric / d parameter}}`` of the loop ``ctrl`` x ``G``.

    ``t`` (uniform, from 0) and ``y`` are the grid and the unit-step response the metrics were
    computed from. None when the quadrature does not apply as written: a delayed plant (its
    loop is not a transfer function) or a closed loop with a direct feedthrough.
    """
    from ..fotf.cq import cq_weights

    if G.delay:
        return None
    C = ctrl.transfer_function()
    closed = (C * G).feedback()
    if closed.high_frequency_gain() != 0.0:
        return None
    n, h = t.size, float(t[1] - t[0])
    e = 1.0 - y
    sign = np.sign(e)
    names = tuple(ctrl.params)

    def rows(s: np.ndarray, _den: np.ndarray) -> np.ndarray:
        # G / (1 + L)^2 = N_G D_G D_C^2 / chi^2 with chi = D_C D_G + N_C N_G
        d_c, n_g, d_g = C.den(s), G.num(s), G.den(s)
        chi = d_c * d_g + C.num(s) * n_g
        common = n_g * d_g * d_c * d_c / (chi * chi * s)
        d = _derivatives(ctrl, s)
        return np.stack([d[k] * common for k in names])

    # one contour for every parameter (the one of the closed loop's own step response)
    dys = cq_weights(rows, n, h, order, denominator=closed.den) / h
    out: dict[str, dict[str, float]] = {m: {} for m in GRADIENT_METRICS}
    for name, dy in zip(names, dys, strict=True):
        dy[0] = 0.0  # as the response itself: the strictly proper loop starts at 0
        de = -dy
        grads = {"itae": np.trapezoid(t * sign * de, t), "iae": np.trapezoid(sign * de, t),
                 "ise": np.trapezoid(2.0 * e * de, t), "itse": np.trapezoid(2.0 * t * e * de, t)}
        for metric, value in grads.items():
            out[metric][name] = float(value)
    if not all(math.isfinite(v) for d in out.values() for v in d.values()):
        return None
    return out
