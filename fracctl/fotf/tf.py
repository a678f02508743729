"""The FO transfer function ``G(s) = N(s) / D(s) exp(-L s)`` and its algebra.

``N`` and ``D`` are pseudo-polynomials (:class:`FOPolynomial`) with real powers of s; ``L >= 0``
is a time delay. Build it from the Laplace variable :data:`s` as in python-control, e.g.
``G = 1 / (0.8 * s**2.2 + 0.5 * s**0.9 + 1) * exp(-0.1 * s)``; integer-order python-control
systems (continuous, SISO) mix in. Sums and products are formed on numerators and denominators
without cancelling common factors, except a common s^m (m the smallest order present in both),
which is divided out, so that ``s**-0.5`` is ``1/s^0.5`` and the
:meth:`~FOTransferFunction.characteristic_polynomial` of ``G.feedback(H)`` is the loop's
``D_G D_H + N_G N_H`` as the stability test (eqs 32-34) takes it. Delays multiply
(``exp(-a s) exp(-b s) = exp(-(a+b) s)``); a sum of terms with different delays and the feedback
loop of a delayed system are not of this form: :func:`feedback` then returns a
:class:`~fracctl.fotf.loop.FeedbackLoop`. SISO only: a MIMO version would need a matrix of
these (common-denominator or per-entry), matrix feedback ``(I + G H)^-1 G`` and a
determinant-based stability test.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from numbers import Real
from typing import Any

import numpy as np

from .._support.validate import real
from ..errors import ConfigError, DimensionError, OrderError
from ..polynomial import FOPolynomial, as_polynomial
from . import interop as _interop
from .frequency import FrequencyResponse, Margins, NyquistData, margins, omega_grid, to_frd

__all__ = ["FOTransferFunction", "s", "exp", "as_fotf", "feedback", "from_control",
           "default_horizon"]

#: order steps below which two terms give no corner frequency (``_corner_range``)
MIN_CORNER_ORDER_STEP = 0.05
#: the corner frequencies of the default ranges are clipped to this band [rad/s]
CORNER_LIMITS = (1e-8, 1e8)

_ONE = FOPolynomial(((1.0, 0.0),))

#: The class of a closed loop with a delay, :class:`~fracctl.fotf.loop.FeedbackLoop`, registered
#: by :mod:`fracctl.fotf.loop` as it is imported (loop builds on this module, so tf cannot
#: import it; ``fracctl.fotf`` imports both).
_FEEDBACK_LOOP: list[Any] = []


def register_feedback_loop(cls: Any) -> None:
    """Register the delayed closed loop's class (:data:`_FEEDBACK_LOOP`) for :meth:`feedback`."""
    _FEEDBACK_LOOP[:] = [cls]


def _is_control_system(obj: Any) -> bool:
    try:
        import control
    except ImportError:  # pragma: no cover - control is a dependency
        return False
    return isinstance(obj, control.TransferFunction | control.StateSpace)


def from_control(sys: Any) -> FOTransferFunction:
    """Convert a continuous-time SISO ``control.TransferFunction`` or ``StateSpace``.

    A state-space system goes through ``control.ss2tf``; numerator coefficients below 1e-13
    times the largest one are its rounding noise and are set to zero.

    Raises
    ------
    DimensionError
        A MIMO system.
    ConfigError
        A discrete-time system.
    """
    import control

    if not isinstance(sys, control.TransferFunction | control.StateSpace):
        raise ConfigError(
            f"expected a control.TransferFunction or control.StateSpace; got {type(sys).__name__}"
        )
    if sys.ninputs != 1 or sys.noutputs != 1:
        raise DimensionError(
            f"a SISO system is required (1 input, 1 output); got {sys.ninputs} inputs and "
            f"{sys.noutputs} outputs (select a channel, e.g. sys[0, 0])"
        )
    if sys.dt not in (0, None):
        raise ConfigError(f"a continuous-time system is required (dt = 0); got dt = {sys.dt!r}")
    is_ss = isinstance(sys, control.StateSpace)
    tf = control.ss2tf(sys) if is_ss else sys
    num = np.atleast_1d(np.asarray(tf.num_array[0, 0], dtype=float))
    den = np.atleast_1d(np.asarray(tf.den_array[0, 0], dtype=float))
    if is_ss:  # ss2tf leaves rounding noise (~1e-16 relative) where coefficients are zero
        num = np.where(np.abs(num) < 1e-13 * np.abs(num).max(initial=0.0), 0.0, num)
    return FOTransferFunction(_poly_from_coeffs(num), _poly_from_coeffs(den))


