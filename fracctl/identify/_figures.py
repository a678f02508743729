"""Figures of an identification: data and fitted response, residuals with their
autocorrelation, and the Bode diagram of the model with the band its 95 % intervals span.

Each follows the house rule of :func:`fracctl.plotting.figure_problems` (a title, axis labels
with units)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["FIGURES", "plot_fit", "plot_residuals", "plot_bode", "write_figures"]

#: Plants drawn from the 95 % box for the Bode band.
BAND_DRAWS = 60


def _fig(nrows: int = 1, sharex: bool = True):
    import matplotlib.pyplot as plt

    return plt.subplots(nrows, 1, figsize=(7.0, 2.9 * nrows + 0.6), sharex=sharex,
                        squeeze=False, layout="constrained")


def plot_fit(r: Any) -> Any:
    """Measured output and the model's response (time), or measured and model Bode points
    (frequency)."""
    if r.domain == "frequency":
        return plot_bode(r)
    s = r.series
    fig, ax = _fig(2)
    y0 = s["baseline"]
    ax[0, 0].plot(s["t"], s["y"] + y0, ".", ms=2, color="0.5", label="measured")
    ax[0, 0].plot(s["t"], s["y_model"] + y0, lw=1.4,
                  label=f"{r.template}: fit {r.fit_percent:.1f} %, RMSE {r.rmse:.3g}")
    if "t_validation" in s:
        ax[0, 0].plot(s["t_validation"], s["y_held_out"] + y0, ".", ms=2, color="0.75",
                      label="measured, held out")
        ax[0, 0].plot(s["t_validation"], s["y_validation"] + y0, lw=1.2, ls="--",
                      label=f"held out: fit {r.validation['fit_percent']:.1f} %")
    ax[0, 0].set_ylabel("output y [units of y]")
    ax[0, 0].set_title(f"measured output and the model's response\n{r.model}", fontsize=8)
    ax[0, 0].legend(fontsize=8)
    u0 = r.info.get("input_baseline", 0.0)
    ax[1, 0].step(np.r_[s["t"][0], s["t"]], np.r_[u0, s["u"] + u0], where="post", lw=1.0)
    ax[1, 0].set_ylabel("input u [units of u]")
    ax[1, 0].set_xlabel("time [s]")
    ax[1, 0].set_title("measured input (held between samples)", fontsize=9)
    for a in ax[:, 0]:
        a.grid(True, alpha=0.3)
    return fig


def _autocorrelation(e: np.ndarray, lags: int) -> np.ndarray:
    e = e - e.mean()
    n = e.size
    size = 1 << int(np.ceil(np.log2(2 * n)))
    f = np.fft.rfft(e, size)
    acf = np.fft.irfft(f * np.conj(f), size)[: lags + 1]
    return acf / acf[0]


def plot_residuals(r: Any) -> Any:
    """Residuals over time (or frequency) and their autocorrelation with the 99 % band of
    white noise (+-2.58 / sqrt(N))."""
    s = r.series
    fig, ax = _fig(2, sharex=False)
    if r.domain == "frequency":
        x, e = s["omega"], np.concatenate([s["res_mag"], s["res_phase"]])
        ax[0, 0].semilogx(x, s["res_mag"], ".", ms=3, label="log magnitude [-]")
        ax[0, 0].semilogx(x, s["res_phase"], ".", ms=3, label="phase [rad]")
        ax[0, 0].set_xlabel("frequency omega [rad/s]")
        ax[0, 0].set_ylabel("residual [-] / [rad]")
        ax[0, 0].legend(fontsize=8)
    else:
        e = s["y_model"] - s["y"]
        ax[0, 0].plot(s["t"], e, lw=0.8)
        ax[0, 0].set_xlabel("time [s]")
        ax[0, 0].set_ylabel("residual [units of y]")
    ax[0, 0].set_title(f"residuals of the {r.template} fit (RMSE {r.rmse:.3g})", fontsize=9)
    lags = int(min(100, e.size // 4))
    acf = _autocorrelation(e, lags)
    ax[1, 0].bar(np.arange(lags + 1), acf, width=0.8)
    band = 2.58 / np.sqrt(e.size)
    ax[1, 0].axhspan(-band, band, color="C1", alpha=0.25, label="99 % band of white noise")
    ax[1, 0].set_xlabel("lag [samples]" if r.domain == "time" else
                        "lag [points of the stacked magnitude and phase residual]")
    ax[1, 0].set_ylabel("autocorrelation [-]")
    ax[1, 0].set_title("autocorrelation of the residuals (white noise stays in the band)",
                       fontsize=9)
    ax[1, 0].legend(fontsize=8)
    for a in ax[:, 0]:
        a.grid(True, alpha=0.3)
    return fig


def _band(r: Any, w: np.ndarray) -> tuple[np.ndarray, ...] | None:
    """Min/max magnitude [dB] and phase [deg] over plants drawn from the 95 % box."""
    from ._templates import template as make

    try:
        tmpl = make(r.template) if r.template != "text" else None
    except Exception:  # noqa: BLE001 - no band for a template that cannot be rebuilt
        tmpl = None
    if tmpl is None or not all(np.all(np.isfinite(r.ci95[k])) for k in tmpl.params):
        return None
    rng = np.random.default_rng(0)
    lo = np.array([r.ci95[k][0] for k in tmpl.params])
    hi = np.array([r.ci95[k][1] for k in tmpl.params])
    mags, phases = [], []
    for _ in range(BAND_DRAWS):
        g = np.asarray(tmpl.build(rng.uniform(lo, hi))(1j * w), dtype=np.complex128)
        mags.append(20 * np.log10(np.abs(g)))
        phases.append(np.degrees(np.unwrap(np.angle(g))))
    m, p = np.array(mags), np.array(phases)
    return m.min(0), m.max(0), p.min(0), p.max(0)


def plot_bode(r: Any) -> Any:
    """Bode diagram of the model (exact) with the band of plants drawn from its 95 % box;
    the measured points for a frequency-domain fit."""
    G = r.transfer_function
    s = r.series
    if r.domain == "frequency":
        w = np.geomspace(s["omega"].min() / 3, s["omega"].max() * 3, 400)
    else:
        span = float(s["t"][-1] - s["t"][0])
        h = span / max(s["t"].size - 1, 1)
        w = np.geomspace(0.1 / span, np.pi / h, 400)
    g = np.asarray(G(1j * w), dtype=complex)
    fig, ax = _fig(2)
    band = _band(r, w)
    if band is not None:
        ax[0, 0].fill_between(w, band[0], band[1], color="C0", alpha=0.25,
                              label="plants of the 95 % box")
        ax[1, 0].fill_between(w, band[2], band[3], color="C0", alpha=0.25)
    ax[0, 0].semilogx(w, 20 * np.log10(np.abs(g)), color="C0", label=f"model ({r.template})")
    ax[1, 0].semilogx(w, np.degrees(np.unwrap(np.angle(g))), color="C0")
    if r.domain == "frequency":
        ax[0, 0].semilogx(s["omega"], 20 * np.log10(np.abs(s["response"])), "k.", ms=4,
                          label="measured")
        ax[1, 0].semilogx(s["omega"], np.degrees(s["phase"]), "k.", ms=4)
    ax[0, 0].set_ylabel("magnitude [dB]")
    ax[1, 0].set_ylabel("phase [deg]")
    ax[1, 0].set_xlabel("frequency omega [rad/s]")
    ax[0, 0].set_title(f"Bode diagram of the identified model\n{r.model}", fontsize=8)
    ax[1, 0].set_title("phase", fontsize=9)
    ax[0, 0].legend(fontsize=8)
    for a in ax[:, 0]:
        a.grid(True, which="both", alpha=0.3)
    return fig


FIGURES = {"fit": plot_fit, "residuals": plot_residuals, "bode": plot_bode}


def write_figures(r: Any, directory: Path) -> dict[str, str]:
    """``fit.png``, ``residuals.png``, ``bode.png`` in ``directory``."""
    import matplotlib.pyplot as plt

    from ..fjedr._plotting import save_figure

    out = {}
    for key, draw in FIGURES.items():
        fig = draw(r)
        save_figure(fig, Path(directory) / f"{key}.png")
        plt.close(fig)
        out[key] = f"{key}.png"
    return out
