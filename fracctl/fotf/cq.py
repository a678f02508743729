"""Convolution quadrature (CQ) of an FO transfer function: weights, grids and response samples.

The numerics of :mod:`fracctl.fotf.timeresp` (which explains the method), written against the
methods of a transfer function (``undelayed``, ``num``, ``den``, ``delay``) or of a delayed
loop (``is_delayed_loop``, ``time_response``, ``forced``) without importing either, so that
:mod:`fracctl.fotf.loop` and :mod:`fracctl.fotf.interop` build on them.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .._support.limits import check_response_samples
from .._support.validate import finite_array
from ..errors import ConfigError

__all__ = ["DEFAULT_ORDER", "cq_weights", "lagrange", "response_samples", "forced_samples"]

#: BDF order p of the generating polynomial delta (1..5; 4 is A(73 deg)-stable).
DEFAULT_ORDER = 4
#: Samples of a time vector built from a final time.
DEFAULT_NUM = 2000


def _delta(zeta: np.ndarray, order: int) -> np.ndarray:
    w = 1.0 - zeta
    acc = np.full_like(w, 1.0 / order)
    for k in range(order - 1, 0, -1):  # Horner: w (1 + w (1/2 + w (1/3 + ...)))
        acc = 1.0 / k + w * acc
    return w * acc


def _check_order(order: Any) -> int:
    if isinstance(order, bool) or not isinstance(order, int | np.integer) or not 1 <= order <= 5:
        raise ConfigError(f"order must be an integer BDF order in 1..5; got {order!r}")
    return int(order)


def cq_weights(
    laplace: Any, n: int, h: float, order: int = DEFAULT_ORDER, denominator: Any = None
) -> np.ndarray:
    """The first ``n`` CQ weights of the operator ``laplace(s)`` on the step ``h`` (real).

    Parameters
    ----------
    laplace : callable
        Maps complex s (ndarray) to K(s); evaluated at s = delta(zeta)/h, |zeta| = rho < 1.
        It may return several operators at once (shape ``(k, s.size)``, the same contour):
        the weights are then of shape ``(k, n)``.
    n : int
        Number of weights.
    h : float
        Step [s].
    order : int
        BDF order p of delta.
    denominator : callable, optional
        The denominator D(s) of K (an FOPolynomial). The winding number of D(delta(zeta)/h)
        on |zeta| = exp(-1/(4n)) counts the poles that make the response grow (unstable ones);
        the circle is shrunk until there are none and rho scaled with it, so that a growing
        response keeps its relative accuracy. With it, ``laplace`` is called as
        ``laplace(s, D(s))``.
    """
    p = _check_order(order)
    m = 1 << max(int(math.ceil(math.log2(2 * n))), 4)
    theta = 2j * np.pi * np.arange(m) / m
    log_rho0 = math.log(np.finfo(float).eps) / (m + n)
    log_test = -0.25 / n  # poles of K(delta/h) inside this circle make the response grow
    if denominator is not None:
        reduced = _without_integrator(denominator)
        for _ in range(200):
            with np.errstate(all="ignore"):
                test = reduced(_delta(np.exp(log_test + theta), p) / h)
            if _winding(test) == 0:
                break
            log_test -= 2.0 / n
    log_rho = log_rho0 + min(log_test, 0.0) if denominator is not None else log_rho0
    s = _delta(np.exp(log_rho + theta), p) / h
    with np.errstate(all="ignore"):
        values = np.asarray(laplace(s) if denominator is None else laplace(s, denominator(s)),
                            dtype=complex)
    if not np.all(np.isfinite(values)):
        raise ConfigError(
            "the transfer function is not finite on the quadrature contour (a pole on the "
            "imaginary axis other than s = 0, or an improper G)"
        )
    with np.errstate(all="ignore"):
        coef = np.fft.fft(values, axis=-1)[..., :n] / m
        out = (coef * np.exp(-log_rho * np.arange(n))).real
    if not np.all(np.isfinite(out)):
        raise ConfigError(
            f"the quadrature weights overflow on the step h = {h:g} s (|K| up to "
            f"{float(np.max(np.abs(values))):.3g} on the contour): use a shorter horizon or "
            "scale the transfer function"
        )
    return out


def _without_integrator(p: Any) -> Any:
    """p / s^a_min: the zero at s = 0 (zeta = 1, on the unit circle) is not counted."""
    low = float(p.orders.min())
    if low == 0:
        return p
    return type(p)(tuple((c, a - low) for c, a in p.terms))


def _winding(values: np.ndarray) -> int:
    if not np.all(np.isfinite(values)):
        raise ConfigError(
            "the denominator of the transfer function is not finite on the quadrature contour "
            "(its coefficients or orders overflow, e.g. 1e308 or s^1e308): scale it"
        )
    phase = np.unwrap(np.angle(np.append(values, values[:1])))
    return int(round((phase[-1] - phase[0]) / (2 * np.pi)))


def _convolve(w: np.ndarray, u: np.ndarray) -> np.ndarray:
    n = u.size
    size = 1 << int(math.ceil(math.log2(2 * n)))
    return np.fft.irfft(np.fft.rfft(w, size) * np.fft.rfft(u, size), size)[:n]


# --------------------------------------------------------------------------- time grids


def _time_grid(timepts: Any, num: Any, horizon: float) -> np.ndarray:
    if timepts is None:
        timepts = horizon
    t = np.asarray(finite_array("timepts", timepts), dtype=float)
    if t.ndim == 0:
        if t <= 0:
            raise ConfigError(f"a final time must be > 0 s; got {float(t):g}")
        n = DEFAULT_NUM if num is None else num
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 2:
            raise ConfigError(f"timepts_num must be an integer >= 2; got {n!r}")
        check_response_samples(int(n), f"timepts_num = {n}")
        return np.linspace(0.0, float(t), int(n))
    if t.ndim != 1 or t.size < 2:
        raise ConfigError("timepts must be a final time or a 1-D array of >= 2 times")
    check_response_samples(t.size, f"timepts of {t.size} samples")
    d = np.diff(t)
    if np.any(d <= 0) or np.ptp(d) > 1e-6 * d.mean():
        raise ConfigError(
            "timepts must be increasing and uniformly spaced (convolution quadrature needs a "
            f"uniform grid); steps range over [{d.min():g}, {d.max():g}] s"
        )
    return t


def _shift(y0: np.ndarray, h: float, delay: float) -> np.ndarray:
    """y0 sampled at k h, returned at k h - delay (0 before the delay), exact on the grid."""
    n = y0.size
    q = delay / h
    m = int(round(q))
    if abs(q - m) < 1e-9 * max(1.0, q):
        return np.concatenate([np.zeros(min(m, n)), y0[: max(n - m, 0)]])
    t = np.arange(n) - q
    out = np.zeros(n)
    ok = t >= 0
    out[ok] = lagrange(y0, t[ok])
    return out


def lagrange(y: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Samples y[k] interpolated at the fractional indices x >= 0 (6-point Lagrange)."""
    n = y.size
    base = np.clip(np.floor(x).astype(int) - 2, 0, max(n - 6, 0))
    rel = x - base
    val = np.zeros(x.size)
    for i in range(min(6, n)):
        li = np.ones(x.size)
        for j in range(min(6, n)):
            if j != i:
                li *= (rel - j) / (i - j)
        val += li * y[np.minimum(base + i, n - 1)]
    return val


