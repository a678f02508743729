"""Hardening table, Python API family: bad arguments to the public functions raise a
FracctlError (never TypeError, ValueError, AxisError or MemoryError from below), and
fuzzing of ``Scenario.with_overrides`` and ``fracdiff``."""

from __future__ import annotations

import numpy as np
import pytest
from _hardening import Case, assert_clean, params
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fracctl.errors import FracctlError


def _load(arg):
    def call(tmp):
        import fracctl

        return fracctl.load_scenario(arg)

    return call


def _over(arg):
    def call(tmp):
        import fracctl

        return fracctl.load_scenario("paper-sim2").with_overrides(arg)

    return call


def _fracdiff(*args, **kw):
    def call(tmp):
        from fracctl.operators import fracdiff

        return fracdiff(*args, **kw)

    return call


def _complex_exact(res, tmp):
    # D^0.5 is linear: D(x + i y) = D x + i D y
    from fracctl.operators import fracdiff

    t = np.linspace(0, 1, 50)
    want = fracdiff(t**2, 0.5, t[1]) + 1j * fracdiff(t, 0.5, t[1])
    got = res.value
    if isinstance(got, FracctlError):
        return None  # refusing complex input is clean too
    if not np.iscomplexobj(got) or not np.allclose(got, want, rtol=1e-13, atol=1e-13):
        return "complex input silently cut to its real part"
    return None


def _accepted(res, tmp):
    return None if res.code == 0 else f"refused: {res.err}"


def _robust_api(**kw):
    def call(tmp):
        import fracctl

        return fracctl.robust("paper-sim2", out=tmp / "r", figures=False, **kw)

    return call


def _simulate_api(arg):
    def call(tmp):
        import fracctl

        return fracctl.simulate(arg)

    return call


_T = np.linspace(0, 1, 50)

CASES = [
    Case("load-none", api=_load(None)),
    Case("load-int", api=_load(5)),
    Case("load-bytes", api=_load(b"paper-sim2")),
    Case("load-list", api=_load(["paper-sim2"])),
    Case("load-empty", api=_load("")),
    Case("load-nul", api=_load("paper\x00.toml")),
    Case("overrides-string", api=_over("controller.kd=80")),
    Case("overrides-list", api=_over([("controller.kd", 80)])),
    Case("overrides-int", api=_over(5)),
    Case("overrides-key-int", api=_over({5: 1})),
    Case("overrides-value-object", api=_over({"controller.kd": object()})),
    Case("overrides-value-complex", api=_over({"controller.kd": 1j})),
    Case("overrides-value-dict", api=_over({"controller.kd": {"a": 1}})),
    Case("overrides-chunk-int64", api=_over({"sim.chunk": np.int64(50)}), codes=(0,),
         check=_accepted),
    Case("overrides-substeps-int32", api=_over({"sim.substeps": np.int32(2)}), codes=(0,),
         check=_accepted),
    Case("overrides-kd-float32", api=_over({"controller.kd": np.float32(80)}), codes=(0,),
         check=_accepted),
    Case("overrides-chunk-bool", api=_over({"sim.chunk": True})),
    Case("overrides-mass-3", api=_over({"robot.links.mass": [1, 2, 3]}),
         check=lambda res, tmp: None if "mass" in res.err and "length" not in res.err
         else f"wrong key named: {res.err}"),
    Case("overrides-array-2d", api=_over({"robot.motors.R": np.ones((2, 2))})),
    Case("fracdiff-axis-5", api=_fracdiff(np.ones(10), 0.5, 0.1, axis=5)),
    Case("fracdiff-axis-float", api=_fracdiff(np.ones(10), 0.5, 0.1, axis=0.5)),
    Case("fracdiff-complex", api=_fracdiff(_T**2 + 1j * _T, 0.5, _T[1]), codes=(0, 2),
         check=_complex_exact),
    Case("fracdiff-object", api=_fracdiff(np.array([object()] * 3), 0.5, 0.1)),
    Case("fracdiff-string", api=_fracdiff("abc", 0.5, 0.1)),
    Case("fracdiff-empty", api=_fracdiff(np.ones(0), 0.5, 0.1)),
    Case("fracdiff-nan-alpha", api=_fracdiff(np.ones(10), float("nan"), 0.1)),
    Case("fracdiff-h-neg", api=_fracdiff(np.ones(10), 0.5, -0.1)),
    Case("fracdiff-kind", api=_fracdiff(np.ones(10), 0.5, 0.1, kind="xx")),
    Case("fracdiff-0d", api=_fracdiff(np.float64(3.0), 0.5, 0.1)),
    Case("gl-weights-n-float", api=lambda tmp: __import__(
        "fracctl.operators", fromlist=["gl_weights"]).gl_weights(0.5, 2.5)),
    Case("gl-weights-n-neg", api=lambda tmp: __import__(
        "fracctl.operators", fromlist=["gl_weights"]).gl_weights(0.5, -1)),
    Case("simulate-path", api=_simulate_api(__import__("pathlib").Path("/nonexistent.toml"))),
    Case("simulate-none", api=_simulate_api(None)),
    Case("robust-negative-R", api=_robust_api(
        uncertainty={"motors.R": {"range": [-2.0, -1.0]}}, samples=2)),
    Case("robust-samples-float", api=_robust_api(samples=2.5)),
    Case("robust-samples-bool", api=_robust_api(samples=True)),
    Case("robust-executor-bad", api=_robust_api(samples=2, executor="nope")),
    Case("tune-budget-neg", api=lambda tmp: __import__("fracctl").tune(
        search=__import__("fracctl").tuning.Search(budget=-1), out=tmp / "t")),
    Case("stability-kw-unknown", api=lambda tmp: __import__("fracctl").check_stability(
        "s+1", bogus=1)),
]


