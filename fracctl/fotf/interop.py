"""python-control interop: the LTI interface of fracctl systems, and integer-order models.

:class:`ExactLTI` is the base of :class:`~fracctl.fotf.FOTransferFunction` and
:class:`~fracctl.fotf.FeedbackLoop`: a ``control.FrequencyResponseData`` whose response is not
data but the exact ``G(j omega)`` at any frequency, so that python-control's own functions take
fracctl systems: ``control.bode_plot``, ``nyquist_plot``, ``frequency_response``,
``stability_margins`` and ``series``/``parallel``/``feedback`` in both argument orders. Its
sample grid :attr:`ExactLTI.omega` (used where python-control wants data: ``bode_plot`` of the
system alone, ``stability_margins``) is the default Bode grid plus the crossover and
stability-margin frequencies found by :meth:`margins`, so that python-control's interpolating
spline passes through the exact response at the crossings and its margins are fracctl's.
python-control 0.10's ``TransferFunction.feedback`` and ``StateSpace.feedback`` convert their
argument to their own class and fail on anything else (``bdalg.feedback`` has a TODO for an
``__rfeedback__``); importing this module wraps those two methods so that an fracctl system as
the feedback path is handed to its :meth:`ExactLTI.__rfeedback__`; every other call goes to
python-control unchanged. Sums, products and loops that are neither an FO transfer function nor
a delayed loop are :class:`FrequencyFunction` objects: exact in frequency, without time
responses.

:func:`approximate` replaces every s^alpha of N(s) and D(s) by one Oustaloup or Matsuda filter
per fractional part (:mod:`fracctl.fotf.approximations`) and returns the rational model with its
:class:`~fracctl.fotf.approximations.ApproximationReport` against the exact frequency response.
The model is returned in zero-pole-gain form and realised as a cascade of first- and
second-order state-space sections (never a companion form of the whole polynomial, whose
step response is destroyed by rounding at orders beyond about 15); the report also carries the
time-domain error of the model's step response against the exact one (:func:`step_response`),
and a ``UserWarning`` is raised when that error exceeds 1 % of the final value.
An integer-order transfer function converts exactly.
"""

from __future__ import annotations

import functools
import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass, replace
from functools import cached_property
from typing import Any

import control
import numpy as np
from control.lti import _process_frequency_response

from ..errors import ConfigError
from ..polynomial import FOPolynomial
from . import approximations as _approx

__all__ = [
    "Approximation", "ExactLTI", "FrequencyFunction", "STEP_ERROR_WARN", "approximate",
    "integer_coefficients", "modal_statespace", "rational_approximation",
]


