"""The compiled closed-loop simulator against interpreted and independent references."""

from __future__ import annotations

import os
import pickle
import tempfile

import casadi as ca
import numpy as np
import pytest

os.environ.setdefault(
    "FRACCTL_CACHE", os.path.join(tempfile.gettempdir(), f"fracctl-test-cache-{os.getuid()}")
)

from fracctl.errors import ConfigError, SimulationDiverged  # noqa: E402
from fracctl.fjedr._scenario import load_scenario  # noqa: E402
from fracctl.fjedr.simulation import (  # noqa: E402
    CompiledSimulator,
    SimResult,
    initial_conditions,
    simulate,
)
from fracctl.fjedr.simulation import _codegen as codegen  # noqa: E402
from fracctl.fjedr.simulation._layout import signal_layout  # noqa: E402
from fracctl.fjedr.simulation._reference import simulate_reference  # noqa: E402
from fracctl.fjedr.simulation._step import build_step  # noqa: E402
from fracctl.fjedr.simulation._structure import SimStructure  # noqa: E402
from fracctl.problem._metrics import summarize  # noqa: E402

SHORT = {"sim.duration": 0.1, "sim.t_ss": 0.05}  # 500 steps


@pytest.fixture(scope="module", params=["paper-sim1", "paper-sim2"])
def short(request):
    return load_scenario(request.param).with_overrides(SHORT)


@pytest.fixture(scope="module")
def short_result(short):
    return simulate(short)


def _rel(a, b):
    return np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300)


@pytest.mark.slow
def test_compiled_agrees_with_interpreted_step(short, short_result):
    """The generated C and the CasADi virtual machine evaluate the same step."""
    st = SimStructure.from_scenario(short)
    step, _, sl = build_step(st)
    sim = CompiledSimulator.for_scenario(short)
    assert sim.compiled
    xs, p = sim.inputs(short)
    sigs = []
    for _ in range(st.n_steps + 1):
        xs_next, sig, acc = step(xs, p)
        sigs.append(np.array(sig).ravel())
        xs = xs_next
    sig = np.array(sigs)
    layout = signal_layout(st.n)
    for name, rows in layout.items():
        ref = sig[:, rows]
        got = short_result.signals[name]
        assert got.shape == ref.shape
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-9 * max(1.0, np.abs(ref).max()))


@pytest.mark.slow
def test_compiled_agrees_with_numpy_reference(short, short_result):
    """An independent plain NumPy loop of the same discrete algorithm (both operators).

    The states agree to rounding; the voltage to about 1e-8 relative, because the
    D^(1+gamma) term amplifies rounding by K_d k_b h^(-1-gamma) (about 1e8 here).
    """
    for op in ("soe", "full"):
        ref = simulate_reference(short, operator=op)
        for name in ("q", "q_dot", "theta", "X"):
            assert _rel(short_result.signals[name], ref.signals[name]) < 1e-10, (op, name)
        for name in ("current", "u", "v", "theta_d"):
            assert _rel(short_result.signals[name], ref.signals[name]) < 1e-6, (op, name)
        for key in ("ts_error_max_m", "js_error_max_rad", "itae", "u_peak_V"):
            assert short_result.metrics[key] == pytest.approx(ref.metrics[key], rel=1e-6)


def test_metrics_paths_agree(short, short_result):
    """In-loop metrics (metrics-only path) == signal path == metrics.summarize on the arrays."""
    sim = CompiledSimulator.for_scenario(short)
    fast = sim.metrics(short)
    full = short_result.metrics
    c = short.controller
    arr = summarize(short_result.t, short_result.signals, v_max=c.v_max, t_ss=short.sim.t_ss,
                    chatter_threshold=short.sim.chatter_threshold, space=c.space)
    for key, val in arr.items():
        assert np.allclose(fast[key], full[key], rtol=1e-13, atol=0), key
        assert np.allclose(full[key], val, rtol=1e-9, atol=1e-15), key


