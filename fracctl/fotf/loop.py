"""Feedback loops with a time delay, which are not ratios of pseudo-polynomials.

``y = F u + sign F H y`` with ``F = F0 exp(-L_F s)`` and ``H = H0 exp(-L_H s)`` has the closed
loop ``F / (1 - sign F H)``, whose characteristic function is the quasi-polynomial
``chi(s) = D_F D_H - sign N_F N_H exp(-L s)``, L = L_F + L_H. Stability: the number of zeros
of chi in Re s > 0 by the argument principle along the imaginary axis (:func:`rhp_zero_count`),
which needs the loop gain strictly proper (retarded type; a neutral loop is refused). Time
responses step the loop explicitly: with ``P = F`` and ``Q = sign F0 H0``, ``y = P[u] + Q[y](t -
L)``, where ``P[u]`` and the weights of ``Q`` come from the convolution quadrature of
:mod:`fracctl.fotf.cq`; because the feedback acts after the delay, each block of L/h
samples is known from the ones before (an internal grid makes L a multiple of the step, and
the result is interpolated to the requested times).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import ConfigError
from ..polynomial import FOPolynomial
from .cq import _shift, _undelayed_response, cq_weights, forced_samples, lagrange
from .frequency import FrequencyResponse, NyquistData, margins, omega_grid, to_frd
from .interop import ExactLTI, loop_latex

__all__ = ["FeedbackLoop", "DelayStability", "rhp_zero_count"]


@dataclass(frozen=True)
class DelayStability:
    """Zeros of ``A(s) + B(s) exp(-L s)`` in Re s > 0 by the argument principle.

    Attributes
    ----------
    unstable_zeros : int
        Zeros counted in the open right half-plane.
    distance : float
        min over omega of |chi(j omega)| / (|A(j omega)| + |B(j omega)|): 0 on the boundary.
    stable : bool
        ``unstable_zeros == 0`` and a distance above 1e-9.
    """

    unstable_zeros: int
    distance: float

    @property
    def stable(self) -> bool:
        """True when no zero lies in the closed right half-plane."""
        return self.unstable_zeros == 0 and self.distance > 1e-9

    def to_dict(self) -> dict:
        """JSON-ready dict."""
        return {"unstable_zeros": self.unstable_zeros, "distance": self.distance,
                "stable": self.stable}


def rhp_zero_count(a: FOPolynomial, b: FOPolynomial, delay: float) -> DelayStability:
    """Right-half-plane zeros of ``a(s) + b(s) exp(-delay s)`` (deg b < deg a).

    Z = deg(a)/2 - Delta_{omega: 0 -> inf} arg chi(j omega) / pi. Up to R, beyond which
    |b/a| < 1/2 at every probe (R, 3R, ..., 1e4 R), chi is followed on a grid fine enough for
    the rotation of exp(-j omega L) (spacing <= pi / (16 L)); beyond R the factor
    1 + (b/a) exp(-j omega L) cannot wind around 0 and tends to 1, so the rest of the change is
    that of arg a (a log grid, no delay) minus arg(1 + (b/a) exp(-j R L)) at R.
    """
    if not b.is_zero and b.degree >= a.degree:
        raise ConfigError(
            f"the delayed loop is of neutral type (deg {b.degree:g} of the delayed term >= deg "
            f"{a.degree:g}): its stability is not decided here; use a strictly proper loop gain"
        )
    d = a.degree
    r = 1e-2
    probes = np.geomspace(1.0, 1e4, 9)
    while r < 1e12 and not b.is_zero:
        w = r * probes
        if np.all(np.abs(b(1j * w)) < 0.5 * np.abs(a(1j * w))):
            break
        r *= 2
    grid = [np.geomspace(1e-9, r, 4000)]
    if delay > 0 and not b.is_zero:
        step = math.pi / (16 * delay)
        grid.append(np.linspace(0.0, r, min(int(r / step) + 2, 400_000))[1:])
    w = np.unique(np.concatenate(grid))
    aw, bw = a(1j * w), b(1j * w) * np.exp(-1j * w * delay)
    chi = aw + bw
    delta = float(np.unwrap(np.angle(chi))[-1] - np.angle(chi[0]))
    tail = np.geomspace(r, r * 1e8, 2000)
    delta += float(np.unwrap(np.angle(a(1j * tail)))[-1] - np.angle(a(1j * r)))
    delta -= float(np.angle(chi[-1] / aw[-1]))
    z = int(round(d / 2 - delta / math.pi))
    dist = float(np.min(np.abs(chi) / (np.abs(aw) + np.abs(bw))))
    return DelayStability(max(z, 0), dist)


@dataclass(frozen=True, eq=False)
class FeedbackLoop(ExactLTI):
    """The closed loop ``F / (1 - sign F H)`` of transfer functions with delays (module doc).

    Parameters
    ----------
    forward, backward : FOTransferFunction
    sign : int
        -1 for negative feedback.
    """

    forward: Any
    backward: Any
    sign: int = -1

    is_delayed_loop = True

    @property
    def loop_delay(self) -> float:
        """The round-trip delay L = L_F + L_H [s]."""
        return self.forward.delay + self.backward.delay

    @property
    def delay(self) -> float:
        """No leading pure delay is factored out of the loop (0.0)."""
        return 0.0

    @property
    def is_proper(self) -> bool:
        """F proper and the loop gain F H strictly proper."""
        return self.forward.is_proper and (self.forward * self.backward).is_strictly_proper

    def high_frequency_gain(self) -> float:
        """G(inf) = F(inf) (the loop gain vanishes at high frequency)."""
        return self.forward.high_frequency_gain()

    def dcgain(self) -> float:
        """T(0) = F(0) / (1 - sign F(0) H(0))."""
        f, hh = self.forward.dcgain(), self.backward.dcgain()
        if math.isinf(f * hh):
            return -1.0 / (self.sign * hh) if hh else math.inf
        return f / (1 - self.sign * f * hh)

    def _evaluate(self, x: Any) -> Any:
        """The closed loop at complex s (principal branch); ``loop(s)`` calls it."""
        f, hh = self.forward(x), self.backward(x)
        with np.errstate(all="ignore"):
            return f / (1 - self.sign * f * hh)

    def _default_omega(self) -> np.ndarray:
        return self.forward.default_frequencies()

    def bode(self, omega: Any = None) -> FrequencyResponse:
        """Exact Bode data (default: the forward path's frequencies)."""
        w = self.forward.default_frequencies() if omega is None else omega_grid(omega)
        return FrequencyResponse(w, self._jw(w), str(self))

    def nyquist(self, omega: Any = None) -> NyquistData:
        """Exact Nyquist data of the closed loop."""
        w = self.forward.default_frequencies() if omega is None else omega_grid(omega)
        return NyquistData(w, self._jw(w), str(self))

    def margins(self, omega_range: tuple[float, float] | None = None, n: int = 4000) -> Any:
        """Margins of the closed-loop response taken as a loop transfer function (for
        python-control's ``stability_margins``); default band: the forward path's."""
        if omega_range is None:
            lo, hi = self.forward._corner_range()
            omega_range = (lo / 1e3, hi * 1e3)
        return margins(self._jw, omega_range, n)

    def to_frd(self, omega: Any = None) -> Any:
        """``control.FrequencyResponseData`` of the exact closed-loop response."""
        w = self.forward.default_frequencies(4000) if omega is None else omega
        return to_frd(self._jw, w, str(self))

    def _repr_latex_(self) -> str:
        """LaTeX for Jupyter: F / (1 - sign F H) with F and H written out."""
        return loop_latex(self.forward, self.backward, self.sign)

    def stability(self) -> DelayStability:
        """Right-half-plane zeros of D_F D_H - sign N_F N_H exp(-L s) (:func:`rhp_zero_count`)."""
        f, hh = self.forward, self.backward
        return rhp_zero_count(f.den * hh.den, -self.sign * (f.num * hh.num), self.loop_delay)

    def undelayed(self) -> Any:
        """The forward path without delay (for the default time horizon)."""
        return self.forward.undelayed()

    def __str__(self) -> str:
        fb = "" if self.backward.num == self.backward.den and not self.backward.delay else \
            f", H = {self.backward}"
        return f"feedback(F = {self.forward}{fb}, sign = {self.sign:+d})"

    # ------------------------------------------------------------------ time stepping
    def _grid(self, n: int, h: float) -> tuple[float, int, int]:
        big = self.loop_delay
        m = max(int(math.ceil(big / h - 1e-9)), 1)
        hi = big / m
        return hi, m, int(math.ceil((n - 1) * h / hi - 1e-9)) + 1

    def time_response(self, kind: str, n: int, h: float, order: int) -> np.ndarray:
        """Step (``kind="step"``) or impulse response at ``k h``, k < n (module docstring)."""
        if not self.is_proper:
            raise ConfigError(f"a time response needs a strictly proper loop gain; got {self}")
        hi, m, ni = self._grid(n, h)
        f = self.forward
        a = _undelayed_response(f, kind, ni, hi, order, exact_start=False)
        a = _shift(a, hi, f.delay)
        y = self._step_loop(a, hi, m, order)
        return _resample(y, hi, n, h)

    def forced(self, u: np.ndarray, h: float, order: int) -> np.ndarray:
        """Response to the sampled input u (step h) from rest."""
        hi, m, ni = self._grid(u.size, h)
        ti = np.arange(ni) * hi
        ui = np.interp(ti, np.arange(u.size) * h, u)
        a = forced_samples(self.forward, ti, ui, order)
        return _resample(self._step_loop(a, hi, m, order), hi, u.size, h)

    def _step_loop(self, a: np.ndarray, hi: float, m: int, order: int) -> np.ndarray:
        q0 = self.sign * (self.forward.undelayed() * self.backward.undelayed())
        q = cq_weights(lambda s, dv: q0.num(s) / dv, a.size, hi, order, denominator=q0.den)
        y = a.copy()
        n = a.size
        if m < 16:
            for i in range(m, n):
                k = i - m + 1
                y[i] += np.dot(q[:k][::-1], y[:k])
            return y
        size = 1 << int(math.ceil(math.log2(2 * n)))
        qf = np.fft.rfft(q, size)
        for start in range(m, n, m):
            hist = np.fft.irfft(qf * np.fft.rfft(y[:start], size), size)
            stop = min(start + m, n)
            y[start:stop] += hist[start - m:stop - m]
        return y


def _resample(y: np.ndarray, hi: float, n: int, h: float) -> np.ndarray:
    if abs(hi - h) <= 1e-12 * h:
        return y[:n]
    return lagrange(y, np.arange(n) * (h / hi))
