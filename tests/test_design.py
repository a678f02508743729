"""fracctl.design: inner-loop modes, true joint loops, design check (notes sections 4, 5)."""

from __future__ import annotations

import math
from dataclasses import replace

import control
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq
from scipy.signal import find_peaks

from fracctl.errors import ConfigError, FracctlError
from fracctl.fjedr import design as an
from fracctl.fotf import as_fotf, s
from fracctl.polynomial import FOPolynomial

# The paper's motor (section 7) and joint 1 at the centre of the reference circle
PLANT = an.JointPlant(R=1.6, L=1e-3, k_m=0.26, k_b=0.26, J_m=2e-4, B_m=1e-3, K=500.0, r=0.02,
                      d=12.985)
SIM2 = an.InnerGains(c1=10.0, rho=2.0, epsilon=0.2, R_hat=0.9 * 1.6, kb_hat=0.9 * 0.26)
SIM1 = replace(SIM2, c1=50.0)
OUTER1 = an.OuterGains(kd=70.0, kp=1400.0, ki=2000.0, gamma=0.8)


def _quartic(p, g):
    """Characteristic quartic written out by hand (module docstring (a))."""
    a, dR = g.rho / g.epsilon, p.R - g.R_hat
    return np.array([
        p.L * p.J_m,
        p.L * p.B_m + dR * p.J_m,
        p.L * p.r**2 * p.K + dR * p.B_m + p.k_m * p.k_b,
        dR * p.r**2 * p.K + p.k_m * (g.kb_hat * g.c1 + a),
        p.k_m * a * g.c1,
    ])


def _hurwitz_stable(c):
    a4, a3, a2, a1, a0 = c
    return bool(min(c) > 0 and a3 * a2 - a4 * a1 > 0 and a3 * a2 * a1 - a4 * a1**2 - a3**2 * a0 > 0)


def test_electromechanical_frequency_is_581():
    assert an.electromechanical_frequency(PLANT) == pytest.approx(581.3777, abs=1e-4)
    assert math.sqrt(0.26**2 / (1e-3 * 2e-4)) == pytest.approx(PLANT.electromechanical_frequency)


@pytest.mark.parametrize("ratio", [0.0, 0.5, 0.8, 0.9, 0.95, 1.0, 1.1])
@pytest.mark.parametrize("gains", [SIM1, SIM2, replace(SIM2, rho=4.0, epsilon=0.1)])
def test_inner_loop_eigenvalues_are_the_quartic_roots_and_obey_hurwitz(ratio, gains):
    g = replace(gains, R_hat=ratio * PLANT.R)
    loop = an.inner_loop(PLANT, g)
    roots = np.roots(_quartic(PLANT, g))
    np.testing.assert_allclose(np.sort_complex(loop.eigenvalues), np.sort_complex(roots),
                               rtol=1e-8)
    np.testing.assert_allclose(an.inner_loop_polynomial(PLANT, g), _quartic(PLANT, g))
    assert loop.stable == _hurwitz_stable(_quartic(PLANT, g))
    em = loop.electromechanical
    assert em.damping == pytest.approx(-em.value.real / abs(em.value))
    if ratio >= 0.8:  # (with a large R - R_hat the electrical pole is real: no 92 Hz pair)
        assert em.natural_frequency == pytest.approx(581.38, rel=0.07)  # the 92 Hz mode


def test_inner_loop_unstable_for_r_hat_at_or_above_r():
    """Notes section 5: with R_hat >= R the electromechanical pair is in the right half plane."""
    for ratio in (1.0, 1.05, 1.2, 1.5):
        for c1 in (10.0, 50.0):
            for rho, eps in ((1.0, 0.2), (2.0, 0.2), (4.0, 0.1), (2.0, 0.5)):
                for kb_hat in (0.9 * 0.26, 0.26):
                    g = an.InnerGains(c1=c1, rho=rho, epsilon=eps, R_hat=ratio * 1.6,
                                      kb_hat=kb_hat)
                    em = an.inner_loop(PLANT, g).electromechanical
                    assert em.value.real > 0 and em.damping < 0, (ratio, c1, rho, eps, kb_hat)