def _poly_from_coeffs(c: np.ndarray) -> FOPolynomial:
    deg = c.size - 1
    return FOPolynomial.from_terms((float(v), float(deg - i)) for i, v in enumerate(c) if v != 0)


def as_fotf(obj: Any) -> FOTransferFunction:
    """Return ``obj`` as an :class:`FOTransferFunction`.

    Accepts an FOTransferFunction, a real number, an :class:`FOPolynomial` or its text (a
    transfer function with denominator 1), or a SISO continuous-time python-control system.
    """
    if isinstance(obj, FOTransferFunction):
        return obj
    if _is_control_system(obj):
        return from_control(obj)
    if isinstance(obj, bool) or isinstance(obj, complex):
        raise ConfigError(f"expected a real number or a transfer function; got {obj!r}")
    if isinstance(obj, Real | np.floating | np.integer):
        return FOTransferFunction(as_polynomial(float(obj)), _ONE)
    if isinstance(obj, FOPolynomial | str):
        return FOTransferFunction(as_polynomial(obj), _ONE)
    raise ConfigError(
        "expected a transfer function (FOTransferFunction, control.TransferFunction, "
        f"control.StateSpace), a polynomial or a real number; got {type(obj).__name__}"
    )


def _coerce(obj: Any) -> FOTransferFunction | None:
    if isinstance(obj, FOTransferFunction):
        return obj
    if _is_control_system(obj):
        return from_control(obj)
    if isinstance(obj, Real | np.floating | np.integer) and not isinstance(obj, bool):
        return FOTransferFunction(as_polynomial(float(obj)), _ONE)
    if isinstance(obj, FOPolynomial):
        return FOTransferFunction(obj, _ONE)
    return None


