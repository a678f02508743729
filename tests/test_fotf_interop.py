"""python-control interop of FO transfer functions: FRD data and sound integer-order models."""

from __future__ import annotations

import warnings

import control
import matplotlib.pyplot as plt
import numpy as np
import pytest

from fracctl.errors import ConfigError
from fracctl.fotf import FOTransferFunction, feedback, from_control, s, step_response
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
    assert rep.step_error < 1e-2 and rep.step_horizon == pytest.approx(loop.default_horizon())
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


@pytest.mark.slow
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
    np.testing.assert_allclose(mag, np.abs(L(1j * omega)), rtol=1e-12)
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
        np.asarray(resp.complex).ravel(), G2(1j * w) * np.exp(-0.3j * w), rtol=1e-12
    )


# ---------------------------------------------------------------- python-control's own functions
CT = control.tf([1.0, 2.0], [1.0, 3.0])
W = np.geomspace(0.05, 50.0, 37)


def test_stability_margins_of_fracctl_systems_are_fracctl_margins():
    L = (20.5 + 3.7343 * s**1.15) * G2
    m = L.margins()
    gm, pm, sm, wpc, wgc, wms = control.stability_margins(L)
    assert pm == pytest.approx(m.phase_margin_deg, rel=1e-9)
    assert wgc == pytest.approx(m.omega_gain_crossover, rel=1e-9)
    assert sm == pytest.approx(m.stability_margin, rel=1e-6)
    assert gm == m.gain_margin == np.inf
    Ld = (C2 * G2).with_delay(0.3)  # phase crossovers exist: the gain margin is checked
    md = Ld.margins()
    gm, pm, _, wpc, wgc, _ = control.stability_margins(Ld)
    assert gm == pytest.approx(md.gain_margin, rel=1e-9)
    assert wpc == pytest.approx(md.omega_phase_crossover, rel=1e-9)
    assert pm == pytest.approx(md.phase_margin_deg, rel=1e-9)


def test_stability_margins_of_an_integer_order_system_match_python_controls_polynomial_method():
    sys = control.tf([4.0], [1.0, 2.0, 3.0, 1.0])
    F = from_control(sys)
    for mine, theirs in zip(control.stability_margins(F), control.stability_margins(sys),
                            strict=True):
        assert mine == pytest.approx(theirs, rel=1e-7)


def test_frequency_response_bode_and_nyquist_take_fracctl_systems():
    L = C2 * G2
    resp = control.frequency_response(L, W)
    np.testing.assert_array_equal(np.asarray(resp.complex), L(1j * W))  # exact, not sampled
    mag, phase, omega = L.frequency_response(W)
    np.testing.assert_allclose(mag, np.abs(L(1j * W)), rtol=1e-15)
    lines = control.bode_plot(L).lines
    w_drawn, mag_drawn = lines[0, 0][0].get_data()
    np.testing.assert_allclose(mag_drawn, np.abs(L(1j * np.asarray(w_drawn))), rtol=1e-12)
    control.bode_plot([L, CT], omega=W)
    # the unity loop of C2 G2 is stable (fracctl's test) and L has no RHP pole: no encirclement
    assert L.feedback().stability().stable
    # (python-control warns that the contour of sampled data does not start at omega = 0)
    assert control.nyquist_response(L, warn_encirclements=False).count == 0
    control.nyquist_plot(L, warn_encirclements=False)
    T = feedback(C2 * G2.with_delay(0.3))
    np.testing.assert_array_equal(np.asarray(control.frequency_response(T, W).complex),
                                  T(1j * W))
    control.bode_plot(T)
    control.nyquist_plot(T)
    plt.close("all")


@pytest.mark.parametrize("other", [CT, control.ss(CT), 2.5], ids=["tf", "ss", "number"])
def test_series_parallel_feedback_in_both_orders_are_exact(other):
    g, c = G2(1j * W), (other(1j * W) if not np.isscalar(other) else other)
    cases = {
        "series(G, C)": (control.series(G2, other), g * c),
        "series(C, G)": (control.series(other, G2), c * g),
        "parallel(G, C)": (control.parallel(G2, other), g + c),
        "parallel(C, G)": (control.parallel(other, G2), c + g),
        "feedback(G, C)": (control.feedback(G2, other), g / (1 + g * c)),
    }
    if not np.isscalar(other):  # python-control turns a leading number into data on G's grid
        cases["feedback(C, G)"] = (control.feedback(other, G2), c / (1 + c * g))
        cases["feedback(C, G, +1)"] = (control.feedback(other, G2, sign=1), c / (1 - c * g))
    for name, (sys, ref) in cases.items():
        assert isinstance(sys, FOTransferFunction), name
        np.testing.assert_allclose(sys(1j * W), ref, rtol=1e-12, err_msg=name)


def test_series_parallel_feedback_of_a_delayed_loop():
    T = feedback(C2 * G2.with_delay(0.3))
    t, c = T(1j * W), CT(1j * W)
    g = G2(1j * W)
    for sys, ref in ((control.series(T, CT), c * t), (control.series(CT, T), c * t),
                     (control.parallel(CT, T), c + t), (control.feedback(T, CT), t / (1 + t * c)),
                     (control.feedback(CT, T), c / (1 + c * t)),
                     (control.feedback(G2, T), g / (1 + g * t))):
        np.testing.assert_allclose(sys(1j * W), ref, rtol=1e-12)
        np.testing.assert_allclose(control.frequency_response(sys, W).complex, ref, rtol=1e-12)
    m = T.margins()
    gm, pm, *_ = control.stability_margins(T)
    assert pm == pytest.approx(m.phase_margin_deg, rel=1e-9)
    assert gm == pytest.approx(m.gain_margin, rel=1e-9)


def test_signal_names_are_refused_and_python_control_systems_keep_their_feedback():
    with pytest.raises(ConfigError, match="carry no signal names"):
        control.series(G2, CT, name="plant")
    closed = control.feedback(CT, control.tf([1.0], [1.0, 1.0]))  # untouched by the hook
    assert isinstance(closed, control.TransferFunction)
    np.testing.assert_allclose(closed(2j), CT(2j) / (1 + CT(2j) / (2j + 1)), rtol=1e-12)
