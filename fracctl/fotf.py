"""Fractional-order SISO transfer functions with python-control interop.

A :class:`FOTransferFunction` is a ratio of two pseudo-polynomials (:class:`FOPolynomial`),
``G(s) = N(s) / D(s)`` with real powers of s. Build it as in python-control, from the Laplace
variable :data:`s`::

    >>> from fracctl.fotf import s
    >>> C = 70 * s**0.8 + 1400 + 2000 / s               # FO-PID^gamma, eq (21)
    >>> loop = (0.5 * C).feedback()                      # q = r theta_d with r = 0.5
    >>> print(loop.characteristic_polynomial())
    35s^1.8 + 701s + 1000

Integer-order :class:`control.TransferFunction` and :class:`control.StateSpace` objects
(continuous time, SISO) mix into the algebra (``C * control.tf([1], [1, 1])``; with python-control
on the left of ``/`` write ``as_fotf(sys) / C``). The result of an operation is always an
``FOTransferFunction``.

Normal form. Sums, products and quotients are formed on numerators and denominators
(``N1/D1 + N2/D2 = (N1 D2 + N2 D1)/(D1 D2)``) without cancelling common factors, with one
exception: a common factor s^m (m = the smallest order present in both numerator and
denominator) is divided out, so that negative powers (``s**-0.5 = 1/s^0.5``) are represented and
``s**1.8 / s`` is ``s^0.8``. Hence :meth:`~FOTransferFunction.characteristic_polynomial` of a
loop built with :meth:`~FOTransferFunction.feedback` is the loop's characteristic
pseudo-polynomial ``D_G D_H + N_G N_H``, as the stability test (eqs 32-34) takes it.

Frequency response. Exact, at s = j omega on the principal branch,
``(j omega)^a = omega^a exp(j a pi/2)``; :meth:`~FOTransferFunction.bode` and
:meth:`~FOTransferFunction.nyquist` return data objects with ``.plot()``;
:meth:`~FOTransferFunction.margins` finds gain, phase and stability margins from the exact
response: crossings are located on a dense log grid and refined with Brent's method (minima of
|1 + L| with a bounded search). The conventions are python-control's ``stability_margins``:
gain margin closest to 1 (0 dB) over the phase crossovers, phase margin of least |PM| over the
gain crossovers, ``PM = mod(arg L, 360 deg) - 180 deg``; ``inf``/``nan`` when there is no crossing.

Integer-order approximations. :meth:`~FOTransferFunction.to_control` replaces every s^alpha
by an Oustaloup or Matsuda approximation over a band (:mod:`fracctl.approx`) and returns a
``control.TransferFunction`` whose attribute ``approximation`` is the
:class:`~fracctl.approx.ApproximationReport` of the whole transfer function against its exact
response over the band; :meth:`~FOTransferFunction.approximate` returns both as an
:class:`Approximation`. An integer-order transfer function converts exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from numbers import Real
from typing import Any

import numpy as np
from scipy.optimize import brentq, minimize_scalar

from . import approx as _approx
from ._validate import real
from .errors import ConfigError, DimensionError, OrderError
from .polynomial import FOPolynomial, as_polynomial

__all__ = [
    "FOTransferFunction",
    "FrequencyResponse",
    "NyquistData",
    "Margins",
    "Approximation",
    "s",
    "as_fotf",
    "feedback",
    "from_control",
]

_ONE = FOPolynomial(((1.0, 0.0),))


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
class FOTransferFunction:
    """A SISO fractional-order transfer function N(s)/D(s) (module docstring).

    Parameters
    ----------
    num, den : FOPolynomial, str or sequence of (coefficient, order)
        Numerator and denominator pseudo-polynomials (anything :func:`as_polynomial` takes).
        A common factor s^m is divided out on construction.

    Raises
    ------
    ConfigError
        A zero denominator.
    """

    num: FOPolynomial
    den: FOPolynomial = _ONE

    def __post_init__(self) -> None:
        num, den = as_polynomial(self.num), as_polynomial(self.den)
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

    def characteristic_polynomial(self) -> FOPolynomial:
        """The denominator D(s): for ``G.feedback(H)`` the loop's ``D_G D_H + N_G N_H``.

        Hand it to :func:`fracctl.stability.check_stability` (or use :meth:`stability`).
        """
        return self.den

    def stability(self, **options: Any):
        """``check_stability(self.characteristic_polynomial(), **options)``."""
        from .stability import check_stability

        return check_stability(self.characteristic_polynomial(), **options)

    def poles(self, **options: Any) -> np.ndarray:
        """Zeros of the denominator on the principal sheet, in the s-plane (complex ndarray).

        From :meth:`stability` (``w = s^(1/m)`` roots with ``|arg w| < pi/m`` mapped by
        ``s = w^m``); for eq (55) the pair -1.508 +- 0.068i (notes section 1).
        """
        report = self.stability(**options)
        poles = getattr(report, "poles", None)
        if poles is not None:
            return np.asarray(poles, dtype=complex)
        w = np.asarray(report.roots, dtype=complex)
        m = report.sheets or 1
        return w[np.abs(np.angle(w)) < math.pi / m] ** m

    # ------------------------------------------------------------------ algebra
    def __add__(self, other: Any) -> FOTransferFunction:
        o = _coerce(other)
        if o is None:
            return NotImplemented
        if self.den == o.den:
            return FOTransferFunction(self.num + o.num, self.den)
        return FOTransferFunction(self.num * o.den + o.num * self.den, self.den * o.den)

    __radd__ = __add__

    def __neg__(self) -> FOTransferFunction:
        return FOTransferFunction(-self.num, self.den)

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
        return FOTransferFunction(self.num * o.num, self.den * o.den)

    __rmul__ = __mul__

    def __truediv__(self, other: Any) -> FOTransferFunction:
        o = _coerce(other)
        if o is None:
            return NotImplemented
        if o.num.is_zero:
            raise ConfigError("cannot divide a transfer function by 0")
        return FOTransferFunction(self.num * o.den, self.den * o.num)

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

    def feedback(self, other: Any = 1, sign: int = -1) -> FOTransferFunction:
        """Closed loop ``G / (1 - sign G H)`` (negative feedback by default), like python-control.

        Returns ``N_G D_H / (D_G D_H - sign N_G N_H)``; its
        :meth:`characteristic_polynomial` is the loop's characteristic pseudo-polynomial.
        """
        h = _coerce(other)
        if h is None:
            raise ConfigError(
                f"feedback needs a transfer function or a real number; got {type(other).__name__}"
            )
        if sign not in (1, -1):
            raise ConfigError(f"sign must be -1 (negative feedback) or +1; got {sign!r}")
        return FOTransferFunction(
            self.num * h.den, self.den * h.den - sign * (self.num * h.num)
        )

    # ------------------------------------------------------------------ evaluation
    def __call__(self, x: Any) -> complex | np.ndarray:
        """Evaluate G at the complex point(s) x (principal branch)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            return self.num(x) / self.den(x)

    def frequency_response(self, omega: Any) -> np.ndarray:
        """Exact G(j omega) for the frequencies omega [rad/s] (complex ndarray)."""
        w = np.asarray(omega, dtype=float)
        return np.asarray(self(1j * w), dtype=complex)

    def default_frequencies(self, n: int = 1000) -> np.ndarray:
        """A log grid covering every corner frequency of N and D by two decades each side."""
        lo, hi = self._corner_range()
        return np.geomspace(lo / 100.0, hi * 100.0, int(n))

    def _corner_range(self) -> tuple[float, float]:
        corners = []
        for p in (self.num, self.den):
            for i, (ci, ai) in enumerate(p.terms):
                for cj, aj in p.terms[i + 1 :]:
                    corners.append((abs(cj) / abs(ci)) ** (1.0 / (ai - aj)))
        corners = [c for c in corners if math.isfinite(c) and c > 0]
        if not corners:
            return 0.1, 10.0
        return min(corners), max(corners)

    def bode(self, omega: Any = None) -> FrequencyResponse:
        """Exact Bode data over ``omega`` (default :meth:`default_frequencies`)."""
        w = self.default_frequencies() if omega is None else _omega(omega)
        return FrequencyResponse(w, self.frequency_response(w), str(self))

    def nyquist(self, omega: Any = None) -> NyquistData:
        """Exact Nyquist data G(j omega), omega > 0 (the plot mirrors it for omega < 0)."""
        w = self.default_frequencies() if omega is None else _omega(omega)
        return NyquistData(w, self.frequency_response(w), str(self))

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
        wb, wh = _approx.validate_band(omega_range)
        return _margins(self.frequency_response, wb, wh, int(n))

    # ------------------------------------------------------------------ to python-control
    def approximate(
        self,
        method: str = "oustaloup",
        band: tuple[float, float] = (1e-3, 1e3),
        order: int = 5,
        *,
        grid: int = 2000,
    ) -> Approximation:
        """Integer-order approximation and its error report over the band.

        Parameters
        ----------
        method : {"oustaloup", "matsuda"}
        band : (float, float)
            (wb, wh) in rad/s, 0 < wb < wh.
        order : int
            N >= 1 (see :mod:`fracctl.approx`).
        grid : int
            Log-grid points for the error report.
        """
        import control

        m = _approx.validate_method(method)
        wb_wh = _approx.validate_band(band)
        n_order = _approx.validate_order(order)
        if self.is_integer_order:
            tf = control.tf(_coeffs(self.num), _coeffs(self.den))
            m = "exact"
        else:
            num, den = _rational(self.num, self.den, wb_wh, n_order, m)
            tf = control.tf(num, den)
        report = _approx.approximation_error(
            self.frequency_response,
            lambda w: np.asarray(tf(1j * np.asarray(w)), dtype=complex),
            wb_wh,
            method=m,
            order=n_order,
            grid=grid,
        )
        return Approximation(tf, report)

    def to_control(
        self,
        method: str = "oustaloup",
        band: tuple[float, float] = (1e-3, 1e3),
        order: int = 5,
    ) -> Any:
        """A ``control.TransferFunction`` approximating this one (exact if integer order).

        The returned object carries the error report as ``tf.approximation``
        (:class:`~fracctl.approx.ApproximationReport`). See :meth:`approximate`.
        """
        result = self.approximate(method, band, order)
        result.tf.approximation = result.report
        return result.tf

    # ------------------------------------------------------------------ text
    def __str__(self) -> str:
        if self.den == _ONE:
            return str(self.num)
        return f"({self.num}) / ({self.den})"

    def __repr__(self) -> str:
        return f"FOTransferFunction({str(self.num)!r}, {str(self.den)!r})"

    def to_dict(self) -> dict:
        """JSON-ready dict with the numerator and denominator polynomials."""
        return {"num": self.num.to_dict(), "den": self.den.to_dict()}


