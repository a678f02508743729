"""Exact time responses of FO transfer functions by convolution quadrature of G itself.

Lubich's convolution quadrature (CQ) approximates ``y = G(d/dt) u`` on a uniform grid of step h
by ``y_n = sum_j w_{n-j} u_j``, the weights ``w_j`` being the Taylor coefficients of
``G(delta(zeta)/h)`` with ``delta(zeta) = sum_{k=1}^{p} (1 - zeta)^k / k``, the generating
polynomial of the p-step BDF. No state space is needed: any G that can be evaluated off the
negative real axis works (FO, irrational). All N weights come from one FFT of G sampled on the
circle |zeta| = rho (M >= 2N points, rho^(M+N) = eps, aliasing and rounding about eps^(2/3));
a convolution is one zero-padded FFT, so the cost is O(N log N). The step response is the
weight sequence of G(s)/s divided by h, the impulse response that of G(s) - G(inf); a forced
response subtracts the input's first-order Taylor part at t = 0 (done exactly through the step
and ramp responses) and convolves the rest. Order: for G(s) ~ s^-mu at infinity the error
at t > 0 is O(h^p t^(mu-p)) for the step (Lubich 1988); the default p = 4 (A(73 deg)-stable)
gives 1e-9 at t = 0.1 for 1/(s^0.5+1) with h = 1e-3. A delay L is applied exactly (a shift,
with 6-point Lagrange interpolation when L is not a multiple of h).
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np

from .._validate import finite_array
from ..errors import ConfigError

__all__ = ["DEFAULT_ORDER", "cq_weights", "step_response", "impulse_response", "forced_response"]

#: BDF order p of the generating polynomial delta (1..5; 4 is A(73 deg)-stable).
DEFAULT_ORDER = 4
#: Samples of a time vector built from a final time.
DEFAULT_NUM = 2000
_MAX_SAMPLES = 50_000_000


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
            if _winding(reduced(_delta(np.exp(log_test + theta), p) / h)) == 0:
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
    coef = np.fft.fft(values)[:n] / m
    return (coef * np.exp(-log_rho * np.arange(n))).real


def _without_integrator(p: Any) -> Any:
    """p / s^a_min: the zero at s = 0 (zeta = 1, on the unit circle) is not counted."""
    low = float(p.orders.min())
    if low == 0:
        return p
    return type(p)(tuple((c, a - low) for c, a in p.terms))


def _winding(values: np.ndarray) -> int:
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
        if n > _MAX_SAMPLES:
            raise ConfigError(f"timepts_num must be <= {_MAX_SAMPLES}; got {n}")
        return np.linspace(0.0, float(t), int(n))
    if t.ndim != 1 or t.size < 2:
        raise ConfigError("timepts must be a final time or a 1-D array of >= 2 times")
    if t.size > _MAX_SAMPLES:
        raise ConfigError(f"timepts must have <= {_MAX_SAMPLES} samples; got {t.size}")
    d = np.diff(t)
    if np.any(d <= 0) or np.ptp(d) > 1e-6 * d.mean():
        raise ConfigError(
            "timepts must be increasing and uniformly spaced (convolution quadrature needs a "
            f"uniform grid); steps range over [{d.min():g}, {d.max():g}] s"
        )
    return t


def _horizon(G: Any) -> float:
    lo, _ = G.undelayed()._corner_range() if hasattr(G, "undelayed") else (0.1, 10.0)
    return float(min(max(20.0 / lo, 1e-3), 1e6)) + getattr(G, "delay", 0.0)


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


# --------------------------------------------------------------------------- responses


def _as_system(sysdata: Any) -> Any:
    from .loop import FeedbackLoop
    from .tf import as_fotf

    G = sysdata if isinstance(sysdata, FeedbackLoop) else as_fotf(sysdata)
    if not G.is_proper:
        raise ConfigError(
            f"a time response needs a proper transfer function (deg N <= deg D); got {G}"
        )
    return G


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


def _response(G: Any, t: np.ndarray, y: np.ndarray, u: np.ndarray | None, title: str,
              plot_inputs: bool = False) -> Any:
    import control

    return control.TimeResponseData(
        t, y, inputs=u, issiso=True, title=f"{title} for {G}", sysname=str(G),
        output_labels=["y"], input_labels=["u"] if u is not None else None,
        plot_inputs=plot_inputs and u is not None,
    )


def _loop_or_tf(G: Any, kind: str, t: np.ndarray, order: int) -> np.ndarray:
    h = float(t[1] - t[0])
    n = t.size
    if getattr(G, "is_delayed_loop", False):
        return G.time_response(kind, n, h, order)
    y0 = _undelayed_response(G, kind, n, h, order)
    return _shift(y0, h, G.delay) if G.delay else y0


def step_response(sysdata: Any, timepts: Any = None, *, timepts_num: int | None = None,
                  order: int = DEFAULT_ORDER) -> Any:
    """Unit-step response of an FO transfer function (convolution quadrature, module docstring).

    Parameters
    ----------
    sysdata : FOTransferFunction, FeedbackLoop, control system or anything as_fotf takes
        A proper transfer function, possibly delayed.
    timepts : float or array, optional
        A final time (``timepts_num`` samples from 0) or a uniformly spaced time vector; the
        system is at rest at ``timepts[0]``. Default: 20 / the lowest corner frequency.
    timepts_num : int, optional
        Samples when ``timepts`` is a final time (default 2000).
    order : int
        BDF order p of the quadrature (1..5).

    Returns
    -------
    control.TimeResponseData
        ``.time``, ``.outputs``; ``.plot()``, ``control.step_info(resp)`` and ``.to_pandas()``
        work as for python-control's own responses.
    """
    G = _as_system(sysdata)
    t = _time_grid(timepts, timepts_num, _horizon(G))
    y = _loop_or_tf(G, "step", t, _check_order(order))
    return _response(G, t, y, np.ones_like(t), "Step response")


def impulse_response(sysdata: Any, timepts: Any = None, *, timepts_num: int | None = None,
                     order: int = DEFAULT_ORDER) -> Any:
    """Unit-impulse response (the kernel of G) by convolution quadrature.

    Arguments as :func:`step_response`. A direct feedthrough G(inf) = D != 0 is a Dirac
    impulse D delta(t) that a sampled output cannot hold: it is left out with a warning, as
    python-control does. Near t = 0 the kernel may be singular (t^(mu-1) for mu < 1); the
    error at t > 0 is O(h^p t^(mu-1-p)).
    """
    G = _as_system(sysdata)
    t = _time_grid(timepts, timepts_num, _horizon(G))
    if G.high_frequency_gain() != 0.0:
        warnings.warn(
            "the system has a direct feedthrough G(inf) != 0: the Dirac impulse at t = L is "
            "not in the output", UserWarning, stacklevel=2,
        )
    y = _loop_or_tf(G, "impulse", t, _check_order(order))
    return _response(G, t, y, None, "Impulse response")


def forced_response(sysdata: Any, timepts: Any, inputs: Any = 0.0, *,
                    order: int = DEFAULT_ORDER) -> Any:
    """Response to the input ``inputs`` sampled at ``timepts`` from rest (python-control's order).

    ``u = u0 + u1 t + r(t)`` with u0, u1 from the first samples: the first two parts go through
    the exact step and ramp responses, r (which vanishes to second order at t = 0) through one
    CQ convolution with the weights of G, so that a smooth input keeps the step's accuracy;
    a discontinuity inside the horizon costs first order locally, as for any sampled input.
    """
    G = _as_system(sysdata)
    t = _time_grid(timepts, None, 0.0)
    u = np.broadcast_to(finite_array("inputs", inputs), t.shape).astype(float)
    p = _check_order(order)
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
    return _response(G, t, y, u.copy(), "Forced response", plot_inputs=True)
