"""Hardening table, urdf family: URDFs that are no tree (a joint cycle, a missing parent, a
joint or link defined twice), too large (2000 joints, /dev/zero, 20 MB), not a file (a FIFO,
a directory), not UTF-8, physically invalid (negative or huge mass, an overflowing axis, an
inertia that is not positive semi-definite) and ``example-robot-data:`` names that are paths
or patterns - each a one-line error, in about a second (issue 27: a cycle looped forever, a
2000-joint chain aborted the process, a FIFO hung, /dev/zero reached 2.8 GB)."""

from __future__ import annotations

import os

import pytest
from _hardening import Case, assert_clean, params

from fracctl.fjedr import from_urdf

LINK = ('<link name="{n}"><inertial><mass value="{m}"/><inertia ixx="{i}" ixy="0" ixz="0" '
        'iyy="{i}" iyz="0" izz="{i}"/></inertial></link>')
JOINT = ('<joint name="{n}" type="revolute"><parent link="{p}"/><child link="{c}"/>'
         '<origin xyz="0 0 0.1"/><axis xyz="{axis}"/><limit effort="1" velocity="1" '
         'lower="-3" upper="3"/></joint>')


def chain(n: int, mass="1", inertia="0.01", axis="0 0 1", extra="", joints=None) -> str:
    links = "".join(LINK.format(n=f"l{k}", m=mass if k else "1", i=inertia if k else "0.01")
                    for k in range(n + 1))
    js = joints if joints is not None else "".join(
        JOINT.format(n=f"j{k}", p=f"l{k}", c=f"l{k + 1}", axis=axis) for k in range(n))
    return f'<robot name="r">{links}{js}{extra}</robot>'


def _file(text: str | bytes, name: str = "r.urdf"):
    def setup(tmp):
        data = text.encode() if isinstance(text, str) else text
        (tmp / name).write_bytes(data)

    return setup


def _fifo(tmp):
    os.mkfifo(tmp / "r.urdf")


def _big(tmp):
    with open(tmp / "r.urdf", "wb") as fh:
        fh.write(b"<robot>")
        fh.truncate(20 * 2**20)


CYCLE = (JOINT.format(n="j0", p="l0", c="l1", axis="0 0 1")
         + JOINT.format(n="j1", p="l2", c="l3", axis="0 0 1")
         + JOINT.format(n="j2", p="l3", c="l2", axis="0 0 1"))
FILES = {
    "cycle": chain(3, joints=CYCLE),
    "missing-parent": chain(2, joints=JOINT.format(n="j0", p="l0", c="l1", axis="0 0 1")
                            + JOINT.format(n="j1", p="nowhere", c="l2", axis="0 0 1")),
    "duplicate-joint": chain(2, joints=JOINT.format(n="j0", p="l0", c="l1", axis="0 0 1")
                             + JOINT.format(n="j0", p="l1", c="l2", axis="0 0 1")),
    "duplicate-link": chain(1, extra=LINK.format(n="l1", m="1", i="0.01")),
    "2000-joints": chain(2000),
    "negative-mass": chain(2, mass="-1"),
    "huge-mass": chain(2, mass="1e308"),
    "not-psd": chain(2, inertia="-0.01"),
    "nan-inertia": chain(2, inertia="nan"),
    "doctype-entities": '<?xml version="1.0"?><!DOCTYPE r [<!ENTITY a "aaaaaaaaaa">'
                        '<!ENTITY b "&a;&a;&a;&a;&a;&a;&a;&a;&a;&a;">]><robot name="&b;"/>',
}
API = [Case(f"api-{k}", api=lambda tmp: from_urdf(tmp / "r.urdf", tip="l2"), setup=_file(v),
            max_s=1.0) for k, v in FILES.items()]


def _api(source: str):
    return lambda tmp: from_urdf(source.replace("{tmp}", str(tmp)), tip="l2")


def _axis_1e308(tmp):
    """``axis xyz="1e308 1e308 0"`` is the unit axis (1, 1, 0)/sqrt 2 (its norm overflowed to
    inf and the axis to zero)."""
    import numpy as np

    (tmp / "r.urdf").write_text(chain(2, axis="1e308 1e308 0"))
    arm = from_urdf(tmp / "r.urdf", tip="l2")
    for body in arm.chain.bodies:
        np.testing.assert_allclose(body.axis, [2**-0.5, 2**-0.5, 0.0], rtol=1e-15)
    return arm


CHECK = ("check", "ur5-ts", "--no-plot", "--set")
CASES = API + [
    Case("api-axis-1e308", api=_axis_1e308, codes=(0,)),
    Case("api-latin1", api=_api("{tmp}/r.urdf"), setup=_file(b'<robot name="caf\xe9"/>')),
    Case("api-fifo", api=_api("{tmp}/r.urdf"), setup=_fifo, max_s=1.0, timeout=20),
    Case("api-20MB", api=_api("{tmp}/r.urdf"), setup=_big, max_s=2.0),
    Case("api-directory", api=_api("{tmp}")),
    Case("api-nul", api=_api("r\x00.urdf")),
    Case("api-dev-zero", api=_api("/dev/zero"), max_s=2.0),
    Case("erd-dotdot", api=_api("example-robot-data:../../../../etc/passwd")),
    Case("erd-star", api=_api("example-robot-data:*")),
    Case("erd-double-star", api=_api("example-robot-data:a**b")),
    Case("erd-slash", api=_api("example-robot-data:ur_description/urdf/ur5_robot")),
    Case("cli-nul-in-path", ("check", "{tmp}/sc.toml", "--no-plot"), setup=_file(
        'base = "ur5-ts"\n[robot.urdf]\npath = "r\\u0000.urdf"\njoints = ["a"]\n', "sc.toml"),
        max_s=5.0),
    Case("cli-latin1-urdf", (*CHECK, "robot.urdf.path={tmp}/r.urdf"),
         setup=_file(b'<robot name="caf\xe9"/>'), max_s=5.0),
    Case("cli-dev-zero", (*CHECK, "robot.urdf.path=/dev/zero"), max_s=5.0),
    Case("cli-fifo", (*CHECK, "robot.urdf.path={tmp}/r.urdf"), setup=_fifo, max_s=5.0,
         timeout=30),
    Case("cli-cycle", (*CHECK, "robot.urdf.path={tmp}/r.urdf"), setup=_file(FILES["cycle"]),
         max_s=5.0),
    Case("cli-2000-joints", (*CHECK, "robot.urdf.path={tmp}/r.urdf"),
         setup=_file(FILES["2000-joints"]), max_s=5.0),
]


@pytest.mark.parametrize("case", params(CASES))
def test_case(case, tmp_path):
    assert_clean(case, tmp_path)


def test_a_chain_at_the_joint_limit_still_builds(tmp_path):
    from fracctl._support.limits import MAX_URDF_JOINTS

    (tmp_path / "r.urdf").write_text(chain(MAX_URDF_JOINTS))
    arm = from_urdf(tmp_path / "r.urdf", joints=["j0", "j1"], tip="l2")
    assert arm.n == 2