#: The Laplace variable: ``kd * s**1.8 + kp * s + ki`` builds an FOTransferFunction.
s = FOTransferFunction(FOPolynomial(((1.0, 1.0),)), _ONE)


def feedback(sys1: Any, sys2: Any = 1, sign: int = -1) -> FOTransferFunction:
    """``sys1 / (1 - sign sys1 sys2)`` with either argument fractional or python-control."""
    return as_fotf(sys1).feedback(sys2, sign)


def _omega(omega: Any) -> np.ndarray:
    from ._validate import finite_array

    w = np.atleast_1d(finite_array("omega", omega))
    if w.ndim != 1 or w.size == 0 or np.any(w <= 0):
        raise ConfigError("omega must be a non-empty 1-D array of frequencies > 0 rad/s")
    return w


def _coeffs(p: FOPolynomial) -> np.ndarray:
    """Integer-order polynomial as coefficients, highest power first."""
    deg = int(round(p.degree))
    c = np.zeros(deg + 1)
    for coef, a in p.terms:
        c[deg - int(round(a))] += coef
    return c


def _rational(
    num: FOPolynomial, den: FOPolynomial, band: tuple[float, float], order: int, method: str
) -> tuple[np.ndarray, np.ndarray]:
    """Replace s^a in N and D by one shared filter per fractional part; return (num, den).

    N ~= sum_f A_f(s) F_f(s) and D ~= sum_f B_f(s) F_f(s) with F_f = n_f/d_f the filter of s^f
    and A_f, B_f integer-order polynomials; both are multiplied by prod_f d_f, which cancels.
    """
    fracs: dict[float, None] = {}
    for p in (num, den):
        for _, a in p.terms:
            f = round(a - math.floor(a + 1e-12), 12)
            fracs[f if f > 1e-12 else 0.0] = None
    filt = {}
    for f in fracs:
        filt[f] = (
            (np.array([1.0]), np.array([1.0]))
            if f == 0.0
            else _approx.fractional_power(f, band, order, method)
        )

    def build(p: FOPolynomial) -> np.ndarray:
        total = np.zeros(1)
        for f, (nf, _) in filt.items():
            terms = [(c, a) for c, a in p.terms if abs((a - f) - round(a - f)) < 1e-9]
            if not terms:
                continue
            deg = max(int(round(a - f)) for _, a in terms)
            a_f = np.zeros(deg + 1)
            for c, a in terms:
                a_f[deg - int(round(a - f))] += c
            prod = np.polymul(a_f, nf)
            for g, (_, dg) in filt.items():
                if g != f:
                    prod = np.polymul(prod, dg)
            total = np.polyadd(total, prod)
        return np.trim_zeros(total, "f")

    return build(num), build(den)


