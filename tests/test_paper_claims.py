"""The paper's Simulations 1 and 2 (section 7) and the hidden inner-loop requirement (notes s. 5).

Full runs: 20 s at h = 2e-4 (1e5 steps), compiled once per structure and cached.
"""

from __future__ import annotations

import os
import tempfile

import pytest

os.environ.setdefault(
    "FRACCTL_CACHE", os.path.join(tempfile.gettempdir(), f"fracctl-test-cache-{os.getuid()}")
)

from fracctl.fjedr._scenario import load_scenario  # noqa: E402
from fracctl.fjedr.simulation import CompiledSimulator, simulate  # noqa: E402
from fracctl.fjedr.simulation._reference import simulate_reference  # noqa: E402

pytestmark = pytest.mark.slow  # seconds per test (pytest -m 'not slow': the quick loop)

ERROR_KEYS = ("ts_error_max_ss_m", "ts_error_rms_ss_m", "js_error_max_ss_rad",
              "js_error_rms_ss_rad", "itae", "u_peak_ss_V", "v_demand_peak_ss_V")


@pytest.fixture(scope="module")
def sim1():
    return simulate(load_scenario("paper-sim1"), signals=False).metrics


@pytest.fixture(scope="module")
def sim2():
    return simulate(load_scenario("paper-sim2"), signals=False).metrics


def test_simulation1_claims(sim1):
    """'the norm of TS tracking error has a maximum value of about 7cm, while the norm of JS
    tracking errors are less than 7e-3 rad' (steady state)."""
    assert 0.06 < sim1["ts_error_max_ss_m"] < 0.08
    assert sim1["js_error_max_ss_rad"] < 7e-3
    assert sim1["saturated_fraction_ss"] == 0.0 and not sim1["diverged"]
    # the 7 cm are purely kinematic (notes): the 0.9x model puts the arm at X_d / 0.9, so the
    # error is |X_d| / 9, at most (0.35 sqrt(2) + 0.15) / 9 on this circle
    assert sim1["ts_error_max_ss_m"] == pytest.approx((0.35 * 2**0.5 + 0.15) / 9, rel=0.02)


def test_simulation2_claims(sim2):
    """Task space: 'end-effector position converges nicely' -- millimetres, no saturation."""
    assert 1e-4 < sim2["ts_error_max_ss_m"] < 5e-3
    assert sim2["saturated_fraction_ss"] == 0.0 and not sim2["diverged"]
    assert sim2["chatter"] < 1.0


@pytest.mark.parametrize("name", ["paper-sim1", "paper-sim2"])
def test_exact_motor_model_makes_the_voltage_chatter(name, sim1, sim2):
    """Notes section 5: R_hat = R leaves the 92 Hz electromechanical mode undamped."""
    base = {"paper-sim1": sim1, "paper-sim2": sim2}[name]
    exact = load_scenario(name).with_overrides({"controller.R_hat": [1.6, 1.6]})
    m = CompiledSimulator.for_scenario(exact).metrics(exact)  # same binary: R_hat is an input
    assert base["chatter"] < 1.0 and base["saturated_fraction_ss"] == 0.0
    assert m["chatter"] > 100.0  # about 85 Hz: 170 reversals a second
    assert m["saturated_fraction_ss"] > 0.2 and m["u_peak_ss_V"] == 40.0
    # the tracking error alone hides it
    assert m["ts_error_max_ss_m"] == pytest.approx(base["ts_error_max_ss_m"], rel=0.02)


@pytest.mark.parametrize("name", ["paper-sim1", "paper-sim2"])
def test_halving_the_step_changes_metrics_below_one_percent(name, sim1, sim2):
    base = {"paper-sim1": sim1, "paper-sim2": sim2}[name]
    half = simulate(load_scenario(name).with_overrides({"sim.h": 1e-4}), signals=False).metrics
    for key in ERROR_KEYS:
        assert half[key] == pytest.approx(base[key], rel=0.01), key
    assert half["saturated_fraction"] == base["saturated_fraction"] == 0.0


@pytest.mark.parametrize("name", ["paper-sim1", "paper-sim2"])
def test_compressed_operator_matches_full_memory(name):
    """Sum-of-exponentials D^gamma vs full-memory GL: every metric within 1e-6 (relative).

    1.9 s horizon (9500 steps) to keep the O(N^2) NumPy reference short (and its dot products
    below OpenBLAS's threading threshold of 1e4, which thrashes on a loaded 2-core machine);
    scripts/bench_simulate.py does the full 20 s.
    """
    sc = load_scenario(name).with_overrides({"sim.duration": 1.9, "sim.t_ss": 1.0})
    fast = simulate(sc, signals=False).metrics
    full = simulate_reference(sc, operator="full").metrics
    for key, val in full.items():
        if isinstance(val, float) and key != "chatter":
            assert fast[key] == pytest.approx(val, rel=1e-6, abs=1e-12), key
    assert fast["chatter"] == full["chatter"]


def test_large_switching_gain_also_chatters(sim1):
    """Notes section 5: rho of about 3 V and more does the same in Simulation 1."""
    sc = load_scenario("paper-sim1").with_overrides({"controller.rho": 3.5})
    m = CompiledSimulator.for_scenario(sc).metrics(sc)
    assert sim1["chatter"] < 1.0 and m["chatter"] > 100.0 and m["saturated_fraction_ss"] > 0.05


def test_step_4e4_excites_the_electromechanical_mode(sim1):
    """Notes section 3: h = 4e-4 starts to excite the 92 Hz mode (joint-space loop)."""
    m = simulate(load_scenario("paper-sim1").with_overrides({"sim.h": 4e-4}), signals=False)
    assert m.metrics["chatter"] > 50.0 > sim1["chatter"]


def test_joint_space_start_off_the_controllers_path_sits_at_the_limit():
    """Why sim.initial = "auto": starting on the true path gives the joint-space loop an initial
    error E(0) = q_d(0) - q(0) != 0, whose D^gamma spike (h^-gamma E(0)) winds the integrators up:
    the loop then sits at v_max with about 1 rad of error (cf. notes section 3)."""
    sc = load_scenario("paper-sim1").with_overrides({"sim.initial": "true"})
    m = CompiledSimulator.for_scenario(sc).metrics(sc)
    assert m["saturated_fraction_ss"] > 0.9 and m["js_error_max_ss_rad"] > 0.5
    assert m["v_demand_peak_V"] > 1e5


def test_without_the_integrator_preset_the_joint_loop_sits_at_the_limit():
    """Notes section 3: without the preset theta_d(0) = theta(0) the joint-space loop sits at
    v_max with about 1 rad of error."""
    sc = load_scenario("paper-sim1").with_overrides({"controller.integrator_preset": "false"})
    m = CompiledSimulator.for_scenario(sc).metrics(sc)
    assert m["saturated_fraction_ss"] > 0.9 and m["js_error_max_ss_rad"] > 0.5
