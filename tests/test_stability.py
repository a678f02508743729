"""check_stability: the paper's eqs (55)-(57), closed-form families, Routh-Hurwitz, marginal and
irrational cases, bad input.  Every expected answer is known independently of the code."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from fracctl.errors import CommensurateOrderError, ConfigError, FracctlError, OrderError, ParseError
from fracctl.polynomial import FOPolynomial
from fracctl.stability import DEFAULTS, StabilityReport, check_stability

PI = math.pi


# --------------------------------------------------------------------------- the paper
def test_eq57_roots_table_and_verdict():
    """Eqs (55)-(57): 70 s^1.8 + 1400 s + 2000, m = 5, nine roots, only w5,6 principal."""
    r = check_stability("70s^1.8+1400s+2000")
    assert r.verdict == "stable" and r.stable and r.sheets == 5
    assert str(r.w_polynomial).replace("s", "w") == "70w^9 + 1400w^5 + 2000"
    paper = [  # eq (57): root, |arg w|
        (1.4768 + 1.4961j, 0.7919),
        (1.4768 - 1.4961j, 0.7919),
        (-1.5125 + 1.4960j, 2.3617),
        (-1.5125 - 1.4960j, 2.3617),
        (0.8842 + 0.6303j, 0.6193),
        (0.8842 - 0.6303j, 0.6193),
        (-0.3181 + 1.0202j, 1.8730),
        (-0.3181 - 1.0202j, 1.8730),
        (-1.0608 + 0j, 3.1416),
    ]
    assert r.roots.shape == (9,)
    for z, (w_paper, _arg) in zip(r.roots, paper, strict=True):
        assert round(z.real, 4) == pytest.approx(w_paper.real, abs=1e-12)
        assert round(z.imag, 4) == pytest.approx(w_paper.imag, abs=1e-12)
    assert np.round(r.root_abs_arg, 4).tolist() == [a for _, a in paper]
    # only w5,6 on the principal sheet |arg w| < pi/m
    assert np.flatnonzero(r.root_sheet == 0).tolist() == [4, 5]
    assert round(r.threshold, 4) == 0.3142
    assert round(r.margin, 4) == round(0.6193 - 0.3142, 4) == 0.3051
    # s = w^5 = -1.508 +- 0.068i (notes, section 1)
    assert np.round(np.sort_complex(r.poles), 3).tolist() == [-1.508 - 0.068j, -1.508 + 0.068j]
    assert r.methods_agreed == ("riemann-sheet", "argument-principle")
    text = str(r)
    for row in (
        "w1,2      1.4768 ± 1.4961i         0.7919",
        "w3,4     -1.5125 ± 1.4960i         2.3617",
        "w5,6      0.8842 ± 0.6303i         0.6193   0 principal",
        "w7,8     -0.3181 ± 1.0202i         1.8730",
        "w9       -1.0608                   3.1416",
        "pi/(2m) = 0.3142",
        "-1.5082 ± 0.0684i",
        "= 0.6193 - 0.3142 = 0.3051",
        "verdict: stable",
    ):
        assert row in text


def test_simulation2_polynomial():
    r = check_stability("90s^1.6+1000s+2000")
    assert r.verdict == "stable" and r.sheets == 5
    principal = r.roots[r.root_sheet == 0]
    assert np.round(np.sort_complex(principal), 4).tolist() == [0.9519 - 0.6522j, 0.9519 + 0.6522j]
    # s = w^5 satisfies P(s) = 0 with the exact float orders
    p = FOPolynomial.parse("90s^1.6+1000s+2000")
    for s in r.poles:
        assert abs(p(s)) < 1e-9 * (90 * abs(s) ** 1.6 + 1000 * abs(s) + 2000)


# --------------------------------------------------------------------------- closed forms
def _family(kind: str, a: float, c: float = 1.0):
    """(pairs, expected verdict, expected margin_s) from the closed form of each family.

    s^a + c:          zeros s = c^(1/a) e^(+-i pi/a)      -> stable iff a < 2
    s^2a - s^a + 1:   s^a = e^(+-i pi/3), arg s = pi/(3a) -> stable iff a < 2/3
    s^2a + s^a + 1:   s^a = e^(+-2i pi/3), arg = 2pi/(3a) -> stable iff a < 4/3
    A zero is on the principal sheet iff its |arg s| <= pi; margin_s = min(pi/2, |arg s| - pi/2).
    """
    if kind == "power":
        pairs, phi = [(1.0, a), (c, 0.0)], PI / a
    elif kind == "minus":
        pairs, phi = [(c, 2 * a), (-c, a), (c, 0.0)], PI / (3 * a)
    else:
        pairs, phi = [(c, 2 * a), (c, a), (c, 0.0)], 2 * PI / (3 * a)
    if abs(phi - PI / 2) < 1e-12:
        verdict = "marginal"
    else:
        verdict = "stable" if phi > PI / 2 else "unstable"
    return pairs, verdict, min(PI / 2, phi - PI / 2)


SQRT2 = math.sqrt(2.0)
CLOSED_FORM_CASES = [
    ("power", 0.3, 1.0),
    ("power", 0.5, 1.0),
    ("power", 1.0, 1.0),
    ("power", 1.5, 1e-4),
    ("power", 1.9, 1e9),
    ("power", 1.99, 1.0),  # m = 100
    ("power", 2.01, 1.0),
    ("power", 2.0 - 5e-4, 1.0),  # m = 2000: no usable commensurate form
    ("power", 2.0 + 5e-4, 1.0),
    ("power", 1.234, 1.0),  # 617/500: m = 500, too large a w-polynomial to root
    ("power", 2.5, 1.0),
    ("power", 3.5, 7.0),
    ("power", SQRT2, 1.0),
    ("power", PI / 2, 1.0),
    ("power", math.e, 1.0),
    ("minus", 0.5, 1.0),
    ("minus", 0.6662, 1.0),  # FOMCON snaps 0.6662 to 0.67 and flips this verdict
    ("minus", 2 / 3 - 5e-4, 1.0),
    ("minus", 2 / 3 + 5e-4, 1.0),
    ("minus", 0.9, 1e-4),
    ("minus", PI / 5, 1.0),
    ("minus", SQRT2 / 2, 1.0),
    ("minus", 0.3, 1e9),  # no principal-sheet zeros at all
    ("plus", 0.8, 1.0),
    ("plus", 1.2, 1e3),
    ("plus", 4 / 3 - 5e-4, 1.0),
    ("plus", 4 / 3 + 5e-4, 1.0),
    ("plus", 1.5, 1.0),
    ("plus", 1.9, 1.0),
    ("plus", SQRT2, 1.0),
    ("plus", PI / 2.4, 1.0),
    ("plus", math.e / 2, 1e-4),
]


@pytest.mark.parametrize(("kind", "a", "c"), CLOSED_FORM_CASES)
def test_closed_form_families(kind, a, c):
    pairs, verdict, margin_s = _family(kind, a, c)
    r = check_stability(pairs)
    assert r.verdict == verdict, r.reason
    assert r.margin_s == pytest.approx(margin_s, abs=1e-7)
    assert len(r.methods_agreed) == 2 and "argument-principle" in r.methods_agreed
    if r.sheets is None:
        assert r.margin == pytest.approx(margin_s, abs=1e-7)
    else:  # the paper's margin: min over all w-roots of |arg w| - pi/(2m)
        assert r.margin == pytest.approx(np.min(r.root_abs_arg) - PI / (2 * r.sheets))


@pytest.mark.parametrize(
    ("text", "verdict"),
    [
        ("s^2 + 1", "marginal"),  # +-i on the axis
        ("s^2 + s", "marginal"),  # FOMCON calls 1/(s^2+s) stable: it drops the root at 0
        ("s^1.8 + 2s^0.5", "marginal"),  # zero at s = 0; s^1.3 = -2 is stable
        ("3s^2", "marginal"),
        ("s^3 + s", "marginal"),
        ("s^(4/3) - s^(2/3) + 1", "marginal"),  # a = 2/3 exactly: zeros at +-i
        ("s^(8/3) + s^(4/3) + 1", "marginal"),  # a = 4/3 exactly
        ("s^4 + 2s^2 + 1", "marginal"),  # double zeros on the axis
        ("s^2 + 1e-12s + 1", "marginal"),  # within boundary_tol of the axis
        ("s^2 + 1e-6s + 1", "stable"),
        ("s^2 - 1e-6s + 1", "unstable"),
        ("s^3 - s^2 + s - 1", "unstable"),  # (s - 1)(s^2 + 1): unstable wins over marginal
        ("s^3.5 + s", "unstable"),  # zero at 0, and s^2.5 = -1 at arg s = pi/2.5
        ("(s+1)^4", None),
    ],
)
def test_marginal_and_boundary_cases(text, verdict):
    if verdict is None:  # quadruple zero at -1, far from the boundary: stable
        p = FOPolynomial.parse("s + 1") ** 4
        r = check_stability(p)
        assert r.verdict == "stable", r.reason
        return
    r = check_stability(text)
    assert r.verdict == verdict, r.reason
    if verdict == "marginal":
        assert not r.stable and abs(r.margin) < 1e-6 and abs(r.margin_s) < 1e-6
        assert r.n_boundary >= 1 and r.n_unstable == 0
    if "s^2 + s" == text:
        assert r.zero_at_origin and 0j in r.poles.tolist()


def _routh_stable(c: list[float]) -> bool:
    """Routh-Hurwitz: all roots of c[0] s^n + ... + c[n] in the open LHP (regular cases)."""
    if c[0] < 0:
        c = [-x for x in c]
    rows = [c[0::2], c[1::2]]
    n = len(c) - 1
    width = len(rows[0])
    rows = [r + [0.0] * (width - len(r)) for r in rows]
    for _ in range(n - 1):
        a, b = rows[-2], rows[-1]
        assert b[0] != 0, "singular Routh array"
        rows.append([(b[0] * a[j + 1] - a[0] * b[j + 1]) / b[0] for j in range(width - 1)] + [0.0])
    return all(r[0] > 0 for r in rows[: n + 1])


ROUTH_CASES = [
    [1, 2, 3, 1],
    [1, 1, 1, 2],
    [1, 2, 3, 4, 5],
    [1, 10, 35, 50, 24],
    [2, 3, 5, 7, 11, 13],
    [1, 4, 8, 8, 4, 1],
    [1, -1, 2],
    [1, 0.5, 1e3],
    [1e-4, 1, 1e4, 1e9],
    [1, 6, 15, 20, 15, 6, 1],
    [1, 1, 4, 3, 2],
    [-1, -3, -2],
]


@pytest.mark.parametrize("c", ROUTH_CASES)
def test_integer_order_against_routh_hurwitz(c):
    n = len(c) - 1
    pairs = [(float(x), float(n - i)) for i, x in enumerate(c)]
    r = check_stability(pairs)
    assert r.sheets == 1
    assert r.verdict == ("stable" if _routh_stable(list(map(float, c))) else "unstable"), r.reason


# --------------------------------------------------------------------------- methods
def test_m100_orders_1_37_and_0_43():
    r = check_stability("s^1.37 + s^0.43 + 1")
    assert r.sheets == 100 and r.roots.size == 137
    assert r.methods_agreed == ("riemann-sheet", "argument-principle")
    # the same zeros by zero tracking (no commensurate form), and on the s-plane directly
    t = check_stability("s^1.37 + s^0.43 + 1", method="zero-tracking")
    assert t.sheets is None and t.verdict == r.verdict == "stable"
    assert np.allclose(np.sort_complex(t.poles), np.sort_complex(r.poles), atol=1e-10)
    assert t.margin_s == pytest.approx(r.margin_s, abs=1e-10)


@pytest.mark.parametrize(
    "text",
    ["70s^1.8+1400s+2000", "s^2.5 + 1", "s^3 + 2s^2 + 3s + 1", "s^1.2 - 2s^0.4 + 3", "s^0.5 + 1"],
)
def test_riemann_sheet_and_zero_tracking_agree(text):
    a = check_stability(text, method="riemann-sheet")
    b = check_stability(text, method="zero-tracking")
    assert a.verdict == b.verdict and a.margin_s == pytest.approx(b.margin_s, abs=1e-9)
    assert np.allclose(np.sort_complex(a.poles), np.sort_complex(b.poles), atol=1e-9)


def test_rational_detection_is_explicit_not_a_grid():
    # 0.8 + 1e-11 is 4/5 within rational_tol = 1e-9; 0.6662 is not 2/3 (no 0.01 grid)
    assert check_stability([(1, 1.8 + 1e-11), (1, 0)]).sheets == 5
    r = check_stability("s^1.3324 - s^0.6662 + 1")
    assert r.sheets is None and r.method == "zero-tracking" and r.verdict == "stable"
    # a tolerance loose enough to call 0.6662 = 2/3 gives the marginal answer for s^(4/3)...
    loose = check_stability("s^1.3332 - s^0.6666 + 1", rational_tol=1e-3, max_sheets=10)
    assert loose.sheets == 3 and loose.verdict == "marginal"
    # ...while the exact orders are stable (0.6666 < 2/3)
    assert check_stability("s^1.3332 - s^0.6666 + 1").verdict == "stable"


def test_forced_sheets_and_option_errors():
    r = check_stability("70s^1.8+1400s+2000", sheets=10)
    assert r.sheets == 10 and r.roots.size == 18 and r.verdict == "stable"
    assert r.margin == pytest.approx(check_stability("70s^1.8+1400s+2000").margin_s / 10)
    with pytest.raises(CommensurateOrderError, match="sheets = 3 is not a commensurate form"):
        check_stability("70s^1.8+1400s+2000", sheets=3)
    with pytest.raises(CommensurateOrderError, match="Riemann-sheet test needs"):
        check_stability("s^1.41421356 + 1", method="riemann-sheet")
    with pytest.raises(ConfigError, match="boundary_tol must be > 0; got -1"):
        check_stability("s + 1", boundary_tol=-1)
    with pytest.raises(ConfigError, match="method must be one of"):
        check_stability("s + 1", method="routh")
    with pytest.raises(ConfigError, match="unknown option"):
        check_stability("s + 1", tolerance=1e-3)
    with pytest.raises(ConfigError, match="does not use; drop one"):
        check_stability("s + 1", sheets=2, method="zero-tracking")
    with pytest.raises(ConfigError, match="max_sheets must be an integer >= 1"):
        check_stability("s + 1", max_sheets=0.5)


@pytest.mark.parametrize(
    ("poly", "error", "match"),
    [
        ("", ParseError, "empty"),
        ("70s^1.8 + garbage", ParseError, "position 10"),
        ("s^-0.5 + 1", OrderError, "orders must be >= 0; got s\\^-0.5"),
        ([(float("nan"), 1.0), (1.0, 0.0)], ConfigError, "must be finite; got nan"),
        ([(float("inf"), 1.0), (1.0, 0.0)], ConfigError, "must be finite; got inf"),
        ("0", OrderError, "zero polynomial"),
        ("s - s", OrderError, "zero polynomial"),
        ("5", OrderError, "constant polynomial '5'"),
        ([(1.0, 1.0000001), (-1.0, 1.0), (1.0, 0.0)], CommensurateOrderError, "too fine"),
        ([(1.0, 1e-10), (1.0, 0.0)], CommensurateOrderError, "1e-10"),
        (None, ConfigError, "got None"),
    ],
)
def test_bad_input_names_value_and_rule(poly, error, match):
    with pytest.raises(error, match=match) as info:
        check_stability(poly)
    assert isinstance(info.value, FracctlError)


def test_report_to_dict_is_strict_json_and_complete():
    for text in ("70s^1.8+1400s+2000", "s^2 + s", "s^1.3324 - s^0.6662 + 1", "3s^2"):
        r = check_stability(text)
        assert isinstance(r, StabilityReport)
        d = json.loads(json.dumps(r.to_dict(), allow_nan=False))
        for key in ("verdict", "stable", "sheets", "roots", "margin", "method", "reason"):
            assert key in d
        assert d["verdict"] == r.verdict and d["margin"] == pytest.approx(r.margin)
        assert len(d["roots"]) == r.roots.size
        if r.roots.size:
            assert set(d["roots"][0]) == {"re", "im"}
        assert d["options"] == DEFAULTS


def test_inconclusive_when_residuals_are_too_large():
    # asking for backward errors below what floating point can deliver must not give a verdict
    r = check_stability("70s^1.8+1400s+2000", residual_tol=1e-30)
    assert r.verdict == "inconclusive" and not r.stable and r.methods_agreed == ()
    assert "backward error" in r.reason
    assert math.isfinite(r.margin)  # an estimate is still reported


def test_margin_is_continuous_through_the_sheet_boundary():
    """Zeros of s^a + 1 reach the principal sheet at a = 1 through the cut (|arg s| = pi)."""
    values = [check_stability([(1.0, a), (1.0, 0.0)]).margin_s for a in (0.95, 0.999, 1.0, 1.001)]
    assert values[:3] == pytest.approx([PI / 2] * 3, abs=1e-12)
    assert values[3] == pytest.approx(PI / 1.001 - PI / 2, abs=1e-9)
    assert abs(values[3] - values[2]) < 0.004


def test_disagreeing_methods_give_inconclusive(monkeypatch):
    """If the argument principle counted differently, the verdict must not be stable."""

    from fracctl.stability import argument

    real = argument.winding

    def off_by_two(*args, **kwargs):
        out = real(*args, **kwargs)
        if out.count is not None:
            out.count += 2
        return out

    monkeypatch.setattr(argument, "winding", off_by_two)
    r = check_stability("70s^1.8+1400s+2000")
    assert r.verdict == "inconclusive" and r.methods_agreed == ()
    assert "finds 0 zero(s) with Re s > 0 but the argument principle counts 2" in r.reason


def test_report_is_immutable():
    r = check_stability("s^2 + 3s + 2")
    with pytest.raises(ValueError):
        r.roots[0] = 0
    with pytest.raises(AttributeError):
        r.verdict = "unstable"
    with pytest.raises(ConfigError, match="verdict must be one of"):
        dataclasses.replace(r, verdict="probably stable")
