"""The model's response to the measured input, from rest, at the measured times.

The input is taken as held between samples (zero-order hold, as an actuator holds its command):
``u(t) = u_k`` on ``[t_k, t_k+1)``, so ``u`` is a sum of steps ``du_k H(t - t_k)`` with
``du_0 = u_0`` (a step at the first sample counts) and the response is exactly

    y(t_n) = sum_k du_k S(t_n - t_k),

S the model's step response, computed by the project's convolution quadrature
(:func:`fracctl.fotf.cq.response_samples`: BDF4 weights of G(s)/s itself, the delay an exact
shift). On a uniform record the sum is one FFT convolution on the record's own grid.
A non-uniform record is simulated, not resampled: the steps are placed on a uniform grid of
step ``min(dt) / 2`` (at most :data:`MAX_GRID` points, the grid refined from the median step
otherwise), and the response is interpolated linearly at the measured times.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..fotf.cq import DEFAULT_ORDER, _shift, response_samples

__all__ = ["Simulator", "MAX_GRID"]

#: Largest uniform simulation grid of a non-uniform record.
MAX_GRID = 200_000
#: Input steps below which the response is summed directly instead of one FFT convolution.
_FEW_STEPS = 16
#: Leading samples of a step response taken from a grid ``_REFINE`` times finer.
_HEAD = 32
_REFINE = 16


class Simulator:
    """Responses of models to one held input at one set of times (module docstring).

    Parameters
    ----------
    t, u : ndarray
        Measured times (strictly increasing) and input deviations.
    uniform : bool
        Whether ``t`` is uniform (within :data:`fracctl.identify._data.UNIFORM_TOL`).
    """

    def __init__(self, t: np.ndarray, u: np.ndarray, uniform: bool) -> None:
        self.t = np.asarray(t, dtype=float)
        n = self.t.size
        if uniform:
            h = (self.t[-1] - self.t[0]) / (n - 1)
            self.grid = self.t[0] + h * np.arange(n)
            idx = np.arange(n)
        else:
            d = np.diff(self.t)
            h = min(d.min() / 2.0, (self.t[-1] - self.t[0]) / 8.0)
            if (self.t[-1] - self.t[0]) / h + 1 > MAX_GRID:
                h = (self.t[-1] - self.t[0]) / (MAX_GRID - 1)
            m = int(math.floor((self.t[-1] - self.t[0]) / h + 1e-9)) + 2
            self.grid = self.t[0] + h * np.arange(m)
            idx = np.minimum(np.rint((self.t - self.t[0]) / h).astype(int), m - 1)
        self.uniform = uniform
        self.h = float(h)
        steps = np.diff(np.asarray(u, dtype=float), prepend=0.0)
        self.du = np.zeros(self.grid.size)
        np.add.at(self.du, idx, steps)
        self.nz = np.flatnonzero(self.du)
        self.treatment = ("uniform record: simulated on its own sample times" if uniform else
                          f"non-uniform record: simulated on a uniform grid of step {h:.4g} s "
                          f"({self.grid.size} points, input held between samples), the response "
                          "interpolated linearly at the measured times")

    def step(self, G: Any) -> np.ndarray:
        """The unit-step response of ``G`` on the simulation grid.

        The quadrature's error at ``t_n`` is O(h^p t_n^(mu - p)) for G ~ s^-mu (Lubich), so
        largest at the first samples (1e-2 at t = h for 2/(3 s^0.7 + 1) on h = 0.05); the
        first :data:`_HEAD` samples are taken from a grid :data:`_REFINE` times finer, which
        lowers that error by about ``_REFINE^p``, before the delay is applied.
        """
        g0 = G.undelayed()
        S = response_samples(g0, "step", self.grid, DEFAULT_ORDER)
        head = min(_HEAD, S.size)
        fine = self.h / _REFINE * np.arange((head - 1) * _REFINE + 1)
        S[:head] = response_samples(g0, "step", fine, DEFAULT_ORDER)[::_REFINE]
        return _shift(S, self.h, G.delay) if G.delay else S

    def response(self, G: Any) -> np.ndarray:
        """The response of ``G`` to the held input at the measured times."""
        S = self.step(G)
        n = S.size
        if self.nz.size <= _FEW_STEPS:
            y = np.zeros(n)
            for k in self.nz:
                y[k:] += self.du[k] * S[: n - k]
        else:
            size = 1 << int(math.ceil(math.log2(2 * n)))
            y = np.fft.irfft(np.fft.rfft(S, size) * np.fft.rfft(self.du, size), size)[:n]
        if self.uniform:
            return y
        return np.interp(self.t, self.grid, y)