def test_initial_state_on_path_with_zero_errors(short, short_result):
    s = short_result.signals
    n = short.robot.n
    assert s["theta_d"][0] == pytest.approx(s["theta"][0], abs=1e-12)  # preset: e(0) = 0
    if short.controller.space == "task":
        np.testing.assert_allclose(s["X"][0], s["X_d"][0], atol=1e-14)
    else:  # joint space: on the controller's q_d (estimated lengths)
        np.testing.assert_allclose(s["q"][0], s["q_d"][0], atol=1e-14)
    for name in ("q", "q_dot", "theta", "theta_dot", "current", "q_d", "theta_d", "u", "v", "S"):
        assert s[name].shape == (501, n), name
    assert s["X"].shape == s["X_d"].shape == (501, 2)
    assert short_result.t[-1] == pytest.approx(0.1) and short_result.t.shape == (501,)


def test_result_contract(short_result):
    assert isinstance(short_result, SimResult)
    d = short_result.to_dict()
    assert set(d) == {"scenario", "metrics", "stability", "timings"}
    assert d["stability"]["paper"]["verdict"] == "stable"
    for key in ("ts_error_max_ss_m", "ts_error_rms_ss_m", "js_error_max_ss_rad",
                "js_error_rms_ss_rad", "itae", "u_peak_V", "u_peak_ss_V", "v_demand_peak_V",
                "saturated_fraction", "saturated_fraction_ss", "chatter", "diverged"):
        assert key in d["metrics"], key
    assert set(d["timings"]) >= {"compile_s", "run_s", "total_s"}
    import json

    from fracctl._support.io import to_jsonable

    json.dumps(to_jsonable(d), allow_nan=False)


def test_batch_matches_single_runs(short):
    sim = CompiledSimulator.for_scenario(short)
    variants = [short.with_overrides({"controller.kd": kd, "robot.motors.R": r})
                for kd, r in ((70.0, 1.6), (40.0, 1.5), (90.0, 1.7))]
    single = [sim.metrics(v) for v in variants]
    for threads in (1, 2):
        batch = sim.run_batch(variants, threads=threads)
        for a, b in zip(batch, single, strict=True):
            for key in ("itae", "ts_error_max_m", "u_peak_V", "chatter"):
                assert a[key] == b[key], key
    assert single[0]["itae"] != single[1]["itae"]  # the parameters really are inputs


def test_pickle_and_cache(short):
    sim = CompiledSimulator.for_scenario(short)
    assert pickle.loads(pickle.dumps(sim)) is sim  # re-created from the structure (registry)
    st = sim.structure
    so = codegen.cache_dir() / f"fracctl_{st.key()}.so"
    assert so.exists()
    funcs, info = codegen.compile_functions(st)
    assert info["cached"] and info["compile_s"] == 0.0
    x0, p = sim.inputs(short)
    n = st.n_steps
    np.testing.assert_array_equal(funcs["native"].run(x0, p, n)[1], sim._native.run(x0, p, n)[1])


def test_progress_path_equals_single_call(short, short_result):
    sim = CompiledSimulator.for_scenario(short)
    t, sig, m = sim.run_signals(short, progress=True)
    for name, arr in sig.items():
        np.testing.assert_allclose(arr, short_result.signals[name], rtol=1e-14, atol=1e-12)
    assert m["itae"] == pytest.approx(short_result.metrics["itae"], rel=1e-14)


@pytest.mark.slow
def test_virtual_machine_fallback(monkeypatch, tmp_path, capfd):
    sc = load_scenario("paper-sim2").with_overrides({"sim.duration": 0.02, "sim.t_ss": 0.01})
    monkeypatch.setenv("FRACCTL_CACHE", str(tmp_path))
    monkeypatch.setattr(codegen, "c_compiler", lambda: None)
    vm = CompiledSimulator(SimStructure.from_scenario(sc))
    assert not vm.compiled
    assert "no C compiler found" in capfd.readouterr().err
    monkeypatch.undo()
    compiled = CompiledSimulator.for_scenario(sc)
    a, b = vm.metrics(sc), compiled.metrics(sc)
    for key in ("itae", "ts_error_max_m", "u_peak_V"):
        assert a[key] == pytest.approx(b[key], rel=1e-12)
    t, sig, _ = vm.run_signals(sc)
    assert sig["u"].shape == (101, 2)


