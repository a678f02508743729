"""Exact time responses of FO transfer functions (convolution quadrature of G itself).

References: Mittag-Leffler closed forms (erfcx for alpha = 1/2, the integral representation
otherwise), python-control on integer-order systems, a Grünwald-Letnikov time-stepping solution
of the same FDE, measured convergence orders, exact shifts for delays.
"""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
from scipy.integrate import quad
from scipy.special import erfcx, gamma

from fracctl.errors import ConfigError
from fracctl.fotf import exp, s
from fracctl.fotf.loop import rhp_zero_count
from fracctl.fotf.timeresp import forced_response, impulse_response, step_response
from fracctl.polynomial import FOPolynomial


def ml_step(a: float, t: float) -> float:
    """Step response of 1/(s^a + 1), 0 < a < 1: 1 - E_a(-t^a) by its integral representation."""
    if t == 0:
        return 0.0
    k = math.sin(a * math.pi) / math.pi

    def f(r: float) -> float:
        den = r ** (2 * a) + 2 * r**a * math.cos(a * math.pi) + 1
        return r ** (a - 1) * math.exp(-r * t) / den

    val = quad(f, 0, 1, limit=200)[0] + quad(f, 1, np.inf, limit=200)[0]
    return 1.0 - k * val


def test_half_order_step_matches_erfcx_closed_form():
    t = np.linspace(0, 10, 10_000)
    r = step_response(1 / (s**0.5 + 1), t)
    err = np.abs(r.outputs - (1 - erfcx(np.sqrt(t))))
    assert err[t >= 0.1].max() < 1e-8
    assert isinstance(r, control.TimeResponseData)


@pytest.mark.parametrize("a", [0.3, 0.7, 0.9])
def test_step_matches_mittag_leffler(a):
    t = np.linspace(0, 5, 5001)
    y = step_response(1 / (s**a + 1), t).outputs
    for tk in (0.2, 1.0, 2.5, 5.0):
        k = int(round(tk / t[1]))
        assert abs(y[k] - ml_step(a, t[k])) < 1e-7


def test_power_law_step_is_exact_power():
    t = np.linspace(0, 2, 2001)
    y = step_response(1 / s**0.6, t).outputs
    exact = t**0.6 / gamma(1.6)
    assert np.abs(y - exact)[t >= 0.1].max() < 1e-9


def test_grunwald_letnikov_time_stepping_agrees_to_first_order():
    a, c, n, h = 0.8, 2.0, 4001, 1e-3
    g = np.ones(n)
    for j in range(1, n):
        g[j] = g[j - 1] * (1 - (a + 1) / j)
    y = np.zeros(n)
    for k in range(1, n):
        hist = np.dot(g[1 : k + 1], y[k - 1 :: -1][:k])
        y[k] = (1 - hist / h**a) / (1 / h**a + c)
    t = np.arange(n) * h
    cq = step_response(1 / (s**a + c), t).outputs
    diff = np.abs(cq - y)[t >= 0.5].max()
    assert diff < 2e-3  # GL is first order: about h
    assert diff > 1e-6  # and the two methods are really different


def test_measured_convergence_order_matches_bdf_order():
    G = 1 / (s**0.5 + 1)
    for p in (2, 3):
        errs, hs = [], []
        for n in (1001, 2001, 4001):
            t = np.linspace(0, 4, n)
            y = step_response(G, t, order=p).outputs
            k = np.searchsorted(t, 1.0)
            errs.append(abs(y[k] - (1 - erfcx(math.sqrt(t[k])))))
            hs.append(t[1])
        slope = np.polyfit(np.log(hs), np.log(errs), 1)[0]
        assert abs(slope - p) < 0.35, (p, slope)


@pytest.mark.parametrize(
    "num, den",
    [([1.0], [1.0, 0.4, 4.0]), ([2.0, 1.0], [1.0, 3.0, 2.0]), ([1.0, 0.0, 1.0], [1.0, 2.0, 5.0])],
)
def test_integer_order_against_python_control(num, den):
    sysc = control.tf(num, den)
    G = control.tf(num, den) * s**0  # mixes into the algebra: an FOTransferFunction
    t = np.linspace(0, 20, 4001)
    late = t >= 0.5
    ys = step_response(G, t).outputs
    assert np.abs(ys - control.step_response(sysc, t).outputs)[late].max() < 1e-7
    u = np.sin(1.3 * t) + 0.5
    yf = forced_response(G, t, u).outputs
    fine = np.linspace(0, 20, 40_001)  # python-control holds the input linearly: O(h^2)
    ref = control.forced_response(sysc, fine, np.sin(1.3 * fine) + 0.5).outputs[::10]
    assert np.abs(yf - ref)[late].max() < 1e-7
    if G.is_strictly_proper:
        yi = impulse_response(G, t).outputs
        assert np.abs(yi - control.impulse_response(sysc, t).outputs)[late].max() < 1e-7


