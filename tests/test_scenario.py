"""Scenarios: built-ins, TOML round trip, overrides and their errors."""

from __future__ import annotations

import dataclasses

import pytest

from fracctl.errors import ConfigError
from fracctl.fjedr._scenario import Scenario, builtin_scenarios, load_scenario


def test_builtin_paper_gains():
    assert set(builtin_scenarios()) == {"paper-sim1", "paper-sim2", "ur5-js", "ur5-ts"}
    c1 = load_scenario("paper-sim1").controller
    assert (c1.space, c1.c1, c1.kd, c1.kp, c1.gamma, c1.ki, c1.epsilon) == (
        "joint", 50.0, 70.0, 1400.0, 0.8, 2000.0, 0.2)
    c2 = load_scenario("paper-sim2").controller
    assert (c2.space, c2.c1, c2.kd, c2.kp, c2.ki, c2.gamma, c2.epsilon) == (
        "task", 10.0, 90.0, 1000.0, 2000.0, 0.6, 0.2)
    for c in (c1, c2):  # notes section 3 defaults
        assert c.v_max == 40.0 and c.rho == 2.0
        assert c.R_hat == pytest.approx((1.44, 1.44)) and c.kb_hat == pytest.approx((0.234,) * 2)
        assert c.link_lengths == pytest.approx((0.9, 0.9))
    s = load_scenario("paper-sim1")
    assert (s.sim.h, s.sim.duration, s.sim.t_ss, s.sim.n_steps) == (2e-4, 20.0, 5.0, 100_000)
    t = s.trajectory
    assert (t.center, t.radius, t.period, t.direction) == ((0.35, 0.35), 0.15, 10.0, 1)
    X, _, _ = t.evaluate(0.0)
    assert X.tolist() == [0.5, 0.35]
    assert s.disturbance.amplitude == (0.0, 0.0)


def test_dict_and_toml_round_trip(tmp_path):
    for name in builtin_scenarios():
        s = load_scenario(name)
        assert Scenario.from_dict(s.to_dict()) == s
        path = s.to_toml(tmp_path / f"{name}.toml")
        assert load_scenario(str(path)) == s


def test_toml_with_base_and_overrides(tmp_path):
    path = tmp_path / "mine.toml"
    path.write_text(
        'base = "paper-sim2"\nname = "mine"\n[controller]\nkd = 55.0\n'
        '[robot.motors]\nR = [1.7, 1.5]\n[sim]\nduration = 2.0\nt_ss = 1.0\n'
        '[uncertainty]\npercent = 5\nparameters = ["motors.R", "motors.k_b"]\n'
        '[uncertainty."motors.R"]\npercent = 30\n'
    )
    s = load_scenario(str(path))
    assert s.name == "mine" and s.controller.kd == 55.0 and s.controller.kp == 1000.0
    assert s.robot.motors.R == (1.7, 1.5) and s.sim.duration == 2.0
    # the file's [uncertainty] table replaces the base's whole: its percent applies to its list
    assert s.uncertainty.names == ("motors.R", "motors.k_b")
    assert s.uncertainty["motors.R"].percent == 30 and s.uncertainty["motors.k_b"].percent == 5


def test_default_uncertainty_is_the_issue_list():
    unc = load_scenario("paper-sim1").uncertainty
    assert unc.names == (
        "links.mass", "links.inertia", "links.length", "motors.K", "motors.J_m", "motors.B_m",
        "motors.k_m", "motors.L", "motors.R", "motors.k_b", "disturbance.amplitude")
    assert all(p.distribution == "uniform" and p.percent == 10 for p in unc.parameters)