# =========================================================================== data objects


@dataclass(frozen=True, eq=False)
class FrequencyResponse:
    """Exact frequency response G(j omega) (principal branch).

    Attributes
    ----------
    omega : ndarray
        Frequencies [rad/s].
    response : ndarray of complex
    label : str
    """

    omega: np.ndarray
    response: np.ndarray
    label: str = ""

    @property
    def magnitude(self) -> np.ndarray:
        """|G(j omega)|."""
        return np.abs(self.response)

    @property
    def magnitude_db(self) -> np.ndarray:
        """20 log10 |G(j omega)| [dB]."""
        with np.errstate(divide="ignore"):
            return 20.0 * np.log10(self.magnitude)

    @property
    def phase_deg(self) -> np.ndarray:
        """arg G(j omega) [deg], unwrapped along omega."""
        return np.degrees(np.unwrap(np.angle(self.response)))

    def to_dict(self) -> dict:
        """JSON-ready dict."""
        return {
            "omega_rad_s": self.omega,
            "magnitude_db": self.magnitude_db,
            "phase_deg": self.phase_deg,
        }

    def plot(self, axes: Any = None, **kwargs: Any) -> Any:
        """Bode plot (magnitude dB, phase deg vs omega rad/s); return the two axes."""
        import matplotlib.pyplot as plt

        if axes is None:
            fig, axes = plt.subplots(2, 1, sharex=True, figsize=(6.4, 5.6))
            fig.suptitle(f"Bode diagram{': ' + self.label if self.label else ''}", fontsize=9)
        ax_m, ax_p = axes
        ax_m.semilogx(self.omega, self.magnitude_db, **kwargs)
        ax_p.semilogx(self.omega, self.phase_deg, **kwargs)
        ax_m.set_ylabel("magnitude [dB]")
        ax_p.set_ylabel("phase [deg]")
        ax_p.set_xlabel("frequency omega [rad/s]")
        for ax in axes:
            ax.grid(True, which="both", alpha=0.3)
        return axes


