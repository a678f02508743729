"""Integer-order approximations of s^alpha (fracctl.approx) and their error reports."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from fracctl.approx import (
    approximation_error,
    fractional_power,
    matsuda,
    oustaloup,
    validate_band,
    validate_order,
)
from fracctl.errors import ConfigError, FracctlError, OrderError
from fracctl.fotf import s

BAND = (1e-2, 1e2)


def _tf(pair):
    return control.tf(*pair)


def _errors(G, alpha, w):
    ratio = G(1j * w) / (1j * w) ** alpha
    return np.abs(20 * np.log10(np.abs(ratio))), np.abs(np.degrees(np.angle(ratio)))


def _report(G, alpha, band, method="oustaloup", order=5):
    return approximation_error(
        lambda w: (1j * w) ** alpha, lambda w: G(1j * w), band, method=method, order=order
    )


def test_oustaloup_poles_zeros_and_centre_magnitude_closed_form():
    """Zeros/poles of Xue's formula; |G(j wc)| = wc^f exactly at wc = sqrt(wb wh)."""
    f, (wb, wh), n = 0.3, (0.1, 1e3), 4
    G = _tf(oustaloup(f, (wb, wh), n))
    k = np.arange(-n, n + 1)
    poles = -wb * (wh / wb) ** ((k + n + 0.5 + f / 2) / (2 * n + 1))
    zeros = -wb * (wh / wb) ** ((k + n + 0.5 - f / 2) / (2 * n + 1))
    np.testing.assert_allclose(np.sort(G.poles().real), np.sort(poles), rtol=1e-9)
    np.testing.assert_allclose(np.sort(G.zeros().real), np.sort(zeros), rtol=1e-7)
    wc = math.sqrt(wb * wh)
    assert abs(G(1j * wc)) == pytest.approx(wc**f, rel=1e-12)
    assert G(1e9j) == pytest.approx(wh**f, rel=1e-6)  # high-frequency gain K = wh^f


@pytest.mark.parametrize("method", ["oustaloup", "matsuda"])
@pytest.mark.parametrize("alpha", [0.5, 0.8, -0.4])
def test_reported_error_bounds_the_error_anywhere_in_the_band(method, alpha):
    G = _tf(fractional_power(alpha, BAND, 5, method))
    rep = _report(G, alpha, BAND, method)
    rng = np.random.default_rng(7)
    w = np.exp(rng.uniform(math.log(BAND[0]), math.log(BAND[1]), 20000))
    w = np.concatenate([w, BAND])
    mag, ph = _errors(G, alpha, w)
    assert mag.max() <= rep.max_magnitude_error_db * (1 + 1e-9) + 1e-12
    assert ph.max() <= rep.max_phase_error_deg * (1 + 1e-9) + 1e-12
    # and the report is attained (it is a maximum, not a loose bound)
    assert mag.max() >= 0.98 * rep.max_magnitude_error_db
    assert ph.max() >= 0.98 * rep.max_phase_error_deg
    assert BAND[0] <= rep.omega_magnitude <= BAND[1]


def test_oustaloup_interior_error_falls_as_the_band_widens():
    """Fixed interior band [0.1, 10]; band 10^-k..10^k with constant pole density N = 2k:
    the phase error left by the band edges falls about tenfold per added decade."""
    errs = []
    for k in (2, 3, 4):
        G = _tf(oustaloup(0.5, (10.0**-k, 10.0**k), 2 * k))
        errs.append(_report(G, 0.5, (0.1, 10.0)).max_phase_error_deg)
    assert errs[0] / errs[1] > 5 and errs[1] / errs[2] > 5
    assert errs[2] < 0.05


def test_matsuda_converges_with_order_and_beats_oustaloup_per_pole():
    errs = [_report(_tf(matsuda(0.5, BAND, n)), 0.5, BAND, "matsuda", n) for n in (3, 5, 8)]
    ph = [r.max_phase_error_deg for r in errs]
    assert ph[0] > ph[1] > ph[2] and ph[2] < 1.0
    # 8 poles of Matsuda against 17 of Oustaloup (N = 8) over the whole band
    oust = _report(_tf(oustaloup(0.5, BAND, 8)), 0.5, BAND)
    assert errs[2].max_phase_error_deg < oust.max_phase_error_deg / 10


def test_matsuda_interpolates_at_its_nodes():
    f, n = 0.7, 4
    G = _tf(matsuda(f, BAND, n))
    x = np.geomspace(*BAND, 2 * n + 1)  # the real interpolation points
    np.testing.assert_allclose(np.real(G(x)), x**f, rtol=1e-9)


@pytest.mark.parametrize("method", ["oustaloup", "matsuda"])
def test_filters_are_stable_and_integer_part_is_exact(method):
    G05 = _tf(fractional_power(0.5, BAND, 4, method))
    G15 = _tf(fractional_power(1.5, BAND, 4, method))
    assert np.all(G05.poles().real < 0)
    w = np.geomspace(0.03, 30, 7)
    np.testing.assert_allclose(G15(1j * w), 1j * w * G05(1j * w), rtol=1e-9)
    num, den = fractional_power(2.0, BAND, 4, method)  # integer order: exact s^2
    np.testing.assert_allclose(control.tf(num, den)(2j), -4.0)


def test_whole_transfer_function_approximation_reports_its_error():
    """1/(70 s^1.8 + 1400 s + 2000) (eq 55) through Matsuda; random points obey the report."""
    G = 1 / (70 * s**1.8 + 1400 * s + 2000)
    band = (1e-2, 1e3)
    tf = G.to_control(method="matsuda", band=band, order=6)
    rep = tf.approximation
    assert rep.method == "matsuda" and rep.band == band
    assert rep.max_magnitude_error_db < 0.5 and rep.max_phase_error_deg < 5
    w = np.geomspace(*band, 3001)
    ratio = tf(1j * w) / G(1j * w)
    assert np.abs(20 * np.log10(np.abs(ratio))).max() <= rep.max_magnitude_error_db + 1e-12
    assert np.abs(np.degrees(np.angle(ratio))).max() <= rep.max_phase_error_deg + 1e-12
    assert np.all(tf.poles().real < 0)


@pytest.mark.parametrize(
    "call, error, words",
    [
        (lambda: validate_band((10.0, 1.0)), ConfigError, ["wb < wh", "10", "1"]),
        (lambda: validate_band((1.0, 1.0)), ConfigError, ["wb < wh"]),
        (lambda: validate_band((0.0, 1.0)), ConfigError, ["wb", "> 0", "0"]),
        (lambda: validate_band((-1.0, 1.0)), ConfigError, ["wb", "> 0", "-1"]),
        (lambda: validate_band((1.0, "x")), ConfigError, ["wh", "real number", "'x'"]),
        (lambda: validate_band(5.0), ConfigError, ["pair", "5.0"]),
        (lambda: validate_order(0), ConfigError, ["order", ">= 1", "0"]),
        (lambda: validate_order(2.5), ConfigError, ["order", "integer", "2.5"]),
        (lambda: oustaloup("a", BAND, 3), OrderError, ["alpha", "'a'"]),
        (lambda: fractional_power(0.5, BAND, 3, "pade"), ConfigError, ["oustaloup", "'pade'"]),
        (lambda: (s**0.5).to_control(band=(1e2, 1e-2)), ConfigError, ["wb < wh"]),
        (lambda: (s**0.5).to_control(order=0), ConfigError, ["order", ">= 1"]),
    ],
)
def test_bad_input(call, error, words):
    with pytest.raises(error) as info:
        call()
    assert isinstance(info.value, FracctlError)
    for word in words:
        assert word in str(info.value)