class ExactLTI(control.FrequencyResponseData):
    """python-control's LTI interface over an exact frequency response (module docstring).

    A subclass provides ``_evaluate(s)`` (the value at complex s, principal branch),
    ``_default_omega()`` (its default Bode grid) and ``margins()``. python-control's
    per-instance attributes are fixed here for a continuous-time SISO system; signal names
    cannot be changed (:meth:`update_names`).
    """

    ninputs = 1
    noutputs = 1
    nstates = None
    input_index = {"u[0]": 0}  # noqa: RUF012 - python-control's layout, never mutated
    output_index = {"y[0]": 0}  # noqa: RUF012
    state_index: dict = {}  # noqa: RUF012
    params: dict = {}  # noqa: RUF012
    dt = 0
    _ifunc = None
    squeeze = None
    return_magphase = False
    _return_singvals = False
    plot_phase = None
    plot_magnitude = None
    title = None
    plot_type = "bode"
    _repr_format = None
    #: Jupyter shows ``_repr_latex_``, not python-control's HTML table of the samples.
    _repr_html_ = None
    _repr_markdown_ = None

    def _evaluate(self, s: Any) -> Any:  # pragma: no cover - every subclass defines it
        raise NotImplementedError

    def _default_omega(self) -> np.ndarray:  # pragma: no cover - every subclass defines it
        raise NotImplementedError

    def default_horizon(self) -> float:  # pragma: no cover - every subclass defines it
        """Default final time [s] of the time responses (:func:`fracctl.fotf.tf.default_horizon`:
        until the response is within about 1 % of its final value)."""
        raise NotImplementedError

    @property
    def name(self) -> str:
        """The system's text (python-control's legends and titles show it)."""
        return str(self)

    @property
    def sysname(self) -> str:
        """Same as :attr:`name`."""
        return str(self)

    @cached_property
    def omega(self) -> np.ndarray:
        """The sample grid [rad/s]: the default Bode grid with the margin frequencies."""
        grid = np.asarray(self._default_omega(), dtype=float)
        m = self.margins()
        marks = np.array([w for w in (*m.phase_crossovers, *m.gain_crossovers, m.omega_stability)
                          if math.isfinite(w) and w > 0])
        if marks.size:  # drop grid points within 1e-6 of a mark (a spline needs distinct nodes)
            near = np.min(np.abs(np.log(grid[:, None] / marks[None, :])), axis=1) < 1e-6
            grid = np.unique(np.concatenate([grid[~near], marks]))
        return grid

    @cached_property
    def frdata(self) -> np.ndarray:
        """The exact response on :attr:`omega`, shape (1, 1, n) as python-control keeps it."""
        return self._jw(self.omega).reshape(1, 1, -1)

    def _jw(self, omega: Any) -> np.ndarray:
        """Exact G(j omega) for real frequencies omega [rad/s] (complex ndarray)."""
        return np.asarray(self._evaluate(1j * np.asarray(omega, dtype=float)), dtype=complex)

    def __call__(self, x: Any, squeeze: bool | None = None, warn_infinite: bool = True) -> Any:
        """Evaluate at the complex point(s) x (principal branch), as python-control's LTI.

        With ``squeeze=None`` the result has the shape of ``x``; ``squeeze=False`` gives
        python-control's (1, 1, ...) layout. ``warn_infinite`` is accepted and unused: a pole
        evaluates to inf or nan silently.
        """
        out = self._evaluate(x)
        if squeeze is None:
            return out
        data = np.asarray(out, dtype=complex).reshape(1, 1, -1)
        return _process_frequency_response(self, x, data, squeeze=squeeze)

    def eval(self, omega: Any, squeeze: bool | None = None) -> Any:
        """G(j omega) at real frequencies, exact (python-control's ``FRD.eval``)."""
        return self(1j * np.asarray(omega, dtype=float), squeeze=squeeze)

    def frequency_response(self, omega: Any = None, squeeze: bool | None = None) -> Any:
        """python-control's frequency response: ``control.FrequencyResponseData`` of the exact
        G(j omega) at ``omega`` [rad/s] (default :attr:`omega`); ``mag, phase, omega = ...``
        unpacks it. For the complex values themselves call ``G(1j * omega)``."""
        from .frequency import omega_grid

        w = self.omega if omega is None else np.sort(omega_grid(omega))
        return control.FrequencyResponseData(
            self._jw(w), w, return_magphase=True, squeeze=squeeze, sysname=self.name,
            plot_type="bode")

    def update_names(self, *, name: Any = None, inputs: Any = None, outputs: Any = None,
                     states: Any = None, input_prefix: Any = None, output_prefix: Any = None,
                     state_prefix: Any = None) -> None:
        """Signal and system names are fixed: only an empty call (python-control's own
        ``series``/``parallel``/``feedback`` make one) passes.

        Raises
        ------
        ConfigError
            Any name given.
        """
        given = {k: v for k, v in {"name": name, "inputs": inputs, "outputs": outputs,
                                   "states": states, "input_prefix": input_prefix,
                                   "output_prefix": output_prefix,
                                   "state_prefix": state_prefix}.items() if v is not None}
        if given:
            raise ConfigError(
                f"fracctl systems carry no signal names; got {sorted(given)} (name the "
                "python-control system instead)"
            )

    def _isstatic(self) -> bool:
        return False

    def __rfeedback__(self, first: Any, sign: int = -1) -> Any:
        """``first / (1 - sign first self)``: python-control's ``feedback(first, self)``."""
        return _CONVERSIONS["as_fotf"](first).feedback(self, sign)

    # ---------------------------------------------------------- algebra in frequency only
    def __mul__(self, other: Any) -> Any:
        return _compose(self, other, "*", lambda a, b: a * b)

    def __rmul__(self, other: Any) -> Any:
        return _compose(other, self, "*", lambda a, b: a * b)

    def __add__(self, other: Any) -> Any:
        return _compose(self, other, "+", lambda a, b: a + b)

    def __radd__(self, other: Any) -> Any:
        return _compose(other, self, "+", lambda a, b: a + b)

    def __sub__(self, other: Any) -> Any:
        return _compose(self, other, "-", lambda a, b: a - b)

    def __rsub__(self, other: Any) -> Any:
        return _compose(other, self, "-", lambda a, b: a - b)

    def __truediv__(self, other: Any) -> Any:
        return _compose(self, other, "/", lambda a, b: a / b)

    def __rtruediv__(self, other: Any) -> Any:
        return _compose(other, self, "/", lambda a, b: a / b)

    def __neg__(self) -> Any:
        return _compose(-1.0, self, "*", lambda a, b: a * b)

    def feedback(self, other: Any = 1, sign: int = -1) -> Any:
        """Closed loop ``self / (1 - sign self other)``, exact in frequency."""
        if sign not in (1, -1):
            raise ConfigError(f"sign must be -1 (negative feedback) or +1; got {sign!r}")
        h = _as_evaluable(other)
        if h is None:
            raise ConfigError(
                f"feedback needs a transfer function or a real number; got {type(other).__name__}"
            )
        f = self._evaluate

        def closed(s: Any) -> Any:
            with np.errstate(all="ignore"):
                fs = f(s)
                return fs / (1 - sign * fs * h(s))

        return FrequencyFunction(closed, f"feedback({self}, {other}, sign = {sign:+d})",
                                 self._default_omega())