@dataclass(frozen=True)
class FOTransferFunction(_interop.ExactLTI):
    """A SISO fractional-order transfer function N(s)/D(s) (module docstring).

    It is a python-control LTI system (:class:`~fracctl.fotf.interop.ExactLTI`): ``G(s)``
    evaluates it exactly, ``G.frequency_response(omega)`` is python-control's
    ``FrequencyResponseData``, and ``control.bode_plot(G)``, ``control.stability_margins(G)``,
    ``control.feedback(C, G)`` and the like take it.

    Parameters
    ----------
    num, den : FOPolynomial, str or sequence of (coefficient, order)
        Numerator and denominator pseudo-polynomials (anything :func:`as_polynomial` takes).
        A common factor s^m is divided out on construction.
    delay : float, default 0
        Time delay L >= 0 [s] of the factor exp(-L s).

    Raises
    ------
    ConfigError
        A zero denominator, a negative or non-finite delay.
    """

    num: FOPolynomial
    den: FOPolynomial = _ONE
    delay: float = 0.0

    def __post_init__(self) -> None:
        num, den = as_polynomial(self.num), as_polynomial(self.den)
        delay = real("the delay L of exp(-L s)", self.delay)
        if delay < 0:
            raise ConfigError(
                f"the delay L of exp(-L s) must be >= 0 (a negative delay is non-causal); "
                f"got {delay:g}"
            )
        object.__setattr__(self, "delay", float(delay))
        if den.is_zero:
            raise ConfigError(f"the denominator of a transfer function must not be 0; got {den}")
        if num.is_zero:
            num, den = FOPolynomial(()), _ONE
        else:
            m = min(float(num.orders.min()), float(den.orders.min()))
            if m > 0:
                num = FOPolynomial(tuple((c, a - m) for c, a in num.terms))
                den = FOPolynomial(tuple((c, a - m) for c, a in den.terms))
        object.__setattr__(self, "num", num)
        object.__setattr__(self, "den", den)

    # ------------------------------------------------------------------ properties
    @property
    def orders(self) -> np.ndarray:
        """All orders of the numerator and the denominator, sorted, without repeats."""
        return np.unique(np.concatenate([self.num.orders, self.den.orders]))

    @property
    def is_integer_order(self) -> bool:
        """True when every order is an integer (an ordinary rational transfer function)."""
        return bool(np.all(np.abs(self.orders - np.round(self.orders)) < 1e-12))

    @property
    def is_proper(self) -> bool:
        """True when deg N <= deg D (|G| bounded at high frequency): time responses exist."""
        return self.num.is_zero or self.num.degree <= self.den.degree + 1e-12

    @property
    def is_strictly_proper(self) -> bool:
        """True when deg N < deg D (|G(j omega)| -> 0)."""
        return self.num.is_zero or self.num.degree < self.den.degree - 1e-12

    def high_frequency_gain(self) -> float:
        """lim G(s) as s -> inf without the delay: the leading-coefficient ratio or 0."""
        if self.is_strictly_proper:
            return 0.0
        if not self.is_proper:
            return math.inf
        return self.num.terms[0][0] / self.den.terms[0][0]

    def dcgain(self) -> float:
        """The steady-state gain G(0) = lim G(s), s -> 0+ (``inf`` with an integrator, signed).

        After the s^m normalisation one of N, D has a constant term; the gain is the ratio of
        the constant terms, 0 when N has none, +-inf when D has none.
        """
        if self.num.is_zero:
            return 0.0
        cn, an = self.num.terms[-1]
        cd, ad = self.den.terms[-1]
        if an > 0:
            return 0.0
        if ad > 0:
            return math.copysign(math.inf, cn / cd)
        return cn / cd

    def undelayed(self) -> FOTransferFunction:
        """N(s)/D(s) without the delay factor."""
        return FOTransferFunction(self.num, self.den) if self.delay else self

    def with_delay(self, delay: float) -> FOTransferFunction:
        """This transfer function times exp(-delay s) (delays add)."""
        return FOTransferFunction(self.num, self.den, self.delay + real("delay", delay))

    def characteristic_polynomial(self) -> FOPolynomial:
        """The denominator D(s): for ``G.feedback(H)`` the loop's ``D_G D_H + N_G N_H``.

        Hand it to :func:`fracctl.stability.check_stability` (or use :meth:`stability`).
        """
        return self.den

    def stability(self, **options: Any):
        """``check_stability(self.characteristic_polynomial(), **options)``."""
        from ..stability import check_stability

        return check_stability(self.characteristic_polynomial(), **options)

    def poles(self, **options: Any) -> np.ndarray:
        """Zeros of the denominator on the principal sheet, in the s-plane (complex ndarray).

        From :meth:`stability` (``w = s^(1/m)`` roots with ``|arg w| < pi/m`` mapped by
        ``s = w^m``); for eq (55) the pair -1.508 +- 0.068i (docs/paper-notes.md §1).
        """
        return _principal_zeros(self.den, options)

    def zeros(self, **options: Any) -> np.ndarray:
        """Zeros of the numerator on the principal sheet, in the s-plane (complex ndarray).

        Found as :meth:`poles` finds the poles; empty for a constant numerator.
        """
        if self.num.is_zero or self.num.degree == 0:
            return np.zeros(0, dtype=complex)
        return _principal_zeros(self.num, options)

    # ------------------------------------------------------------------ algebra
    def __add__(self, other: Any) -> FOTransferFunction:
        o = _coerce(other)
        if o is None:
            return NotImplemented
        if o.num.is_zero:
            return self
        if self.num.is_zero:
            return o
        if self.delay != o.delay:
            raise ConfigError(
                f"a sum of transfer functions with different delays ({self.delay:g} s and "
                f"{o.delay:g} s) is not N(s)/D(s) exp(-L s); factor the delay out, or close the "
                "loop with fracctl.fotf.feedback"
            )
        if self.den == o.den:
            return FOTransferFunction(self.num + o.num, self.den, self.delay)
        return FOTransferFunction(
            self.num * o.den + o.num * self.den, self.den * o.den, self.delay
        )

    __radd__ = __add__

    def __neg__(self) -> FOTransferFunction:
        return FOTransferFunction(-self.num, self.den, self.delay)

    def __pos__(self) -> FOTransferFunction:
        return self

    def __sub__(self, other: Any) -> FOTransferFunction:
        o = _coerce(other)
        if o is None:
            return NotImplemented
        return self + (-o)

    def __rsub__(self, other: Any) -> FOTransferFunction:
        o = _coerce(other)
        if o is None:
            return NotImplemented
        return o + (-self)

    def __mul__(self, other: Any) -> FOTransferFunction:
        o = _coerce(other)
        if o is None:
            return NotImplemented
        return FOTransferFunction(self.num * o.num, self.den * o.den, self.delay + o.delay)

    __rmul__ = __mul__

    def __truediv__(self, other: Any) -> FOTransferFunction:
        o = _coerce(other)
        if o is None:
            return NotImplemented
        if o.num.is_zero:
            raise ConfigError("cannot divide a transfer function by 0")
        if o.delay > self.delay:
            raise ConfigError(
                f"dividing by a delay exp(-{o.delay:g} s) larger than the numerator's "
                f"({self.delay:g} s) gives a negative delay: the result is non-causal"
            )
        return FOTransferFunction(self.num * o.den, self.den * o.num, self.delay - o.delay)

    def __rtruediv__(self, other: Any) -> FOTransferFunction:
        o = _coerce(other)
        if o is None:
            return NotImplemented
        return o / self

    def __pow__(self, exponent: Any) -> FOTransferFunction:
        if isinstance(exponent, bool) or not isinstance(
            exponent, Real | np.floating | np.integer
        ):
            raise OrderError(f"the exponent of s must be a real number; got {exponent!r}")
        e = real("the exponent of s", exponent, OrderError)
        if self.delay:
            if not float(e).is_integer() or e < 0:
                raise ConfigError(
                    f"a delayed transfer function can only be raised to an integer power >= 0 "
                    f"(else the delay is fractional or negative); got {e:g}"
                )
            base = FOTransferFunction(self.num, self.den) ** e
            return base.with_delay(self.delay * e)
        nt, dt = self.num.terms, self.den.terms
        if len(nt) == 1 and len(dt) == 1:
            (cn, an), (cd, ad) = nt[0], dt[0]
            ratio = cn / cd
            if ratio < 0 and not float(e).is_integer():
                raise OrderError(
                    f"a negative gain {ratio:g} cannot be raised to the non-integer power {e:g} "
                    "(the result would be complex)"
                )
            gain = ratio ** int(e) if float(e).is_integer() else ratio**e
            order = e * (an - ad)
            if order >= 0:
                return FOTransferFunction(FOPolynomial(((gain, order),)), _ONE)
            return FOTransferFunction(FOPolynomial(((gain, 0.0),)), FOPolynomial(((1.0, -order),)))
        if not float(e).is_integer():
            raise OrderError(
                f"only a monomial c*s^a can be raised to a non-integer power; got ({self})**{e:g} "
                "(the result is not a ratio of pseudo-polynomials)"
            )
        k = int(e)
        base = self if k >= 0 else FOTransferFunction(self.den, self.num)
        if base.den.is_zero or (k < 0 and self.num.is_zero):
            raise ConfigError("cannot raise the zero transfer function to a negative power")
        return FOTransferFunction(base.num ** abs(k), base.den ** abs(k))

    def feedback(self, other: Any = 1, sign: int = -1) -> Any:
        """Closed loop ``G / (1 - sign G H)`` (negative feedback by default), like python-control.

        Returns ``N_G D_H / (D_G D_H - sign N_G N_H)``; its
        :meth:`characteristic_polynomial` is the loop's characteristic pseudo-polynomial.
        With a delay in G or H the loop is not of that form: a
        :class:`~fracctl.fotf.loop.FeedbackLoop` is returned.
        """
        h = _coerce(other)
        if h is None and isinstance(other, _interop.ExactLTI):
            return _interop.ExactLTI.feedback(self, other, sign)
        if h is None:
            raise ConfigError(
                f"feedback needs a transfer function or a real number; got {type(other).__name__}"
            )
        if sign not in (1, -1):
            raise ConfigError(f"sign must be -1 (negative feedback) or +1; got {sign!r}")
        if self.delay or h.delay:
            return _FEEDBACK_LOOP[0](self, h, sign)
        return FOTransferFunction(
            self.num * h.den, self.den * h.den - sign * (self.num * h.num)
        )

    # ------------------------------------------------------------------ evaluation
    def default_horizon(self) -> float:
        """Default final time [s] of the time responses (:func:`default_horizon`: until the
        response is within about 1 % of its final value)."""
        return default_horizon(self)

    def _evaluate(self, x: Any) -> complex | np.ndarray:
        """G at the complex point(s) x (principal branch); ``G(x)`` calls it."""
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            g = self.num(x) / self.den(x)
            return g * np.exp(-self.delay * np.asarray(x)) if self.delay else g

    def _default_omega(self) -> np.ndarray:
        return self.default_frequencies()

    def default_frequencies(self, n: int = 1000) -> np.ndarray:
        """A log grid two decades beyond the poles and zeros each side (their moduli, as
        python-control's default range), or beyond the corner frequencies of N and D when
        there are none (an FO system with no pole on the principal sheet)."""
        lo, hi = self._feature_range()
        return np.geomspace(lo / 100.0, hi * 100.0, int(n))

    def _feature_range(self) -> tuple[float, float]:
        from ..errors import FracctlError

        try:
            feats = np.abs(np.concatenate([self.poles(), self.zeros()]))
        except FracctlError:
            feats = np.zeros(0)
        feats = feats[np.isfinite(feats) & (feats > 1e-12 * max(1.0, feats.max(initial=0)))]
        if feats.size == 0:
            return self._corner_range()
        return float(feats.min()), float(feats.max())

    def _corner_range(self) -> tuple[float, float]:
        """Smallest and largest corner frequency |c_j/c_i|^(1/(a_i - a_j)) of two terms of N
        or D, within :data:`CORNER_LIMITS` [rad/s].  Terms whose orders differ by less than
        :data:`MIN_CORNER_ORDER_STEP` are skipped: they hardly change the slope, and their
        corner runs off to 1e-40 rad/s or overflows (orders 0.9 and 0.9012 of a tuned
        FO-PID)."""
        corners = []
        for p in (self.num, self.den):
            for i, (ci, ai) in enumerate(p.terms):
                for cj, aj in p.terms[i + 1 :]:
                    if abs(ai - aj) < MIN_CORNER_ORDER_STEP:
                        continue
                    with np.errstate(all="ignore"):  # 1e308 gains: inf, dropped below
                        corners.append(float(np.exp((np.log(abs(cj)) - np.log(abs(ci)))
                                                    / (ai - aj))))
        lo_lim, hi_lim = CORNER_LIMITS
        corners = [min(max(c, lo_lim), hi_lim) for c in corners if math.isfinite(c) and c > 0]
        if not corners:
            return 0.1, 10.0
        return min(corners), max(corners)

    def bode(self, omega: Any = None) -> FrequencyResponse:
        """Exact Bode data over ``omega`` (default :meth:`default_frequencies`)."""
        w = self.default_frequencies() if omega is None else omega_grid(omega)
        return FrequencyResponse(w, self._jw(w), str(self))

    def nyquist(self, omega: Any = None) -> NyquistData:
        """Exact Nyquist data G(j omega), omega > 0 (the plot mirrors it for omega < 0)."""
        w = self.default_frequencies() if omega is None else omega_grid(omega)
        return NyquistData(w, self._jw(w), str(self))

    def margins(self, omega_range: tuple[float, float] | None = None, n: int = 4000) -> Margins:
        """Gain, phase and stability margins of this loop transfer function L (module docstring).

        Parameters
        ----------
        omega_range : (float, float), optional
            Search band [rad/s]; by default the corner frequencies widened by three decades.
        n : int
            Points of the log grid (crossings closer than the grid spacing can be missed).
        """
        if omega_range is None:
            lo, hi = self._corner_range()
            omega_range = (lo / 1e3, hi * 1e3)
        return margins(self._jw, omega_range, n)

    def to_frd(self, omega: Any = None) -> Any:
        """The exact response as ``control.FrequencyResponseData`` (for python-control's
        ``bode_plot``, ``nyquist_plot``, ``stability_margins``); default
        :meth:`default_frequencies` with 4000 points."""
        w = self.default_frequencies(4000) if omega is None else omega
        return to_frd(self._jw, w, str(self))

    # ------------------------------------------------------------------ to python-control
    def approximate(
        self,
        method: str = "oustaloup",
        band: tuple[float, float] = (1e-3, 1e3),
        order: int = 5,
        *,
        grid: int = 2000,
    ) -> _interop.Approximation:
        """Integer-order approximation and its error report over the band.

        Parameters
        ----------
        method : {"oustaloup", "matsuda"}
        band : (float, float)
            (wb, wh) in rad/s, 0 < wb < wh.
        order : int
            N >= 1 (see :mod:`fracctl.fotf.approximations`).
        grid : int
            Log-grid points for the error report.
        """
        return _interop.approximate(self, method, band, order, grid=grid)

    def to_control(
        self,
        method: str = "oustaloup",
        band: tuple[float, float] = (1e-3, 1e3),
        order: int = 5,
    ) -> Any:
        """An integer-order python-control model of this transfer function.

        A real modal ``control.StateSpace`` (block-diagonal A, well conditioned at any order)
        for an FO transfer function, the exact ``control.TransferFunction`` for an
        integer-order one. It carries the error report as ``sys.approximation``
        (:class:`~fracctl.fotf.approximations.ApproximationReport`: band errors and the step
        error against the exact response, with a warning when that is above 1 %); see
        :meth:`approximate`.
        """
        result = self.approximate(method, band, order)
        result.model.approximation = result.report
        return result.model

    # ------------------------------------------------------------------ text
    def __str__(self) -> str:
        delay = f" exp(-{self.delay:g}s)" if self.delay else ""
        if self.den == _ONE:
            return f"({self.num}){delay}" if delay and len(self.num.terms) > 1 else \
                f"{self.num}{delay}"
        if delay and self.num == _ONE:
            top = delay.strip()
        elif len(self.num.terms) == 1 and (self.num.terms[0][0] > 0 or not delay):
            top = f"{self.num}{delay}"
        else:
            top = f"({self.num}){delay}"
        return f"{top} / ({self.den})"

    def __repr__(self) -> str:
        tail = f", delay={self.delay!r}" if self.delay else ""
        return f"FOTransferFunction({format(self.num, '.6g')!r}, {format(self.den, '.6g')!r}{tail})"

    def _repr_latex_(self) -> str:
        """LaTeX for Jupyter: the fraction, the delay as e^{-Ls}."""
        return f"$$ {self._latex_body()} $$"

    def _latex_body(self) -> str:
        body = (_latex(self.num) if self.den == _ONE else
                rf"\frac{{{_latex(self.num)}}}{{{_latex(self.den)}}}")
        if self.delay:
            body += rf"\, e^{{-{self.delay:.6g}s}}"
        return body

    def to_dict(self) -> dict:
        """JSON-ready dict with the numerator and denominator polynomials and the delay."""
        return {"num": self.num.to_dict(), "den": self.den.to_dict(), "delay": self.delay}


