"""Identification from a measured frequency response (FOMCON's ``ffid`` job).

The residual of a model G at the measured points ``M(j omega_k)`` is the stacked vector
``[ln|G| - ln|M|, arg G - arg M]`` (natural log magnitude, phase in rad, both unwrapped along
omega and the model's phase moved by a multiple of 2 pi to meet the data at the lowest
frequency): relative errors of the magnitude weigh as phase errors in radians, so neither the
low-frequency gain nor the high-frequency roll-off dominates. The same multi-start bounded
least squares (:mod:`._fit`) fits it; the static gain of a start is solved in closed form
(``ln K`` enters additively). The fit percentage is the NRMSE fit of that stacked vector.
"""

from __future__ import annotations

import os
import time
from typing import Any

import numpy as np

from .._support.validate import choice
from ..errors import ConfigError, DimensionError
from ._data import columns
from ._result import IdentificationResult
from ._uncertainty import covariance, criteria, fit_percent, intervals, plant_uncertainty, rmse

__all__ = ["identify_frequency", "FrequencyData", "frequency_from_file"]


class FrequencyData:
    """A measured response as the fit sees it: ``response(G)`` is G's stacked log magnitude
    and phase at the measured frequencies, ``y`` the data's (module docstring)."""

    treatment = "frequency response: log magnitude and phase at the measured frequencies"

    def __init__(self, omega: np.ndarray, g: np.ndarray) -> None:
        self.omega = omega
        self.g = g
        self.phase = np.unwrap(np.angle(g))
        self.y = np.concatenate([np.log(np.abs(g)), self.phase])

    def response(self, G: Any) -> np.ndarray:
        """``[ln|G(j w)|, arg G(j w)]`` with the phase aligned to the data's first point."""
        v = np.asarray(G(1j * self.omega), dtype=complex)
        ph = np.unwrap(np.angle(v))
        ph += 2 * np.pi * np.round((self.phase[0] - ph[0]) / (2 * np.pi))
        with np.errstate(divide="ignore"):
            return np.concatenate([np.log(np.abs(v)), ph])

    def solve_gain(self, r: np.ndarray, y: np.ndarray) -> tuple[float, np.ndarray]:
        """The gain factor that best shifts ``ln|G|`` onto the data, and the shifted ``r``."""
        n = self.omega.size
        shift = float(np.mean(y[:n] - r[:n]))
        out = r.copy()
        out[:n] += shift
        return float(np.exp(shift)), out

    def features(self) -> dict[str, float]:
        """Scales for the starts: the -3 dB time constant, a delay from the phase lag beyond
        -90 deg at the top frequency, the frequency range as "span" and "h"."""
        mag = np.abs(self.g)
        below = np.flatnonzero(mag <= mag[0] / np.sqrt(2))
        w_c = self.omega[below[0]] if below.size else self.omega[-1]
        lag = -(self.phase[-1] - self.phase[0]) - np.pi / 2
        delay = max(lag / self.omega[-1], 0.0)
        span = 10.0 / self.omega[0]
        return {"gain": float(mag[0]), "delay": float(min(delay, 0.5 * span)),
                "tau": float(1.0 / w_c), "span": float(span),
                "h": float(0.3 / self.omega[-1]), "settled": 1.0}


def _check(omega: Any, response: Any) -> tuple[np.ndarray, np.ndarray]:
    w = np.asarray(omega, dtype=float)
    g = np.asarray(response, dtype=complex)
    if w.ndim != 1 or g.shape != w.shape:
        raise DimensionError(f"omega and the response must be 1-D of one length; got shapes "
                             f"{w.shape} and {g.shape}")
    if w.size < 3:
        raise ConfigError(f"{w.size} frequency points: a frequency response needs at least 3 "
                          "(and 5 per parameter: each gives a magnitude and a phase)")
    bad = ~(np.isfinite(w) & np.isfinite(g))
    if bad.any():
        raise ConfigError(f"{int(bad.sum())} non-finite frequency point(s) (rows "
                          f"{', '.join(str(k + 1) for k in np.flatnonzero(bad)[:5])}); drop "
                          "them with --dropna")
    if np.any(w <= 0) or np.any(np.diff(w) <= 0):
        raise ConfigError("the frequencies must be > 0 rad/s and strictly increasing")
    if np.any(np.abs(g) == 0):
        raise ConfigError("a magnitude of 0 has no logarithm; drop those points")
    return w, g