def test_paper_figures_of_the_electromechanical_mode():
    em2 = an.inner_loop(PLANT, SIM2).electromechanical            # paper-sim2 inner loop
    assert em2.value.real == pytest.approx(-58.30, abs=0.01)
    assert em2.value.imag == pytest.approx(574.78, abs=0.01)
    assert em2.damping == pytest.approx(0.1009, abs=1e-4)
    em1 = an.inner_loop(PLANT, SIM1).electromechanical            # paper-sim1 (c1 = 50)
    assert em1.damping == pytest.approx(0.0693, abs=1e-4)
    exact = an.inner_loop(PLANT, replace(SIM2, R_hat=1.6)).electromechanical
    assert exact.value.real == pytest.approx(21.07, abs=0.01) and exact.damping < 0


def test_damping_sweeps_cross_zero_where_hurwitz_says():
    ratios = np.linspace(0.8, 1.1, 31)
    sw = an.inner_loop_sweep(PLANT, SIM2, "R_hat_ratio", ratios)
    assert np.all(np.diff(sw.damping) < 0)  # less damping as R_hat approaches and passes R

    def delta3(r):
        a4, a3, a2, a1, a0 = _quartic(PLANT, replace(SIM2, R_hat=r * PLANT.R))
        return a3 * a2 * a1 - a4 * a1**2 - a3**2 * a0

    critical = brentq(delta3, 0.8, 1.1)
    crossing = np.interp(0.0, sw.damping[::-1], ratios[::-1])
    assert crossing == pytest.approx(critical, abs=2e-3)
    assert 0.9 < critical < 1.0
    # larger rho/epsilon and c1 take damping away (notes section 5)
    for name, values in (("rho", [1.0, 2.0, 3.0, 4.0]), ("c1", [5.0, 10.0, 50.0, 100.0]),
                         ("epsilon", [0.4, 0.2, 0.1])):
        zeta = an.inner_loop_sweep(PLANT, SIM2, name, values).damping
        assert np.all(np.diff(zeta) < 0), (name, zeta)


# --------------------------------------------------------------------------- simulation


def _nonlinear_joint(R_hat, *, gravity, T, dI, kb_hat=0.234, c1=10.0, rho=2.0, eps=0.2,
                     v_max=40.0, q0=0.3, n=20000):
    """Single joint from the paper's equations (6)-(8), (13), (20), (23), with sat and limiter.

    Set point theta_d constant; the link is a pendulum (joint 1 with link 2 folded, gravity
    m g l cos q) on its spring; started at the equilibrium with the current perturbed by dI.
    """
    R, L, km, kb, Jm, Bm, K, r, d = (PLANT.R, PLANT.L, PLANT.k_m, PLANT.k_b, PLANT.J_m,
                                     PLANT.B_m, PLANT.K, PLANT.r, PLANT.d)
    mgl = (15 * 0.5 + 6 * 1.0) * 9.81 if gravity else 0.0
    tau_g = mgl * math.cos(q0)
    th0 = (q0 + tau_g / K) / r
    I0 = r * tau_g / km
    z0 = eps * (R - R_hat) * I0 / (rho * c1)  # integrator state that holds the current
    theta_d = th0

    def voltage(x):
        _, _, th, _, cur, z = x
        e = theta_d - th
        S = e + c1 * z
        v = R_hat * cur + kb_hat * c1 * e + rho * np.clip(S / eps, -1, 1)
        return np.clip(v, -v_max, v_max)

    def f(_t, x):
        q, qd, th, thd, cur, _ = x
        u = voltage(x)
        return [qd, (K * (r * th - q) - mgl * math.cos(q)) / d, thd,
                (km * cur - Bm * thd - r * K * (r * th - q)) / Jm, (u - R * cur - kb * thd) / L,
                theta_d - th]

    t = np.linspace(0, T, int(T * n) + 1)
    x0 = [q0, 0.0, th0, 0.0, I0 + dI, z0]
    sol = solve_ivp(f, (0, T), x0, t_eval=t, rtol=1e-10, atol=1e-13, method="RK45")
    assert sol.success
    return t, sol.y, np.array(x0), voltage


