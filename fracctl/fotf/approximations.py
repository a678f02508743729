"""Integer-order approximations of the fractional operator s^alpha, and their error reports.

Two methods, each returning a polynomial pair ``(num, den)`` (coefficients, highest power
first, as :class:`control.TransferFunction` takes them) of a rational function that matches
s^alpha over a frequency band ``(wb, wh)`` [rad/s]: Oustaloup's recursive filter
(:func:`oustaloup`) and Matsuda and Fujii's continued-fraction interpolation
(:func:`matsuda`). The integer part of alpha is exact: s^alpha = s^floor(alpha) * s^f.

Every approximation comes with an :class:`ApproximationReport`: the largest magnitude error
(dB) and phase error (degrees) against the exact principal-branch response (j omega)^alpha
over the band, measured on a dense log grid (``grid`` points, default 2000) whose largest local
maxima are refined by a bounded scalar search, so that the figure bounds the error at any
frequency of the band up to the search tolerance.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from numbers import Integral, Real

import numpy as np
from scipy.optimize import minimize_scalar

from .._support.validate import positive, real
from ..errors import ConfigError, OrderError

__all__ = [
    "METHODS",
    "ApproximationReport",
    "validate_band",
    "validate_order",
    "validate_method",
    "oustaloup",
    "matsuda",
    "fractional_power",
    "approximation_error",
]

#: Approximation methods for s^alpha accepted by :func:`fractional_power`.
METHODS: tuple[str, ...] = ("oustaloup", "matsuda")


@dataclass(frozen=True)
class ApproximationReport:
    """How well an integer-order approximation follows an exact fractional response.

    Attributes
    ----------
    method : str
        ``"oustaloup"``, ``"matsuda"`` or ``"exact"`` (integer orders only).
    band : tuple of float
        (wb, wh) in rad/s.
    order : int
        The order N handed to the method.
    max_magnitude_error_db : float
        max over the band of |20 log10 |G_approx(jw) / G_exact(jw)||, dB.
    max_phase_error_deg : float
        max over the band of |arg(G_approx(jw) / G_exact(jw))|, degrees.
    omega_magnitude : float
        Frequency (rad/s) of the largest magnitude error.
    omega_phase : float
        Frequency (rad/s) of the largest phase error.
    grid : int
        Number of log-spaced frequencies of the dense grid before refinement.
    step_error : float
        max |y_model - y_exact| / max |y_exact| of the model's simulated step response
        against the exact one over [0, step_horizon] (``nan`` when not measured).
    step_horizon : float
        The horizon of that comparison [s].
    """

    method: str
    band: tuple[float, float]
    order: int
    max_magnitude_error_db: float
    max_phase_error_deg: float
    omega_magnitude: float
    omega_phase: float
    grid: int
    step_error: float = math.nan
    step_horizon: float = math.nan

    def to_dict(self) -> dict:
        """Return a JSON-ready dict."""
        return {
            "method": self.method,
            "band": list(self.band),
            "order": self.order,
            "max_magnitude_error_db": self.max_magnitude_error_db,
            "max_phase_error_deg": self.max_phase_error_deg,
            "omega_magnitude": self.omega_magnitude,
            "omega_phase": self.omega_phase,
            "grid": self.grid,
            "step_error": self.step_error,
            "step_horizon_s": self.step_horizon,
        }

    def __str__(self) -> str:
        wb, wh = self.band
        return (
            f"{self.method} (N = {self.order}) over [{wb:g}, {wh:g}] rad/s: "
            f"max |magnitude error| {self.max_magnitude_error_db:.3g} dB "
            f"(at {self.omega_magnitude:.4g} rad/s), "
            f"max |phase error| {self.max_phase_error_deg:.3g} deg "
            f"(at {self.omega_phase:.4g} rad/s)"
            + (f", step error {100 * self.step_error:.3g} % over [0, {self.step_horizon:g}] s"
               if math.isfinite(self.step_horizon) else "")
        )


# --------------------------------------------------------------------------- validation


def validate_band(band: object) -> tuple[float, float]:
    """Return ``band`` as ``(wb, wh)`` with 0 < wb < wh, or raise ConfigError naming it."""
    try:
        # any object may come in: a non-iterable one raises TypeError, reported below
        items: tuple[object, ...] = tuple(band)  # type: ignore[arg-type]
    except TypeError:
        raise ConfigError(
            f"band must be a pair (wb, wh) of frequencies in rad/s; got {band!r}"
        ) from None
    if len(items) != 2:
        raise ConfigError(
            f"band must be a pair (wb, wh) of frequencies in rad/s; got {len(items)} values"
        )
    wb = positive("band lower limit wb", items[0])
    wh = positive("band upper limit wh", items[1])
    if not wb < wh:
        raise ConfigError(f"band must have wb < wh; got wb = {wb:g}, wh = {wh:g}")
    return wb, wh


def validate_order(order: object) -> int:
    """Return ``order`` as an int >= 1, or raise ConfigError naming it."""
    if isinstance(order, bool) or not isinstance(order, Integral):
        if isinstance(order, Real) and float(order).is_integer():
            order = int(math.trunc(order))  # int() of a Real: numbers.Real has __trunc__
        else:
            raise ConfigError(f"approximation order must be an integer >= 1; got {order!r}")
    if int(order) < 1:
        raise ConfigError(f"approximation order must be an integer >= 1; got {order}")
    if int(order) > 30:
        raise ConfigError(
            f"approximation order must be <= 30 (higher orders are numerically meaningless "
            f"in polynomial form); got {order}"
        )
    return int(order)


def validate_method(method: object) -> str:
    """Return ``method`` lower-cased if it is one of :data:`METHODS`, else raise ConfigError."""
    if not isinstance(method, str) or method.lower() not in METHODS:
        raise ConfigError(f"method must be one of {', '.join(METHODS)}; got {method!r}")
    return method.lower()


def _split_order(alpha: object) -> tuple[int, float]:
    a = real("fractional order alpha", alpha, OrderError)
    n = math.floor(a)
    f = a - n
    if abs(f) < 1e-12 or abs(f - 1.0) < 1e-12:
        return int(round(a)), 0.0
    return int(n), float(f)


# --------------------------------------------------------------------------- the filters


def _checked(alpha: object, band: object, order: object) -> tuple[float, float, int, int, float]:
    """The checked band ``(wb, wh)``, order N, and alpha's integer and fractional parts."""
    wb, wh = validate_band(band)
    n_order = validate_order(order)
    n_int, f = _split_order(alpha)
    return wb, wh, n_order, n_int, f


