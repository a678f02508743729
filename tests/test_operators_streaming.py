"""Streaming fractional operators (issue 3): full memory, short memory and the
sum-of-exponentials form, in NumPy and CasADi, against the whole-signal GL sum."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import IntegrationWarning, quad
from scipy.signal import fftconvolve

from fracctl.errors import ConfigError, FracctlError, OrderError
from fracctl.operators import (
    FullMemoryGL,
    ShortMemoryGL,
    SumOfExponentialsGL,
    fracdiff,
    gl_weights,
)

H = 2e-4  # the simulator's step


def full_gl(x: np.ndarray, a: float, h: float) -> np.ndarray:
    """Independent reference: exact GL weights, zero-padded FFT convolution."""
    return h ** (-a) * fftconvolve(x, gl_weights(a, x.size))[: x.size]


def test_signal(n: int, h: float) -> np.ndarray:
    t = np.arange(n) * h
    return 0.3 + np.sin(3 * t) + 0.5 * np.cos(17 * t) + 0.2 * t


test_signal.__test__ = False  # a helper, not a test


def stream(op, x):
    state = op.initial_state()
    out = np.empty(x.size)
    for k, xk in enumerate(x):
        state, out[k] = op.step(state, xk)
    return state, out


def casadi_run(op, x, chunk=1000):
    """Every step through the CasADi Function: a mapaccum over chunks of steps (as a compiled
    loop would), the state handed from chunk to chunk."""
    f = op.casadi_function("fo_step")
    state = op.initial_state()
    out = []
    accs = {}
    for lo in range(0, x.size, chunk):
        piece = x[lo : lo + chunk]
        if piece.size not in accs:
            accs[piece.size] = f.mapaccum("acc", piece.size, [0], [0])
        acc = accs[piece.size]
        states, y = acc(state, piece.reshape(1, -1))
        state = np.asarray(states)[:, -1]
        out.append(np.asarray(y).ravel())
    return np.concatenate(out)


# -- full and short memory -----------------------------------------------------------------------
@pytest.mark.parametrize("a", [-1.4, -0.5, 0.6, 1.3])
def test_full_memory_is_the_gl_sum(a):
    h = 1e-2
    x = test_signal(300, h)
    op = FullMemoryGL(a, h, n_steps=300)
    assert op.state_size == 300
    ref = fracdiff(x, a, h, kind="gl")
    np.testing.assert_allclose(op.run(x), ref, rtol=1e-12, atol=1e-12)
    state, y = stream(op, x)
    np.testing.assert_allclose(y, ref, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(state[:5], x[::-1][:5])  # newest sample first
    np.testing.assert_allclose(casadi_run(op, x), ref, rtol=1e-12, atol=1e-12)


def test_short_memory_truncates_the_sum_and_loses_the_integral():
    h, n, window = 1e-2, 400, 50
    x = test_signal(n, h)
    op = ShortMemoryGL(0.7, h, window=window)
    w = gl_weights(0.7, window + 1) * h**-0.7
    direct = np.array([w[: min(k, window) + 1] @ x[k::-1][: window + 1] for k in range(n)])
    np.testing.assert_allclose(op.run(x), direct, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(stream(op, x)[1], direct, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(casadi_run(op, x), direct, rtol=1e-12, atol=1e-12)
    # the half-integral of a constant grows like sqrt(t); a window of 0.5 s saturates
    ones = np.ones(n)
    full = FullMemoryGL(-0.5, h, n_steps=n).run(ones)
    short = ShortMemoryGL(-0.5, h, window=window).run(ones)
    exact = 2 * np.sqrt(np.arange(n) * h / np.pi)
    assert np.max(np.abs(full - exact)[1:]) < 0.05
    assert np.abs(short[-1] - exact[-1]) > 0.5


# -- sum of exponentials -------------------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("a", [0.6, 0.8])
def test_soe_matches_full_memory_over_1e5_steps(a):
    """The simulator's use: D^gamma at h = 2e-4 over 1e5 steps, NumPy and CasADi forms."""
    n = 100_000
    x = test_signal(n, H)
    op = SumOfExponentialsGL(a, H, n_steps=n)
    ref = full_gl(x, a, H)
    scale = np.max(np.abs(ref))
    y = op.run(x)
    dev = np.max(np.abs(y - ref))
    assert dev <= 1e-9 * scale
    assert dev <= op.error_bound * np.max(np.abs(x)) + 1e-13 * scale
    assert op.weight_error <= op.tol
    y_ca = casadi_run(op, x)
    assert np.max(np.abs(y_ca - ref)) <= 1e-9 * scale
    np.testing.assert_allclose(y_ca, y, rtol=0, atol=1e-12 * scale)
    # fixed state: L recent taps + p modes, cost independent of the horizon
    assert op.state_size == op.recent + op.n_modes < 64  # 16 taps + about 40 modes
    assert op.flops_per_step == 2 * (op.recent + 1) + 4 * op.n_modes


