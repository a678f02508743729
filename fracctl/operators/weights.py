"""Convolution weights of the discretised fractional operators.

* :func:`gl_weights` -- the Grünwald-Letnikov weights of eq (2) of the paper,
  ``w_j = (-1)^j binom(alpha, j)``: the Taylor coefficients of ``(1 - z)^alpha``
  (convolution quadrature on backward Euler, first order).
* :func:`bdf2_weights` -- Lubich's convolution-quadrature weights on BDF2, the coefficients of
  ``(3/2 - 2 z + z^2/2)^alpha = (3/2)^alpha (1 - z)^alpha (1 - z/3)^alpha`` (second order).

Both are pure functions of the order and the length; the grid step enters as ``h^-alpha``
outside.
"""

from __future__ import annotations

import numpy as np

from .._support.limits import check_length
from .._support.validate import real
from ..errors import OrderError
from ._checks import check_count

__all__ = ["gl_weights", "bdf2_weights"]


def gl_weights(alpha: float, n: int) -> np.ndarray:
    """Grünwald-Letnikov weights ``w_j = (-1)^j binom(alpha, j)``, ``0 <= j < n``.

    They are the coefficients of ``(1 - z)^alpha`` and are computed by the exact recurrence
    ``w_0 = 1``, ``w_j = w_{j-1} (1 - (alpha + 1) / j)``, eq (2) of the paper (whose left side is
    misprinted as ``f(t)``; it is ``aD_t^alpha f(t)``).

    Parameters
    ----------
    alpha : float
        Any real order (negative: fractional integral).
    n : int
        Number of weights, >= 1.

    Returns
    -------
    numpy.ndarray
        Shape ``(n,)``.
    """
    a = real("alpha", alpha, OrderError)
    n = check_length("n (number of weights)", check_count("n (number of weights)", n, 1))
    w = np.empty(n)
    w[0] = 1.0
    if n > 1:
        w[1:] = np.cumprod(1.0 - (a + 1.0) / np.arange(1, n, dtype=float))
    return w


def bdf2_weights(alpha: float, n: int) -> np.ndarray:
    """Convolution-quadrature weights of BDF2: coefficients of ``(3/2 - 2z + z^2/2)^alpha``.

    Computed as ``(3/2)^alpha`` times the product of the series of ``(1 - z)^alpha`` (the GL
    weights) and of ``(1 - z/3)^alpha`` (GL weights scaled by ``3^-j``, which fall below 1e-16
    of the first after 36 terms, so the product is a short direct convolution: O(36 n)).

    Parameters
    ----------
    alpha : float
        Any real order.
    n : int
        Number of weights, >= 1.

    Returns
    -------
    numpy.ndarray
        Shape ``(n,)``.
    """
    a = real("alpha", alpha, OrderError)
    n = check_count("n (number of weights)", n, 1)
    return _bdf2_scaled(a, n, 1.0)


def _bdf2_scaled(a: float, n: int, factor: float) -> np.ndarray:
    """``factor`` times the BDF2 weights (the factor folded into the 36 short taps)."""
    g = gl_weights(a, n)
    m = min(n, 36)
    short = g[:m] * ((factor * 1.5**a) * 3.0 ** -np.arange(m, dtype=float))
    return np.convolve(g, short)[:n]