def oustaloup(alpha: float, band: tuple[float, float], order: int) -> tuple[np.ndarray, np.ndarray]:
    """Oustaloup's filter for s^alpha; returns ``(num, den)``.

    A. Oustaloup et al., IEEE TCAS-I 47(1), 2000, in the form of D. Xue's FOTF toolbox::

        s^f ~= wh^f * prod_{k=-N}^{N} (s + z_k) / (s + p_k),
        z_k = wb * (wh/wb)^((k + N + 1/2 - f/2) / (2N + 1)),
        p_k = wb * (wh/wb)^((k + N + 1/2 + f/2) / (2N + 1)),

    for the fractional part 0 < f < 1 of alpha: ``order=N`` gives 2N + 1 pole-zero pairs,
    placed symmetrically in log-frequency about the band centre wc = sqrt(wb*wh), where the
    magnitude is exact: |G(j wc)| = wc^f.

    Parameters
    ----------
    alpha : float
        Any real order; its integer part is exact, its fractional part is approximated.
    band : (float, float)
        (wb, wh), 0 < wb < wh, rad/s.
    order : int
        N >= 1: 2N + 1 pole-zero pairs.
    """
    wb, wh, n_order, n_int, f = _checked(alpha, band, order)
    if f == 0.0:
        return _integer_power(n_int)
    k = np.arange(-n_order, n_order + 1)
    mu = wh / wb
    zeros = wb * mu ** ((k + n_order + 0.5 - f / 2) / (2 * n_order + 1))
    poles = wb * mu ** ((k + n_order + 0.5 + f / 2) / (2 * n_order + 1))
    num = wh**f * np.poly(-zeros)
    den = np.poly(-poles)
    return _times_integer_power(num, den, n_int)


def matsuda(alpha: float, band: tuple[float, float], order: int) -> tuple[np.ndarray, np.ndarray]:
    """Matsuda's continued-fraction interpolation of s^alpha; returns ``(num, den)``.

    The method of K. Matsuda and H. Fujii, "H-infinity optimized wave-absorbing control:
    analytical and experimental results", J. Guidance, Control, and Dynamics 16(6),
    1146-1153, 1993: the function x^f is interpolated at 2N + 1 log-spaced real points of the
    band by Thiele's continued fraction (inverse differences), which is then read as a
    rational function of s. ``order=N`` gives N poles and N zeros; for the same number of
    poles it is markedly more accurate than Oustaloup's filter inside the band (see the error
    reports).

    Parameters
    ----------
    alpha : float
        Any real order; its integer part is exact, its fractional part is approximated.
    band : (float, float)
        (wb, wh), 0 < wb < wh, rad/s.
    order : int
        N >= 1: 2N + 1 interpolation points, N poles and N zeros.
    """
    wb, wh, n_order, n_int, f = _checked(alpha, band, order)
    if f == 0.0:
        return _integer_power(n_int)
    wc = math.sqrt(wb * wh)
    # Interpolate x^f, x = s / wc, at log-spaced points of the normalised band (well scaled).
    x = np.geomspace(wb / wc, wh / wc, 2 * n_order + 1)
    phi = x**f
    a = np.empty_like(x)
    for i in range(x.size):  # Thiele's inverse differences
        a[i] = phi[i]
        phi[i + 1 :] = (x[i + 1 :] - x[i]) / (phi[i + 1 :] - a[i])
    # R(x) = a0 + (x - x0) / (a1 + (x - x1) / (... + (x - x_{M-2}) / a_{M-1}))
    p = np.array([a[-1]])
    q = np.array([1.0])
    for i in range(x.size - 2, -1, -1):
        p, q = np.polyadd(a[i] * p, np.polymul([1.0, -x[i]], q)), p
    # back to s: a polynomial c(x) = sum c_j x^j becomes sum c_j wc^-j s^j
    num = wc**f * _rescale(p, wc)
    den = _rescale(q, wc)
    lead = den[0]
    return _times_integer_power(num / lead, den / lead, n_int)