@pytest.mark.parametrize("a", [-1.6, -1.0, -0.7, -0.3, 0.3, 0.95, 1.0, 1.5, 2.0])
def test_soe_all_orders_against_full_memory(a):
    n = 6000
    h = 1e-3
    x = test_signal(n, h)
    op = SumOfExponentialsGL(a, h, n_steps=n, recent=8)
    ref = full_gl(x, a, h)
    scale = np.max(np.abs(ref))
    y = op.run(x)
    assert np.max(np.abs(y - ref)) <= op.error_bound * np.max(np.abs(x)) + 1e-12 * scale
    assert np.max(np.abs(y - ref)) <= 1e-9 * scale
    if float(a).is_integer() and a > 0:
        assert op.n_modes == 0  # (1 - z)^a is a polynomial: taps only
    m = 400  # step, run and CasADi agree sample by sample
    _, ys = stream(op, x[:m])
    np.testing.assert_allclose(ys, y[:m], rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(casadi_run(op, x[:m]), y[:m], rtol=0, atol=1e-12 * scale)


def test_soe_tolerance_controls_modes_and_error():
    loose = SumOfExponentialsGL(0.8, H, tol=1e-5, n_steps=20_000)
    tight = SumOfExponentialsGL(0.8, H, tol=1e-12, n_steps=20_000)
    assert loose.weight_error <= 1e-5 and tight.weight_error <= 1e-12
    assert loose.n_modes < tight.n_modes
    x = test_signal(20_000, H)
    ref = full_gl(x, 0.8, H)
    for op in (loose, tight):
        assert np.max(np.abs(op.run(x) - ref)) <= op.error_bound * np.max(np.abs(x)) + 1e-12
    # the measured weight error is real: exact tail weights vs the modes
    j = np.arange(tight.recent + 1, 20_001)
    modes = tight._coef @ np.exp(np.outer(np.log(tight._lam), j - tight.recent - 1))
    exact = gl_weights(0.8, 20_001)[j] * H**-0.8
    assert np.max(np.abs(modes - exact) / np.abs(exact)) <= 1e-12
    # fewer recent taps: more modes for the same tolerance
    assert SumOfExponentialsGL(0.8, H, recent=4, n_steps=20_000).n_modes > loose.n_modes


@pytest.mark.parametrize(("a", "recent"), [(0.8, 16), (-0.9, 16), (-1.7, 8), (0.8, 200)])
def test_soe_state_space_form_and_both_step_paths(a, recent):
    """step() (dense state-space form up to 160 states, structured beyond), the LTI matrices of
    state_space() and the vectorised run() are one operator."""
    h, n = 1e-3, 1500
    x = test_signal(n, h)
    op = SumOfExponentialsGL(a, h, n_steps=n, recent=recent)
    y = op.run(x)
    scale = np.max(np.abs(y))
    _, ys = stream(op, x)
    np.testing.assert_allclose(ys, y, rtol=0, atol=1e-12 * scale)
    A, B, C, D = op.state_space()
    assert A.shape == (op.state_size, op.state_size)
    assert np.max(np.abs(np.linalg.eigvals(A))) <= 1.0 + 1e-12  # modes decay, sums marginal
    s, yl = op.initial_state(), np.empty(n)
    for k, xk in enumerate(x):
        yl[k] = C @ s + D * xk
        s = A @ s + B * xk
    np.testing.assert_allclose(yl, y, rtol=0, atol=1e-12 * scale)


def test_casadi_function_on_sx_and_mx_symbols():
    op = SumOfExponentialsGL(0.6, H, n_steps=10_000)
    f = op.casadi_function("d_gamma")
    assert f.name() == "d_gamma"
    assert f.size_in(0) == (op.state_size, 1) and f.size_in(1) == (1, 1)
    assert f.size_out(0) == (op.state_size, 1) and f.size_out(1) == (1, 1)
    rng = np.random.default_rng(0)
    s0 = rng.normal(size=op.state_size)
    ns, y = op.step(s0, 0.37)
    for sym in (ca.SX, ca.MX):
        s = sym.sym("s", op.state_size)
        u = sym.sym("u")
        s1, y1 = f(s, u)
        s2, y2 = f(s1, 2 * u)  # nested inside a bigger expression
        g = ca.Function("g", [s, u], [s1, y1, y2])
        out = g(s0, 0.37)
        np.testing.assert_allclose(np.asarray(out[0]).ravel(), ns, rtol=1e-14, atol=1e-14)
        assert abs(float(out[1]) - y) < 1e-11 * max(1.0, abs(y))
        ns2, y_2 = op.step(ns, 0.74)
        assert abs(float(out[2]) - y_2) < 1e-11 * max(1.0, abs(y_2))


def test_soe_solves_the_relaxation_equation():
    """Implicit GL stepping of D^a (y - 1) = -y with the streaming SOE operator converges to
    the Mittag-Leffler solution E_a(-t^a) with first order."""
    a = 0.6

    def ml(t):
        def f(r):
            return r ** (a - 1) * np.exp(-r * t) / (r ** (2 * a) + 2 * r**a * np.cos(a * np.pi) + 1)

        with np.errstate(all="ignore"):
            import warnings

            with warnings.catch_warnings():
                warnings.simplefilter("ignore", IntegrationWarning)
                v = quad(f, 0, 1, limit=200)[0] + quad(f, 1, np.inf, limit=200)[0]
        return np.sin(a * np.pi) / np.pi * v

    exact = ml(1.0)
    errs = []
    for n in (250, 500, 1000):
        h = 1.0 / n
        op = SumOfExponentialsGL(a, h, n_steps=n + 1, recent=4)
        w0 = h**-a
        state = op.initial_state()
        for _ in range(n + 1):
            _, history = op.step(state, 0.0)  # h^-a sum_{j>=1} w_j z_{k-j}
            z = -(1.0 + history) / (1.0 + w0)  # z = y - 1
            state, _ = op.step(state, z)
        errs.append(abs(1.0 + z - exact))
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all((orders > 0.85) & (orders < 1.2)), errs


def test_operators_are_frozen_descriptions():
    op = SumOfExponentialsGL(0.8, H, n_steps=1000)
    with pytest.raises(AttributeError):
        op.alpha = 0.5  # type: ignore[misc]
    assert op == SumOfExponentialsGL(0.8, H, n_steps=1000)
    assert "SumOfExponentialsGL(alpha=0.8" in repr(op)
    s = op.initial_state()
    assert s.shape == (op.state_size,) and not s.any()


# -- bad input -----------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("build", "error", "match"),
    [
        (lambda: SumOfExponentialsGL(0.0, H), OrderError, r"alpha must be in \(-2, 2\].*got 0.0"),
        (lambda: SumOfExponentialsGL(2.2, H), OrderError, "got 2.2"),
        (lambda: FullMemoryGL(-2.0, H, 10), OrderError, "got -2.0"),
        (lambda: SumOfExponentialsGL(0.5, 0.0), ConfigError, r"h \(the grid step\) must be > 0"),
        (lambda: ShortMemoryGL(0.5, -1.0, 10), ConfigError, "must be > 0; got -1.0"),
        (lambda: SumOfExponentialsGL(0.5, H, tol=0.0), ConfigError, r"tol must be in \(0, 1\)"),
        (lambda: SumOfExponentialsGL(0.5, H, tol=1.0), ConfigError, "got 1.0"),
        (
            lambda: SumOfExponentialsGL(0.5, H, tol=1e-30, n_steps=500),
            ConfigError,
            "does not reach tol = 1e-30 over a horizon of 500 steps",
        ),
        (lambda: SumOfExponentialsGL(0.5, H, recent=1), ConfigError, "recent .* >= 2; got 1"),
        (lambda: SumOfExponentialsGL(0.5, H, n_steps=0), ConfigError, "n_steps .* >= 1; got 0"),
        (lambda: ShortMemoryGL(0.5, H, 2.5), ConfigError, "window .* integer >= 1; got 2.5"),
        (lambda: FullMemoryGL(0.5, H, True), ConfigError, "n_steps must be an integer"),
        (lambda: FullMemoryGL(0.5, H, 5).run([1.0, np.nan]), ConfigError, "must be finite"),
        (lambda: SumOfExponentialsGL(0.5, H, n_steps=9).run(np.ones((2, 2))), FracctlError, "1-D"),
    ],
)
def test_bad_input(build, error, match):
    with pytest.raises(error, match=match):
        build()