def _peak_fit(t, x):
    """Growth rate and angular frequency of the dominant oscillation from its extrema."""
    pk, _ = find_peaks(x)
    tr, _ = find_peaks(-x)
    n = min(len(pk), len(tr)) - 1
    amp = (x[pk[:n]] - x[tr[:n]]) / 2
    tm = (t[pk[:n]] + t[tr[:n]]) / 2
    sigma = np.polyfit(tm, np.log(amp), 1)[0]
    omega = 2 * math.pi / np.mean(np.diff(t[pk]))
    return sigma, omega


def test_linearised_inner_loop_matches_a_simulation_of_the_same_loop():
    """Small signal, no gravity: the nonlinear loop (sat, limiter) stays in the boundary layer and
    its trajectory equals python-control's response of the linearised state space."""
    t, y, x0, _ = _nonlinear_joint(0.9 * 1.6, gravity=False, T=0.05, dI=1e-3)
    loop = an.inner_loop(PLANT, SIM2, link="coupled")
    # states (I, theta, theta_dot, z, q, q_dot) as deviations from the equilibrium
    dx0 = np.array([1e-3, 0.0, 0.0, 0.0, 0.0, 0.0])
    resp = control.initial_response(loop.system, T=t, X0=dx0)
    lin_I = resp.states[0]
    np.testing.assert_allclose(y[4] - (x0[4] - 1e-3), lin_I, atol=1e-8 * 1e3 * 1e-3)
    np.testing.assert_allclose(y[2] - x0[2], resp.states[1], atol=1e-9)


@pytest.mark.slow
def test_mode_growth_and_frequency_agree_with_a_nonlinear_simulation():
    """With gravity: the fitted decay (R_hat = 0.9 R) and growth (R_hat = R) of the
    electromechanical oscillation in a nonlinear simulation equal the analysis' eigenvalue."""
    t, y, x0, _ = _nonlinear_joint(0.9 * 1.6, gravity=True, T=0.05, dI=1e-3)
    sigma, omega = _peak_fit(t, y[4] - x0[4] + 1e-3)
    em = an.inner_loop(PLANT, SIM2, link="coupled").electromechanical
    assert sigma == pytest.approx(em.value.real, rel=0.02)
    assert omega == pytest.approx(em.value.imag, rel=0.01)

    t, y, x0, voltage = _nonlinear_joint(1.6, gravity=True, T=0.6, dI=1e-5)
    em = an.inner_loop(PLANT, replace(SIM2, R_hat=1.6), link="coupled").electromechanical
    lin = (t > 0.05) & (t < 0.3)  # still small: linear growth
    sigma, omega = _peak_fit(t[lin], y[4][lin] - x0[4] + 1e-5)
    assert em.value.real > 0
    assert sigma == pytest.approx(em.value.real, rel=0.03)
    assert omega == pytest.approx(em.value.imag, rel=0.01)
    # it does not die out: a limit cycle of the current about 3 orders above the start
    late = t > 0.5
    assert np.ptp(y[4][late]) > 100 * 1e-5 * 2
    u = np.array([voltage(y[:, k]) for k in np.flatnonzero(late)])
    assert np.ptp(u) > 1.0  # the voltage chatters by volts at ~ 90 Hz


# --------------------------------------------------------------------------- true loops


def _principal_roots(poly, m):
    """s-plane zeros from the w = s^(1/m) companion roots, written out independently."""
    deg = int(round(poly.degree * m))
    c = np.zeros(deg + 1)
    for coef, a in poly.terms:
        c[deg - int(round(a * m))] += coef
    w = np.roots(c)
    return np.sort_complex(w[np.abs(np.angle(w)) < math.pi / m] ** m)


def test_true_loop_polynomials_from_transfer_function_algebra():
    o = replace(OUTER1, kappa=1 / 0.9)
    C = o.kappa * (o.kd * s**o.gamma + o.kp + o.ki / s)
    z = np.array([1 + 1j, 20j, -3 + 8j, 0.2])

    def same(p1, p2):
        np.testing.assert_allclose(p1.orders, p2.orders)
        np.testing.assert_allclose(p1.coefficients, p2.coefficients, rtol=1e-14)
        np.testing.assert_allclose(p1(z), p2(z), rtol=1e-13)

    rigid = (PLANT.r * C).feedback().characteristic_polynomial()
    same(rigid, an.rigid_loop_polynomial(PLANT, o))
    flex = (C * (PLANT.K * PLANT.r / (PLANT.d * s**2 + PLANT.K))).feedback()
    same(flex.characteristic_polynomial(), an.flexible_loop_polynomial(PLANT, o))
    assert an.paper_polynomial(OUTER1) == FOPolynomial.parse("70s^1.8+1400s+2000")


