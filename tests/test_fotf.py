"""Fractional transfer functions (fracctl.fotf): algebra, exact responses, margins, interop."""

from __future__ import annotations

import math

import control
import matplotlib
import numpy as np
import pytest

from fracctl.errors import ConfigError, DimensionError, FracctlError, OrderError
from fracctl.fotf import FOTransferFunction, as_fotf, feedback, from_control, s
from fracctl.polynomial import FOPolynomial

matplotlib.use("Agg")

RNG = np.random.default_rng(3)
#: test points: right half plane, imaginary axis and left half plane off the cut
POINTS = np.concatenate(
    [
        RNG.uniform(0.1, 5, 6) + 1j * RNG.uniform(-5, 5, 6),
        1j * np.geomspace(0.1, 50, 5),
        -RNG.uniform(0.1, 3, 4) + 1j * RNG.uniform(0.5, 3, 4),
    ]
)


def _principal(z, a):
    return np.exp(a * np.log(z))


G = (2 * s**0.7 + 1) / (s**1.6 + 3 * s + 0.5)
H = (s**0.3 + 4) / (s**2.2 + s**0.5 + 1)


def test_s_powers_and_structure():
    assert (s**1.8 / s) == s**0.8
    assert (s**0.5) ** 2 == s
    assert s**-0.5 * s**0.5 == as_fotf(1)
    assert s**-0.5 == FOTransferFunction("1", "s^0.5")
    assert (4 * s**3) ** 0.5 == 2 * s**1.5
    assert str(70 * s**1.8 + 1400 * s + 2000) == "70s^1.8 + 1400s + 2000"
    assert (G - G).num.is_zero
    assert (s + 1) ** 2 == FOTransferFunction("s^2 + 2s + 1")
    np.testing.assert_allclose(((s + 1) ** -2 * (s + 1) ** 2)(POINTS), 1.0, rtol=1e-12)


@pytest.mark.parametrize(
    "expr, exact",
    [
        (lambda: G + H, lambda z: G(z) + H(z)),
        (lambda: G - 2.5 * H, lambda z: G(z) - 2.5 * H(z)),
        (lambda: G * H, lambda z: G(z) * H(z)),
        (lambda: G / H, lambda z: G(z) / H(z)),
        (lambda: 3 / G, lambda z: 3 / G(z)),
        (lambda: 1 - G, lambda z: 1 - G(z)),
        (lambda: G * (H + 1), lambda z: G(z) * H(z) + G(z)),
        (lambda: G.feedback(H), lambda z: G(z) / (1 + G(z) * H(z))),
        (lambda: G.feedback(H, sign=1), lambda z: G(z) / (1 - G(z) * H(z))),
        (lambda: feedback(G), lambda z: G(z) / (1 + G(z))),
        (lambda: s**0.8 * s**1.1, lambda z: _principal(z, 1.9)),
    ],
)
def test_algebra_identities_pointwise(expr, exact):
    got = expr()(POINTS)
    np.testing.assert_allclose(got, exact(POINTS), rtol=1e-11)


def test_feedback_characteristic_polynomial():
    C = 70 * s**0.8 + 1400 + 2000 / s
    loop = (0.5 * C).feedback()
    assert loop.characteristic_polynomial() == FOPolynomial.parse("35s^1.8 + 701s + 1000")
    # general: D_G D_H + N_G N_H
    cl = G.feedback(H)
    expected = G.den * H.den + G.num * H.num
    np.testing.assert_allclose(cl.characteristic_polynomial()(POINTS), expected(POINTS))


def test_poles_on_the_principal_sheet():
    np.testing.assert_allclose(np.sort((1 / (s**2 + 3 * s + 2)).poles().real), [-2, -1],
                               rtol=1e-10)
    p = (1 / (70 * s**1.8 + 1400 * s + 2000)).poles()  # eq (55): w5,6 of eq (57) to the 5th
    w56 = 0.8842 + 0.6303j
    np.testing.assert_allclose(np.sort_complex(p), np.sort_complex([w56**5, np.conj(w56) ** 5]),
                               rtol=2e-3)