def fractional_power(
    alpha: float, band: tuple[float, float], order: int, method: str = "oustaloup"
) -> tuple[np.ndarray, np.ndarray]:
    """Return ``(num, den)`` approximating s^alpha by ``method`` (one of :data:`METHODS`)."""
    m = validate_method(method)
    return (oustaloup if m == "oustaloup" else matsuda)(alpha, band, order)


def _rescale(c: np.ndarray, wc: float) -> np.ndarray:
    deg = c.size - 1
    return c * wc ** (-np.arange(deg, -1, -1, dtype=float))


def _integer_power(n: int) -> tuple[np.ndarray, np.ndarray]:
    return _times_integer_power(np.array([1.0]), np.array([1.0]), n)


def _times_integer_power(num: np.ndarray, den: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    if n > 0:
        num = np.concatenate([num, np.zeros(n)])
    elif n < 0:
        den = np.concatenate([den, np.zeros(-n)])
    return np.asarray(num, dtype=float), np.asarray(den, dtype=float)


# --------------------------------------------------------------------------- errors


def approximation_error(
    exact: Callable[[np.ndarray], np.ndarray],
    approx: Callable[[np.ndarray], np.ndarray],
    band: tuple[float, float],
    *,
    method: str,
    order: int,
    grid: int = 2000,
) -> ApproximationReport:
    """Measure the magnitude (dB) and phase (deg) error of ``approx`` against ``exact``.

    Parameters
    ----------
    exact, approx : callable
        Map an array of frequencies omega (rad/s) to the complex responses at s = j omega.
    band : (float, float)
        (wb, wh) in rad/s.
    method, order : str, int
        Recorded in the report.
    grid : int
        Number of log-spaced frequencies; the 16 largest local maxima found on the grid are
        refined by a bounded search between their neighbours.

    Returns
    -------
    ApproximationReport
    """
    wb, wh = validate_band(band)
    if isinstance(grid, bool) or not isinstance(grid, Integral) or grid < 10:
        raise ConfigError(f"grid must be an integer >= 10; got {grid!r}")
    lw = np.linspace(math.log(wb), math.log(wh), int(grid))

    def ratio(logw: np.ndarray) -> np.ndarray:
        w = np.exp(np.atleast_1d(logw))
        with np.errstate(all="ignore"):
            return np.asarray(approx(w), dtype=complex) / np.asarray(exact(w), dtype=complex)

    def mag_err(logw):
        return np.abs(20.0 * np.log10(np.abs(ratio(logw))))

    def phase_err(logw):
        return np.abs(np.degrees(np.angle(ratio(logw))))

    out = []
    for err in (mag_err, phase_err):
        values = err(lw)
        if not np.all(np.isfinite(values)):
            bad = int(np.argmax(~np.isfinite(values)))
            return ApproximationReport(
                method, (wb, wh), int(order), math.inf, math.inf,
                float(np.exp(lw[bad])), float(np.exp(lw[bad])), int(grid),
            )
        best_v, best_lw = float(values.max()), float(lw[int(values.argmax())])
        # refine every local maximum of the grid (including the band edges)
        idx = [
            i
            for i in range(values.size)
            if (i == 0 or values[i] >= values[i - 1])
            and (i == values.size - 1 or values[i] >= values[i + 1])
        ]
        # only the candidates that can hold the maximum: the 16 largest local maxima
        idx = sorted(idx, key=lambda i: -values[i])[:16]
        for i in idx:
            lo, hi = lw[max(i - 1, 0)], lw[min(i + 1, lw.size - 1)]
            if hi <= lo:
                continue
            res = minimize_scalar(
                lambda t: -float(err(t)[0]),  # noqa: B023 - evaluated immediately
                bounds=(lo, hi),
                method="bounded",
                options={"xatol": 1e-10},
            )
            if -res.fun > best_v:
                best_v, best_lw = float(-res.fun), float(res.x)
        out.append((best_v, min(max(math.exp(best_lw), wb), wh)))
    (m_db, w_m), (p_deg, w_p) = out
    return ApproximationReport(method, (wb, wh), int(order), m_db, p_deg, w_m, w_p, int(grid))
