"""The batched native loop (SIMD lanes, lane pool) against the scalar loop, plant by plant."""

from __future__ import annotations

import json
import os
import tempfile

import numpy as np
import pytest

os.environ.setdefault(
    "FRACCTL_CACHE", os.path.join(tempfile.gettempdir(), f"fracctl-test-cache-{os.getuid()}")
)

from fracctl._support import limits  # noqa: E402
from fracctl.errors import ResourceLimitError  # noqa: E402
from fracctl.fjedr import with_values  # noqa: E402
from fracctl.fjedr._scenario import load_scenario  # noqa: E402
from fracctl.fjedr.simulation import (  # noqa: E402
    CompiledSimulator,
    simulate,
    simulate_batch,
)
from fracctl.fjedr.simulation._lanes import count_flops, vector_step_source  # noqa: E402
from fracctl.problem import Uncertainty  # noqa: E402
from fracctl.robustness.sampling import sample_parameters  # noqa: E402

SHORT = {"sim.duration": 0.06, "sim.t_ss": 0.03}  # 300 steps


@pytest.fixture(scope="module")
def base():
    return load_scenario("paper-sim2").with_overrides(SHORT)


@pytest.fixture(scope="module")
def sim(base):
    s = CompiledSimulator.for_scenario(base)
    if not s.compiled or s.lane_library() is None:
        pytest.skip("no C compiler: the batch runs on the virtual machine")
    return s


def _plants(base, n, seed=3):
    """n random plants of the +-10 % box, each with its own gains, order and estimates."""
    unc = Uncertainty.uniform(10.0, ("links.mass", "links.length", "motors.R", "motors.k_b",
                                      "motors.J_m", "motors.K"))
    sc0 = base
    nominal = {"links.mass": np.array(sc0.robot.links.mass),
               "links.length": np.array(sc0.robot.links.length),
               "motors.R": np.array(sc0.robot.motors.R),
               "motors.k_b": np.array(sc0.robot.motors.k_b),
               "motors.J_m": np.array(sc0.robot.motors.J_m),
               "motors.K": np.array(sc0.robot.motors.K)}
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        values = dict(sample_parameters(unc, nominal, seed, i))
        values.update({"kd": rng.uniform(60, 120), "kp": rng.uniform(700, 1300),
                       "ki": rng.uniform(1000, 3000), "gamma": rng.uniform(0.3, 0.9),
                       "R_hat_frac": rng.uniform(0.7, 0.95)})
        out.append(with_values(sc0, values))
    return out


def _same(a, b):
    """Metric dicts (or lists of them) equal to the last bit, NaN equal to NaN."""
    return json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)


def _arrays(sim, scenarios):
    pairs = [sim.inputs(s) for s in scenarios]
    return np.stack([a for a, _ in pairs]), np.stack([b for _, b in pairs])


def test_batch_equals_scalar_on_64_random_plants(base, sim):
    """Every lane computes the scalar step's numbers: final state and accumulators equal to
    the last bit, on every kernel this CPU runs (AVX-512, AVX2, SSE2)."""
    plants = _plants(base, 64)
    X0, P = _arrays(sim, plants)
    n = sim.structure.n_steps
    scalar = [sim._native.run(X0[j], P[j], n) for j in range(len(plants))]
    XS_s = np.stack([s[0] for s in scalar])
    ACC_s = np.stack([s[1] for s in scalar])
    itae = sim.state_layout.slices["itae_ts"].start - sim.state_layout.acc_start
    assert np.unique(ACC_s[:, itae]).size == 64  # the plants really differ
    native = sim._native
    for isa in range(1, native.lane_variants + 1):
        width = native.lane_width(isa)
        try:
            XS, ACC = native.run_batch(X0, P, n, isa=isa)
        except RuntimeError:  # a kernel this CPU lacks (code 3)
            continue
        np.testing.assert_array_equal(ACC, ACC_s, err_msg=f"lanes of width {width}")
        np.testing.assert_array_equal(XS, XS_s, err_msg=f"lanes of width {width}")
    m_batch = simulate_batch(plants)
    assert _same(m_batch, [sim.metrics(p) for p in plants])


def test_results_do_not_depend_on_batch_size_or_threads(base, sim):
    plants = _plants(base, 64, seed=11)
    ref = sim.run_batch(plants, lanes=False)  # one plant after the other
    for size in (1, 7, 64):
        got = []
        for lo in range(0, len(plants), size):
            got += sim.run_batch(plants[lo:lo + size])
        assert _same(got, ref), size
    assert _same(sim.run_batch(plants, threads=2), ref)