def test_exact_frequency_response_closed_forms():
    w = np.geomspace(1e-3, 1e3, 41)
    for a in (0.3, 1.0, 1.8, -0.6):
        fr = (s**a).bode(w)
        np.testing.assert_allclose(fr.magnitude_db, 20 * a * np.log10(w), atol=1e-10)
        np.testing.assert_allclose(fr.phase_deg, 90 * a, atol=1e-10)
    a = 0.6
    G1 = 1 / (s**a + 1)
    c, sn = math.cos(a * math.pi / 2), math.sin(a * math.pi / 2)
    mag = 1 / np.sqrt(1 + 2 * w**a * c + w ** (2 * a))
    phase = -np.degrees(np.arctan2(w**a * sn, 1 + w**a * c))
    fr = G1.bode(w)
    np.testing.assert_allclose(fr.magnitude, mag, rtol=1e-12)
    np.testing.assert_allclose(fr.phase_deg, phase, atol=1e-10)
    ny = G1.nyquist(w)
    np.testing.assert_allclose(ny.response, mag * np.exp(1j * np.radians(phase)), rtol=1e-12)


def test_margins_closed_forms():
    # Bode's ideal loop k / s^a: |L| = 1 at w = k^(1/a); PM = 180 - 90 a; no phase crossover
    k, a = 8.0, 1.4
    m = (k / s**a).margins()
    assert m.omega_gain_crossover == pytest.approx(k ** (1 / a), rel=1e-10)
    assert m.phase_margin_deg == pytest.approx(180 - 90 * a, abs=1e-8)
    assert math.isinf(m.gain_margin) and math.isnan(m.omega_phase_crossover)
    # k / (s^1.5 (s + 1)): phase -135 - atan(w) = -180 at w = 1; GM = sqrt(2)/k
    k = 0.5
    m = (k / (s**1.5 * (s + 1))).margins()
    assert m.omega_phase_crossover == pytest.approx(1.0, rel=1e-10)
    assert m.gain_margin == pytest.approx(math.sqrt(2) / k, rel=1e-10)
    assert m.gain_margin_db == pytest.approx(20 * math.log10(math.sqrt(2) / k), rel=1e-10)


SYSTEMS = [
    control.tf([4.0], [1.0, 3.0, 2.0, 0.0]),
    control.tf([1.0, 2.0], [1.0, 0.5, 4.0, 1.0]),
    control.tf([10.0, 1.0], [1.0, 6.0, 11.0, 6.0]),
]


@pytest.mark.parametrize("sys", SYSTEMS)
def test_integer_order_results_equal_python_control(sys):
    F = from_control(sys)
    w = np.geomspace(1e-2, 1e2, 50)
    np.testing.assert_allclose(F(1j * w), sys(1j * w), rtol=1e-12)
    mine, theirs = F.frequency_response(w), sys.frequency_response(w)  # python-control's type
    np.testing.assert_allclose(mine.magnitude, theirs.magnitude, rtol=1e-12)
    np.testing.assert_allclose(mine.phase, theirs.phase, rtol=1e-12, atol=1e-12)
    gm, pm, sm, wpc, wgc, wms = control.stability_margins(sys)
    m = F.margins()
    for mine, theirs in ((m.gain_margin, gm), (m.phase_margin_deg, pm), (m.stability_margin, sm),
                         (m.omega_phase_crossover, wpc), (m.omega_gain_crossover, wgc)):
        if math.isinf(theirs) or math.isnan(theirs):
            assert math.isinf(mine) or math.isnan(mine)
        else:
            assert mine == pytest.approx(theirs, rel=1e-7)
    # closed loop: characteristic polynomial = python-control's feedback denominator
    cl = control.feedback(sys)
    den = np.asarray(cl.den_array[0, 0], dtype=float)
    mine = F.feedback().characteristic_polynomial()
    deg = den.size - 1
    expected = FOPolynomial.from_terms([(c, deg - i) for i, c in enumerate(den)])
    np.testing.assert_allclose(mine(POINTS) / den[0], expected(POINTS) / den[0], rtol=1e-10)
    # and back to python-control exactly
    tf = F.feedback().to_control()
    assert tf.approximation.method == "exact"
    assert tf.approximation.max_magnitude_error_db < 1e-9
    np.testing.assert_allclose(tf(1j * w), cl(1j * w), rtol=1e-10)


