"""Whole-signal fractional derivatives and integrals on a uniform grid (NumPy, O(N log N)).

``fracdiff(x, alpha, h, kind, scheme)`` samples ``t_n = n h``, ``n = 0 .. N-1``, lower terminal
``a = t_0 = 0``.  Every convolution is a *linear* one: a real FFT of length
``next_fast_len(2N - 1)`` (zero padding), never the N-point circular product.  The kinds
(Grünwald-Letnikov, Riemann-Liouville, Caputo: eqs (2), (3), (5) of the paper, with their
misprints corrected) and the schemes (Grünwald sum, BDF2 convolution quadrature with starting
corrections) are described in :func:`fracdiff`.
"""

from __future__ import annotations

import math
from functools import lru_cache
from numbers import Integral

import numpy as np

from .._support.validate import finite_array
from ..errors import ConfigError, DimensionError
from ._checks import check_order, check_step
from .weights import _bdf2_scaled, gl_weights

__all__ = ["fracdiff", "KINDS", "SCHEMES"]

#: Operator kinds of :func:`fracdiff`: Grünwald-Letnikov, Riemann-Liouville, Caputo.
KINDS = ("gl", "rl", "caputo")
#: Discretisation schemes of :func:`fracdiff`: the Grünwald sum (order 1), Lubich's BDF2 (order 2).
SCHEMES = ("gl", "bdf2")

#: Minimum number of samples of each (scheme, needs x'(0)) combination.
_MIN_SAMPLES = {"gl": 1, "bdf2": 2}


@lru_cache(maxsize=8)
def _kernel(scheme: str, a: float, n: int, scale: float) -> tuple[np.ndarray, np.ndarray, int]:
    """The scheme's weights (times ``scale`` = h^-alpha), their spectrum zero-padded to the FFT
    length ``m >= 2N - 1``, and ``m``.

    Cached: the same order, length and step are common (a signal bank, a parameter sweep, a
    benchmark); a call with a new (alpha, N, h) computes both, which costs about one FFT more.
    The arrays are read-only.
    """
    import scipy.fft as sfft  # lazy here and below: scipy.fft costs 0.2 s of start-up

    w = gl_weights(a, n) * scale if scheme == "gl" else _bdf2_scaled(a, n, scale)
    m = sfft.next_fast_len(2 * n - 1, real=True)
    fw = sfft.rfft(w, m)
    w.setflags(write=False)
    fw.setflags(write=False)
    return w, fw, m


def _causal_convolve(fw: np.ndarray, m: int, x: np.ndarray) -> np.ndarray:
    """First N terms of the linear convolution ``w * x`` along the last axis, given the
    spectrum ``fw`` of ``w`` zero-padded to ``m >= 2N - 1`` (never the N-point circular one)."""
    import scipy.fft as sfft

    n = x.shape[-1]
    fx = sfft.rfft(x, m, axis=-1)
    fx *= fw
    return sfft.irfft(fx, m, axis=-1, overwrite_x=True)[..., :n]


def _taylor_slope(x: np.ndarray, h: float) -> np.ndarray:
    """``x'(0)`` from the third-order one-sided difference of ``x_0 .. x_3``."""
    return (-11.0 * x[..., 0] + 18.0 * x[..., 1] - 9.0 * x[..., 2] + 2.0 * x[..., 3]) / (6.0 * h)