@pytest.mark.slow
def test_divergence_runaway_bound():
    # the runaway bound on |I|; the initial current holds gravity, I = r g(q) / k_m ~ 7.8 A
    sc = load_scenario("paper-sim1").with_overrides(SHORT | {"sim.current_bound": 5.0})
    i0 = initial_conditions(sc)["plant"][8]
    assert i0 > 5.0
    with pytest.raises(SimulationDiverged, match=r"diverged at t = 0.0002 s") as info:
        simulate(sc)
    assert info.value.time == pytest.approx(2e-4)
    assert info.value.state["current"][0] == i0  # the last good state: the initial one
    r = simulate(sc, on_divergence="return", signals=False)
    assert r.metrics["diverged"] and r.metrics["diverged_at_s"] == pytest.approx(2e-4)
    with pytest.raises(SimulationDiverged):
        simulate_reference(sc)


def test_divergence_of_an_unstable_current_loop():
    # R_hat >> R is positive current feedback; without the limiter the current runs away
    sc = load_scenario("paper-sim2").with_overrides(
        SHORT | {"controller.R_hat": 20.0, "controller.v_max": 1e12}
    )
    r = simulate(sc, on_divergence="return")
    t_div = r.metrics["diverged_at_s"]
    assert r.metrics["diverged"] and 0 < t_div < 0.01
    state = r.metrics["diverged_state"]
    assert all(np.isfinite(v).all() for v in state.values())
    assert max(abs(i) for i in state["current"]) <= 1000.0
    ref = simulate_reference(sc, on_divergence="return")
    assert ref.metrics["diverged_at_s"] == pytest.approx(t_div)


@pytest.mark.parametrize("gamma", [0.23, 0.6137, 0.95])
def test_one_binary_serves_every_gamma(gamma):
    """gamma is a runtime parameter: one binary, and each order's metrics match the NumPy loop
    with full-memory GL of that order."""
    base = load_scenario("paper-sim2").with_overrides(SHORT)
    sim = CompiledSimulator.for_scenario(base)
    sc = base.with_overrides({"controller.gamma": gamma})
    assert CompiledSimulator.for_scenario(sc) is sim and sim.accepts(sc)
    m = sim.metrics(sc)
    ref = simulate_reference(sc, operator="full").metrics
    for key in ("itae", "ts_error_max_m", "js_error_rms_rad", "u_peak_V", "v_demand_peak_V"):
        assert m[key] == pytest.approx(ref[key], rel=1e-6), key
    assert m["itae"] != pytest.approx(sim.metrics(base)["itae"], rel=1e-3)


def test_bad_inputs():
    s1 = load_scenario("paper-sim1").with_overrides(SHORT)
    sim = CompiledSimulator.for_scenario(s1)
    with pytest.raises(ConfigError, match="structural settings differ"):
        sim.inputs(s1.with_overrides({"sim.h": 1e-4}))
    with pytest.raises(ConfigError, match="on_divergence must be"):
        simulate(s1, on_divergence="ignore")
    with pytest.raises(ConfigError, match="outside the workspace"):
        simulate(s1.with_overrides({"trajectory.center": [1.8, 0.0]}))
    with pytest.raises(ConfigError, match="estimated"):  # reachable only by the true arm
        simulate(s1.with_overrides({"trajectory.center": [1.85, 0.0], "trajectory.radius": 0.0}))
    x0, p = sim.inputs(s1)
    from fracctl.errors import DimensionError

    with pytest.raises(DimensionError, match="p must have"):
        sim.run_metrics(x0, p[:-1])
    assert ca.__version__  # casadi importable (used by the simulator)


def test_non_finite_state_is_divergence(short):
    sim = CompiledSimulator.for_scenario(short)
    x0, p = sim.inputs(short)
    x0[sim.state_layout.slices["plant"].start + 1] = np.nan  # q_2
    m = sim.run_metrics(x0, p)
    assert m["diverged"] and m["diverged_at_s"] == pytest.approx(short.sim.h)


def test_package_level_simulate_is_callable(short):
    import fracctl

    # the module is fracctl.simulation, so fracctl.simulate stays the function
    r = fracctl.simulate(short, signals=False)
    assert r.metrics["itae"] == pytest.approx(simulate(short, signals=False).metrics["itae"])


