"""FOPolynomial: parsing what people write, normal form, arithmetic, principal-branch evaluation."""

from __future__ import annotations

import cmath
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fracctl.errors import ConfigError, FracctlError, OrderError, ParseError
from fracctl.polynomial import FOPolynomial, as_polynomial

EQ55 = ((70.0, 1.8), (1400.0, 1.0), (2000.0, 0.0))


@pytest.mark.parametrize(
    ("text", "terms"),
    [
        ("70s^1.8+1400s+2000", EQ55),
        ("70*s^1.8 + 1400*s + 2000", EQ55),
        ("  70 s ^ 1.8 +1400 * s+ 2000  ", EQ55),
        ("2000 + 1400s + 70s**1.8", EQ55),
        ("70s^(9/5)+1400s^1+2000s^0", EQ55),
        ("s^(9/5)", ((1.0, 1.8),)),
        ("s**1.8", ((1.0, 1.8),)),
        ("1e3 s^0.5", ((1000.0, 0.5),)),
        ("-s^2 + 3", ((-1.0, 2.0), (3.0, 0.0))),
        ("2.5*s", ((2.5, 1.0),)),
        ("S^2+.5", ((1.0, 2.0), (0.5, 0.0))),
        ("s + s + 2s^0.5 - s^0.5", ((2.0, 1.0), (1.0, 0.5))),
        ("s^0.5 - s^(1/2) + 1", ((1.0, 0.0),)),
        ("1e-4s^2 + 1E9", ((1e-4, 2.0), (1e9, 0.0))),
        ("+3s^( 2 / 3 )", ((3.0, 2.0 / 3.0),)),
        ("0", ()),
    ],
)
def test_parse_accepts_what_people_write(text, terms):
    assert FOPolynomial.parse(text).terms == terms


@pytest.mark.parametrize(
    ("text", "position", "match"),
    [
        ("", 0, "empty"),
        ("   ", 3, "empty"),
        ("abc", 0, "expected a number or 's'"),
        ("70s^1.8#", 7, "expected '\\+' or '-'"),
        ("s2", 1, "write powers as s\\^2"),
        ("2*3", 2, "expected 's' after"),
        ("s^", 2, "expected an order"),
        ("s^9/5", 3, "parentheses"),
        ("s^(9/5", 6, "expected '\\)'"),
        ("s^(1/0)", 5, "denominator"),
        ("1e400s", 0, "finite"),
        ("s + + s", 4, "expected a number or 's'"),
        ("2e s", 1, "expected '\\+' or '-'"),
        ("nan", 0, "expected a number or 's'"),
    ],
)
def test_parse_error_points_at_offending_character(text, position, match):
    with pytest.raises(ParseError, match=match) as info:
        FOPolynomial.parse(text)
    assert info.value.position == position
    assert f"position {position}" in str(info.value)
    assert info.value.caret().splitlines()[1] == " " * position + "^"


@pytest.mark.parametrize("text", ["s^-1", "2s^(-1/2) + 1", "s^ - 0.5"])
def test_negative_order_is_an_order_error(text):
    with pytest.raises(OrderError, match="orders must be >= 0; got s\\^-"):
        FOPolynomial.parse(text)


@pytest.mark.parametrize(
    ("pairs", "error", "match"),
    [
        ([(1.0, -0.5)], OrderError, "order of term 0 must be >= 0; got -0.5"),
        ([(1.0, 1.0), (float("nan"), 0.5)], ConfigError, "coefficient of term 1 must be finite"),
        ([(float("inf"), 0.5)], ConfigError, "coefficient of term 0 must be finite; got inf"),
        ([(1.0, float("inf"))], OrderError, "order of term 0 must be finite"),
        ([(1.0, 2.0, 3.0)], ConfigError, "term 0 must be a \\(coefficient, order\\) pair"),
        ([(1j, 1.0)], ConfigError, "coefficient of term 0 must be a real number"),
        ("70s+1", ConfigError, "Use FOPolynomial.parse"),
    ],
)
def test_from_terms_rejects_bad_values_naming_them(pairs, error, match):
    with pytest.raises(error, match=match):
        FOPolynomial.from_terms(pairs)


def test_normal_form_sums_sorts_and_drops():
    p = FOPolynomial.from_terms([(2000, 0), (1400, 1), (35, 1.8), (35, 1.8), (3, 0.5), (-3, 0.5)])
    assert p.terms == EQ55
    assert p.orders.tolist() == [1.8, 1.0, 0.0]
    assert p.coefficients.tolist() == [70.0, 1400.0, 2000.0]
    assert p.degree == 1.8
    assert FOPolynomial().degree == -math.inf and FOPolynomial().is_zero
    # cancellation noise (0.1 + 0.2 - 0.3 = 5.6e-17) counts as zero
    assert FOPolynomial.from_terms([(0.1, 1), (0.2, 1), (-0.3, 1), (1, 0)]).terms == ((1.0, 0.0),)
    # orders within a few ulp of a short decimal are that decimal: s^0.1 s^0.2 = s^0.3
    s01, s02 = FOPolynomial.parse("s^0.1"), FOPolynomial.parse("s^0.2")
    assert (s01 * s02).terms == ((1.0, 0.3),)
    # but genuinely different orders stay apart
    assert len(FOPolynomial.from_terms([(1, 1.0), (1, 1.0 + 1e-12)]).terms) == 2