def test_a_nan_lane_fails_alone(base, sim):
    """A NaN parameter in one plant diverges that plant at its first step; its lane
    neighbours keep their numbers."""
    plants = _plants(base, 9, seed=5)
    X0, P = _arrays(sim, plants)
    kd = sim.param_layout.slices["controller.kd"]
    P[4, kd] = np.nan
    X0[6, sim.state_layout.slices["plant"].start] = np.inf
    n = sim.structure.n_steps
    XS, ACC = sim._native.run_batch(X0, P, n)
    for j in range(len(plants)):
        xs, acc, _ = sim._native.run(X0[j], P[j], n)
        np.testing.assert_array_equal(ACC[j], acc)
        np.testing.assert_array_equal(XS[j], xs)
    metrics = sim.run_batch_arrays(X0.T, P.T)
    assert [m["diverged"] for m in metrics] == [j in (4, 6) for j in range(len(plants))]
    assert metrics[4]["diverged_at_s"] == pytest.approx(sim.structure.h)
    assert _same(metrics[0], sim.metrics(plants[0]))


def test_a_diverged_plant_stops_and_keeps_its_time(base, sim):
    """R_hat >> R is positive current feedback: the loop runs away within milliseconds.  The
    batch stops that plant there (the next plant takes its lane) and reports the divergence
    time of the full signal run."""
    bad = base.with_overrides({"controller.R_hat": 20.0, "controller.v_max": 1e12})
    full = simulate(bad, on_divergence="return")
    plants = [bad] + _plants(base, 5, seed=9)
    got = simulate_batch(plants)
    assert got[0]["diverged"] and got[0]["diverged_at_s"] == full.metrics["diverged_at_s"]
    assert got[0]["diverged_at_s"] < 0.01
    assert _same(got[0], sim.metrics(bad))
    assert _same(got[1:], [sim.metrics(p) for p in plants[1:]])


def test_a_batch_too_large_is_refused_before_it_starts(base, sim, monkeypatch):
    monkeypatch.setattr(limits, "MAX_BATCH_BYTES", 10 * 2**20)
    need = 700 * (8.0 * sim.batch_values + limits.BATCH_BYTES_PER_PLANT)
    assert need > 10 * 2**20
    with pytest.raises(ResourceLimitError, match=rf"a batch of 700 closed loops needs about "
                       rf"{need / 2**30:.3g} GiB .* limit is .*MAX_BATCH_BYTES"):
        simulate_batch([base] * 700)


def test_translator_rejects_unknown_statements():
    src = ("static int casadi_f0(const casadi_real** arg, casadi_real** res, casadi_int* iw, "
           "casadi_real* w, int mem) {\n  casadi_real a0, a1;\n  a0=arg[0][0];\n  a1=%s;\n"
           "  res[0][0]=a1;\n  return 0;\n}")
    good = vector_step_source(src % "sin(a0)", "f")
    assert "fv_sin(a0)" in good and "r0[0]=a1;" in good
    assert "fv_fmax(a0,fv_bc(2.5e-01))" in vector_step_source(src % "casadi_fmax(a0,2.5e-01)",
                                                              "f")
    assert vector_step_source(src % "some_unknown_helper(a0)", "f") is None
    assert vector_step_source(src % "w[3]", "f") is None
    flops = count_flops(src % "(a0*a0)")
    assert flops == {"arith": 1, "select": 0}


def test_an_explicit_kernel_runs_only_where_the_cpu_has_it():
    """Asking for a kernel by number (``isa``) on a CPU without its instruction set returns
    code 3 (RuntimeError), never runs AVX-512 code on an AVX2 machine (SIGILL): every case of
    the entry point, explicit or automatic, is guarded by its CPU test."""
    import re

    src = ("static int casadi_f0(const casadi_real** arg, casadi_real** res, casadi_int* iw, "
           "casadi_real* w, int mem) {\n  casadi_real a0;\n  a0=arg[0][0];\n"
           "  res[0][0]=a0;\n  return 0;\n}")
    from fracctl.fjedr.simulation._lanes import lane_source, lane_variants

    entry = lane_source(src, "x86_64").split("fracctl_loop_lanes(", 1)[1]
    cases = re.findall(r"  if \((.*?)\) \{ if \(width\)", entry)
    assert len(cases) == len(lane_variants("x86_64")) == 3
    for k, ((_, target, _), cond) in enumerate(zip(lane_variants("x86_64"), cases,
                                                   strict=True)):
        test = f'__builtin_cpu_supports("{target}")' if target else "1"
        assert cond == f"(isa == 0 || isa == {k + 1}) && {test}", cond