def _undelayed_response(G: Any, kind: str, n: int, h: float, order: int,
                        exact_start: bool = True) -> np.ndarray:
    """Impulse (without its Dirac part), step or ramp response of G0 at k h, k < n.

    The feedthrough D = G0(inf) is exact (D for the step, D t for the ramp); the quadrature
    only sees the strictly proper G0 - D, whose step and ramp responses are 0 at t = 0
    (the initial-value theorem), which sets the first sample exactly. ``exact_start=False``
    keeps the quadrature's own first sample: a feedback loop stepped on these samples is then
    the quadrature of the closed loop itself (the rules compose), which is more accurate.
    """
    d = G.undelayed().high_frequency_gain()
    y = _undelayed_weights(G, kind, n, h, order) / h
    if exact_start and kind in ("step", "ramp"):
        y[0] = 0.0  # initial-value theorem: the strictly proper part starts at 0
    if kind == "step":
        y += d
    elif kind == "ramp":
        y += d * h * np.arange(n)
    return y


def _undelayed_weights(G: Any, kind: str, n: int, h: float, order: int) -> np.ndarray:
    """CQ weights of (G0(s) - G0(inf)) s^-k (k = 0 impulse, 1 step, 2 ramp), no delay."""
    g0 = G.undelayed()
    d = g0.high_frequency_gain()
    k = {"impulse": 0, "step": 1, "ramp": 2}[kind]

    def lap(s: np.ndarray, dvals: np.ndarray) -> np.ndarray:
        g = g0.num(s) / dvals - d
        return g / s**k if k else g

    return cq_weights(lap, n, h, order, denominator=g0.den)


def response_samples(G: Any, kind: str, t: np.ndarray, order: int) -> np.ndarray:
    """Step, impulse or ramp response of ``G`` (a transfer function or a delayed loop) at the
    uniform times ``t`` (system at rest at ``t[0]``)."""
    h = float(t[1] - t[0])
    n = t.size
    if getattr(G, "is_delayed_loop", False):
        return _finite(G.time_response(kind, n, h, order), G, t)
    y0 = _undelayed_response(G, kind, n, h, order)
    return _finite(_shift(y0, h, G.delay) if G.delay else y0, G, t)


def _finite(y: np.ndarray, G: Any, t: np.ndarray) -> np.ndarray:
    """``y``, or ConfigError when a sample is not finite (never NaN samples silently)."""
    if not np.all(np.isfinite(y)):
        bad = int(np.flatnonzero(~np.isfinite(y))[0])
        raise ConfigError(
            f"the time response of {G} is not finite from t = {t[bad]:g} s (sample {bad} of "
            f"{t.size}; step {t[1] - t[0]:g} s): the horizon {t[-1]:g} s is beyond what "
            "double precision holds for this system; use a shorter one"
        )
    return y


def forced_samples(G: Any, t: np.ndarray, u: np.ndarray, p: int) -> np.ndarray:
    """Response of ``G`` to the input samples ``u`` at the uniform times ``t`` from rest:
    ``u = u0 + u1 t + r(t)``, the first two parts through the exact step and ramp responses,
    ``r`` through one CQ convolution with the weights of G."""
    h = float(t[1] - t[0])
    tau = t - t[0]
    u0 = u[0]
    u1 = (-3 * u[0] + 4 * u[1] - u[2]) / (2 * h) if u.size >= 3 else (u[1] - u[0]) / h
    r = u - u0 - u1 * tau
    if getattr(G, "is_delayed_loop", False):
        y = G.forced(u, h, p)
    else:
        n = t.size
        y0 = u0 * _undelayed_response(G, "step", n, h, p)
        if u1 != 0:
            y0 = y0 + u1 * _undelayed_response(G, "ramp", n, h, p)
        if np.any(r != 0):
            y0 = y0 + _convolve(_undelayed_weights(G, "impulse", n, h, p), r)
            y0 = y0 + G.undelayed().high_frequency_gain() * r
        y = _shift(y0, h, G.delay) if G.delay else y0
    return _finite(y, G, t)
