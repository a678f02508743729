"""Discretised fractional operators: whole-signal numerics and streaming forms.

Whole signal (NumPy, O(N log N), zero-padded FFT): :func:`fracdiff` with kinds ``"gl"``
(eq (2)), ``"rl"`` (eq (3)), ``"caputo"`` (eq (5)), schemes ``"gl"`` (first order) and
``"bdf2"`` (Lubich convolution quadrature, second order).

Streaming (one sample in, one value out; NumPy and CasADi): :class:`FullMemoryGL`,
:class:`ShortMemoryGL`, :class:`SumOfExponentialsGL`; :class:`SOEFamily`, one fixed-shape
sum-of-exponentials operator for every order in (0, 1) whose order is a runtime input.

Weights: :func:`gl_weights` (``w_j = (-1)^j binom(alpha, j)``), :func:`bdf2_weights`.
"""

from __future__ import annotations

from .family import SOEFamily
from .streaming import FullMemoryGL, ShortMemoryGL, SumOfExponentialsGL
from .weights import bdf2_weights, gl_weights
from .whole import KINDS, SCHEMES, fracdiff

__all__ = [
    "KINDS",
    "SCHEMES",
    "fracdiff",
    "FullMemoryGL",
    "ShortMemoryGL",
    "SumOfExponentialsGL",
    "SOEFamily",
    "bdf2_weights",
    "gl_weights",
]