#: FOTransferFunction's conversions ``as_fotf`` (raising) and ``coerce`` (None when ``obj`` is
#: no system), registered by :mod:`fracctl.fotf.tf` as it is imported: tf subclasses ExactLTI,
#: so this module cannot import tf.
_CONVERSIONS: dict[str, Callable[[Any], Any]] = {}


def register_conversions(as_fotf: Callable[[Any], Any], coerce: Callable[[Any], Any]) -> None:
    """Register :mod:`fracctl.fotf.tf`'s ``as_fotf`` and ``_coerce`` (module docstring)."""
    _CONVERSIONS.update(as_fotf=as_fotf, coerce=coerce)


def loop_latex(forward: Any, backward: Any, sign: int) -> str:
    """LaTeX of the closed loop ``F / (1 - sign F H)`` (Jupyter's view of a FeedbackLoop)."""
    f = forward._latex_body()
    unity = backward.num == backward.den and not backward.delay
    fh = rf"\left({f}\right)" + ("" if unity else rf"\left({backward._latex_body()}\right)")
    op = "+" if sign < 0 else "-"
    return rf"$$ T(s) = \frac{{{f}}}{{1 {op} {fh}}} $$"


def _as_evaluable(obj: Any) -> Any:
    """A callable s -> value for an fracctl system, a python-control system or a number."""
    if isinstance(obj, ExactLTI):
        return obj._evaluate
    g = _CONVERSIONS["coerce"](obj)
    return None if g is None else g._evaluate


def _compose(a: Any, b: Any, op: str, fn: Any) -> Any:
    fa, fb = _as_evaluable(a), _as_evaluable(b)
    if fa is None or fb is None:
        return NotImplemented
    grid = next(x._default_omega() for x in (a, b) if isinstance(x, ExactLTI))

    def value(s: Any) -> Any:
        with np.errstate(all="ignore"):
            return fn(fa(s), fb(s))

    return FrequencyFunction(value, f"({a}) {op} ({b})", grid)


@dataclass(frozen=True, eq=False)
class FrequencyFunction(ExactLTI):
    """An exact frequency response that is neither an FO transfer function nor a delayed loop.

    What sums and products with a :class:`~fracctl.fotf.FeedbackLoop` give: python-control's
    plots, frequency responses and margins work on it; time responses need a transfer function
    or a loop (build it with :func:`fracctl.fotf.feedback`).
    """

    function: Any
    label: str
    grid: Any

    def _evaluate(self, s: Any) -> Any:
        return self.function(s)

    def _default_omega(self) -> np.ndarray:
        return np.asarray(self.grid, dtype=float)

    @property
    def is_proper(self) -> bool:
        """Unknown in general: time responses are refused."""
        return False

    def default_horizon(self) -> float:
        """No time responses here (ConfigError)."""
        raise ConfigError(f"{self} has no time response here; build the loop with "
                          "fracctl.fotf.feedback")

    def margins(self, omega_range: tuple[float, float] | None = None, n: int = 4000) -> Any:
        """Margins of this response as a loop transfer function (default: its grid's band)."""
        from .frequency import margins

        w = self._default_omega()
        return margins(self._jw, omega_range or (float(w[0]), float(w[-1])), n)

    def __str__(self) -> str:
        return self.label


