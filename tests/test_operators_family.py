"""SOEFamily: one fixed-shape sum-of-exponentials operator whose order is a runtime input,
checked against the exact GL weights and a full-memory GL sum (zero-padded FFT)."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from scipy.signal import fftconvolve

from fracctl.errors import ConfigError, OrderError
from fracctl.operators import SOEFamily, SumOfExponentialsGL, gl_weights

H = 2e-4
N = 100_000


def direct_weights(modes, recent: int, j: np.ndarray) -> np.ndarray:
    """Independent evaluation of the SOE weights: sum_i c_i lambda_i^(j - L - 1) by powers."""
    return np.power(modes.lam[None, :], (j - recent - 1)[:, None]) @ modes.coef


@pytest.mark.parametrize("recent,n_steps,tol", [(16, N, 1e-10), (8, 6000, 1e-8)])
def test_every_order_has_the_same_shape_and_meets_tol(recent, n_steps, tol):
    fam = SOEFamily(H, tol=tol, n_steps=n_steps, recent=recent)
    orders = np.concatenate([[1e-4, 0.001, 0.5, 0.999, 0.9999],
                             np.random.default_rng(3).uniform(0, 1, 12)])
    j = np.unique(np.geomspace(recent + 1, n_steps, 400).astype(int))
    for a in orders:
        modes = fam.modes(a)
        assert modes.lam.size == fam.n_modes and modes.coef.size == fam.n_modes
        assert fam.params(a).size == fam.n_params == recent + 1 + 2 * fam.n_modes
        exact = gl_weights(a, n_steps + 1)[j]
        rel = np.max(np.abs(direct_weights(modes, recent, j) - exact) / np.abs(exact))
        assert rel <= tol, (a, rel)
        assert modes.rel_error <= tol
        np.testing.assert_array_equal(modes.taps, gl_weights(a, recent + 1))


def test_mode_count_is_close_to_the_single_order_operator():
    fam = SOEFamily(H, n_steps=N)
    single = max(SumOfExponentialsGL(a, H, n_steps=N).n_modes for a in (0.2, 0.5, 0.8))
    assert single <= fam.n_modes <= single + 8


@pytest.mark.slow
@pytest.mark.parametrize("a", [0.37, 0.8])
def test_one_casadi_function_serves_every_order(a):
    """Streaming 1e5 steps with the runtime parameters of order a matches full-memory GL."""
    fam = SOEFamily(H, n_steps=N)
    f = fam.casadi_function()
    t = np.arange(N) * H
    x = 0.3 + np.sin(3 * t) + 0.5 * np.cos(17 * t) + 0.2 * t
    ref = H ** (-a) * fftconvolve(x, gl_weights(a, N))[:N]
    scale = np.max(np.abs(ref))
    acc = f.mapaccum("acc", 1000, [0], [0])
    theta = fam.params(a)
    state = np.zeros(fam.state_size)
    out = []
    for lo in range(0, N, 1000):
        states, y = acc(state, x[lo : lo + 1000].reshape(1, -1), theta)
        state = np.asarray(states)[:, -1]
        out.append(np.asarray(y).ravel())
    y_ca = np.concatenate(out)
    assert np.max(np.abs(y_ca - ref)) <= 1e-9 * scale
    op = fam.operator(a)
    np.testing.assert_allclose(op.run(x), y_ca, rtol=0, atol=1e-12 * scale)
    assert np.max(np.abs(y_ca - ref)) <= op.error_bound * np.max(np.abs(x)) + 1e-13 * scale


def test_operator_step_agrees_with_casadi_and_symbolic_theta():
    fam = SOEFamily(1e-3, n_steps=2000, recent=4)
    op = fam.operator(0.45)
    f = fam.casadi_function()
    s_np, s_ca = op.initial_state(), np.zeros(fam.state_size)
    for xk in np.cos(np.arange(50) * 0.3):
        s_np, y_np = op.step(s_np, xk)
        s_ca, y_ca = f(s_ca, xk, fam.params(0.45))
        assert abs(float(y_ca) - y_np) <= 1e-12 * max(1.0, abs(y_np))
    th = ca.SX.sym("th", fam.n_params)
    s = ca.SX.sym("s", fam.state_size)
    nxt, y = f(s, 1.0, th)
    assert nxt.shape == (fam.state_size, 1) and ca.depends_on(y, th)


@pytest.mark.parametrize("bad", [0.0, 1.0, -0.2, 1.3])
def test_orders_outside_the_open_unit_interval_are_refused(bad):
    with pytest.raises(OrderError, match=r"alpha must be in \(0, 1\) for a runtime-order"):
        SOEFamily(H, n_steps=1000).params(bad)


def test_bad_settings_and_foreign_modes_are_refused():
    with pytest.raises(ConfigError, match="recent .* >= 2; got 1"):
        SOEFamily(H, recent=1)
    with pytest.raises(ConfigError, match="sum-of-exponentials memory does not reach tol"):
        SOEFamily(H, tol=1e-15, n_steps=500).modes(0.5)
    modes = SOEFamily(H, n_steps=1000).modes(0.5)
    with pytest.raises(ConfigError, match="modes must be those of alpha = 0.6"):
        SumOfExponentialsGL(0.6, H, n_steps=1000, modes=modes)