@pytest.mark.slow
def test_in_loop_reversal_counter_equals_reversal_count():
    """The compiled loop's hysteresis counter against fracctl.metrics.reversal_count on random
    walks with many reversals (two channels, threshold 1)."""
    from fracctl.fjedr.simulation._step import _hysteresis
    from fracctl.problem._metrics import reversal_count

    u = ca.SX.sym("u", 2)
    lo, hi, dr, rev = (ca.SX.sym(k, 2) for k in ("lo", "hi", "dr", "rev"))
    f = ca.Function("h", [u, lo, hi, dr, rev], list(_hysteresis(u, lo, hi, dr, rev, 1.0)))
    rng = np.random.default_rng(5)
    x = np.cumsum(rng.normal(0, 0.7, (3000, 2)), axis=0)
    state = [np.zeros(2), np.zeros(2), np.full(2, 2.0), np.zeros(2)]
    for row in x:
        state = [np.asarray(v).ravel() for v in f(row, *state)]
    expected = reversal_count(x, 1.0)
    assert expected.min() > 100
    np.testing.assert_array_equal(state[3], expected)


def test_native_loop_equals_the_virtual_machine_step_by_step(short):
    """The native driver keeps the operators' memory itself (a ring and the modes) and sums in
    the order of the CasADi operator: the states after N steps are the same numbers, bit for
    bit (same operations in the same order, no -ffast-math)."""
    st = SimStructure.from_scenario(short)
    step, _, _ = build_step(st)
    sim = CompiledSimulator.for_scenario(short)
    xs, p = sim.inputs(short)
    n = 200
    ref = ca.DM(xs)
    for _ in range(n):
        ref = step(ref, p)[0]
    got, _, _ = sim._native.run(xs, p, n)
    np.testing.assert_array_equal(got, np.asarray(ref).ravel())


def test_rk4_with_shared_sines_matches_plain_rk4():
    """The planar arm's RK4 with two sin/cos pairs per joint (angle-sum identities and a series
    for the small stage increments) against :func:`fracctl.integrators.rk4`."""
    from fracctl.fjedr import _model as robots
    from fracctl.fjedr._integrators import rk4
    from fracctl.fjedr.simulation._step import _rk4_shared_trig

    robot = robots.two_link_params()
    x = ca.SX.sym("x", 10)
    u = ca.SX.sym("u", 2)

    def f(tt, xx, trig=None):
        return robots.state_derivative(robot, xx, u, trig=trig)

    h = 2e-4
    plain = ca.Function("plain", [x, u], [rk4(f, 0.0, x, h, 2)])
    shared = ca.Function("shared", [x, u], [_rk4_shared_trig(f, 0.0, x, h, 2, 2)])
    rng = np.random.default_rng(3)
    for scale in (1.0, 50.0, 400.0):  # link rates up to the runaway bound (500 rad/s)
        x0 = rng.uniform(-1, 1, 10) * np.array([3, 3, scale, scale, 100, 100, 1e3, 1e3, 5, 5])
        u0 = rng.uniform(-20, 20, 2)
        a = np.asarray(plain(x0, u0)).ravel()
        b = np.asarray(shared(x0, u0)).ravel()
        np.testing.assert_allclose(b, a, rtol=1e-13, atol=1e-13 * np.max(np.abs(a)))


def test_workspace_check_of_a_circle_agrees_with_the_sampled_check():
    """The analytic test (the circle inside the annulus with a margin) never accepts a circle
    the sampled inverse kinematics refuses; near the boundary the points are checked."""
    from fracctl.fjedr._model import inverse_kinematics_np
    from fracctl.fjedr._trajectories import Circle
    from fracctl.fjedr.simulation._simulator import _circle_inside

    rng = np.random.default_rng(7)
    accepted = 0
    for _ in range(400):
        lengths = tuple(rng.uniform(0.3, 1.2, 2))
        c = Circle(center=tuple(rng.uniform(-1.2, 1.2, 2)), radius=float(rng.uniform(0, 0.8)))
        if _circle_inside(c, lengths):
            accepted += 1
            Xd, _, _ = c.evaluate(np.linspace(0.0, c.period, 721))
            inverse_kinematics_np(lengths, Xd)  # raises ConfigError if a point is outside
    assert 20 < accepted < 400
    sc = load_scenario("paper-sim2")
    with pytest.raises(ConfigError, match="outside the workspace"):
        initial_conditions(sc.with_overrides({"trajectory.radius": 2.5}))