def fracdiff(
    x: object,
    alpha: float,
    h: float,
    kind: str = "rl",
    scheme: str | None = None,
    *,
    correction: int = 1,
    axis: int = -1,
) -> np.ndarray:
    """Fractional derivative (``alpha > 0``) or integral (``alpha < 0``) of a sampled signal.

    Parameters
    ----------
    x : array_like
        Samples ``x(t_n)``, ``t_n = n h``, along ``axis``; finite.
    alpha : float
        Order in (-2, 2], nonzero; ``1 < alpha < 2`` is supported (e.g. ``D^(1+gamma)``).
    h : float
        Grid step, > 0.
    kind : {"rl", "gl", "caputo"}
        Definition: eq (3), eq (2) or eq (5) of the paper (Notes: the initial-condition
        convention of each).
    scheme : {"gl", "bdf2"}, optional
        Discretisation; default ``"gl"`` for kind ``"gl"``, ``"bdf2"`` otherwise.
    correction : int
        ``"bdf2"`` only: degree ``d`` in {-1, 0, 1, 2} of the polynomials the starting correction
        makes exact (it removes the interpolant of ``x_0 .. x_d``); ``-1`` is the bare
        quadrature.  The default ``1`` (Lubich's choice for a second-order rule: exact for ``1``
        and ``t``) gives ``O(h^2)`` for ``t`` bounded away from 0 and ``O(h^(2 - alpha))`` at
        ``t ~ h`` for smooth ``x``, and keeps order ``1 + beta`` for ``t^beta`` components.
        ``d = 2`` is exact for quadratics (``O(h^min(2, 3 - alpha))`` over all samples for smooth
        ``x``) but degrades to order ``beta`` for non-smooth signals such as
        ``E_alpha(-t^alpha) = 1 - t^alpha / Gamma(1 + alpha) + ...``.
    axis : int
        Time axis of ``x``.

    Returns
    -------
    numpy.ndarray
        Same shape as ``x``.

    Raises
    ------
    OrderError
        ``alpha`` zero or outside (-2, 2].
    ConfigError
        Non-positive ``h``, NaN/inf samples, unknown ``kind``, ``scheme`` or ``correction``.
    DimensionError
        Fewer samples than the scheme needs (``gl``: 1, ``bdf2``: ``d + 1``; Caputo with
        ``1 < alpha <= 2``: 4).

    Notes
    -----
    Kinds (the initial-condition convention):

    ``"gl"``  Grünwald-Letnikov, eq (2) of the paper (left side misprinted there as ``f(t)``; it is
              ``aD_t^alpha f(t)``): zero history, ``x = 0`` for ``t < 0``.
    ``"rl"``  Riemann-Liouville, eq (3): the same operator as ``"gl"`` for functions sampled from
              ``t = 0`` (the GL limit equals the RL derivative); no initial values are removed, so
              ``D^alpha 1 = t^-alpha / Gamma(1 - alpha)`` is singular at ``t = 0``.
    ``"caputo"``  Caputo, eq (5) with ``1/Gamma(n - alpha)`` (the paper misprints it as
              ``1/Gamma(alpha - n)``):
              ``D_C^alpha x = D_RL^alpha (x - sum_{k<n} x^(k)(0) t^k / k!)``,
              ``n = ceil(alpha)``; ``x(0)`` is the first sample, ``x'(0)`` (for
              ``1 < alpha <= 2``) the third-order one-sided difference of the first four
              samples.  For ``alpha < 0`` Caputo and RL integrals coincide.

    Schemes:

    ``"gl"``    the Grünwald sum ``h^-alpha sum_j w_j x_{n-j}``, ``w_j = (-1)^j binom(alpha, j)``
                (convolution quadrature on backward Euler): first order.  Default for kind ``"gl"``.
    ``"bdf2"``  Lubich's convolution quadrature on BDF2 (weights of ``(3/2 - 2z + z^2/2)^alpha``)
                with starting corrections that make it exact for polynomials of degree
                ``correction`` (default 1: ``1`` and ``t``): the interpolant ``P`` of the first
                samples is removed, the quadrature is applied to ``x - P`` and the exact derivative
                of ``P`` (``D^alpha t^k = k! t^(k-alpha) / Gamma(k+1-alpha)``) is added.  Second
                order for smooth ``x``.  Default for kinds ``"rl"`` and ``"caputo"``.

    ``Gamma`` is Euler's integral ``Gamma(n) = int_0^inf t^(n-1) e^(-t) dt`` (eq (4); the paper
    prints the lower limit as ``a`` and mixes ``t`` and ``tau``).

    The value at ``t = 0``: ``0`` for integrals and for Caputo derivatives; for RL/GL
    derivatives the exact value is infinite when ``x(0) != 0``, and ``h^-alpha w_0 x_0`` (the
    uncorrected quadrature) is returned.
    """
    a, h, scheme, d = _check_options(alpha, h, kind, scheme, correction)
    arr = _time_last(x, axis)
    n = arr.shape[-1]
    caputo = kind == "caputo" and a > 0.0
    need = max(d + 1, 4 if (caputo and a > 1.0) else 1)
    if n < need:
        raise DimensionError(
            f"x must have at least {need} samples for kind {kind!r}, scheme {scheme!r}, "
            f"alpha = {a:g}" + (f" and correction {d}" if scheme == "bdf2" else "") + f"; got {n}"
        )
    scale = _step_scale(h, a)
    j = np.arange(n, dtype=float)
    z = arr
    if caputo:  # remove the Taylor polynomial of eq (5): x(0) and, for alpha > 1, x'(0) t
        z = arr - arr[..., :1]
        if a > 1.0:
            z = z - _taylor_slope(arr, h)[..., None] * (h * j)

    if scheme == "gl":
        _, fw, m = _kernel("gl", a, n, scale)
        return np.moveaxis(_causal_convolve(fw, m, z), -1, axis)
    y = _bdf2(arr, z, a, scale, d, j, caputo)
    return np.moveaxis(y, -1, axis)


