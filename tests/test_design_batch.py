"""The vectorised design check against fracctl check's scalar one, joint by joint."""

from __future__ import annotations

import numpy as np
import pytest

from fracctl.fjedr import design, design_margins, with_values
from fracctl.fjedr._scenario import load_scenario
from fracctl.fjedr.design._batch import DECISION_TOL, check_joints
from fracctl.problem import Uncertainty
from fracctl.robustness.sampling import sample_parameters

BOX = ("links.mass", "links.inertia", "links.length", "motors.K", "motors.J_m", "motors.B_m",
       "motors.k_m", "motors.L", "motors.R", "motors.k_b")


def _joints(n, seed=7):
    """The joints of n random plants of paper-sim2's +-10 % box, each under random gains and
    estimates wide enough that some fail the check (R_hat > R, high K_d)."""
    sc = load_scenario("paper-sim2")
    unc = Uncertainty.uniform(10.0, BOX)
    robot = sc.robot
    nominal = {k: np.array(getattr(getattr(robot, k.split(".")[0]), k.split(".")[1]))
               for k in BOX}
    rng = np.random.default_rng(seed)
    joints = []
    for i in range(n):
        values = dict(sample_parameters(unc, nominal, seed, i))
        values.update({"kd": rng.uniform(40, 600), "kp": rng.uniform(300, 3000),
                       "ki": rng.uniform(500, 5000), "R_hat_frac": rng.uniform(0.6, 1.1)})
        models, _ = design.joint_models(with_values(sc, values))
        joints += list(models)
    return joints, sc.sim.h


def _compare(joints, h, **kw):
    got = check_joints(joints, h=h, **kw)
    for k, (p, i, o) in enumerate(joints):
        jc = design.check_joint(p, i, o, h=h, margins=False, **kw)
        ref = design_margins(jc)
        assert got[k]["passed"] == jc.passed, (k, got[k], ref)
        assert got[k]["stable"] == ref["stable"], k
        for key in ("outer", "inner"):
            assert got[k][key] == pytest.approx(ref[key], rel=1e-9, abs=1e-12), (k, key)
    return got


def test_batch_verdicts_equal_the_scalar_check():
    joints, h = _joints(16)
    got = _compare(joints, h)
    assert {g["passed"] for g in got} == {True, False}  # both verdicts occur
    assert sum(g["route"] == "batch" for g in got) >= 0.9 * len(got)


def test_a_joint_at_a_threshold_goes_to_the_scalar_check():
    joints, h = _joints(3, seed=1)
    first = check_joints(joints, h=h)
    k = next(k for k, g in enumerate(first) if g["stable"])
    at = first[k]["outer"] + 0.1 * DECISION_TOL  # the limit where the batch cannot decide
    got = _compare(joints, h, min_damping=at)
    assert got[k]["route"] == "scalar"


def test_continuous_controller_and_empty_batch():
    joints, _ = _joints(4, seed=3)
    _compare(joints, 0.0)
    assert check_joints([]) == []


@pytest.mark.slow
def test_batch_verdicts_on_1000_plants_of_the_box():
    """fracctl check's verdict on each joint of 1,000 random plants (and gains) of the box."""
    joints, h = _joints(1000, seed=11)
    got = _compare(joints, h)
    assert sum(g["route"] == "batch" for g in got) >= 0.9 * len(got)