def test_exact_delay_shift_on_and_off_the_grid():
    G = 1 / (s**2 + 0.4 * s + 4)
    t = np.linspace(0, 20, 4001)
    y0 = step_response(G, t).outputs
    y = step_response(G * exp(-0.5 * s), t).outputs
    m = 100  # 0.5 s / 5 ms
    assert np.array_equal(y[:m], np.zeros(m))
    assert np.allclose(y[m:], y0[: t.size - m], atol=1e-15)
    off = step_response(G * exp(-0.5013 * s), t).outputs
    tau = np.clip(t - 0.5013, 0, None)
    zeta, wd = 0.1, 2 * math.sqrt(0.99)
    osc = np.cos(wd * tau) + zeta / math.sqrt(0.99) * np.sin(wd * tau)
    exact = 0.25 * (1 - np.exp(-0.2 * tau) * osc)
    assert np.abs(off - exact)[t >= 0.6].max() < 1e-7
    assert np.all(off[t < 0.5013] == 0)


def test_unstable_plant_keeps_relative_accuracy():
    t = np.linspace(0, 20, 4001)
    y = step_response(1 / (s - 0.5), t).outputs
    exact = (np.exp(0.5 * t) - 1) / 0.5
    assert np.abs(y - exact).max() / exact.max() < 1e-6


def test_delayed_loop_against_high_order_pade():
    loop = (2 * exp(-0.2 * s) / (s + 1)).feedback()
    t = np.linspace(0, 20, 4001)
    y = step_response(loop, t).outputs
    num, den = control.pade(0.2, 10)
    pade = control.tf(num, den)
    ref = control.step_response(control.feedback(control.tf([2], [1, 1]) * pade), t)
    assert np.abs(y - ref.outputs)[t >= 1].max() < 1e-6
    assert abs(y[-1] - 2 / 3) < 1e-6
    assert loop.stability().stable


def test_delay_stability_against_critical_gain():
    # K e^{-s}/(s+1): phase crossover w + atan(w) = pi, w = 2.0288; K_crit = sqrt(1 + w^2) = 2.2618
    a = FOPolynomial.parse("s + 1")
    assert rhp_zero_count(a, FOPolynomial.parse("2.2"), 1.0).unstable_zeros == 0
    assert rhp_zero_count(a, FOPolynomial.parse("2.3"), 1.0).unstable_zeros == 2
    half = FOPolynomial.parse("s^0.5 - 1")  # zero at s = 1
    assert rhp_zero_count(half, FOPolynomial(()), 0.0).unstable_zeros == 1


def test_step_info_works_on_the_response():
    r = step_response(1 / (s**2 + 0.4 * s + 4), np.linspace(0, 100, 20_001))
    info = control.step_info(r.outputs, r.time)
    assert r.plot() is not None
    zeta, wn = 0.1, 2.0
    assert abs(info["Overshoot"] - 100 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2))) < 0.1
    assert abs(info["SteadyStateValue"] - 0.25) < 1e-6
    assert abs(info["PeakTime"] - math.pi / (wn * math.sqrt(1 - zeta**2))) < 0.01


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: step_response(s / (s**0.5 + 1), 1.0), "proper"),
        (lambda: step_response(1 / (s + 1), [0, 0.1, 0.3]), "uniformly spaced"),
        (lambda: step_response(1 / (s + 1), -1.0), "final time"),
        (lambda: step_response(1 / (s + 1), 1.0, order=7), "BDF order"),
        (lambda: exp(0.1 * s), "non-causal"),
        (lambda: exp(s**2), "real multiple"),
        (lambda: 1 / (s + 1) + exp(-0.1 * s) / (s + 2), "different delays"),
        (lambda: (1 / (s + 1)) / exp(-0.1 * s), "non-causal"),
    ],
)
def test_bad_input(call, match):
    with pytest.raises(ConfigError, match=match):
        call()


def test_zeros_dcgain_and_representations():
    G = (-2 * s**0.63 + 4) / (2 * s**3.501 + 3.8 * s**2.42 + 2.6 * s**1.798 + 2.5 * s**1.31 + 1.5)
    assert G.dcgain() == pytest.approx(4 / 1.5)
    z = (s**0.5 - 2).zeros()  # s^0.5 = 2 -> s = 4
    assert np.allclose(z, [4.0])
    assert (1 / s**0.5).dcgain() == math.inf and (s / (s + 1)).dcgain() == 0.0
    Gd = 1 / (0.8 * s**2.2 + 0.5 * s**0.9 + 1) * exp(-0.1 * s)
    assert "delay=0.1" in repr(Gd) and "exp(-0.1s)" in str(Gd)
    assert Gd._repr_latex_() == r"$$ \frac{1}{0.8s^{2.2} + 0.5s^{0.9} + 1}\, e^{-0.1s} $$"
    want = np.exp(-0.2j) / (0.8 * (2j) ** 2.2 + 0.5 * (2j) ** 0.9 + 1)
    assert abs(Gd(1j * 2.0) - want) < 1e-14
    assert Gd.with_delay(0.2).delay == pytest.approx(0.3)
    assert (Gd * exp(-0.4 * s)).delay == pytest.approx(0.5)
