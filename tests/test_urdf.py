"""Robots from a URDF: rigid-body terms against Pinocchio and the planar Lagrangian, energy."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from fracctl.errors import ConfigError, DimensionError, FracctlError, ParseError
from fracctl.fjedr import _model as robots
from fracctl.fjedr import _urdf as urdf

pin = pytest.importorskip("pinocchio")

UR5 = ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint",
       "wrist_2_joint", "wrist_3_joint")
PANDA = tuple(f"panda_joint{i}" for i in range(1, 8))


def _terms(arm):
    n = arm.n
    q, qd = ca.SX.sym("q", n), ca.SX.sym("qd", n)
    D, Cqd, g = arm.rigid_terms(q, qd)
    return ca.Function("t", [q, qd], [D, Cqd, g, arm.tip_position(q), arm.jacobian(q)])


def _pinocchio(name, joints, tip):
    model = pin.buildModelFromUrdf(str(urdf._erd_path(name)))
    locked = [i for i in range(1, model.njoints) if model.names[i] not in joints]
    if locked:
        model = pin.buildReducedModel(model, locked, pin.neutral(model))
    assert tuple(model.names[1:]) == joints
    return model, model.createData(), model.getFrameId(tip)


def _rel(a, b, floor=0.0):
    """Largest difference relative to the largest reference entry (or ``floor`` if larger)."""
    b = np.array(b, dtype=float)
    a = np.array(a, dtype=float).reshape(b.shape)
    return np.abs(a - b).max() / max(np.abs(b).max(), floor)


@pytest.mark.parametrize(
    "name, joints, tip", [("ur5", UR5, "tool0"), ("panda", PANDA, "panda_hand_tcp")]
)
def test_rigid_terms_match_pinocchio(name, joints, tip):
    """crba, rnea, computeGeneralizedGravity, frameJacobian at random configurations."""
    arm = robots.from_urdf(f"example-robot-data:{name}", joints=joints, tip=tip, task="xyz")
    assert arm.joints == joints and arm.n == len(joints)
    f = _terms(arm)
    model, data, fid = _pinocchio(name, joints, tip)
    rng = np.random.default_rng(11)
    for _ in range(8):
        q, qd = rng.uniform(-np.pi, np.pi, arm.n), rng.uniform(-3, 3, arm.n)
        D, Cqd, g, X, J = (np.array(v) for v in f(q, qd))
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        gp = pin.computeGeneralizedGravity(model, data, q)
        bias = pin.rnea(model, data, q, qd, np.zeros(arm.n)) - gp
        pin.forwardKinematics(model, data, q)
        pin.updateFramePlacements(model, data)
        Jp = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
        assert _rel(D, M) < 1e-9
        assert _rel(Cqd, bias) < 1e-9
        assert _rel(g, gp) < 1e-9
        assert _rel(X, data.oMf[fid].translation) < 1e-9
        assert _rel(J, Jp) < 1e-9


def test_bundled_ur5_is_example_robot_data_ur5():
    a = robots.from_urdf("fracctl:ur5", tip="tool0")
    b = robots.from_urdf("example-robot-data:ur5", tip="tool0")
    assert a.chain == b.chain and a.joints == UR5


def _planar_urdf(lengths, masses, coms, inertias) -> str:
    """A planar arm in the x-z plane (joints about -y), as the two-link file is written."""
    parts = ['<robot name="planar"><link name="base"/>']
    parent = "base"
    offset = 0.0
    for i, (ln, m, c, inertia) in enumerate(zip(lengths, masses, coms, inertias, strict=True)):
        parts.append(
            f'<joint name="j{i}" type="revolute"><parent link="{parent}"/>'
            f'<child link="l{i}"/><origin xyz="{offset} 0 0"/><axis xyz="0 -1 0"/></joint>'
            f'<link name="l{i}"><inertial><origin xyz="{c} 0 0"/><mass value="{m}"/>'
            f'<inertia ixx="{inertia}" iyy="{inertia}" izz="{inertia}" ixy="0" ixz="0" iyz="0"/>'
            "</inertial></link>"
        )
        parent, offset = f"l{i}", ln
    parts.append(
        f'<joint name="tipj" type="fixed"><parent link="{parent}"/><child link="tip"/>'
        f'<origin xyz="{offset} 0 0"/></joint><link name="tip"/></robot>'
    )
    return "".join(parts)


@pytest.mark.slow
@pytest.mark.parametrize("n", [1, 3, 4])
def test_planar_urdf_matches_generic_lagrangian(tmp_path, n):
    rng = np.random.default_rng(n)
    lengths, masses = rng.uniform(0.3, 1.2, n), rng.uniform(1, 10, n)
    coms, inertias = lengths * rng.uniform(0.2, 0.8, n), rng.uniform(0.1, 3, n)
    path = tmp_path / "planar.urdf"
    path.write_text(_planar_urdf(lengths, masses, coms, inertias))
    arm = robots.from_urdf(path, tip="tip", task="xz")
    links = robots.LinkParams(
        mass=tuple(masses), length=tuple(lengths), com=tuple(coms), inertia=tuple(inertias)
    )
    for _ in range(5):
        q, qd = ca.DM(rng.uniform(-3, 3, n)), ca.DM(rng.uniform(-2, 2, n))
        ours = arm.rigid_terms(q, qd)
        ref = robots.rigid_terms(links, q, qd, closed_form=False)
        for a, b in zip(ours, ref, strict=True):  # C q_dot is zero for one link
            assert _rel(np.array(a), np.array(b), floor=1e-3) < 1e-9
        assert _rel(arm.forward_kinematics(q), robots.forward_kinematics(links.length, q)) < 1e-12
        assert _rel(arm.jacobian(q), robots.jacobian(links.length, q)) < 1e-12


def test_two_link_urdf_is_the_papers_arm():
    """The bundled two-link URDF gives the closed forms of eq (52) and eqs (53)-(54)."""
    arm = robots.from_urdf("fracctl:two-link", task="xz")
    paper = robots.two_link_params().links
    rng = np.random.default_rng(5)
    for _ in range(5):
        q, qd = rng.uniform(-3, 3, 2), rng.uniform(-2, 2, 2)
        for a, b in zip(arm.rigid_terms(ca.DM(q), ca.DM(qd)),
                        robots.rigid_terms_np(paper, q, qd), strict=True):
            np.testing.assert_allclose(np.array(a).reshape(b.shape), b, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(
            np.array(arm.forward_kinematics(ca.DM(q))).ravel(),
            robots.forward_kinematics_np((1.0, 1.0), q), atol=1e-14,
        )


def _lossless_ur5():
    arm = robots.from_urdf("fracctl:ur5", tip="tool0")
    n = arm.n
    motors = robots.MotorParams(
        K=(2000.0,) * n, r=(0.01,) * n, J_m=(5e-5,) * n, B_m=(0.0,) * n, k_m=(0.1,) * n,
        L=(1e-3,) * n, R=(0.0,) * n, k_b=(0.1,) * n,
    )
    return robots.RobotParams(arm, motors)


@pytest.mark.slow
def test_ur5_energy_is_conserved_without_losses():
    """B_m = 0, R = 0, u = 0, k_m = k_b: eqs (6)-(8) with gravity conserve the stored energy."""
    robot = _lossless_ur5()
    x = ca.SX.sym("x", 30)
    f = ca.Function("f", [x], [robots.state_derivative(robot, x, ca.DM.zeros(6))])
    energy = ca.Function("E", [x], [robots.energy(robot, x)])
    rng = np.random.default_rng(3)
    q, qd = rng.uniform(-1.5, 1.5, 6), rng.uniform(-2, 2, 6)
    th = (q + rng.uniform(-0.01, 0.01, 6)) / 0.01
    x0 = np.concatenate([q, qd, th, qd / 0.01 + rng.uniform(-5, 5, 6), rng.uniform(-2, 2, 6)])
    sol = solve_ivp(lambda t, z: np.array(f(z)).ravel(), (0, 1), x0, method="DOP853",
                    rtol=1e-12, atol=1e-12)
    e = np.array([float(energy(z)) for z in sol.y.T])
    assert sol.success and e[0] > 10 and np.ptp(sol.y[1]) > 0.1  # energy and real motion
    assert np.abs(e - e[0]).max() / e[0] < 1e-8


@pytest.mark.slow
def test_ur5_equilibrium_has_zero_derivative():
    robot = _lossless_ur5()
    f = robots.casadi_model(robot)
    q = np.array([0.3, -1.0, 1.2, 0.4, -0.7, 0.2])
    x = robots.equilibrium_state(robot, q)
    xd = np.array(f(x, np.zeros(6), np.zeros(6))).ravel()
    g = np.array(robot.links.rigid_terms(ca.DM(q), ca.DM.zeros(6))[2]).ravel()
    assert np.abs(g).max() > 1 and np.abs(xd).max() < 1e-9 * np.abs(g).max()


# -- bad input -----------------------------------------------------------------------------


def test_urdf_that_does_not_parse_names_the_line(tmp_path):
    path = tmp_path / "bad.urdf"
    path.write_text('<robot name="x">\n  <link name="a">\n  </lnk>\n</robot>\n')
    with pytest.raises(ParseError, match="does not parse: mismatched tag at line 3"):
        robots.from_urdf(path)


def test_bad_number_names_the_line(tmp_path):
    path = tmp_path / "bad.urdf"
    path.write_text(_planar_urdf([1.0], [1.0], [0.5], [0.1]).replace('xyz="0.5 0 0"', 'xyz="a"'))
    with pytest.raises(ParseError, match=r"xyz='a' at line 1 must be 3 finite numbers"):
        robots.from_urdf(path)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"joints": ["elbow"], "tip": "tool0"},
         "joint 'elbow' is not in URDF fracctl:ur5; its movable joints"),
        ({"tip": "hand"}, "tip link 'hand' is not in URDF"),
        ({"joints": ["elbow_joint", "shoulder_pan_joint"], "tip": "tool0"},
         "listed from the base to the tip"),
        ({"joints": ["wrist_3_joint"], "tip": "forearm_link"},
         "tip link 'forearm_link' is not downstream of joint 'wrist_3_joint'"),
        ({"tip": None}, "several leaf links"),
        ({"tip": "tool0", "task": "zx"}, "task must be a subset of 'xyz' in order"),
        ({"tip": "tool0", "gravity": (0, -9.81)}, "gravity must be 3 finite numbers"),
    ],
)
def test_bad_arguments(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        robots.from_urdf("fracctl:ur5", **kwargs)


def test_continuous_and_prismatic_joints_are_named():
    with pytest.raises(ConfigError, match="'panda_finger_joint1' .* is prismatic"):
        robots.from_urdf("example-robot-data:panda", joints=[*PANDA, "panda_finger_joint1"],
                         tip="panda_leftfinger")
    with pytest.raises(ConfigError, match="joint 'joint1' .* is continuous; the FJEDR"):
        robots.from_urdf("example-robot-data:double_pendulum_continuous", tip="link2")


def test_unknown_sources():
    with pytest.raises(ConfigError, match="unknown bundled URDF 'fracctl:ur7'"):
        robots.from_urdf("fracctl:ur7")
    with pytest.raises(ConfigError, match="example-robot-data has no URDF 'nosuch'"):
        robots.from_urdf("example-robot-data:nosuch")
    with pytest.raises(ConfigError, match="cannot read URDF"):
        robots.from_urdf("/nonexistent/arm.urdf")


def test_motors_of_the_wrong_length():
    arm = robots.from_urdf("fracctl:ur5", tip="tool0")
    with pytest.raises(DimensionError, match="links describe 6 joints but motors describe 2"):
        robots.RobotParams(arm, robots.two_link_params().motors)
    assert issubclass(DimensionError, FracctlError)


def test_fk_jacobian_is_safe_across_threads():
    """The numeric kinematics of an arm is one cached object with one CasADi buffer; Dask's
    threaded workers call it at once.  Every (X, J) must match the separate fk / jacobian
    evaluations (without the lock about 2 % of 20000 calls in 4 threads did not)."""
    import threading

    arm = urdf.from_urdf("fracctl:ur5", tip="tool0")
    num = urdf._Numeric(arm)
    qs = np.random.default_rng(0).uniform(-1.0, 1.0, (4, 5000, arm.n))
    bad = [0] * 4

    def work(k):
        for q in qs[k]:
            X, J = num.fk_jacobian(q)
            bad[k] += not (np.allclose(X, num.fk(q)) and np.allclose(J, num.jacobian(q)))

    threads = [threading.Thread(target=work, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert bad == [0, 0, 0, 0]
