"""Monte-Carlo of the paper's closed loop on the compiled simulator (short horizons).

The physics check is paper-notes section 5: the controller's current feedback R_hat I damps the
electromechanical mode at sqrt(k_m k_b / (L J_m)) (about 92 Hz) only while the true armature
resistance exceeds R_hat; with R below R_hat the voltage chatters between +-v_max.  Sampling
only R around the paper's value (R_hat = 0.9 R stays fixed in the controller) must therefore
flag the plants with some R_j < R_hat_j as chattering, and the plants with every R_j well
above R_hat_j as smooth.  (The sampled loop, zero-order hold at h = 2e-4, needs a little more
resistance than the continuous-time analysis: measured, the boundary sits near R = 1.04 R_hat,
so samples with min_j R_j / R_hat_j in [1, 1.07] are not called.)
"""

from __future__ import annotations

import numpy as np
import pytest

from fracctl.fjedr._robust_model import (
    DEFAULT_PARAMETERS,
    KNOWN_PARAMETERS,
    ScenarioModel,
    apply_parameters,
)
from fracctl.fjedr.simulation import simulate
from fracctl.robustness import Uncertainty, robust

pytestmark = pytest.mark.slow  # seconds per test (pytest -m 'not slow': the quick loop)

# one structure (h, N) for every test here and in test_dask_cluster: one compiled binary
SETTINGS = {"sim.duration": "1.0", "sim.t_ss": "0.5"}


@pytest.fixture(scope="module")
def model():
    return ScenarioModel.from_scenario("paper-sim2", overrides=SETTINGS)


def test_sampling_changes_the_plant_never_the_controller(model):
    base = model.scenario
    params = {"motors.R": [1.2, 2.0], "links.length": [0.95, 1.05],
              "disturbance.amplitude": [0.3, 0.1]}
    sc = apply_parameters(base, params)
    assert sc.robot.motors.R == (1.2, 2.0) and sc.robot.links.length == (0.95, 1.05)
    assert sc.disturbance.amplitude == (0.3, 0.1)
    assert sc.controller == base.controller  # R_hat = 0.9 * 1.6, J_hat lengths 0.9 m, gains
    assert sc.controller.R_hat == pytest.approx((1.44, 1.44))
    assert sc.robot.motors.k_b == base.robot.motors.k_b and sc.sim == base.sim
    assert set(DEFAULT_PARAMETERS) < set(KNOWN_PARAMETERS)
    assert {"links.com", "motors.r"} == set(KNOWN_PARAMETERS) - set(DEFAULT_PARAMETERS)


def test_zero_spread_reproduces_the_nominal_simulation(model):
    import fracctl

    res = fracctl.robust(model, 0.0, samples=2, seed=1, executor="serial", figures=False)
    assert isinstance(res, fracctl.RobustResult)
    ref = simulate(model.scenario, signals=False, on_divergence="return").metrics
    for rec in res.records:
        assert rec["status"] == "ok"
        for key in ("ts_error_max_ss_m", "itae", "u_peak_V", "chatter", "saturated_fraction"):
            assert rec["metrics"][key] == ref[key]


