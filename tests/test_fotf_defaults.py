"""Defaults that work: time horizons from the poles and the FO tail, Bode ranges from the
poles and zeros, and short notebook representations."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fracctl.fotf import feedback, s, step_response
from fracctl.fotf.tf import HORIZON_TOLERANCE, default_horizon


def _integer_loop():
    """A PID loop around a slow second-order plant: all poles from numpy's roots."""
    C = 2.0 + 0.05 / s + 4.0 * s
    G = 1 / ((50 * s + 1) * (10 * s + 1))
    T = feedback(C * G)
    # characteristic polynomial s (50 s + 1)(10 s + 1) + 4 s^2 + 2 s + 0.05, by hand
    poles = np.roots([500.0, 60.0 + 4.0, 1.0 + 2.0, 0.05])
    zeros = np.roots([4.0, 2.0, 0.05])
    return T, poles, zeros


def test_the_horizon_of_an_integer_loop_is_set_by_its_slowest_pole():
    T, poles, _ = _integer_loop()
    num, den = [4.0, 2.0, 0.05], [500.0, 64.0, 3.0, 0.05]
    residues = np.polyval(num, poles) / (poles * np.polyval(np.polyder(den), poles))
    residues *= np.where(poles.imag != 0, 2.0, 1.0)  # a pair's real mode: 2 |r| e^(sigma t)
    assert np.all(poles.real < 0)  # each mode r e^(p t) of the step falls to tol |T(0)| = tol
    expected = np.max(np.log(np.abs(residues) / HORIZON_TOLERANCE) / -poles.real)
    assert default_horizon(T) == pytest.approx(expected, rel=1e-8)
    assert default_horizon(T) < 2e3  # was 1e6 s (20 / the lowest polynomial corner, clipped)
    y = np.asarray(step_response(T).outputs)
    assert abs(y[-1] - T.dcgain()) < 2 * HORIZON_TOLERANCE  # the transient is over, visibly


def test_the_horizon_of_an_fo_tail_follows_its_power_law():
    nu = 0.9
    G = 1 / (s**nu + 1)  # no pole on the principal sheet; 1 - y ~ t^-nu / Gamma(1 - nu)
    h = default_horizon(G)
    assert h == pytest.approx((1 / (HORIZON_TOLERANCE * math.gamma(1 - nu))) ** (1 / nu),
                              rel=1e-12)
    y = np.asarray(step_response(G).outputs)
    assert 1 - y[-1] == pytest.approx(HORIZON_TOLERANCE, rel=0.25)  # the asymptote's error


def test_a_creeping_tail_is_capped_and_a_delayed_loop_adds_round_trips():
    assert default_horizon(1 / (s**0.5 + 1)) == pytest.approx(100.0)  # 100 / corner at 1
    G2 = 1 / (0.8 * s**2.2 + 0.5 * s**0.9 + 1)
    loop = feedback(G2.with_delay(0.3))
    # five round trips of the loop delay, and the forward path's own delay first
    assert default_horizon(loop) == pytest.approx(default_horizon(G2.feedback()) + 1.5 + 0.3)


def test_the_bode_range_spans_the_poles_and_zeros_by_two_decades():
    T, poles, zeros = _integer_loop()
    feats = np.abs(np.concatenate([poles, zeros]))
    w = T.default_frequencies()
    assert w[0] == pytest.approx(feats.min() / 100, rel=1e-8)
    assert w[-1] == pytest.approx(feats.max() * 100, rel=1e-8)


def test_notebook_representations_are_short():
    G2 = 1 / (0.8 * s**2.2 + 0.5 * s**0.9 + 1)
    text = repr(G2.bode())
    assert len(text) < 200 and "1000 frequencies" in text
    m = (G2 * (1 + 0.5 * s**-0.9 + s**0.9)).with_delay(3).margins()
    assert len(m.phase_crossovers) > 20
    text = repr(m)
    assert len(text) < 300 and f"{len(m.phase_crossovers)} phase crossovers" in text
    latex = feedback(G2.with_delay(0.3))._repr_latex_()
    assert latex.startswith("$$ T(s) = \\frac{") and "e^{-0.3s}" in latex and "1 +" in latex
    assert G2._repr_html_ is None  # Jupyter shows the LaTeX, not python-control's table


def test_a_long_response_title_is_wrapped_and_fits_the_figure():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from fracctl.fotf.timeresp import TITLE_WIDTH

    G = 1 / (0.8 * s**2.2 + 0.5 * s**0.9 + 1)
    resp = step_response(feedback((3 + 1.5 * s**-0.9 + 2.4 * s**0.9) * G.with_delay(0.1)), 5)
    lines = resp.title.splitlines()
    assert len(lines) > 1 and max(map(len, lines)) <= TITLE_WIDTH
    assert " ".join(lines) == f"Step response for {resp.sysname}"
    fig = resp.plot().figure
    fig.canvas.draw()
    box = fig._suptitle.get_window_extent()
    assert box.x0 >= 0 and box.x1 <= fig.bbox.width and box.y1 <= fig.bbox.height
    plt.close(fig)