@dataclass(frozen=True, eq=False)
class NyquistData:
    """Exact Nyquist curve G(j omega), omega > 0."""

    omega: np.ndarray
    response: np.ndarray
    label: str = ""

    def to_dict(self) -> dict:
        """JSON-ready dict."""
        return {"omega_rad_s": self.omega, "response": self.response}

    def plot(self, ax: Any = None, **kwargs: Any) -> Any:
        """Nyquist plot (omega > 0 solid, omega < 0 mirrored dashed, -1 marked); return axes."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(5.6, 5.6))
        g = self.response
        (line,) = ax.plot(g.real, g.imag, **kwargs)
        ax.plot(g.real, -g.imag, "--", color=line.get_color())
        ax.plot([-1], [0], "r+", markersize=10)
        ax.set_xlabel("Re G(j omega) [-]")
        ax.set_ylabel("Im G(j omega) [-]")
        ax.set_title(f"Nyquist diagram{': ' + self.label if self.label else ''}", fontsize=9)
        ax.grid(True, alpha=0.3)
        return ax


@dataclass(frozen=True)
class Margins:
    """Stability margins of a loop transfer function from its exact response.

    Attributes
    ----------
    gain_margin : float
        1/|L(j wpc)| at the phase crossover whose margin is closest to 1; ``inf`` if none.
    phase_margin_deg : float
        mod(arg L(j wgc), 360) - 180 at the gain crossover of least |PM|; ``inf`` if none.
    stability_margin : float
        min |1 + L(j w)| over the search band.
    omega_phase_crossover, omega_gain_crossover, omega_stability : float
        The frequencies [rad/s] of the three (``nan`` when there is no crossing).
    phase_crossovers, gain_crossovers : tuple of float
        Every crossing found.
    """

    gain_margin: float
    phase_margin_deg: float
    stability_margin: float
    omega_phase_crossover: float
    omega_gain_crossover: float
    omega_stability: float
    phase_crossovers: tuple[float, ...] = ()
    gain_crossovers: tuple[float, ...] = ()

    @property
    def gain_margin_db(self) -> float:
        """20 log10(gain_margin) [dB]."""
        return 20.0 * math.log10(self.gain_margin) if self.gain_margin > 0 else -math.inf

    def to_dict(self) -> dict:
        """JSON-ready dict."""
        return {
            "gain_margin": self.gain_margin,
            "gain_margin_db": self.gain_margin_db,
            "phase_margin_deg": self.phase_margin_deg,
            "stability_margin": self.stability_margin,
            "omega_phase_crossover_rad_s": self.omega_phase_crossover,
            "omega_gain_crossover_rad_s": self.omega_gain_crossover,
            "omega_stability_rad_s": self.omega_stability,
            "phase_crossovers_rad_s": list(self.phase_crossovers),
            "gain_crossovers_rad_s": list(self.gain_crossovers),
        }


def _margins(resp: Any, wb: float, wh: float, n: int) -> Margins:
    if n < 10:
        raise ConfigError(f"n must be an integer >= 10; got {n}")
    lw = np.linspace(math.log(wb), math.log(wh), n)

    def at(t: float) -> complex:
        return complex(resp(np.array([math.exp(t)]))[0])

    g = resp(np.exp(lw))
    ok = np.isfinite(g) & (g != 0)

    def crossings(f_grid: np.ndarray, f: Any) -> list[float]:
        out = []
        for i in range(n - 1):
            if not (ok[i] and ok[i + 1]):
                continue
            a, b = f_grid[i], f_grid[i + 1]
            if a == 0:
                out.append(lw[i])
            elif a * b < 0:
                out.append(brentq(f, lw[i], lw[i + 1], xtol=1e-14, rtol=1e-14))
        return out

    with np.errstate(all="ignore"):
        logmag = np.log(np.abs(g))
        sin_arg = g.imag / np.abs(g)
    wc = crossings(logmag, lambda t: math.log(abs(at(t))))
    w180 = [t for t in crossings(sin_arg, lambda t: at(t).imag / abs(at(t))) if at(t).real < 0]
    gms = [1.0 / abs(at(t)) for t in w180]
    pms = [(math.degrees(np.angle(at(t))) % 360.0) - 180.0 for t in wc]
    if gms:
        i = int(np.argmin(np.abs(np.log(gms))))
        gm, wpc = gms[i], math.exp(w180[i])
    else:
        gm, wpc = math.inf, math.nan
    if pms:
        j = int(np.argmin(np.abs(pms)))
        pm, wgc = pms[j], math.exp(wc[j])
    else:
        pm, wgc = math.inf, math.nan
    dist = np.where(ok, np.abs(g + 1.0), np.inf)
    k = int(np.argmin(dist))
    lo, hi = lw[max(k - 1, 0)], lw[min(k + 1, n - 1)]
    res = minimize_scalar(lambda t: abs(at(t) + 1.0), bounds=(lo, hi), method="bounded",
                          options={"xatol": 1e-12})
    sm, wms = (float(res.fun), math.exp(res.x)) if res.fun < dist[k] else (float(dist[k]),
                                                                          math.exp(lw[k]))
    return Margins(
        float(gm), float(pm), sm, float(wpc), float(wgc), float(wms),
        tuple(math.exp(t) for t in w180), tuple(math.exp(t) for t in wc),
    )


@dataclass(frozen=True, eq=False)
class Approximation:
    """An integer-order ``control.TransferFunction`` and its :class:`ApproximationReport`."""

    tf: Any
    report: _approx.ApproximationReport

    def to_dict(self) -> dict:
        """JSON-ready dict (the report and the polynomial coefficients)."""
        return {
            "report": self.report.to_dict(),
            "num": np.asarray(self.tf.num_array[0, 0], dtype=float),
            "den": np.asarray(self.tf.den_array[0, 0], dtype=float),
        }