#: The Laplace variable: ``kd * s**1.8 + kp * s + ki`` builds an FOTransferFunction.
s = FOTransferFunction(FOPolynomial(((1.0, 1.0),)), _ONE)


#: The default horizon shows a response until it is within about this fraction of its end.
HORIZON_TOLERANCE = 0.01


def default_horizon(G: Any) -> float:
    """Default final time [s] of ``step_response``/``impulse_response`` of ``G``.

    The time by which the response is within about 1 % (:data:`HORIZON_TOLERANCE`) of its
    final value, from the two slow parts of an FO response: the modes ``r e^(p t)`` of the
    poles p of G on the principal sheet (r = N(p) / (p D'(p)), the residue of G(s)/s, doubled
    for a complex pair; each
    until ``|r| e^(Re p t) = tol |G(0)|``; a growing pole: ``ln(100) / Re p``; one on the
    imaginary axis: ten periods) and the power-law tail of an FO system, ``y(t) - G(0) ~ c
    t^-nu / Gamma(1 - nu)`` with ``G(s) - G(0) ~ c s^nu`` at s -> 0 (non-integer nu), capped
    at 100 / the lowest corner frequency of N and D (a slower tail creeps for ever and would
    hide the transient). Without either, 20 / that corner frequency. A delayed
    :class:`~fracctl.fotf.FeedbackLoop`: that of the loop without its delay plus five round
    trips. Clipped to [1e-3, 1e6] s; plus G's own delay.
    """
    if getattr(G, "is_delayed_loop", False):
        inner = G.forward.undelayed().feedback(G.backward.undelayed(), G.sign)
        return min(default_horizon(inner) + 5.0 * G.loop_delay, 1e6) + G.forward.delay
    G0 = G.undelayed()
    lo, _ = G0._corner_range()
    span = max(_pole_span(G0), min(_tail_span(G0), 100.0 / lo))
    if span == 0.0:
        span = 20.0 / lo
    return float(min(max(span, 1e-3), 1e6)) + G.delay


