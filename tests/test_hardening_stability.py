"""Hardening table, stability family: degree limits in every path, bad numbers, near-multiple
zeros, and fuzzing of ``check_stability`` and ``fracctl stability`` (every bad input: a
FracctlError or exit 2 with one line)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from _hardening import Case, assert_clean, params
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fracctl.errors import FracctlError
from fracctl.polynomial import FOPolynomial


def _stab(text, **kw):
    from fracctl.stability import check_stability

    return lambda tmp: check_stability(text, **kw)


def _names_limit(res, tmp):
    msg = res.err
    if "limit" not in msg or not any(ch.isdigit() for ch in msg):
        return f"the message gives no estimate and limit: {msg!r}"
    return None


def _no_duplicate_zero(res, tmp):
    """Point 9: a verdict (not inconclusive) and no zero listed twice in the root table."""
    r = res.value
    if r.verdict == "inconclusive":
        return f"inconclusive: {r.reason}"
    poles = np.asarray(r.poles)
    for i in range(poles.size):
        for j in range(i + 1, poles.size):
            if abs(poles[i] - poles[j]) <= 1e-6 * (1 + abs(poles[i])):
                return f"zero {poles[i]} listed twice"
    if len(r.methods_agreed) < 2:
        return f"methods_agreed = {r.methods_agreed}"
    return None


def _stable_double(res, tmp):
    why = _no_duplicate_zero(res, tmp)
    if why:
        return why
    # (s^1.99 + 1)^2: double zeros at exp(+-i pi/1.99), |arg s| = pi/1.99 > pi/2: stable
    if res.value.verdict != "stable":
        return f"verdict {res.value.verdict}, expected stable"
    return None


def _check_ok(value_check):
    return lambda res, tmp: value_check(res.value)


CASES = [
    # --- degree limits, refused at once with the estimate and the limit (CLI and API)
    *[
        Case(f"cli-degree-{txt}", ("stability", txt), max_s=1.0, check=_names_limit)
        for txt in ("s^5000+1", "s^1000.5+1", "s^20000+1", "s^1e300+1")
    ],
    Case("cli-order-too-fine", ("stability", "s^(1/3001)+1"), max_s=1.0),
    Case("cli-sheets-1e9", ("stability", "70s^1.8+1400s+2000", "--sheets", "1000000000"),
         max_s=1.0),
    Case("cli-sheets-0", ("stability", "70s^1.8+1400s+2000", "--sheets", "0")),
    Case("cli-sheets-text", ("stability", "s+1", "--sheets", "many")),
    Case("cli-sheets-not-multiple", ("stability", "70s^1.8+1400s+2000", "--sheets", "7")),
    Case("api-degree-5000", api=_stab("s^5000+1"), max_s=1.0, check=_names_limit),
    Case("api-degree-5000-maxdeg", api=_stab("s^5000+1", max_degree=100000), max_s=1.0,
         check=_names_limit),
    Case("api-tracking-5000.5", api=_stab("s^5000.5+1", method="zero-tracking"), max_s=1.0),
    Case("api-riemann-5000", api=_stab("s^5000+1", method="riemann-sheet"), max_s=1.0),
    Case("api-sheets-1e9", api=_stab("s+1", sheets=10**9), max_s=1.0),
    Case("api-max-sheets-1e12", api=_stab("s^0.5+1", max_sheets=10**12, sheets=10**11),
         max_s=1.0),
    Case("api-power-huge", api=lambda tmp: FOPolynomial.parse("s+1") ** (10**9), max_s=1.0),
    Case("api-many-terms", api=_stab("+".join(f"s^{k}" for k in range(1, 30001)) + "+1"),
         max_s=2.0, check=_names_limit),
    Case("cli-long-text", ("stability", "s" + "+s" * 300_000), max_s=1.0, check=_names_limit),
    # --- bad numbers: one line, never a numpy error
    Case("cli-subnormal-coef", ("stability", "1e-320s+1"), codes=(0, 2)),
    Case("cli-tiny-coef", ("stability", "1e-300s^2+1e300"), codes=(0, 1, 2)),
    Case("cli-huge-coef", ("stability", "1e308s^2+1e308s+1e-308"), codes=(0, 1, 2)),
    Case("cli-overflow-coef", ("stability", "1e309s+1")),
    Case("cli-nan-coef", ("stability", "nan s+1")),
    Case("cli-tiny-order", ("stability", "s^1e-300+1")),
    Case("cli-negative-order", ("stability", "s^-1+1")),
    Case("cli-zero", ("stability", "0")),
    Case("cli-constant", ("stability", "5")),
    Case("cli-empty", ("stability", "")),
    Case("cli-garbage", ("stability", "s^^2+1")),
    Case("cli-unicode", ("stability", "s²+1")),
    Case("cli-nul", ("stability", "s+1\x00")),
    Case("cli-rtol-nan", ("stability", "s+1", "--rational-tol", "nan")),
    Case("cli-btol-neg", ("stability", "s+1", "--boundary-tol", "-1")),
    Case("cli-rtol-huge", ("stability", "s^0.5+1", "--rational-tol", "1e300"), codes=(0, 2)),
    Case("api-option-unknown", api=_stab("s+1", tol=1)),
    Case("api-not-a-poly", api=_stab(object())),
    Case("api-pairs-bad", api=_stab([(1, "x"), (1, 0)])),
    Case("api-complex-coef", api=_stab([(1j, 1), (1, 0)])),
    Case("api-bool-sheets", api=_stab("s+1", sheets=True)),
    # --- point 9: near-multiple zeros at commensurate degrees in the hundreds
    Case("double-zero-m100", api=_stab(FOPolynomial.parse("s^1.99+1") ** 2), codes=(0,),
         check=_stable_double),
    Case("double-zero-m100-eps",
         api=_stab(FOPolynomial.parse("s^1.99+0.5") ** 2 + 1e-13), codes=(0,),
         check=_no_duplicate_zero),
    Case("triple-zero-m100", api=_stab(FOPolynomial.parse("s^1.01+1") ** 3), codes=(0,),
         check=_no_duplicate_zero),
    Case("triple-zero-m100-2", api=_stab(FOPolynomial.parse("s^1.01+2") ** 3), codes=(0,),
         check=_no_duplicate_zero),
    Case("triple-zero-m199", api=_stab(FOPolynomial.parse("s^1.99+1") ** 3), codes=(0,),
         check=_no_duplicate_zero),
]


@pytest.mark.parametrize("case", params(CASES))
def test_case(case, tmp_path):
    assert_clean(case, tmp_path)


def test_double_zero_table_lists_each_zero_once():
    from fracctl.stability import check_stability

    r = check_stability(FOPolynomial.parse("s^1.99+1") ** 2)
    # the zeros are exp(+-i pi/1.99) (closed form), each double
    exact = np.exp(1j * math.pi / 1.99)
    assert r.verdict == "stable"
    assert min(abs(r.poles - exact)) < 1e-6 and min(abs(r.poles - exact.conjugate())) < 1e-6
    assert r.margin_s == pytest.approx(math.pi / 1.99 - math.pi / 2, abs=1e-6)
    table = str(r)
    assert "2-fold" in table


# --------------------------------------------------------------------------- fuzzing
FUZZ = settings(max_examples=60, deadline=None, suppress_health_check=list(HealthCheck))

_num = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1e-320, 1e308, 5e-324, 1e-300, 1e300]),
    st.integers(-10**400, 10**400),
)
_order = st.one_of(_num, st.fractions(-1000, 1000, max_denominator=10**6).map(float))


@FUZZ
@given(st.lists(st.tuples(_num, _order), min_size=0, max_size=6))
def test_fuzz_check_stability_pairs(pairs):
    from fracctl.stability import check_stability

    try:
        r = check_stability(pairs)
    except FracctlError as err:
        assert "\n" not in str(err)
        return
    assert r.verdict in ("stable", "unstable", "marginal", "inconclusive")


_chars = st.sampled_from(list("s0123456789.+-^()/*e ") + ["s^", "1e400", "nan", "inf", "^("])


@FUZZ
@given(st.lists(_chars, max_size=40).map("".join),
       st.sampled_from([[], ["--sheets", "1000000000"], ["--sheets", "3"], ["--json"],
                        ["--method", "zero-tracking"], ["--method", "riemann-sheet"],
                        ["--rational-tol", "1e-300"], ["--residual-tol", "inf"]]))
def test_fuzz_cli_stability(text, extra):
    from _hardening import _run_inprocess

    code, out, err, exc = _run_inprocess(["stability", text, *extra])
    assert exc is None, exc
    assert code in (0, 1, 2)
    if code == 2:
        assert len(err.strip().splitlines()) == 1, err