@pytest.mark.parametrize("case", params(CASES))
def test_case(case, tmp_path):
    assert_clean(case, tmp_path)


# --------------------------------------------------------------------------- fuzzing
FUZZ = settings(max_examples=60, deadline=None, suppress_health_check=list(HealthCheck))
_KEYS = st.sampled_from([
    "controller.kd", "controller.gamma", "sim.h", "sim.duration", "sim.chunk", "sim.substeps",
    "robot.motors.R", "robot.links.mass", "controller.R_hat", "sim.initial", "controller.space",
    "uncertainty.motors.R", "name", "nope", "robot", "", "controller.kd.x", "sim.t_ss"])
_VALS = st.one_of(
    st.none(), st.booleans(), st.integers(-10**30, 10**30), st.floats(allow_nan=True),
    st.text(max_size=10), st.lists(st.floats(allow_nan=True), max_size=4),
    st.sampled_from([np.int64(5), np.float32(1.5), np.array([1.0, 2.0]), 1j, b"x",
                     {"range": [1, 2]}, [[1]], (), "nan", "1e400", "9" * 500]),
)


@FUZZ
@given(st.dictionaries(_KEYS, _VALS, min_size=1, max_size=3))
def test_fuzz_with_overrides(over):
    import fracctl

    sc = fracctl.load_scenario("paper-sim2")
    try:
        sc.with_overrides(over)
    except FracctlError as err:
        assert "\n" not in str(err).strip()


_ARRAYS = st.one_of(
    st.lists(st.floats(allow_nan=True, width=64), max_size=30).map(np.array),
    st.sampled_from([np.ones((3, 4)), np.ones((0, 3)), np.ones(1), np.array([np.inf, 1.0]),
                     np.arange(5) + 0j, np.array(["a"]), np.ones((2, 2, 2)), 3.0, None, "x"]),
)


@FUZZ
@given(_ARRAYS, st.one_of(st.floats(allow_nan=True), st.integers(-5, 5)),
       st.one_of(st.floats(allow_nan=True), st.sampled_from([1e-320, 0.0, -1.0, 1e300])),
       st.sampled_from(["rl", "caputo", "gl", "bad"]),
       st.sampled_from([None, "gl", "l1", "bdf2", "bad"]), st.integers(-4, 4))
def test_fuzz_fracdiff(x, alpha, h, kind, scheme, axis):
    from fracctl.operators import fracdiff

    try:
        y = fracdiff(x, alpha, h, kind, scheme, axis=axis)
    except FracctlError as err:
        assert "\n" not in str(err).strip()
        return
    assert np.shape(y) == np.shape(x)
