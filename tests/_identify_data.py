"""Test data for identification, made by a method independent of the one that fits.

:func:`gl_response` solves the FDE ``sum_i a_i D^alpha_i y + y = K u(t - L)`` (zero initial
state) by implicit Grünwald-Letnikov time stepping on a grid ``r`` times finer than the
record, the input held between the record's samples, and removes the scheme's first-order
error by Richardson extrapolation over the grids ``r`` and ``2r``; the fit simulates with the
convolution quadrature of G itself (fracctl.fotf.cq). :func:`heat_rod` is a thermal plant
that no template contains: a rod heated at one end, read by a sensor inside it (the heat
equation by the method of lines), quantised like a laboratory thermometer.
"""

from __future__ import annotations

import numpy as np


def _gl_weights(alpha: float, n: int) -> np.ndarray:
    w = np.empty(n)
    w[0] = 1.0
    for j in range(1, n):
        w[j] = w[j - 1] * (1.0 - (alpha + 1.0) / j)
    return w


def _gl_solve(terms, K, L, t, u, r):
    h = (t[1] - t[0]) / r
    n = (t.size - 1) * r + 1
    shift = int(round(L / h))
    assert abs(shift * h - L) < 1e-9 * max(1.0, L), "the delay must lie on the fine grid"
    # held input u_k on [t_k, t_k+1), taken left-continuous on the grid (backward-Euler-like
    # GL applies a jump one fine step late: an O(h) error that the extrapolation removes)
    uf = np.concatenate([[0.0], np.repeat(u, r)[: n - 1]])
    ud = np.zeros(n)
    ud[shift:] = uf[: n - shift]
    ws = [(a * h ** -al, _gl_weights(al, n)) for a, al in terms]
    diag = 1.0 + sum(c for c, _ in ws)
    y = np.zeros(n)
    for k in range(1, n):
        acc = K * ud[k]
        for c, w in ws:
            acc -= c * np.dot(w[1 : k + 1], y[k - 1 :: -1][:k])
        y[k] = acc / diag
    return y[::r]


def gl_response(terms, K, L, t, u, r=8):
    """Response of ``K exp(-L s) / (sum a s^alpha + 1)`` (``terms`` = [(a, alpha), ...]) to
    the held input ``u`` at the uniform times ``t``, Richardson-extrapolated GL."""
    y1 = _gl_solve(terms, K, L, t, u, r)
    y2 = _gl_solve(terms, K, L, t, u, 2 * r)
    return 2.0 * y2 - y1


def prbs(n: int, period: int, seed: int) -> np.ndarray:
    """A pseudo-random binary sequence of +-1 held ``period`` samples at least (seeded)."""
    rng = np.random.default_rng(seed)
    levels = np.where(rng.random(n // period + 1) < 0.5, -1.0, 1.0)
    levels[0] = 1.0
    return np.repeat(levels, period)[:n]


def heat_rod(n: int = 1000, dt: float = 1.0, quantum: float = 0.3, seed: int = 0,
             rise: float = 30.0, sensor: float = 0.25):
    """A heater step test that no template contains: a rod (the heat equation, 40 cells,
    implicit Euler in 20 sub-steps a sample) with heat loss along it, heated at one end from
    t = 10 s, read at the relative depth ``sensor``; the rise scaled to ``rise`` degC at the
    end, 0.05 degC sensor noise, quantised to ``quantum`` like a laboratory thermometer.
    Returns times [s], heater power [%] and temperature [degC]."""
    m, sub = 40, 20
    dx = 1.0 / m
    kappa, loss = 1.0 / 600.0, 1.0 / 400.0  # diffusion over the rod, loss [1/s]
    lap = -2.0 * np.eye(m) + np.eye(m, k=1) + np.eye(m, k=-1)
    lap[0, 0] = lap[-1, -1] = -1.0  # insulated ends; the heater's flux enters cell 0
    h = dt / sub
    step = np.linalg.inv(np.eye(m) - h * (kappa / dx**2 * lap - loss * np.eye(m)))
    t = np.arange(n) * dt
    u = np.where(t >= 10.0, 50.0, 0.0)
    x = np.zeros(m)
    y = np.empty(n)
    k_sensor = int(sensor * m)
    for k in range(n):
        y[k] = x[k_sensor]
        b = np.zeros(m)
        b[0] = u[k] / dx
        for _ in range(sub):
            x = step @ (x + h * b)
    y *= rise / y[-1]
    rng = np.random.default_rng(seed)
    y = 22.0 + y + 0.05 * rng.standard_normal(n)
    return t, u, quantum * np.round(y / quantum)