def _fracctl_feedback(original: Any) -> Any:
    """python-control's ``feedback`` method, handing an fracctl feedback path to it."""
    if getattr(original, "_fracctl_hook", False):
        return original

    @functools.wraps(original)
    def feedback(self: Any, other: Any = 1, sign: int = -1, *args: Any, **kwargs: Any) -> Any:
        if isinstance(other, ExactLTI) and not args and not kwargs:
            return other.__rfeedback__(self, sign)
        return original(self, other, sign, *args, **kwargs)

    feedback._fracctl_hook = True  # type: ignore[attr-defined]
    return feedback


for _cls in (control.TransferFunction, control.StateSpace):
    _cls.feedback = _fracctl_feedback(_cls.feedback)


def integer_coefficients(p: FOPolynomial) -> np.ndarray:
    """Integer-order polynomial as coefficients, highest power first."""
    deg = int(round(p.degree))
    c = np.zeros(deg + 1)
    for coef, a in p.terms:
        c[deg - int(round(a))] += coef
    return c


def rational_approximation(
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
        total: np.ndarray = np.zeros(1)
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




@dataclass(frozen=True, eq=False)
class Approximation:
    """An integer-order model, its rational form and its :class:`ApproximationReport`.

    Attributes
    ----------
    tf : control.TransferFunction
        The rational function as polynomial coefficients (for inspection; do not simulate a
        high-order one: its companion realisation is ill-conditioned).
    report : ApproximationReport
        Frequency-domain errors over the band and the step-response error of ``model``.
    model : control.StateSpace or control.TransferFunction
        What :meth:`~fracctl.fotf.FOTransferFunction.to_control` returns: a real modal
        (block-diagonal) state space for an FO transfer function, the exact transfer function
        for an integer-order one.
    """

    tf: Any
    report: _approx.ApproximationReport
    model: Any = None

    def to_dict(self) -> dict:
        """JSON-ready dict (the report and the polynomial coefficients)."""
        return {
            "report": self.report.to_dict(),
            "num": np.asarray(self.tf.num_array[0, 0], dtype=float),
            "den": np.asarray(self.tf.den_array[0, 0], dtype=float),
        }


#: Relative step-response error of a model above which :func:`approximate` warns.
STEP_ERROR_WARN = 1e-2


def approximate(
    G: Any, method: str = "oustaloup", band: tuple[float, float] = (1e-3, 1e3),
    order: int = 5, *, grid: int = 2000,
) -> Approximation:
    """Integer-order approximation of the FO transfer function ``G`` and its error report.

    See :meth:`fracctl.fotf.FOTransferFunction.approximate`. A delay has no rational form here:
    approximate ``G`` without it (``FOTransferFunction(G.num, G.den)``) and add a Pade factor.
    The report's ``step_error`` is max |y_model - y_exact| / max |y_exact| of python-control's
    step response of ``model`` against :func:`~fracctl.fotf.step_response` on the default
    horizon; above :data:`STEP_ERROR_WARN` a ``UserWarning`` says so.
    """
    if getattr(G, "delay", 0.0):
        raise ConfigError(
            f"a delayed transfer function (L = {G.delay:g} s) has no rational approximation "
            "here; approximate it without the delay and add control.pade(L, n)"
        )
    m = _approx.validate_method(method)
    wb_wh = _approx.validate_band(band)
    n_order = _approx.validate_order(order)
    if G.is_integer_order:
        tf = control.tf(integer_coefficients(G.num), integer_coefficients(G.den))
        model, m = tf, "exact"
        evaluate = _tf_response(tf)
    else:
        num, den = rational_approximation(G.num, G.den, wb_wh, n_order, m)
        tf = control.tf(num, den)
        zeros, poles, gain = np.roots(num), np.roots(den), num[0] / den[0]
        model = modal_statespace(zeros, poles, gain)
        evaluate = _zpk_response(zeros, poles, gain)
    report = _approx.approximation_error(
        G._jw,
        evaluate,
        wb_wh,
        method=m,
        order=n_order,
        grid=grid,
    )
    horizon, err = _step_error(G, model)
    report = replace(report, step_error=err, step_horizon=horizon)
    if err > STEP_ERROR_WARN:
        warnings.warn(
            f"the integer-order model's step response is off by {100 * err:.3g} % of the exact "
            f"one over [0, {horizon:g}] s ({report}); widen the band or raise the order, or "
            "use fracctl.fotf.step_response", UserWarning, stacklevel=3,
        )
    return Approximation(tf, report, model)


def _tf_response(tf: Any) -> Any:
    return lambda w: np.asarray(tf(1j * np.asarray(w)), dtype=complex)


def _zpk_response(zeros: np.ndarray, poles: np.ndarray, gain: float) -> Any:
    """The model's frequency response in zero-pole-gain form (equal to the modal realisation
    to rounding, and fast to evaluate at single points)."""

    def response(w: Any) -> np.ndarray:
        jw = 1j * np.atleast_1d(np.asarray(w, dtype=float))[:, None]
        return gain * np.prod(jw - zeros, axis=1) / np.prod(jw - poles, axis=1)

    return response


def _step_error(G: Any, model: Any) -> tuple[float, float]:
    import control

    from .cq import DEFAULT_ORDER, response_samples

    if not G.is_proper:
        return math.nan, math.nan
    fine = np.linspace(0.0, G.default_horizon(), 20_001)  # fine enough that the exact one is exact
    exact = response_samples(G, "step", fine, DEFAULT_ORDER)[::10]
    t = fine[::10]  # python-control's step is exact at any spacing (zero-order hold)
    with np.errstate(all="ignore"):
        y = np.squeeze(np.asarray(control.step_response(model, t).outputs))
    scale = float(np.max(np.abs(exact)))
    if not np.all(np.isfinite(y)) or scale == 0:
        return float(t[-1]), math.inf
    return float(t[-1]), float(np.max(np.abs(y - exact)) / scale)


def modal_statespace(zeros: np.ndarray, poles: np.ndarray, gain: float) -> Any:
    """Real modal (block-diagonal) ``control.StateSpace`` of ``gain prod(s - z) / prod(s - p)``.

    G = d + sum_i r_i / (s - p_i) with the residues r_i; a real pole is a 1x1 block, a complex
    pair [[a, b], [-b, a]] with input [0, 1] and output [-2 Im r, 2 Re r]. Distinct poles only
    (the Oustaloup and Matsuda filters' are); repeated poles fall back to python-control's
    realisation of the polynomial form.
    """
    import control

    p, z = np.asarray(poles, complex), np.asarray(zeros, complex)
    n = p.size
    gaps = np.abs(p[:, None] - p[None, :])
    np.fill_diagonal(gaps, np.inf)
    if n and np.min(gaps / np.maximum(np.abs(p)[:, None], 1e-300)) < 1e-8:
        return control.ss(control.zpk(z, p, gain))
    res = np.array([gain * np.prod(pi - z) / np.prod(pi - np.delete(p, i)) for i, pi in
                    enumerate(p)])
    a_m, b_m, c_m = np.zeros((n, n)), np.zeros((n, 1)), np.zeros((1, n))
    used, j = np.zeros(n, bool), 0
    for idx in np.argsort(np.abs(p)):
        if used[idx]:
            continue
        pi, ri = p[idx], res[idx]
        used[idx] = True
        if abs(pi.imag) <= 1e-9 * max(1.0, abs(pi)):
            a_m[j, j], b_m[j, 0], c_m[0, j] = pi.real, 1.0, ri.real
            j += 1
            continue
        mate = int(np.argmin(np.where(used, np.inf, np.abs(p - pi.conjugate()))))
        used[mate] = True
        r = ri if pi.imag > 0 else ri.conjugate()
        a, b = pi.real, abs(pi.imag)
        a_m[j : j + 2, j : j + 2] = [[a, b], [-b, a]]
        b_m[j + 1, 0] = 1.0
        c_m[0, j : j + 2] = [-2 * r.imag, 2 * r.real]
        j += 2
    d = gain if z.size == n else 0.0
    return control.ss(a_m, b_m, c_m, [[d]])