def test_inner_loop_trap_r_below_r_hat_chatters(model, tmp_path):
    unc = Uncertainty.from_dict({"parameters": ["motors.R"], "percent": 25}, model.known)
    res = robust(model, unc, samples=16, seed=6, executor="serial", out=tmp_path / "trap")
    r_hat = np.asarray(model.scenario.controller.R_hat)
    below, above = 0, 0
    for rec in res.records:
        ratio = np.asarray(rec["parameters"]["motors.R"]) / r_hat
        chatters = rec["index"] in res.summary["chattering_indices"]
        if 1.0 <= np.min(ratio) <= 1.07:
            continue  # too close to the stability boundary to call
        if np.any(ratio < 1):
            below += 1
            assert chatters, f"R/R_hat = {ratio} should chatter ({rec['metrics']['chatter']}/s)"
            assert rec["metrics"]["saturated_fraction_ss"] > 0.05
        else:
            above += 1
            assert not chatters, f"R/R_hat = {ratio} should not chatter"
            assert rec["metrics"]["u_peak_ss_V"] < 0.9 * rec["metrics"]["v_max_V"]
    assert below >= 3 and above >= 3  # both sides of the boundary are exercised
    # every sample's metrics are those of simulating its plant directly (signals path)
    worst = res.worst("itae")
    direct = simulate(model.apply(worst["parameters"]), on_divergence="return")
    assert worst["metrics"]["itae"] == pytest.approx(direct.metrics["itae"], rel=1e-12)
    assert worst["metrics"]["chatter"] == pytest.approx(direct.metrics["chatter"], rel=1e-12)
    # the report: worst-case trajectories re-simulated, the page names the worst sample
    out = tmp_path / "trap"
    for name in ("worst_tracking.png", "worst_voltages.png", "metrics_box.png",
                 "sensitivity.png", "worst_chatter_voltages.png"):
        assert (out / name).stat().st_size > 5000
    page = (out / "summary.md").read_text()
    assert f"## Worst case of `itae`: sample {worst['index']}" in page
    assert "motors.R: uniform +-25 %" in page


def test_spec_ships_the_compiled_binary_to_a_fresh_worker(model, tmp_path):
    """A worker with an empty cache installs the shipped binary instead of compiling, and
    computes exactly what this process computes."""
    import json
    import os
    import pickle
    import subprocess
    import sys
    from pathlib import Path

    from fracctl.execution import Batch, run_batch

    spec = model.evaluator_spec()
    assert spec.binary and spec.binary_name.endswith(".so")
    params = {"motors.R": np.array([1.5, 1.7]), "links.mass": np.array([14.0, 6.5])}
    here = run_batch(spec, Batch(0, (0,), (params,)))
    (tmp_path / "spec.pkl").write_bytes(pickle.dumps((spec, params)))
    cache = tmp_path / "empty-cache"
    code = (
        "import json, pickle\n"
        "from fracctl.execution import Batch, run_batch\n"
        f"spec, params = pickle.loads(open({str(tmp_path / 'spec.pkl')!r}, 'rb').read())\n"
        "rec = run_batch(spec, Batch(0, (0,), (params,)))\n"
        "from fracctl.fjedr.simulation import CompiledSimulator\n"
        "info = CompiledSimulator.for_scenario(spec.scenario).info\n"
        "print(json.dumps({'rec': rec, 'compile_s': info['compile_s']}))\n"
    )
    env = dict(os.environ, FRACCTL_CACHE=str(cache),
               PYTHONPATH=str(Path(__file__).resolve().parents[1]))
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    there = json.loads(proc.stdout.strip().splitlines()[-1])
    assert (cache / spec.binary_name).read_bytes() == spec.binary  # installed, not rebuilt
    assert there["compile_s"] == 0.0
    assert there["rec"] == json.loads(json.dumps(here))  # bitwise the same metrics


def test_python_resume_takes_the_study_from_its_directory(model, tmp_path):
    unc = Uncertainty.from_dict({"parameters": ["motors.R"], "percent": 5}, model.known)
    first = robust(model, unc, samples=3, seed=4, executor="serial", out=tmp_path,
                   figures=False)
    # robust(resume=DIR) alone: scenario, uncertainty, seed and sample count from study.json,
    # nothing simulated again; a larger sample count extends the study with the same draws
    again = robust(resume=tmp_path, executor="serial", figures=False)
    assert again.timings["simulated"] == len(first.failed) == 0
    assert again.records == first.records and again.seed == 4 and again.samples == 3
    assert again.uncertainty == first.uncertainty
    more = robust(resume=tmp_path, samples=4, executor="serial", figures=False)
    assert more.timings["simulated"] == 1 and more.records[:3] == first.records