def test_str_and_repr():
    assert str(FOPolynomial.parse("70s^1.8+1400s+2000")) == "70s^1.8 + 1400s + 2000"
    assert str(FOPolynomial.parse("-s^2 + 3 - 2.5s^0.5")) == "-s^2 - 2.5s^0.5 + 3"
    assert str(FOPolynomial.parse("s - 1")) == "s - 1"
    assert str(FOPolynomial()) == "0"
    p = FOPolynomial.parse("1e-4s^2 + 1e9")
    assert eval(repr(p), {"FOPolynomial": FOPolynomial}) == p


orders_st = st.floats(0, 4, allow_nan=False).map(lambda x: round(x, 3))
coef_st = st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False).filter(
    lambda c: c == 0 or abs(c) > 1e-6
)
poly_st = st.lists(st.tuples(coef_st, orders_st), min_size=0, max_size=5).map(
    FOPolynomial.from_terms
)
point_st = st.complex_numbers(min_magnitude=0.05, max_magnitude=5, allow_nan=False)


@pytest.mark.slow
@settings(max_examples=60, deadline=None)
@given(poly_st)
def test_str_parse_round_trip(p):
    assert FOPolynomial.parse(str(p)) == p


def _close(x, y, scale):
    return abs(x - y) <= 1e-9 * scale


@settings(max_examples=60, deadline=None)
@given(poly_st, poly_st, point_st, st.floats(-10, 10, allow_nan=False))
def test_arithmetic_agrees_with_evaluation(p, q, s, k):
    """(p op q)(s) = p(s) op q(s) on the principal branch: s^a s^b = s^(a+b) there."""
    scale = (1 + abs(p(s))) * (1 + abs(q(s))) * (1 + abs(k))
    scale *= max(1.0, abs(s)) ** 8
    assert _close((p + q)(s), p(s) + q(s), scale)
    assert _close((p - q)(s), p(s) - q(s), scale)
    assert _close((p * q)(s), p(s) * q(s), scale)
    assert _close((k * p)(s), k * p(s), scale)
    assert _close((p + k)(s), p(s) + k, scale)
    assert _close((k - p)(s), k - p(s), scale)
    # p^2 rounds relative to |p(s)|^2, which the scale above misses when q = 0
    assert _close((p**2)(s), p(s) ** 2, (1 + abs(p(s))) ** 2 * max(1.0, abs(s)) ** 8)
    assert (p - p).is_zero
    assert p * 1 == p and p + 0 == p and (p.__neg__()).__neg__() == p


def test_evaluation_principal_branch_closed_forms():
    p = FOPolynomial.parse("s^0.5")
    assert cmath.isclose(p(-4), 2j)  # arg(-4) = +pi on the principal branch
    assert cmath.isclose(p(complex(-4, -0.0)), -2j)  # the lower side of the cut
    assert cmath.isclose(p(1j), cmath.exp(1j * math.pi / 4))
    eq55 = FOPolynomial(EQ55)
    w = 0.8842395212 + 0.6302710616j  # eq (57): w5, a root of 70w^9 + 1400w^5 + 2000
    assert abs(eq55(w**5)) < 1e-6 * (70 * abs(w) ** 9 + 1400 * abs(w) ** 5 + 2000)
    assert eq55(0) == 2000 and FOPolynomial.parse("s^0.5 + s")(0) == 0
    grid = np.array([[0, 1j], [-2, 3 + 4j]])
    values = eq55(grid)
    assert values.shape == (2, 2) and values.dtype == complex
    for idx in np.ndindex(2, 2):
        assert cmath.isclose(values[idx], eq55(complex(grid[idx])), rel_tol=1e-12)


def test_arithmetic_with_unknown_types_defers():
    p = FOPolynomial(EQ55)

    class Other:
        def __radd__(self, other):
            return "deferred"

        __rmul__ = __radd__

    assert p + Other() == "deferred" and p * Other() == "deferred"
    with pytest.raises(TypeError):
        p + "s"
    with pytest.raises(ConfigError, match="integer power >= 0; got 0.5"):
        p**0.5
    with pytest.raises(ConfigError, match="divide a polynomial by zero"):
        p / 0
    assert (p / 70).terms[0] == (1.0, 1.8)


@pytest.mark.parametrize(
    "obj", ["70s^1.8+1400s+2000", FOPolynomial(EQ55), list(EQ55), EQ55, np.array(EQ55)]
)
def test_as_polynomial_accepts_text_objects_and_pairs(obj):
    assert as_polynomial(obj) == FOPolynomial(EQ55)


@pytest.mark.parametrize("obj", [None, {"a": 1}, 1j, object()])
def test_as_polynomial_rejects_other_types(obj):
    with pytest.raises(FracctlError):
        as_polynomial(obj)


def test_hashable_and_frozen():
    p = FOPolynomial(EQ55)
    assert {p: 1}[FOPolynomial.parse(str(p))] == 1
    with pytest.raises(AttributeError):
        p.terms = ()
    assert p.to_dict() == {"text": str(p), "terms": [list(t) for t in EQ55]}


def test_format_spec_rounds_coefficients_for_display_only():
    p = FOPolynomial.parse("9024.444444444443s^1.5 + 4313.333333333332s + 2137777.7777777775")
    assert f"{p:.6g}" == "9024.44s^1.5 + 4313.33s + 2137780"
    assert f"{p}" == str(p) and FOPolynomial.parse(str(p)) == p