def test_python_control_objects_mix_into_the_algebra():
    P = control.tf([1.0], [1.0, 1.0])
    Pss = control.ss(P)
    C = 2 * s**0.5 + 1
    ref = C(POINTS) / (POINTS + 1)
    for expr in (C * P, P * C, C * Pss, Pss * C, C / as_fotf(P) ** -1):
        assert isinstance(expr, FOTransferFunction)
        np.testing.assert_allclose(expr(POINTS), ref, rtol=1e-10)
    np.testing.assert_allclose((P + C)(POINTS), 1 / (POINTS + 1) + C(POINTS), rtol=1e-10)
    np.testing.assert_allclose((P - C)(POINTS), 1 / (POINTS + 1) - C(POINTS), rtol=1e-10)
    np.testing.assert_allclose((C - Pss)(POINTS), C(POINTS) - 1 / (POINTS + 1), rtol=1e-10)
    np.testing.assert_allclose(feedback(P, C)(POINTS), ref / C(POINTS) / (1 + ref), rtol=1e-10)


def test_bode_and_nyquist_plots_are_labelled():
    import matplotlib.pyplot as plt

    L = 8 / s**1.4
    ax_m, ax_p = L.bode().plot()
    assert "rad/s" in ax_p.get_xlabel() and "dB" in ax_m.get_ylabel()
    assert "deg" in ax_p.get_ylabel() and ax_m.figure._suptitle.get_text()
    ax = L.nyquist().plot()
    assert "Re" in ax.get_xlabel() and "Im" in ax.get_ylabel() and ax.get_title()
    plt.close("all")


@pytest.mark.parametrize(
    "call, error, words",
    [
        (lambda: s ** "a", OrderError, ["exponent", "real number", "'a'"]),
        (lambda: s ** None, OrderError, ["exponent", "None"]),
        (lambda: (s + 1) ** 0.5, OrderError, ["monomial", "0.5"]),
        (lambda: (-2 * s) ** 0.5, OrderError, ["negative gain", "0.5"]),
        (lambda: from_control(control.tf([[[1], [2]]], [[[1, 1], [1, 2]]])), DimensionError,
         ["SISO", "2 inputs", "1 outputs"]),
        (lambda: s * control.ss(np.eye(2) * -1, np.eye(2), np.eye(2), np.zeros((2, 2))),
         DimensionError, ["SISO", "2 inputs"]),
        (lambda: from_control(control.tf([1], [1, 1], 0.1)), ConfigError, ["dt", "0.1"]),
        (lambda: FOTransferFunction("1", "0"), ConfigError, ["denominator", "0"]),
        (lambda: s / (s - s), ConfigError, ["divide", "0"]),
        (lambda: as_fotf([1, 2]), ConfigError, ["list"]),
        (lambda: s.feedback(1, sign=2), ConfigError, ["sign", "2"]),
        (lambda: s.bode([1.0, -1.0]), ConfigError, ["omega", "> 0"]),
        (lambda: (1 / (s + 1)).margins(omega_range=(10, 1)), ConfigError, ["wb < wh"]),
    ],
)
def test_bad_input(call, error, words):
    with pytest.raises(error) as info:
        call()
    assert isinstance(info.value, FracctlError)
    for word in words:
        assert word in str(info.value), str(info.value)
