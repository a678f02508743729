"""Scenarios of URDF arms: the [robot.urdf] table, per-joint checks with their origin, UR5."""

from __future__ import annotations

import numpy as np
import pytest

from fracctl.errors import ConfigError
from fracctl.fjedr._scenario import Scenario, load_scenario
from fracctl.fjedr._urdf_scenarios import UR5_JOINTS


def _toml(tmp_path, text: str):
    path = tmp_path / "s.toml"
    path.write_text(text)
    return path


def test_ur5_builtins_round_trip(tmp_path):
    for name, space in (("ur5-js", "joint"), ("ur5-ts", "task")):
        sc = load_scenario(name)
        assert sc.robot.n == 3 and sc.robot.links.joints == UR5_JOINTS
        assert sc.controller.space == space and sc.controller.link_lengths == ()
        assert sc.to_dict()["robot"]["urdf"]["tip"] == "tool0"
        assert load_scenario(sc.to_toml(tmp_path / f"{name}.toml")) == sc
        assert Scenario.from_dict(sc.to_dict()) == sc
        assert not any(k.startswith("links.") for k in sc.uncertainty.to_dict())


def test_ur5_stiffness_is_scaled_to_the_arm():
    """K_i = 500 d_i / 3.5: every joint's flexible mode is the paper's joint-2 one."""
    sc = load_scenario("ur5-ts")
    arm = sc.robot.links
    num = arm.numeric()
    from fracctl.fjedr._redundancy import solve_ik

    q_c = solve_ik(num.fk, num.jacobian, np.array([sc.trajectory.center]), np.array(arm.home))
    d = np.diag(num.rigid_terms(q_c[0], np.zeros(3))[0])
    np.testing.assert_allclose(np.sqrt(np.array(sc.robot.motors.K) / d), np.sqrt(500 / 3.5),
                               rtol=0.05)


def test_urdf_arm_on_a_paper_base_names_inherited_values(tmp_path):
    path = _toml(tmp_path, 'base = "paper-sim2"\n[robot.urdf]\npath = "fracctl:ur5"\n'
                 f'joints = {list(UR5_JOINTS)}\ntip = "tool0"\n')
    with pytest.raises(ConfigError, match=(
        r"robot.motors.K must have 3 values, one per joint of the URDF arm \(robot.urdf\); "
        r"got 2 values \[500.0, 500.0\] \(from base 'paper-sim2'\)"
    )):
        load_scenario(path)


def test_fewer_joints_on_a_ur5_base_names_the_base(tmp_path):
    path = _toml(tmp_path, 'base = "ur5-ts"\n[robot.urdf]\npath = "fracctl:ur5"\n'
                 'joints = ["shoulder_pan_joint", "shoulder_lift_joint"]\ntip = "tool0"\n'
                 '[robot.motors]\nK = [300.0, 300.0]\n')
    with pytest.raises(ConfigError, match=r"robot.motors.r must have 2 values.*base 'ur5-ts'"):
        load_scenario(path)


def test_a_file_value_of_the_wrong_length_names_the_file(tmp_path):
    path = _toml(tmp_path, 'base = "ur5-js"\n[controller]\nR_hat = [1.4, 1.4]\n')
    with pytest.raises(ConfigError, match=r"controller.R_hat must have 3 values.*from the "
                                          r"scenario file"):
        load_scenario(path)


@pytest.mark.parametrize(
    "overrides, match",
    [
        ({"controller.link_lengths": "[0.9, 0.9, 0.9]"}, "controller.link_lengths must be empty"),
        ({"robot.urdf.joints": "x"}, "joint 'x' is not in URDF fracctl:ur5"),
        ({"robot.urdf.tip": "nowhere"}, "tip link 'nowhere' is not in URDF"),
        ({"robot.urdf.task": "xz"}, "trajectory.center must have 2 values"),
        ({"uncertainty.links.mass.percent": 5}, "links.mass"),

    ],
)
def test_urdf_scenario_errors(overrides, match):
    with pytest.raises(ConfigError, match=match):
        load_scenario("ur5-ts").with_overrides(overrides)


@pytest.mark.parametrize("n", [1, 3])
def test_planar_arms_other_than_two_links_point_to_urdf(tmp_path, n):
    vals = ", ".join(["1.0"] * n)
    text = f'base = "paper-sim1"\n[robot.links]\nmass = [{vals}]\nlength = [{vals}]\n' \
           f'com = [{vals}]\ninertia = [{vals}]\n'
    for sec, keys in (("robot.motors", "K r J_m B_m k_m L R k_b"),
                      ("controller", "R_hat kb_hat link_lengths"),
                      ("disturbance", "amplitude frequency phase bias")):
        text += f"[{sec}]\n" + "".join(f"{k} = [{vals}]\n" for k in keys.split())
    with pytest.raises(ConfigError, match="planar arm .* must have 2 links.*as a URDF"):
        load_scenario(_toml(tmp_path, text))


def test_relative_urdf_path_is_relative_to_the_toml(tmp_path, monkeypatch):
    from fracctl.fjedr._urdf import resolve_urdf

    sub = tmp_path / "robots"
    sub.mkdir()
    (sub / "arm.urdf").write_text(resolve_urdf("fracctl:ur5")[1])
    (sub / "s.toml").write_text('base = "ur5-ts"\n[robot.urdf]\npath = "arm.urdf"\n'
                                f'joints = {list(UR5_JOINTS)}\ntip = "tool0"\n'
                                'home = [0.0, -1.2, 1.8]\n')
    monkeypatch.chdir(tmp_path)  # elsewhere than the file
    sc = load_scenario("robots/s.toml")
    assert sc.robot.links.chain == load_scenario("ur5-ts").robot.links.chain


def test_more_task_coordinates_than_joints():
    d = load_scenario("ur5-ts").to_dict()
    d["robot"]["urdf"].update(joints=list(UR5_JOINTS[1:]), home=[-1.2, 1.8])
    for table in (d["robot"]["motors"], d["disturbance"]):
        for key, v in table.items():
            table[key] = v[:2]
    for key in ("R_hat", "kb_hat"):
        d["controller"][key] = d["controller"][key][:2]
    with pytest.raises(ConfigError, match="at least as many joints as task coordinates"):
        Scenario.from_dict(d)