def frequency_from_file(path: str | os.PathLike, frequency: str, magnitude: str | None,
                        phase: str | None, real: str | None = None, imag: str | None = None,
                        dropna: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Frequencies [rad/s] and the complex response from the named columns: magnitude
    (absolute) and phase [deg], or real and imaginary parts."""
    if real is not None or imag is not None:
        if real is None or imag is None:
            raise ConfigError("a complex response needs both --real and --imag")
        w, a, b = columns(path, frequency, real, imag, roles=("frequency", "real", "imag"))
        g = a + 1j * b
    else:
        if magnitude is None or phase is None:
            raise ConfigError("a frequency response needs --magnitude and --phase (or --real "
                              "and --imag)")
        w, m, p = columns(path, frequency, magnitude, phase,
                          roles=("frequency", "magnitude", "phase"))
        g = m * np.exp(1j * np.radians(p))
    if dropna:
        keep = np.isfinite(w) & np.isfinite(g)
        w, g = w[keep], g[keep]
    return w, g


def identify_frequency(omega: Any, response: Any, model: str | None = None, *, free: Any = None,
                       bounds: Any = None, start: Any = None, criterion: str = "aic",
                       max_evaluations: int | None = None) -> IdentificationResult:
    """Identify an FO model from its frequency response (module docstring).

    Parameters
    ----------
    omega : array_like
        Frequencies [rad/s], > 0 and increasing.
    response : array_like
        The complex response G(j omega) at them.
    model, free, bounds, start, criterion, max_evaluations
        As for :func:`fracctl.identify`.

    Returns
    -------
    IdentificationResult
        With ``domain == "frequency"``; ``rmse`` is that of the stacked log-magnitude and
        phase residual.
    """
    from ._api import _fit_all, _templates
    from ._data import IdentificationData

    t0 = time.perf_counter()
    criterion = choice("criterion", criterion, ("aic", "bic"))
    w, g = _check(omega, response)
    fd = FrequencyData(w, g)
    tmpls = _templates(model, free, bounds, start)
    stub = IdentificationData(np.arange(fd.y.size, dtype=float), np.ones(fd.y.size), fd.y,
                              0.0, 0.0, True)
    candidates, fits = _fit_all(tmpls, stub, fd, max_evaluations, features=fd.features())
    tmpl, fit = min(fits, key=lambda tf: criteria(tf[1].residual, len(tf[0].params))[criterion])
    cov = covariance(fit.residual, fit.jac)
    se, ci = intervals(fit.x, cov, fd.y.size, tmpl.lower, tmpl.upper)
    crit = criteria(fit.residual, len(tmpl.params))
    n = w.size
    return IdentificationResult(
        model=tmpl.model_text(fit.x), template=tmpl.name,
        params=dict(zip(tmpl.params, fit.x.tolist(), strict=True)),
        stderr=dict(zip(tmpl.params, se.tolist(), strict=True)),
        ci95={k: list(v) for k, v in zip(tmpl.params, ci.tolist(), strict=True)},
        rmse=rmse(fit.residual), fit_percent=fit_percent(fd.y, fd.y + fit.residual),
        aic=crit["aic"], bic=crit["bic"], criterion=criterion, validation=None,
        candidates=tuple(candidates), plant_uncertainty=plant_uncertainty(tmpl, fit.x, ci),
        converged=fit.converged, domain="frequency",
        info={"samples": int(n), "treatment": fd.treatment, "evaluations": fit.nfev,
              "starts": fit.starts, "solver": fit.message,
              "seconds": round(time.perf_counter() - t0, 3)},
        series={"omega": w, "response": g, "phase": fd.phase,
                "res_mag": fit.residual[:n], "res_phase": fit.residual[n:]},
    )
