"""Exact frequency responses of FO transfer functions: Bode and Nyquist data, margins.

Everything here works on a callable ``G(j omega)`` evaluated on the principal branch,
``(j omega)^a = omega^a exp(j a pi/2)``, and a delay as ``exp(-j omega L)``. The margins follow
python-control's ``stability_margins``: gain margin closest to 1 (0 dB) over the phase
crossovers, phase margin of least |PM| over the gain crossovers, ``PM = mod(arg L, 360 deg) -
180 deg``; ``inf``/``nan`` when there is no crossing. Crossings are located on a dense log grid
and refined with Brent's method; the stability margin min |1 + L| with a bounded search.
:func:`to_frd` hands the exact response to python-control as ``control.FrequencyResponseData``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import brentq, minimize_scalar

from .._support.limits import check_length
from .._support.validate import finite_array, integer
from ..errors import ConfigError
from .approximations import validate_band

__all__ = ["FrequencyResponse", "NyquistData", "Margins", "margins", "to_frd", "omega_grid"]


def omega_grid(omega: Any) -> np.ndarray:
    """Return ``omega`` as a non-empty 1-D float array of frequencies > 0, or raise ConfigError."""
    w = np.atleast_1d(finite_array("omega", omega))
    if w.ndim != 1 or w.size == 0 or np.any(w <= 0):
        raise ConfigError("omega must be a non-empty 1-D array of frequencies > 0 rad/s")
    return w


def to_frd(response: Any, omega: np.ndarray, name: str = "") -> Any:
    """``control.FrequencyResponseData`` of the exact response at ``omega`` [rad/s].

    python-control's ``bode_plot``, ``nyquist_plot`` and ``stability_margins`` accept it;
    the margins are those of the sampled data (dense ``omega`` for accurate figures).
    """
    import control

    w = omega_grid(omega)
    # python-control's system names may not contain '.': decimals get a middle dot
    return control.frd(np.asarray(response(w), dtype=complex), w,
                       name=name.replace(".", "\u00b7") or None)




def _span(omega: np.ndarray, response: np.ndarray, label: str) -> str:
    """``'G': 1000 frequencies in [0.01, 100] rad/s, |G| in [-40, 0.5] dB`` (no arrays)."""
    with np.errstate(divide="ignore"):
        db = 20.0 * np.log10(np.abs(response))
    db = db[np.isfinite(db)]
    mag = f", |G| in [{db.min():.4g}, {db.max():.4g}] dB" if db.size else ""
    return (f"{label!r}: {omega.size} frequencies in [{omega.min():.4g}, {omega.max():.4g}] "
            f"rad/s{mag}")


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

    def __repr__(self) -> str:
        return f"FrequencyResponse({_span(self.omega, self.response, self.label)})"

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
        """Bode plot (magnitude dB, phase deg vs ω rad/s); return the two axes.

        See :func:`fracctl.fotf.figures.bode_figure`.
        """
        from .figures import bode_figure

        return bode_figure(self.omega, self.magnitude_db, self.phase_deg, self.label, axes,
                           **kwargs)


@dataclass(frozen=True, eq=False)
class NyquistData:
    """Exact Nyquist curve G(j omega), omega > 0."""

    omega: np.ndarray
    response: np.ndarray
    label: str = ""

    def __repr__(self) -> str:
        return f"NyquistData({_span(self.omega, self.response, self.label)})"

    def to_dict(self) -> dict:
        """JSON-ready dict."""
        return {"omega_rad_s": self.omega, "response": self.response}

    def plot(self, ax: Any = None, **kwargs: Any) -> Any:
        """Nyquist plot (ω > 0 solid, ω < 0 dashed, -1 marked, a range that shows the curve).

        Returns the axes of the curve; see :func:`fracctl.fotf.figures.nyquist_figure`.
        """
        from .figures import nyquist_figure

        return nyquist_figure(self.omega, self.response, self.label, ax, **kwargs)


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

    def __repr__(self) -> str:
        """One line at 4 significant digits; the crossings counted, the first three shown."""
        def crossings(ws: tuple[float, ...], what: str) -> str:
            shown = ", ".join(f"{w:.4g}" for w in ws[:3]) + (", ..." if len(ws) > 3 else "")
            return f"{len(ws)} {what} crossover{'s' if len(ws) != 1 else ''}" + (
                f" [{shown}] rad/s" if ws else "")

        return (f"Margins(gain {self.gain_margin_db:.4g} dB at {self.omega_phase_crossover:.4g}"
                f" rad/s, phase {self.phase_margin_deg:.4g} deg at "
                f"{self.omega_gain_crossover:.4g} rad/s, stability {self.stability_margin:.4g} "
                f"at {self.omega_stability:.4g} rad/s; "
                f"{crossings(self.phase_crossovers, 'phase')}, "
                f"{crossings(self.gain_crossovers, 'gain')})")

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

    with np.errstate(all="ignore"):
        logmag = np.log(np.abs(g))
        sin_arg = g.imag / np.abs(g)

    def crossings(f_grid: np.ndarray, f: Any, keep: np.ndarray) -> list[float]:
        """Sign changes of f on the grid where ``keep``; the (at most) 8 with the largest
        |L| are refined by Brent's method, the others interpolated (a delay's phase
        crosses -180 deg without end where |L| is tiny and no margin is decided)."""
        idx = np.nonzero(ok[:-1] & ok[1:] & keep[:-1] & (f_grid[:-1] * f_grid[1:] <= 0)
                         & (f_grid[1:] != 0))[0]
        order = idx[np.argsort(-logmag[idx])]
        out = []
        for rank, i in enumerate(order):
            a, b = f_grid[i], f_grid[i + 1]
            if a == 0:
                out.append(lw[i])
            elif rank < 8:
                out.append(brentq(f, lw[i], lw[i + 1], xtol=1e-14, rtol=1e-14))
            else:
                out.append(lw[i] + (lw[i + 1] - lw[i]) * a / (a - b))
        return sorted(out)

    wc = crossings(logmag, lambda t: math.log(abs(at(t))), np.ones(n, bool))
    w180 = [t for t in crossings(sin_arg, lambda t: at(t).imag / abs(at(t)), g.real < 0)
            if at(t).real < 0]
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




def margins(response: Any, omega_range: tuple[float, float], n: int = 4000) -> Margins:
    """Gain, phase and stability margins of the loop response ``L(j omega)`` over a band.

    Parameters
    ----------
    response : callable
        Maps an array of frequencies [rad/s] to the complex L(j omega).
    omega_range : (float, float)
        Search band [rad/s], 0 < low < high.
    n : int
        Points of the log grid (crossings closer than the grid spacing can be missed).
    """
    wb, wh = validate_band(omega_range)
    n = check_length("n (frequency points)", integer("n (frequency points)", n, 16), 10**7)
    return _margins(response, wb, wh, n)