def test_flexible_joint_has_the_lightly_damped_pair_the_paper_misses():
    """Notes section 4: joint 1 at the paper's Simulation 1 gains: -13 +- 36i."""
    loops = an.true_loop(PLANT, OUTER1, SIM1, models=("paper", "flexible"))
    assert loops["paper"].stable and loops["flexible"].stable
    expected = _principal_roots(an.flexible_loop_polynomial(PLANT, OUTER1), 5)
    got = np.sort_complex([m.value for m in loops["flexible"].roots])
    top = expected[expected.imag > 0]
    np.testing.assert_allclose(np.sort_complex(got), np.sort_complex(top), rtol=1e-9)
    dom = loops["flexible"].dominant
    assert dom.value.real == pytest.approx(-13.30, abs=0.01)
    assert dom.value.imag == pytest.approx(36.23, abs=0.01)
    assert dom.damping == pytest.approx(0.345, abs=1e-3)
    # the paper's own test sees only the well-damped pair -1.508 +- 0.068i (notes section 1)
    p = loops["paper"].dominant.value
    assert p == pytest.approx(-1.508 + 0.068j, abs=1e-3)


def _link_tf_from_state_space(g):
    sys = an.inner_loop(PLANT, g, link="coupled").system
    q_td = control.ss2tf(sys[4, 0])
    q_tdd = control.ss2tf(sys[4, 1])
    gq = control.minreal(q_td + control.tf([1.0, 0.0], [1.0]) * q_tdd, verbose=False)
    assert len(gq.poles()) == 6  # I, theta, theta_dot, z, q, q_dot
    num = np.asarray(gq.num_array[0, 0], dtype=float)
    num[np.abs(num) < 1e-12 * np.abs(num).max()] = 0.0  # ss2tf rounding noise (~1e-16 rel.)
    return control.tf(np.trim_zeros(num, "f"), gq.den_array[0, 0])


def test_full_loop_polynomial_against_the_state_space():
    g = SIM1
    # integer case gamma = 1 (a PID): closed-loop poles from python-control's algebra
    o = replace(OUTER1, gamma=1.0)
    Gq = _link_tf_from_state_space(g)
    C = control.tf([o.kd, o.kp, o.ki], [1.0, 0.0])
    with np.errstate(all="ignore"):
        cl = control.feedback(C * Gq)
    poles = control.poles(control.minreal(cl, verbose=False))
    poly = an.full_loop_polynomial(PLANT, g, o)
    mine = np.roots([c for c, _ in poly.terms]) if np.all(np.diff(poly.orders) == -1) else None
    assert mine is not None
    np.testing.assert_allclose(np.sort_complex(mine), np.sort_complex(poles), rtol=1e-6)
    # fractional case: FOTF algebra on the state-space transfer function, pointwise
    full_fo = (an.outer_controller(OUTER1) * as_fotf(Gq)).feedback().characteristic_polynomial()
    ref = an.full_loop_polynomial(PLANT, g, OUTER1)
    z = np.array([1 + 2j, 30j, -5 + 40j, 600j, 0.3 + 0.1j])
    ratio = full_fo(z) / ref(z)
    np.testing.assert_allclose(ratio, ratio[0], rtol=1e-5)  # ss2tf + minreal rounding
    # and the closed form of q/theta_d
    w = np.geomspace(0.1, 2000, 9)
    np.testing.assert_allclose(an.link_transfer_function(PLANT, g)(1j * w), Gq(1j * w),
                               rtol=1e-6)


def test_full_loop_reduces_to_the_flexible_loop_for_a_fast_inner_loop():
    """With a stiff, well-damped inner loop the full loop's outer roots approach the ideal ones."""
    fast = an.InnerGains(c1=10.0, rho=400.0, epsilon=0.2, R_hat=0.0, kb_hat=0.26)
    plant = replace(PLANT, L=1e-5)  # fast electrical pole
    loops = an.true_loop(plant, OUTER1, fast, models=("flexible", "full"), margins=False)
    assert loops["full"].stable
    target = loops["flexible"].dominant.value
    near = min((m.value for m in loops["full"].roots), key=lambda v: abs(v - target))
    assert abs(near - target) < 0.05 * abs(target)


