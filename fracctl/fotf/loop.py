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

from .._support.limits import check_response_samples
from ..errors import ConfigError
from ..polynomial import FOPolynomial
from . import tf as _tf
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
        Zeros counted in the open right half-plane (meaningful only when ``resolved``).
    distance : float
        min over omega of |chi(j omega)| / (|A(j omega)| + |B(j omega)|): 0 on the boundary.
    resolved : bool
        False when the count could not be made reliably (a phase that the frequency grid does
        not resolve, a count far from an integer, a loop gain above 1/2 up to 1e12 rad/s):
        the verdict is then "inconclusive", never "stable".
    reason : str
        Why the count is unresolved ("" when resolved).
    """

    unstable_zeros: int
    distance: float
    resolved: bool = True
    reason: str = ""

    @property
    def stable(self) -> bool:
        """True when the count is resolved and no zero lies in the closed right half-plane."""
        return self.resolved and self.unstable_zeros == 0 and self.distance > 1e-9

    @property
    def verdict(self) -> str:
        """"stable", "unstable" or "inconclusive"."""
        if not self.resolved:
            return "inconclusive"
        return "stable" if self.stable else "unstable"

    def to_dict(self) -> dict:
        """JSON-ready dict."""
        return {"unstable_zeros": self.unstable_zeros, "distance": self.distance,
                "stable": self.stable, "resolved": self.resolved, "verdict": self.verdict,
                "reason": self.reason}


#: frequencies of the first log grid of :func:`rhp_zero_count` (refined where a phase jumps)
_BASE_POINTS = 6000
#: most frequencies of the refined grid (beyond: unresolved, "inconclusive")
_MAX_AXIS_POINTS = 400_000
#: most frequencies of the exact evaluation of |chi| for the distance (else its lower bound)
_MAX_DISTANCE_POINTS = 400_000
#: largest turn of arg a or arg b between two frequencies of the grid [rad]
_MAX_TURN = math.pi / 8


def rhp_zero_count(a: FOPolynomial, b: FOPolynomial, delay: float) -> DelayStability:
    """Right-half-plane zeros of ``chi(s) = a(s) + b(s) exp(-delay s)`` (deg b < deg a).

    Z = deg(a)/2 - Delta_{omega: 0 -> inf} arg chi(j omega) / pi, counted exactly in the delay,
    whatever its size: with z = (b/a) exp(-j omega L), where |b/a| < 1 ``chi = a (1 + z)`` and
    arg(1 + z) is a principal value (Re(1 + z) > 0); where |b/a| > 1 ``chi = b exp(-j omega
    L) (1 + 1/z)``, whose phase is arg b - omega L plus a principal value.  So only the
    delay-free phases of a and b are followed, on a log grid from 1e-9 rad/s to 1e8 R (R:
    beyond it |b/a| < 1/2 at every probe up to 1e4 R) refined until no step turns either by
    more than pi/8, and the two kinds of band are joined where |b/a| = 1 (bisection).  The
    count is unresolved (verdict "inconclusive", never "stable") when the grid cannot be
    refined enough, when the count is not within 0.25 of an integer, or when |b/a| >= 1/2
    persists up to 1e12 rad/s.  The distance is :func:`_distance`.
    """
    if not b.is_zero and b.degree >= a.degree:
        raise ConfigError(
            f"the delayed loop is of neutral type (deg {b.degree:g} of the delayed term >= deg "
            f"{a.degree:g}): its stability is not decided here; use a strictly proper loop gain"
        )
    r = _small_gain_start(a, b)
    if r is None:
        return DelayStability(0, 0.0, False, "the loop gain |b/a| of the delayed loop stays "
                              "above 1/2 up to 1e12 rad/s")
    grid = _axis_grid(a, b, np.geomspace(1e-9, r * 1e8, _BASE_POINTS))
    if grid is None:
        return DelayStability(0, 0.0, False, "a phase of the loop turns too fast for "
                              f"{_MAX_AXIS_POINTS} frequencies (a pole or zero on the axis?)")
    w, aw, bw = grid
    rho = np.abs(bw) / np.abs(aw) if not b.is_zero else np.zeros(w.size)
    with np.errstate(all="ignore"):
        rot = np.exp(-1j * w * delay)
        lo = np.angle(aw[1:] / aw[:-1]) + np.diff(np.angle(1 + bw / aw * rot))
        hi = (np.angle(bw[1:] / bw[:-1]) - np.diff(w) * delay
              + np.diff(np.angle(1 + aw / (bw * rot))))
    high = rho[1:] + rho[:-1] > 2  # no band changes inside a step (joined at |b/a| = 1)
    delta = float(np.sum(np.where(high, hi, lo)))
    count = a.degree / 2 - delta / math.pi
    dist = _distance(a, b, w, aw, bw, rho, delay, r)
    z = int(round(count)) if math.isfinite(count) else 0
    if not math.isfinite(count) or abs(count - z) > 0.25:
        return DelayStability(max(z, 0), dist, False,
                              f"the argument principle gave {count:.3g} zeros, not an integer")
    return DelayStability(max(z, 0), dist)


def _small_gain_start(a: FOPolynomial, b: FOPolynomial) -> float | None:
    """R with |b/a| < 1/2 at R, 3R, ..., 1e4 R (None: not below 1e12 rad/s)."""
    r = 1e-2
    probes = np.geomspace(1.0, 1e4, 9)
    while not b.is_zero:
        if r >= 1e12:
            return None
        w = r * probes
        if np.all(np.abs(b(1j * w)) < 0.5 * np.abs(a(1j * w))):
            break
        r *= 2
    return r


def _axis_grid(a: FOPolynomial, b: FOPolynomial, w: np.ndarray):
    """``(w, a(jw), b(jw))`` refined until arg a turns by at most pi/8 per step where
    |b/a| <= 1 and arg b where |b/a| >= 1, with the points |b/a| = 1 inserted (None: more
    than :data:`_MAX_AXIS_POINTS` needed)."""
    for _ in range(40):
        aw, bw = np.asarray(a(1j * w)), np.asarray(b(1j * w))  # complex arrays: w is one
        mag = np.abs(bw) - np.abs(aw)
        with np.errstate(all="ignore"):
            turn_a = np.abs(np.angle(aw[1:] / aw[:-1]))
            turn_b = np.abs(np.angle(bw[1:] / bw[:-1])) if not b.is_zero else 0 * turn_a
        low = (mag[1:] <= 0) | (mag[:-1] <= 0)
        up = (mag[1:] >= 0) | (mag[:-1] >= 0)
        bad = (low & ~(turn_a <= _MAX_TURN)) | (up & ~(turn_b <= _MAX_TURN))
        if not bad.any():
            return _join_bands(a, b, w, aw, bw, mag)
        if w.size + bad.sum() > _MAX_AXIS_POINTS:
            return None
        w = np.sort(np.concatenate([w, np.sqrt(w[:-1][bad] * w[1:][bad])]))
    return None


def _join_bands(a, b, w, aw, bw, mag):
    """Insert the frequencies where |b| = |a| between grid points (60 bisections in log w)."""
    cross = np.flatnonzero(mag[1:] * mag[:-1] < 0)
    if cross.size == 0:
        return w, aw, bw
    lo, hi = np.log(w[cross]), np.log(w[cross + 1])
    sign_lo = np.sign(mag[cross])
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        wm = np.exp(mid)
        m = np.abs(b(1j * wm)) - np.abs(a(1j * wm))
        same = np.sign(m) == sign_lo
        lo, hi = np.where(same, mid, lo), np.where(same, hi, mid)
    wj = np.exp(0.5 * (lo + hi))
    w = np.insert(w, cross + 1, wj)
    return w, a(1j * w), b(1j * w)


def _distance(a, b, w, aw, bw, rho, delay: float, r: float) -> float:
    """min over omega of |chi(j omega)| / (|a| + |b|).

    Exact on the grid ``w`` refined up to R to steps of at most pi / (16 L) while that takes
    at most :data:`_MAX_DISTANCE_POINTS` frequencies; beyond, exact on ``w`` and on a fine grid
    of +-4 pi / L around each point |b| = |a|; elsewhere (and beyond R) the lower bound
    ||a| - |b|| / (|a| + |b|), which the loop comes within pi / L (in omega) of reaching, since
    exp(-j omega L) turns through every phase.
    """
    def exact(x):
        ax, bx = a(1j * x), b(1j * x)
        with np.errstate(all="ignore"):
            return np.abs(ax + bx * np.exp(-1j * x * delay)) / (np.abs(ax) + np.abs(bx))

    with np.errstate(all="ignore"):
        best = float(np.nanmin(np.abs(aw + bw * np.exp(-1j * w * delay))
                               / (np.abs(aw) + np.abs(bw))))
    if delay == 0 or not np.any(rho):
        return best
    bound = np.abs(1 - rho) / (1 + rho)
    # beyond the last |b/a| >= 1/2 (a resonance may lie beyond R) the bound is above 1/3
    r = max(r, float(np.max(w[rho >= 0.5], initial=0.0)))
    step = math.pi / (16 * delay)
    inside = w[1:] <= r
    per = np.where(inside, np.ceil(np.diff(w) / step), 0.0)
    if per.sum() <= _MAX_DISTANCE_POINTS:
        fine = np.flatnonzero(per > 1)
        parts = [np.linspace(w[i], w[i + 1], int(per[i]) + 1)[1:-1] for i in fine]
        far = w > r
    else:
        near = w[np.abs(rho - 1) < 1e-9]
        parts = [x + step * np.arange(-64, 65) for x in near]
        far = np.ones(w.size, bool)
        for x in near:
            far &= np.abs(w - x) > 4 * math.pi / delay
    if far.any():
        best = min(best, float(np.nanmin(bound[far])))
    if parts:
        x = np.concatenate(parts)
        x = x[x > 0]
        for k in range(0, x.size, 100_000):
            best = min(best, float(np.nanmin(exact(x[k:k + 100_000]))))
    return best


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

    def default_horizon(self) -> float:
        """Default final time [s] of the time responses (:func:`fracctl.fotf.tf.default_horizon`:
        that of the loop without its delays plus five round trips)."""
        return _tf.default_horizon(self)

    def __str__(self) -> str:
        fb = "" if self.backward.num == self.backward.den and not self.backward.delay else \
            f", H = {self.backward}"
        return f"feedback(F = {self.forward}{fb}, sign = {self.sign:+d})"

    # ------------------------------------------------------------------ time stepping
    def _grid(self, n: int, h: float) -> tuple[float, int, int]:
        big = self.loop_delay
        m = max(int(math.ceil(big / h - 1e-9)), 1)
        hi = big / m
        ni = (n - 1) * h / hi + 1
        if ni > 2**62:
            check_response_samples(2**62, f"the loop's internal grid (step L = {hi:g} s)")
        ni = int(math.ceil(ni - 1e-9))
        check_response_samples(ni, f"the loop's internal grid of step L/{m} = {hi:g} s")
        return hi, m, ni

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


_tf.register_feedback_loop(FeedbackLoop)