def _pole_span(G: FOTransferFunction) -> float:
    """When the slowest step-response mode ``r e^(p t)``, r = N(p) / (p D'(p)) (twice that
    for a complex pair), falls to tol |G(0)| (the largest over the poles); a growing pole:
    ln(1/tol) / Re p; a pole on the imaginary axis: ten periods; 0 without poles."""
    from ..errors import FracctlError

    try:
        p = np.asarray(G.poles(), dtype=complex)
    except FracctlError:
        return 0.0
    p = p[np.isfinite(p) & (np.abs(p) > 1e-9 * max(1.0, np.abs(p).max(initial=0)))]
    if p.size == 0:
        return 0.0
    decays = math.log(1.0 / HORIZON_TOLERANCE)
    if np.any(p.real > 1e-12 * np.abs(p)):
        return decays / float(p.real.max())
    if np.any(np.abs(p.real) <= 1e-12 * np.abs(p)):
        return 10 * 2 * math.pi / float(np.abs(p).min())
    g0 = abs(G.dcgain())
    scale = HORIZON_TOLERANCE * (g0 if math.isfinite(g0) and g0 > 0 else 1.0)
    with np.errstate(all="ignore"):
        slope = sum(c * a * p ** (a - 1) for c, a in G.den.terms if a != 0)
        pair = np.where(np.abs(p.imag) > 1e-9 * np.abs(p), 2.0, 1.0)
        r = np.abs(G.num(p) / (p * slope)) * pair
    r = np.where(np.isfinite(r), r, 1.0 / HORIZON_TOLERANCE)  # a double pole: no residue
    return float(np.max(np.log(np.maximum(r / scale, 1.0)) / -p.real))