def test_per_parameter_uncertainty_toml_round_trip(tmp_path):
    path = tmp_path / "unc.toml"
    path.write_text(
        'base = "paper-sim2"\n[uncertainty]\npercent = 10\ndistribution = "uniform"\n'
        'parameters = ["links.mass", "motors.R", "disturbance.amplitude"]\n'
        'chatter_threshold = 15\n'
        '[uncertainty."motors.R"]\ndistribution = "normal"\npercent = 5\n'
        '[uncertainty."disturbance.amplitude"]\ndistribution = "range"\nlow = 0\nhigh = 0.5\n'
    )
    s = load_scenario(str(path))
    unc = s.uncertainty
    assert unc.names == ("links.mass", "motors.R", "disturbance.amplitude")
    assert (unc["links.mass"].distribution, unc["links.mass"].percent) == ("uniform", 10.0)
    assert (unc["motors.R"].distribution, unc["motors.R"].percent) == ("normal", 5.0)
    amp = unc["disturbance.amplitude"]
    assert (amp.distribution, amp.low, amp.high) == ("range", 0.0, 0.5)
    assert unc.chatter_threshold == 15.0
    saved = s.to_toml(tmp_path / "saved.toml")
    again = load_scenario(str(saved))
    assert again == s and again.uncertainty == unc
    text = saved.read_text()
    assert '[uncertainty."motors.R"]' in text and 'distribution = "normal"' in text
    assert Scenario.from_dict(s.to_dict()) == s


@pytest.mark.parametrize(
    ("table", "match"),
    [
        ('[uncertainty."motors.Rx"]\npercent = 5\n', "unknown uncertain parameter 'motors.Rx'"),
        ('[uncertainty]\nparameters = ["links.masses"]\n',
         "unknown uncertain parameter 'links.masses'"),
        ('[uncertainty."motors.R"]\npercent = 150\n',
         r"uncertainty.motors.R \(percent\) must be in \[0, 100\); got 150"),
        ('[uncertainty."motors.R"]\npct = 5\n', "unknown key uncertainty.motors.R.pct"),
        ('[uncertainty."disturbance.amplitude"]\nlow = 0\nhigh = 0.5\n',
         "uncertainty.disturbance.amplitude: low / high are the bounds of distribution 'range'"),
        ('[uncertainty.relative]\n"motors.R" = 0.1\n', "uncertainty.relative .* is not read"),
    ],
)
def test_bad_uncertainty_table_is_a_config_error_naming_the_key(tmp_path, table, match):
    path = tmp_path / "bad.toml"
    path.write_text('base = "paper-sim1"\n' + table)
    with pytest.raises(ConfigError, match=match):
        load_scenario(str(path))


def test_scenario_rejects_an_uncertainty_over_other_parameters():
    from fracctl.problem._uncertainty import Uncertainty

    s = load_scenario("paper-sim1")
    with pytest.raises(ConfigError, match="unknown uncertain parameter 'R'"):
        dataclasses.replace(s, uncertainty=Uncertainty.uniform(10, ("R",)))
    with pytest.raises(ConfigError, match="must be a fracctl.uncertainty.Uncertainty; got dict"):
        dataclasses.replace(s, uncertainty={"percent": 10})


def test_with_overrides_parses_strings_and_typed_values():
    s = load_scenario("paper-sim1")
    o = s.with_overrides({
        "controller.kd": "90", "robot.motors.R": "1.5", "controller.R_hat": "[1.6, 1.4]",
        "sim.chunk": "50", "controller.space": "task", "trajectory.center": "0.3,0.4",
        "uncertainty.links.mass.percent": "5", "uncertainty.chatter_threshold": "12",
    })
    assert o.controller.kd == 90.0 and o.robot.motors.R == (1.5, 1.5)
    assert o.controller.R_hat == (1.6, 1.4) and o.sim.chunk == 50
    assert o.controller.space == "task" and o.trajectory.center == (0.3, 0.4)
    assert o.uncertainty["links.mass"].percent == 5.0 and o.uncertainty["motors.R"].percent == 10
    assert o.uncertainty.chatter_threshold == 12.0
    u = s.with_overrides({"uncertainty.parameters": "motors.R, motors.k_b",
                          "uncertainty.percent": "20",
                          "uncertainty.disturbance.amplitude.distribution": "range",
                          "uncertainty.disturbance.amplitude.low": "0",
                          "uncertainty.disturbance.amplitude.high": 0.3}).uncertainty
    assert u.names == ("motors.R", "motors.k_b", "disturbance.amplitude")
    assert (u["motors.R"].percent, u["motors.k_b"].percent) == (20.0, 20.0)
    assert (u["disturbance.amplitude"].low, u["disturbance.amplitude"].high) == (0.0, 0.3)
    n = s.with_overrides({"uncertainty.distribution": "normal"}).uncertainty
    assert {p.distribution for p in n.parameters} == {"normal"}
    short = s.with_overrides({"sim.duration": 2, "sim.t_ss": 1, "controller.kp": 10})
    assert short.sim.duration == 2.0 and short.sim.t_ss == 1.0 and short.controller.kp == 10.0
    assert s.with_overrides(**{}) == s
    # every listed key accepts its own value back
    d = s.to_dict()
    unc = d["uncertainty"]
    for key in s.keys():
        if key.startswith("uncertainty."):
            name, _, sub = key[len("uncertainty."):].rpartition(".")
            node = unc.get(name, {}).get(sub) if name else unc.get(sub)
            if node is None:  # e.g. uncertainty.percent, low / high of a uniform parameter
                continue
        else:
            node = d
            for part in key.split("."):
                node = node[part]
        assert s.with_overrides({key: node}) == s, key
    assert "uncertainty.motors.R.percent" in s.keys()


