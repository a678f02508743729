"""Property-based tests of check_stability (hypothesis)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from fracctl.polynomial import FOPolynomial
from fracctl.stability import check_stability

SETTINGS = settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.too_slow])

nonzero_int = st.integers(-9, 9).filter(lambda x: x != 0)


@SETTINGS
@given(st.lists(st.integers(-9, 9), min_size=0, max_size=5), nonzero_int, nonzero_int)
def test_integer_orders_match_numpy_roots(middle, lead, const):
    """Verdict == all numpy.roots in the open LHP, for roots away from the imaginary axis."""
    c = [float(lead), *map(float, middle), float(const)]
    roots = np.roots(c)
    scale = max(1.0, float(np.max(np.abs(roots))))
    assume(np.min(np.abs(roots.real)) > 1e-3 * scale)
    n = len(c) - 1
    r = check_stability([(x, float(n - i)) for i, x in enumerate(c)])
    expected = "stable" if np.all(roots.real < 0) else "unstable"
    assert r.verdict == expected, r.reason
    assert len(r.methods_agreed) == 2
    assert (r.margin_s > 0) == (expected == "stable")


orders_grid = st.integers(1, 60).map(lambda k: k / 20)  # multiples of 0.05 up to 3
coefs = st.floats(0.05, 50).flatmap(lambda x: st.sampled_from([x, -x]))


@st.composite
def fo_polys(draw, orders=orders_grid):
    k = draw(st.integers(1, 3))
    terms = [(draw(coefs), draw(orders)) for _ in range(k)]
    terms.append((draw(st.floats(0.05, 50)), 0.0))
    p = FOPolynomial.from_terms(terms)
    assume(p.degree > 0 and len(p.terms) >= 2)
    return p


@pytest.mark.slow
@SETTINGS
@given(fo_polys(), st.floats(1e-3, 1e3))
def test_scaling_by_a_positive_constant_changes_nothing(p, k):
    a, b = check_stability(p), check_stability(k * p)
    assert a.verdict == b.verdict, (a.reason, b.reason)
    assert b.margin_s == pytest.approx(a.margin_s, abs=1e-7)
    assert b.sheets == a.sheets


@pytest.mark.slow
@SETTINGS
@given(fo_polys(), st.integers(2, 3))
def test_a_finer_commensurate_order_changes_nothing(p, k):
    """The same orders written over k*m sheets: same verdict and s-plane zeros."""
    a = check_stability(p)
    assume(a.sheets is not None and a.sheets * k * p.degree <= 300)
    b = check_stability(p, sheets=k * a.sheets)
    assert b.sheets == k * a.sheets
    assert a.verdict == b.verdict, (a.reason, b.reason)
    assert b.margin_s == pytest.approx(a.margin_s, abs=1e-7)
    assert np.allclose(np.sort_complex(a.poles), np.sort_complex(b.poles), rtol=1e-7, atol=1e-9)
    # every principal-sheet root is seen k times finer: |arg w| scales by 1/k
    if a.poles.size and not a.zero_at_origin:
        prin_a = np.sort(a.root_abs_arg[a.root_sheet == 0])
        prin_b = np.sort(b.root_abs_arg[b.root_sheet == 0])
        assert prin_b == pytest.approx(prin_a / k, abs=1e-8)


@pytest.mark.slow
@SETTINGS
@given(fo_polys(orders=st.floats(0.05, 2.9)))
def test_exact_float_orders_are_decided_and_cross_checked(p):
    """Arbitrary float orders (almost never a commensurate form): orders at least 0.05 apart
    are always decided, by two agreeing methods, and every reported pole is a zero of P."""
    orders = np.sort(p.orders)
    assume(np.min(np.diff(orders)) >= 0.05)
    r = check_stability(p)
    assert r.verdict in ("stable", "unstable", "marginal"), r.reason
    assert len(r.methods_agreed) == 2
    assert (r.margin_s > 0) == (r.verdict == "stable")
    for s in r.poles:
        scale = sum(abs(c) * abs(s) ** a for c, a in p.terms)
        assert abs(p(s)) <= 1e-9 * scale


@pytest.mark.slow
@SETTINGS
@given(st.floats(1e-2, 1e4), st.floats(1e-2, 1e4), st.floats(1e-2, 1e4), st.floats(0.01, 0.99))
def test_paper_family_is_always_stable(kd, kp, ki, gamma):
    """Notes section 1: K_d s^(1+gamma) + K_p s + K_I has no zero with |arg s| <= pi/2 for
    positive gains and 0 < gamma < 1 (Im P > 0 on the closed upper right quadrant)."""
    r = check_stability([(kd, 1 + gamma), (kp, 1.0), (ki, 0.0)])
    assert r.verdict == "stable", r.reason
    assert r.margin_s > 0 and math.isfinite(r.margin)