def _tail_span(G: FOTransferFunction) -> float:
    """When |c| t^-nu / |Gamma(1 - nu)| falls to tol |G(0)| (module docstring); 0 if no tail."""
    g0 = G.dcgain()
    if G.num.is_zero or not math.isfinite(g0) or g0 == 0.0:
        return 0.0

    def low(p: FOPolynomial) -> tuple[float, list]:
        c0 = next((c for c, a in p.terms if a == 0), 0.0)
        return c0, [(c, a) for c, a in p.terms if a > 0]

    n0, n_pos = low(G.num)
    d0, d_pos = low(G.den)
    with np.errstate(all="ignore"):  # gains near 1e308: inf, never an OverflowError
        terms = [(np.float64(c) / d0, a) for c, a in n_pos] + \
            [(-np.float64(n0) * c / d0 / d0, a) for c, a in d_pos]
        if not terms:
            return 0.0
        nu = min(a for _, a in terms)
        c = sum(ci for ci, a in terms if abs(a - nu) < 1e-12)
        if abs(nu - round(nu)) < 1e-9 or c == 0.0 or not np.isfinite(c):
            return 0.0  # an integer power: no power-law tail (the poles decide)
        scale = np.abs(c) / (HORIZON_TOLERANCE * abs(g0) * abs(math.gamma(1.0 - nu)))
        span = float(np.exp(np.log(scale) / nu))
    return span if math.isfinite(span) else 0.0


