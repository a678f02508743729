"""Whole-signal fractional operators (issue 3): closed forms, convergence orders, limits,
Caputo conventions, Mittag-Leffler solutions, causality (circular-convolution regression) and
bad input."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from _standins import eoc
from scipy.integrate import IntegrationWarning, quad
from scipy.special import binom, rgamma

from fracctl.errors import ConfigError, DimensionError, FracctlError, OrderError
from fracctl.operators import bdf2_weights, fracdiff, gl_weights


def power_derivative(p: float, a: float, t: np.ndarray) -> np.ndarray:
    """Closed form D^a t^p = Gamma(p+1) / Gamma(p+1-a) t^(p-a) (RL, lower terminal 0)."""
    with np.errstate(divide="ignore"):
        return math.gamma(p + 1.0) * rgamma(p + 1.0 - a) * t ** (p - a)


def mittag_leffler_neg(a: float, t: np.ndarray) -> np.ndarray:
    """E_a(-t^a) for 0 < a < 1 from its completely monotone integral representation

    E_a(-t^a) = sin(a pi)/pi int_0^inf r^(a-1) exp(-r t) / (r^(2a) + 2 r^a cos(a pi) + 1) dr,

    cross-checked against the power series in ``test_mittag_leffler_evaluation``.
    """
    out = np.empty(np.size(t))
    for i, ti in enumerate(np.atleast_1d(t)):
        if ti == 0.0:
            out[i] = 1.0
            continue

        def f(r, ti=ti):
            return (
                r ** (a - 1) * np.exp(-r * ti) / (r ** (2 * a) + 2 * r**a * np.cos(a * np.pi) + 1)
            )

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", IntegrationWarning)
            v1 = quad(f, 0.0, 1.0, limit=200, epsabs=1e-15, epsrel=1e-13)[0]
            v2 = quad(f, 1.0, np.inf, limit=200, epsabs=1e-15, epsrel=1e-13)[0]
        out[i] = np.sin(a * np.pi) / np.pi * (v1 + v2)
    return out


def mittag_leffler_series(a: float, z: np.ndarray, terms: int = 150) -> np.ndarray:
    k = np.arange(terms)
    return np.array([np.sum(zi**k * rgamma(a * k + 1.0)) for zi in np.atleast_1d(z)])


def grid(n: int) -> tuple[np.ndarray, float]:
    t = np.linspace(0.0, 1.0, n)
    return t, float(t[1])


# -- weights -----------------------------------------------------------------------------------
@pytest.mark.parametrize("a", [-1.7, -0.5, 0.3, 0.8, 1.4, 2.0])
def test_gl_weights_are_signed_binomials(a):
    j = np.arange(60)
    np.testing.assert_allclose(gl_weights(a, 60), (-1.0) ** j * binom(a, j), rtol=1e-12, atol=1e-15)


def test_gl_weights_compose_like_powers_of_one_minus_z():
    # (1 - z)^0.3 (1 - z)^0.5 = (1 - z)^0.8 and (1 - z)^0.6 (1 - z)^-0.6 = 1
    n = 400
    np.testing.assert_allclose(
        np.convolve(gl_weights(0.3, n), gl_weights(0.5, n))[:n], gl_weights(0.8, n), atol=1e-14
    )
    ident = np.convolve(gl_weights(0.6, n), gl_weights(-0.6, n))[:n]
    np.testing.assert_allclose(ident, np.eye(1, n)[0], atol=1e-14)


def test_bdf2_weights_integer_and_composed_orders():
    np.testing.assert_allclose(bdf2_weights(1.0, 6), [1.5, -2.0, 0.5, 0, 0, 0], atol=1e-15)
    np.testing.assert_allclose(
        bdf2_weights(2.0, 6),
        np.convolve([1.5, -2.0, 0.5], [1.5, -2.0, 0.5]).tolist() + [0],
        atol=1e-14,
    )
    n = 300
    np.testing.assert_allclose(
        np.convolve(bdf2_weights(0.35, n), bdf2_weights(0.45, n))[:n],
        bdf2_weights(0.8, n),
        atol=1e-13,
    )


# -- convergence against closed forms ------------------------------------------------------------
@pytest.mark.parametrize("a", [-1.6, -0.5, 0.3, 0.8, 1.5, 1.9])
@pytest.mark.parametrize("p", [2.7, 3.0])
def test_bdf2_second_order_against_closed_form(a, p):
    errs = []
    for n in (201, 401, 801):
        t, h = grid(n)
        y = fracdiff(t**p, a, h, kind="rl", scheme="bdf2")
        m = t >= 0.25
        errs.append(np.max(np.abs(y - power_derivative(p, a, t))[m]))
    assert 1.9 < eoc(errs) < 2.2, errs
    assert errs[-1] < 3e-5


@pytest.mark.parametrize("a", [-0.7, 0.4, 0.8, 1.3])
def test_gl_first_order_against_closed_form(a):
    errs = []
    for n in (201, 401, 801):
        t, h = grid(n)
        y = fracdiff(t**2, a, h, kind="gl")
        errs.append(np.max(np.abs(y - power_derivative(2.0, a, t))[t >= 0.25]))
    assert 0.95 < eoc(errs) < 1.1, errs


@pytest.mark.parametrize("a", [-1.3, -0.4, 0.5, 0.8, 1.6])
def test_bdf2_is_exact_for_its_correction_polynomials(a):
    t, h = grid(300)
    for d, powers in ((1, (0.0, 1.0)), (2, (0.0, 1.0, 2.0))):
        for p in powers:
            y = fracdiff(t**p, a, h, correction=d)
            ref = power_derivative(p, a, t)
            np.testing.assert_allclose(y[1:], ref[1:], rtol=1e-10, atol=1e-11)


def test_max_error_over_all_samples_converges_for_the_benchmark_signal():
    # D^0.8 t^2: correction 1 leaves O(h^(2 - 0.8)) at t ~ h, second order beyond
    errs = []
    for n in (1001, 2001, 4001):
        t, h = grid(n)
        errs.append(np.max(np.abs(fracdiff(t**2, 0.8, h) - power_derivative(2.0, 0.8, t))))
    assert 1.1 < eoc(errs) < 1.35, errs
    # correction 2 is exact for t^2 and second order over all samples for t^3
    errs3 = []
    for n in (1001, 2001, 4001):
        t, h = grid(n)
        y = fracdiff(t**3, 0.8, h, correction=2)
        errs3.append(np.max(np.abs(y - power_derivative(3.0, 0.8, t))))
    assert 1.9 < eoc(errs3) < 2.1, errs3


def test_uncorrected_bdf2_is_only_first_order_for_a_constant():
    errs = []
    for n in (201, 401, 801):
        t, h = grid(n)
        y = fracdiff(np.ones(n), 0.5, h, correction=-1)
        errs.append(np.max(np.abs(y - power_derivative(0.0, 0.5, t))[t >= 0.25]))
    assert 0.9 < eoc(errs) < 1.1


def test_multichannel_along_axis():
    t, h = grid(257)
    x = np.stack([t**2, np.sin(3 * t), 1 + t], axis=0)  # (3, N), time last
    y = fracdiff(x, 0.7, h)
    for i in range(3):
        np.testing.assert_allclose(y[i], fracdiff(x[i], 0.7, h), rtol=1e-13, atol=1e-13)
    y0 = fracdiff(x.T, 0.7, h, axis=0)
    np.testing.assert_allclose(y0, y.T, rtol=1e-13, atol=1e-13)


# -- limits --------------------------------------------------------------------------------------
def test_order_to_one_and_to_zero():
    t, h = grid(2001)
    x = np.sin(2 * t) + t**2
    dx = 2 * np.cos(2 * t) + 2 * t
    d1 = fracdiff(x, 1.0, h)
    # BDF2 with a corrected start: the slope of the linear interpolant at t = h (O(h)), then
    # second order
    assert abs(d1[1] - dx[1]) < 2 * h
    np.testing.assert_allclose(d1[2:], dx[2:], atol=2e-6)
    for eps in (1e-4, 1e-6):
        assert np.max(np.abs(fracdiff(x, 1.0 - eps, h) - d1)[1:]) < 20 * eps
        assert np.max(np.abs(fracdiff(x, 1.0 + eps, h) - d1)[1:]) < 20 * eps
        for sign in (1.0, -1.0):
            y = fracdiff(x, sign * eps, h)
            assert np.max(np.abs(y - x)[1:]) < 20 * eps


def test_order_two_is_the_second_derivative_and_minus_one_the_integral():
    t, h = grid(2001)
    x = np.exp(t)
    # the second derivative needs the quadratic start (correction 2) to be right at t = h
    np.testing.assert_allclose(fracdiff(x, 2.0, h, correction=2)[1:], np.exp(t)[1:], atol=2 * h)
    np.testing.assert_allclose(fracdiff(x, 2.0, h)[4:], np.exp(t)[4:], atol=5e-5)
    np.testing.assert_allclose(fracdiff(x, -1.0, h), np.exp(t) - 1, atol=1e-7)


# -- Caputo --------------------------------------------------------------------------------------
@pytest.mark.parametrize("scheme", ["bdf2", "gl"])
def test_caputo_removes_the_initial_values(scheme):
    t, h = grid(2001)
    tol = 2e-6 if scheme == "bdf2" else 2e-3
    # 0 < a < 1: D_C^a (3 + t^2) = 2 t^(2-a) / Gamma(3-a); RL keeps 3 t^-a / Gamma(1-a)
    a = 0.6
    x = 3 + t**2
    c = fracdiff(x, a, h, kind="caputo", scheme=scheme)
    err = np.abs(c - power_derivative(2.0, a, t))
    assert np.max(err[t >= 0.05]) < tol
    assert np.max(err) < (2e-5 if scheme == "bdf2" else 2e-3)  # O(h^(2 - a)) at t ~ h
    r = fracdiff(x, a, h, kind="rl", scheme=scheme)
    ref = 3 * power_derivative(0.0, a, t) + power_derivative(2.0, a, t)
    assert np.max(np.abs(r - ref)[t >= 0.25]) < tol
    # 1 < a < 2: D_C^a (1 + 2t + t^3) = 6 t^(3-a) / Gamma(4-a)
    a = 1.4
    x = 1 + 2 * t + t**3
    c = fracdiff(x, a, h, kind="caputo", scheme=scheme)
    assert np.max(np.abs(c - power_derivative(3.0, a, t))[t >= 0.05]) < 5 * tol
    # integrals: Caputo and RL coincide
    np.testing.assert_array_equal(
        fracdiff(x, -0.5, h, kind="caputo", scheme=scheme),
        fracdiff(x, -0.5, h, kind="rl", scheme=scheme),
    )


def test_mittag_leffler_evaluation():
    for a in (0.3, 0.7):
        t = np.array([0.05, 0.4, 1.0, 1.7])
        np.testing.assert_allclose(
            mittag_leffler_neg(a, t), mittag_leffler_series(a, -(t**a)), rtol=1e-11
        )
    t = np.array([0.3, 1.2])  # a = 1/2: E_1/2(-sqrt t) = exp(t) erfc(sqrt t)
    from scipy.special import erfcx

    np.testing.assert_allclose(mittag_leffler_neg(0.5, t), erfcx(np.sqrt(t)), rtol=1e-12)


@pytest.mark.slow
@pytest.mark.parametrize("a", [0.3, 0.6, 0.9])
def test_mittag_leffler_solves_relaxation(a):
    """y = E_a(-t^a) solves D_C^a y = -y: the residual converges with order 1 + a (the t^a
    term of y limits it), for t away from 0."""
    errs = []
    fine = mittag_leffler_neg(a, grid(401)[0])  # nested grids: evaluate once, subsample
    for step in (4, 2, 1):
        t, h = grid(400 // step + 1)
        y = fine[::step]
        errs.append(np.max(np.abs(fracdiff(y, a, h, kind="caputo") + y)[t >= 0.25]))
    assert eoc(errs) > 1 + a - 0.15, errs
    assert errs[-1] < 3e-4


# -- causality: the regression test for a circular (non-padded) FFT ------------------------------
def _direct_gl(x, a, h):
    w = gl_weights(a, x.size)
    return h ** (-a) * np.array([w[: k + 1] @ x[k::-1] for k in range(x.size)])


def _circular_gl(x, a, h):  # the differint bug: N-point FFT product, no zero padding
    w = gl_weights(a, x.size)
    return h ** (-a) * np.real(np.fft.ifft(np.fft.fft(w) * np.fft.fft(x)))


@pytest.mark.parametrize("scheme", ["gl", "bdf2"])
def test_no_circular_convolution(scheme):
    t, h = grid(600)
    x = t**2 + np.cos(5 * t)
    y = fracdiff(x, 0.8, h, scheme=scheme)
    # causal: the first m outputs depend on the first m samples only
    for m in (5, 77, 300):
        np.testing.assert_allclose(
            y[:m], fracdiff(x[:m], 0.8, h, scheme=scheme), rtol=1e-11, atol=1e-11
        )
    if scheme == "gl":
        direct = _direct_gl(x, 0.8, h)
        np.testing.assert_allclose(y, direct, rtol=1e-12, atol=1e-10)
        # the same check fails on the circular product
        assert np.max(np.abs(_circular_gl(x, 0.8, h) - direct)) > 1.0


def test_circular_bug_is_large_on_the_benchmark_signal():
    t, h = grid(10_000)
    x = t**2
    exact = power_derivative(2.0, 0.8, t)
    assert np.max(np.abs(fracdiff(x, 0.8, h, kind="gl") - exact)) < 1e-3
    assert np.max(np.abs(_circular_gl(x, 0.8, h) - exact)) > 10.0


# -- bad input -----------------------------------------------------------------------------------
X = np.linspace(0, 1, 50) ** 2


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"alpha": 0.0}, OrderError, r"alpha must be in \(-2, 2\] and nonzero.*got 0.0"),
        ({"alpha": 2.5}, OrderError, r"alpha must be in \(-2, 2\].*got 2.5"),
        ({"alpha": -2.0}, OrderError, r"got -2.0"),
        ({"alpha": float("nan")}, OrderError, "alpha must be finite"),
        ({"alpha": "0.5"}, OrderError, "alpha must be a real number"),
        ({"h": 0.0}, ConfigError, r"h \(the grid step\) must be > 0; got 0.0"),
        ({"h": -1e-3}, ConfigError, "must be > 0"),
        ({"x": np.r_[X[:10], np.nan]}, ConfigError, "x .* must be finite; got nan at index"),
        ({"x": np.r_[X[:10], np.inf]}, ConfigError, "must be finite; got inf"),
        ({"x": 3.0}, DimensionError, "at least one dimension"),
        ({"x": X[:1]}, DimensionError, "at least 2 samples .*bdf2.*got 1"),
        ({"x": X[:2], "alpha": 1.5, "kind": "caputo"}, DimensionError, "at least 4 samples"),
        ({"x": X[:2], "correction": 2}, DimensionError, "at least 3 samples"),
        ({"kind": "hadamard"}, ConfigError, "kind must be one of gl, rl, caputo; got 'hadamard'"),
        ({"scheme": "l1"}, ConfigError, "scheme must be one of gl, bdf2; got 'l1'"),
        ({"correction": 3}, ConfigError, "correction must be one of -1, 0, 1, 2; got 3"),
        ({"correction": 1.0}, ConfigError, "correction must be one of"),
    ],
)
def test_bad_input(kwargs, error, match):
    args = {"x": X, "alpha": 0.5, "h": 0.02} | kwargs
    with pytest.raises(error, match=match) as info:
        fracdiff(**args)
    assert isinstance(info.value, FracctlError)
