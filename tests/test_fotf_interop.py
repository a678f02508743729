"""python-control interop of FO transfer functions: FRD data and sound integer-order models."""

from __future__ import annotations

import warnings

import control
import matplotlib.pyplot as plt
import numpy as np
import pytest

from fracctl.fotf import s, step_response
from fracctl.fotf.interop import modal_statespace

G2 = 1 / (0.8 * s**2.2 + 0.5 * s**0.9 + 1)
C2 = 1 + 0.5 * s**-0.9 + s**0.9


def test_to_control_is_sound_for_the_high_order_loop():
    loop = (C2 * G2).feedback()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the default model is good: no warning
        model = loop.to_control()
    assert isinstance(model, control.StateSpace) and model.nstates == 36
    assert np.allclose(np.tril(model.A, -2), 0) and np.allclose(np.triu(model.A, 2), 0)
    t = np.linspace(0, 30, 3001)
    y = np.asarray(control.step_response(model, t).outputs)
    exact = np.asarray(step_response(loop, t).outputs)
    assert np.abs(y - exact).max() < 5e-3  # was -4580 at t = 30 s through the companion form
    rep = model.approximation
    assert rep.step_error < 1e-2 and rep.step_horizon > 30
    assert "step error" in str(rep) and "step_error" in rep.to_dict()


def test_a_poor_model_warns_with_its_step_error():
    loop = (C2 * G2).feedback()
    with pytest.warns(UserWarning, match="step response is off by"):
        model = loop.to_control(band=(1e-1, 1e1), order=2)
    assert model.approximation.step_error > 0.05


def test_modal_realisation_matches_zero_pole_gain():
    z = np.array([-1.0, -2.0 + 3j, -2.0 - 3j])
    p = np.array([-0.5, -4.0, -1.0 + 10j, -1.0 - 10j, -30.0])
    sys = modal_statespace(z, p, 7.0)
    w = np.geomspace(1e-2, 1e3, 50)
    ref = 7.0 * np.prod(1j * w[:, None] - z, axis=1) / np.prod(1j * w[:, None] - p, axis=1)
    np.testing.assert_allclose(sys(1j * w), ref, rtol=1e-12)
    twice = modal_statespace([], [-1.0, -1.0], 1.0)  # repeated poles: python-control's form
    np.testing.assert_allclose(twice(2j), 1 / (2j + 1) ** 2, rtol=1e-12)


def test_frequency_response_data_margins_match_fracctl():
    L = (20.5 + 3.7343 * s**1.15) * G2  # Podlubny's controller on G2
    mine = L.margins()
    frd = L.to_frd(np.geomspace(1e-2, 1e3, 2000))
    gm, pm, _, wpc, wgc, _ = control.stability_margins(frd)
    assert pm == pytest.approx(mine.phase_margin_deg, abs=0.05)
    assert wgc == pytest.approx(mine.omega_gain_crossover, rel=1e-3)
    if np.isfinite(mine.gain_margin):
        assert gm == pytest.approx(mine.gain_margin, rel=1e-3)
        assert wpc == pytest.approx(mine.omega_phase_crossover, rel=1e-3)
    mag, phase, omega = control.frequency_response(frd)  # what bode_plot draws
    np.testing.assert_allclose(mag, np.abs(L.frequency_response(omega)), rtol=1e-12)
    small = L.to_frd(np.geomspace(1e-2, 1e3, 400))
    control.bode_plot(small)
    control.nyquist_plot(small)
    plt.close("all")


def test_frd_of_a_delayed_plant_keeps_the_delay_phase():
    Gd = G2 * (1 / (1 + 0 * s)).with_delay(0.3)
    w = np.geomspace(0.1, 10, 200)
    frd = Gd.to_frd(w)
    resp = control.frequency_response(frd, w)
    np.testing.assert_allclose(
        np.asarray(resp.complex).ravel(), G2.frequency_response(w) * np.exp(-0.3j * w), rtol=1e-12
    )