def feedback(sys1: Any, sys2: Any = 1, sign: int = -1) -> Any:
    """``sys1 / (1 - sign sys1 sys2)`` with either argument fractional or python-control.

    An :class:`FOTransferFunction` without delays, else a
    :class:`~fracctl.fotf.loop.FeedbackLoop`.
    """
    return as_fotf(sys1).feedback(sys2, sign)


def exp(x: Any) -> FOTransferFunction:
    """The delay ``exp(-L s)`` written as ``exp(-L * s)`` with L >= 0 (``exp(0 * s)`` = 1).

    Raises
    ------
    ConfigError
        ``x`` is not ``-L * s`` (a real multiple of s), or L < 0 (non-causal).
    """
    t = _coerce(x)
    if t is not None and t.num.is_zero:
        return FOTransferFunction(_ONE, _ONE)
    ok = (
        t is not None and t.delay == 0 and t.den == _ONE and len(t.num.terms) == 1
        and t.num.terms[0][1] == 1.0
    )
    if t is None or not ok:  # (t is None implies not ok; the test narrows t for mypy)
        raise ConfigError(
            f"exp() takes -L*s, a real multiple of the Laplace variable (a delay L >= 0); "
            f"got {x!r}"
        )
    coef = t.num.terms[0][0]
    if coef > 0:
        raise ConfigError(
            f"exp({coef:g}*s) is a negative delay (a prediction), which is non-causal; "
            "write exp(-L*s) with L >= 0"
        )
    return FOTransferFunction(_ONE, _ONE, -coef)


def _principal_zeros(p: FOPolynomial, options: dict) -> np.ndarray:
    from ..stability import check_stability

    report = check_stability(p, **options)
    poles = getattr(report, "poles", None)
    if poles is not None:
        return np.asarray(poles, dtype=complex)
    w = np.asarray(report.roots, dtype=complex)
    m = report.sheets or 1
    return w[np.abs(np.angle(w)) < math.pi / m] ** m


def _latex(p: FOPolynomial) -> str:
    text = format(p, ".6g")
    return re.sub(r"s\^([0-9.e+-]+)", r"s^{\1}", text)


_interop.register_conversions(as_fotf, _coerce)