@pytest.mark.parametrize(
    ("key", "value", "match"),
    [
        ("controller.kdd", "1", "unknown scenario key 'controller.kdd'"),
        ("control.kd", "1", "unknown scenario key 'control.kd'"),
        ("controller.gamma", "1.2", r"controller.gamma must be in \(0, 1\)"),
        ("controller.kd", "ninety", "controller.kd: cannot read 'ninety'"),
        ("sim.h", "0", r"sim.h must be in \(0, 0.1\)"),
        ("sim.t_ss", "30", r"sim.t_ss must be in \[0, duration=20\)"),
        ("sim.chunk", "2.5", "sim.chunk: cannot read"),
        ("sim.initial", "random", "sim.initial must be one of"),
        ("robot.motors.R", "[1, 2, 3]", "robot.motors.R must have 2 values"),
        ("robot.links.mass", "-1", r"robot.links.mass\[0\] must be > 0"),
        ("trajectory.period", "0", "trajectory.period must be > 0"),
        ("disturbance.frequency", "-1", "disturbance.frequency must be >= 0"),
        ("uncertainty.motors.X.percent", "1",
         "unknown scenario key 'uncertainty.motors.X.percent'"),
        ("uncertainty.motors.R.percent", "200",
         r"uncertainty.motors.R \(percent\) must be in \[0, 100\); got 200"),
        ("uncertainty.motors.R.percent", "ten", "uncertainty.motors.R.percent: cannot read 'ten'"),
        ("uncertainty.motors.R.distribution", "cauchy", "uncertainty.motors.R.distribution must"),
        ("uncertainty.distribution", "range", "a range needs low and high per parameter"),
        ("controller.kd", float("inf"), "controller.kd must be finite"),
    ],
)
def test_override_errors_name_the_key(key, value, match):
    with pytest.raises(ConfigError, match=match):
        load_scenario("paper-sim1").with_overrides({key: value})


def test_load_errors(tmp_path):
    with pytest.raises(ConfigError, match="unknown scenario 'paper-sim3'"):
        load_scenario("paper-sim3")
    with pytest.raises(ConfigError, match="cannot read scenario file"):
        load_scenario(str(tmp_path / "missing.toml"))
    bad = tmp_path / "bad.toml"
    bad.write_text("name = [unclosed\n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_scenario(str(bad))
    unknown = tmp_path / "unknown.toml"
    unknown.write_text('base = "paper-sim1"\n[controler]\nkd = 1.0\n')
    with pytest.raises(ConfigError, match="unknown scenario key 'controler'"):
        load_scenario(str(unknown))
    incomplete = tmp_path / "incomplete.toml"
    incomplete.write_text('name = "x"\n')
    with pytest.raises(ConfigError, match="'robot' is missing"):
        load_scenario(str(incomplete))


def test_frozen_and_replace():
    s = load_scenario("paper-sim2")
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.name = "x"  # type: ignore[misc]
    c = dataclasses.replace(s.controller, kd=10.0)
    assert dataclasses.replace(s, controller=c).controller.kd == 10.0


@pytest.mark.parametrize("key", ["sim.initial", "controller.space"])
def test_an_array_for_a_named_mode_is_a_config_error(key):
    """A mode given as an array (found by the overrides fuzz test) is refused by name, not by
    numpy's 'truth value of an array is ambiguous'."""
    import numpy as np

    from fracctl.errors import ConfigError

    sc = load_scenario("paper-sim1")
    with pytest.raises(ConfigError, match=f"{key} must be one of"):
        sc.with_overrides({key: np.array([1.0, 2.0])})