# --------------------------------------------------------------------------- design check


def test_design_check_sees_what_the_paper_misses():
    jc = an.check_joint(PLANT, SIM1, OUTER1, joint=1)
    assert jc.loops["paper"].stable and not jc.passed
    text = " | ".join(jc.warnings)
    assert "inner loop poorly damped" in text and "flexible-joint loop poorly damped" in text
    assert "although the paper's test passes" in text
    bad = an.check_joint(PLANT, replace(SIM2, R_hat=1.6), OUTER1)
    assert not bad.inner.stable and not bad.loops["full"].stable
    assert any("inner loop UNSTABLE" in w for w in bad.warnings)
    assert any("full loop (real inner loop) is UNSTABLE" in w for w in bad.warnings)
    ok = an.check_joint(PLANT, SIM2, OUTER1, min_damping=0.2, inner_min_damping=0.05)
    assert ok.passed, ok.warnings


def test_analyse_builtin_scenario_to_dict():
    result = an.analyse("paper-sim2")
    assert len(result.joints) == 2
    cfg = result.configuration
    assert cfg["link_inertia_d"][0] == pytest.approx(12.985, abs=1e-3)  # d11 at the centre
    assert cfg["link_inertia_d"][1] == pytest.approx(3.5)                # d22 = m2 lc2^2 + I2
    np.testing.assert_allclose(cfg["kappa"], 1 / 0.9, rtol=1e-9)          # task space, 0.9 l
    d = result.to_dict()
    for key in ("inner_loop", "true_loop", "paper_test", "rigid_loop", "full_loop"):
        assert len(d[key]) == 2
    inner = d["inner_loop"][0]
    assert isinstance(inner["modes"][0], complex) and len(inner["damping"]) == len(inner["modes"])
    true = d["true_loop"][0]
    assert true["stability"]["verdict"] == "stable" and "s^3" in true["polynomial"]
    assert "poorly damped" in result.table()


@pytest.mark.parametrize(
    "call, words",
    [
        (lambda: an.JointPlant(R=-1.0), ["plant.R", ">= 0", "-1"]),
        (lambda: an.JointPlant(L=0.0), ["plant.L", "> 0", "0"]),
        (lambda: an.InnerGains(epsilon="x"), ["inner.epsilon", "real number", "'x'"]),
        (lambda: an.OuterGains(gamma=2.3), ["outer.gamma", "[0, 2)", "2.3"]),
        (lambda: an.OuterGains(kd=-1), ["outer.kd", ">= 0"]),
        (lambda: an.inner_loop(PLANT, SIM2, link="rigid"), ["link", "frozen", "'rigid'"]),
        (lambda: an.inner_loop_sweep(PLANT, SIM2, "L", [1]), ["sweep parameter", "'L'"]),
        (lambda: an.true_loop(PLANT, OUTER1, models=("full",)), ["inner-loop gains"]),
        (lambda: an.check_joint(PLANT, SIM2, OUTER1, min_damping=2), ["min_damping", "2"]),
        (lambda: an.analyse("paper-sim1", q=[0.1]), ["q", "2 values", "1"]),
    ],
)
def test_bad_input(call, words):
    with pytest.raises(ConfigError) as info:
        call()
    assert isinstance(info.value, FracctlError)
    for word in words:
        assert word in str(info.value), str(info.value)


# --------------------------------------------------------------------------- sampling


def _exact_zoh_mode(g, h):
    """Electromechanical eigenvalue of the sampled inner loop, exactly (q frozen): the plant
    under a zero-order hold (matrix exponential), the law at the samples, the integrator
    W_{k+1} = W_k + h e_k as in fracctl.simulate; mapped back by s = log(z)/h."""
    from scipy.linalg import expm

    p = PLANT
    a = g.rho / g.epsilon
    kc = g.kb_hat * g.c1 + a
    Ap = np.array([[-p.R / p.L, 0, -p.k_b / p.L], [0, 0, 1],
                   [p.k_m / p.J_m, -p.r**2 * p.K / p.J_m, -p.B_m / p.J_m]])
    M = np.zeros((4, 4))
    M[:3, :3], M[0, 3] = Ap * h, h / p.L
    E = expm(M)
    Phi, Gam = E[:3, :3], E[:3, 3:]
    Acl = np.zeros((4, 4))
    Acl[:3, :3] = Phi + Gam @ np.array([[g.R_hat, -kc, 0.0]])
    Acl[:3, 3:] = Gam * a * g.c1
    Acl[3, 1], Acl[3, 3] = -h, 1.0
    s_eq = np.log(np.linalg.eigvals(Acl).astype(complex)) / h
    return s_eq[np.argmax(s_eq.imag)]