def _check_options(alpha: float, h: float, kind: str, scheme: str | None,
                   correction: int) -> tuple[float, float, str, int]:
    """Checked order, step, scheme and starting-correction degree of :func:`fracdiff`."""
    a = check_order(alpha)
    h = check_step(h)
    if kind not in KINDS:
        raise ConfigError(f"kind must be one of {', '.join(KINDS)}; got {kind!r}")
    if scheme is None:
        scheme = "gl" if kind == "gl" else "bdf2"
    if scheme not in SCHEMES:
        raise ConfigError(f"scheme must be one of {', '.join(SCHEMES)}; got {scheme!r}")
    if (
        isinstance(correction, bool)
        or not isinstance(correction, Integral)
        or correction not in (-1, 0, 1, 2)
    ):
        raise ConfigError(f"correction must be one of -1, 0, 1, 2; got {correction!r}")
    return a, h, scheme, int(correction) if scheme == "bdf2" else -1


def _time_last(x: object, axis: object) -> np.ndarray:
    """The finite samples ``x`` with the time axis ``axis`` moved last."""
    arr = finite_array("x (the signal)", x)
    if arr.ndim == 0:
        raise DimensionError("x must have at least one dimension (the time axis); got a scalar")
    if (isinstance(axis, bool) or not isinstance(axis, Integral)
            or not -arr.ndim <= int(axis) < arr.ndim):
        raise DimensionError(f"axis must be an integer in [{-arr.ndim}, {arr.ndim - 1}] for x "
                             f"of shape {arr.shape}; got {axis!r}")
    return np.moveaxis(arr, axis, -1)


def _step_scale(h: float, a: float) -> float:
    """``h^-alpha``, refused when beyond the float range."""
    try:
        scale = h ** (-a)
    except OverflowError:
        scale = math.inf
    if not math.isfinite(scale):
        raise ConfigError(f"h^-alpha = {h:g}^{-a:g} is beyond the float range; use a larger h "
                          "(or rescale time)")
    return scale


def _bdf2(arr: np.ndarray, z: np.ndarray, a: float, scale: float, d: int, j: np.ndarray,
          caputo: bool) -> np.ndarray:
    """The BDF2 quadrature of ``z`` with the starting correction of degree ``d`` (time last)."""
    n = z.shape[-1]
    w, fw, m = _kernel("bdf2", a, n, scale)  # h^-alpha folded into the weights
    c = _interpolant(z, d)  # coefficients of P(j) = sum_k c_k j^k through z_0 .. z_d
    resid = z
    if c:  # z - P(j), Horner
        poly = np.multiply.outer(c[-1], j) if len(c) > 1 else None
        for ck in c[-2:0:-1]:
            poly += ck[..., None]
            poly *= j
        resid = z - c[0][..., None]
        if poly is not None:
            resid -= poly
    y = _causal_convolve(fw, m, resid)
    if c:
        y[..., 1:] += _polynomial_part(c, a, scale, j[1:])
    if a > 0.0 and not caputo:
        y[..., 0] = w[0] * arr[..., 0]  # exact value infinite when x(0) != 0
    else:
        y[..., 0] = 0.0
    return y


def _polynomial_part(c: list[np.ndarray], a: float, scale: float, tn: np.ndarray) -> np.ndarray:
    """The exact operator on the interpolant: ``D^alpha (t/h)^k = h^-alpha k! /
    Gamma(k + 1 - alpha) n^(k - alpha)``, i.e. ``h^-alpha n^-alpha sum_k k! c_k n^k /
    Gamma(k + 1 - alpha)``, summed by Horner at ``n = tn``."""
    from scipy.special import rgamma

    coef = [(scale * math.factorial(k) * rgamma(k + 1.0 - a)) * ck for k, ck in enumerate(c)]
    if len(coef) == 1:
        part = np.multiply.outer(coef[0], np.ones_like(tn))
    else:
        part = np.multiply.outer(coef[-1], tn)
        for ck in coef[-2:0:-1]:
            part += ck[..., None]
            part *= tn
        part += coef[0][..., None]
    part *= tn ** (-a)
    return part


def _interpolant(z: np.ndarray, d: int) -> list[np.ndarray]:
    """Monomial coefficients (in ``j = t/h``) of the interpolant of ``z_0 .. z_d``."""
    if d < 0:
        return []
    z0 = z[..., 0]
    if d == 0:
        return [z0]
    if d == 1:
        return [z0, z[..., 1] - z0]
    c2 = 0.5 * (z[..., 2] - 2.0 * z[..., 1] + z0)
    return [z0, z[..., 1] - z0 - c2, c2]