@pytest.mark.parametrize("gains", [SIM1, SIM2, replace(SIM2, R_hat=1.6), replace(SIM1, rho=3.0)])
@pytest.mark.parametrize("h", [1e-4, 2e-4, 4e-4])
def test_pade_hold_matches_the_exact_sampled_loop(gains, h):
    exact = _exact_zoh_mode(gains, h)
    em = an.inner_loop(PLANT, gains, h=h).electromechanical.value
    assert abs(em - exact) < 0.015 * abs(exact)
    tol = 2.5e-3 if h <= 2e-4 else 5e-3  # the Pade delay is a low-frequency approximation
    assert -em.real / abs(em) == pytest.approx(-exact.real / abs(exact), abs=tol)
    poly_roots = np.roots(an.inner_loop_polynomial(PLANT, gains, h))
    assert np.min(np.abs(poly_roots - em)) < 1e-6 * abs(em)
    # for the damped (R_hat < R) loops, sampling takes damping away: the hold is a delay
    if gains.R_hat < PLANT.R:
        assert -em.real / abs(em) < an.inner_loop(PLANT, gains).electromechanical.damping


@pytest.mark.slow
@pytest.mark.parametrize(
    "name, overrides, unstable",
    [
        ("paper-sim2", {"controller.R_hat": "1.6"}, True),   # exact motor model (notes 5)
        ("paper-sim2", {}, False),                           # R_hat = 0.9 R
        ("paper-sim1", {"controller.rho": "3"}, True),       # rho = 3 V in Simulation 1
        ("paper-sim1", {}, False),                           # rho = 2 V
    ],
)
def test_simulation_chatters_exactly_where_the_analysis_says_unstable(name, overrides, unstable):
    """fracctl.simulate (the compiled nonlinear two-link loop, sampled at h) against the
    per-joint linear analysis with the same sample period."""
    from fracctl.fjedr._scenario import load_scenario
    from fracctl.fjedr.simulation import simulate

    sc = load_scenario(name).with_overrides({**overrides, "sim.duration": "3", "sim.t_ss": "1.5"})
    check = an.analyse(sc)
    says_unstable = any(not jc.inner.stable or not jc.loops["full"].stable for jc in check.joints)
    assert says_unstable == unstable
    assert all(jc.loops["paper"].stable for jc in check.joints)  # the paper sees nothing
    m = simulate(sc, signals=False, on_divergence="return").metrics
    assert not m["diverged"]
    if unstable:
        assert m["chatter"] > 100 and m["saturated_fraction_ss"] > 0.05  # +-v_max reversals
        bad = [r for jc in check.joints for r in (*jc.inner.modes, *jc.loops["full"].roots)
               if r.value.real > 0]
        f_mode = max(r.frequency_hz for r in bad)
        assert m["chatter"] / 2 == pytest.approx(f_mode, rel=0.15)  # ~85 Hz either way
    else:
        assert m["chatter"] == 0 and m["saturated_fraction_ss"] == 0


@pytest.mark.slow
def test_sweep_and_root_map_figures(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sw = an.inner_loop_sweep(PLANT, SIM2, "rho", [1.0, 2.0, 3.0], h=2e-4)
    ax = sw.plot()
    assert ax.get_xlabel() == "rho" and "damping" in ax.get_ylabel() and ax.get_title()
    assert sw.eigenvalues.shape == (3, 5)  # four states and the hold's Pade state
    result = an.analyse("paper-sim1")
    path = result.save_root_map(tmp_path / "map.png")
    assert path.read_bytes()[:4] == b"\x89PNG"
    plt.close("all")
