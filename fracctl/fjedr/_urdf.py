"""Robot arms from a URDF file: the rigid part of the FJEDR (eq 6) of any serial arm.

:func:`from_urdf` reads a URDF (a path, ``"example-robot-data:ur5"`` for a model of the
``example-robot-data`` package, or ``"fracctl:ur5"`` / ``"fracctl:two-link"`` for the copies
shipped with fracctl), keeps the revolute joints it is given (the others are locked at zero
and their links merged into the moving body they hang from) and returns a :class:`URDFArm`:
the tree of :mod:`fracctl.rigid_body` with its tip link.  Used as the ``links`` of a
:class:`fracctl.robots.RobotParams`, with flexible joints and motors per joint
(:class:`fracctl.robots.MotorParams`, eqs 7-8), every URDF arm becomes an FJEDR.
"""

from __future__ import annotations

import os
import re
import threading
import xml.parsers.expat
from collections.abc import Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import cast

import casadi as ca
import numpy as np

from .._support.io import read_text
from ..errors import ConfigError, ParseError
from . import _rigid_body as rb

__all__ = ["URDFArm", "from_urdf", "resolve_urdf", "BUNDLED"]

#: URDF files shipped with fracctl (``"fracctl:NAME"``).
BUNDLED = {"ur5": "ur5.urdf", "two-link": "two_link.urdf"}
_ERD_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_-]*")
_ERD_FILES = {
    "ur3": "ur_description/urdf/ur3_robot.urdf",
    "ur5": "ur_description/urdf/ur5_robot.urdf",
    "ur10": "ur_description/urdf/ur10_robot.urdf",
    "panda": "panda_description/urdf/panda.urdf",
    "double_pendulum": "double_pendulum_description/urdf/double_pendulum.urdf",
}


@dataclass(frozen=True)
class _Element:
    tag: str
    attrs: dict
    line: int
    children: list = field(default_factory=list)

    def find(self, tag: str):
        return next((c for c in self.children if c.tag == tag), None)


def _parse_xml(text: str, source: str) -> _Element:
    """XML to a tree of elements that know their line numbers."""
    parser = xml.parsers.expat.ParserCreate()
    root: list[_Element] = []
    stack: list[_Element] = []

    def start(tag, attrs):
        el = _Element(tag, dict(attrs), parser.CurrentLineNumber)
        (stack[-1].children if stack else root).append(el)
        stack.append(el)

    def doctype(*_):
        raise ParseError(f"URDF {source}: a <!DOCTYPE> (entity declarations) is not accepted "
                         f"in a URDF (line {parser.CurrentLineNumber})")

    parser.StartElementHandler = start
    parser.EndElementHandler = lambda tag: stack.pop()
    parser.StartDoctypeDeclHandler = doctype
    try:
        parser.Parse(text, True)
    except xml.parsers.expat.ExpatError as exc:
        raise ParseError(
            f"URDF {source} does not parse: {xml.parsers.expat.ErrorString(exc.code)} at line "
            f"{exc.lineno}, column {exc.offset + 1}"
        ) from None
    if not root or root[0].tag != "robot":
        tag = root[0].tag if root else None
        raise ParseError(f"URDF {source}: the root element must be <robot>; got <{tag}>")
    return root[0]


def _floats(el: _Element | None, key: str, default: str, count: int, source: str) -> np.ndarray:
    text = default if el is None else el.attrs.get(key, default)
    try:
        vals = [float(v) for v in text.split()]
    except ValueError:
        vals = []
    if len(vals) != count or not np.all(np.isfinite(vals)):
        line = "" if el is None else f" at line {el.line}"
        assert el is not None  # the defaults are valid: only a parsed element fails
        raise ParseError(
            f"URDF {source}: <{el.tag}> {key}={text!r}{line} must be {count} finite numbers"
        )
    return np.array(vals)


def _pose(el: _Element | None, source: str) -> tuple[np.ndarray, np.ndarray]:
    return rb.rpy_matrix(_floats(el, "rpy", "0 0 0", 3, source)), _floats(
        el, "xyz", "0 0 0", 3, source
    )


@dataclass(frozen=True)
class _Joint:
    name: str
    type: str
    parent: str
    child: str
    R: np.ndarray
    p: np.ndarray
    axis: np.ndarray
    line: int


def _inertial(el: _Element, source: str) -> tuple[float, np.ndarray, np.ndarray]:
    """(mass, com, inertia about the com) of a <link> in its own frame."""
    inert = el.find("inertial")
    if inert is None:
        return 0.0, np.zeros(3), np.zeros((3, 3))
    mass = float(_floats(inert.find("mass"), "value", "0", 1, source)[0])
    R, p = _pose(inert.find("origin"), source)
    ie = inert.find("inertia")
    keys = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    v = [float(_floats(ie, k, "0", 1, source)[0]) for k in keys] if ie is not None else [0.0] * 6
    Ic = np.array([[v[0], v[1], v[2]], [v[1], v[3], v[4]], [v[2], v[4], v[5]]])
    _check_inertial(el, mass, Ic, source)
    return mass, p, R @ Ic @ R.T


#: largest link mass [kg] and principal moment [kg m^2] accepted (beyond them the merged
#: inertias of :func:`_bodies` overflow or lose every digit of the small ones)
MAX_MASS = 1e9
MAX_MOMENT = 1e9


def _check_inertial(el: _Element, mass: float, Ic: np.ndarray, source: str) -> None:
    """A physical rigid body: 0 <= mass <= MAX_MASS, inertia entries at most MAX_MOMENT and
    positive semi-definite (the triangle inequality I3 <= I1 + I2 is not asked: 10 of the
    45 URDFs of example-robot-data break it)."""
    where = f"URDF {source}: link {el.attrs.get('name')!r} at line {el.line}"
    if not 0.0 <= mass <= MAX_MASS:
        raise ParseError(f"{where} has mass {mass:g} kg; a mass must be in [0, {MAX_MASS:g}] "
                         "kg (fracctl.urdf.MAX_MASS)")
    moments = np.linalg.eigvalsh(Ic) if np.all(np.abs(Ic) <= MAX_MOMENT) else None
    if moments is None:
        raise ParseError(f"{where}: an inertia entry exceeds {MAX_MOMENT:g} kg m^2 "
                         "(fracctl.urdf.MAX_MOMENT)")
    tol = 1e-9 * float(np.max(np.abs(moments)))
    if moments[0] < -tol:
        raise ParseError(
            f"{where} has an inertia that is not positive semi-definite (principal moments "
            f"{', '.join(f'{m:.4g}' for m in moments)} kg m^2); a rigid body's are >= 0"
        )


def _read_model(text: str, source: str):
    from .._support.limits import MAX_URDF_JOINTS

    robot = _parse_xml(text, source)
    n_joints = sum(el.tag == "joint" for el in robot.children)
    if n_joints > MAX_URDF_JOINTS:
        raise ConfigError(
            f"URDF {source} has {n_joints} joints; the limit is {MAX_URDF_JOINTS} "
            "(fracctl.limits.MAX_URDF_JOINTS: the symbolic model of a longer chain outgrows "
            "CasADi's stack)"
        )
    links = {}
    for el in robot.children:
        if el.tag == "link":
            if "name" not in el.attrs:
                raise ParseError(f"URDF {source}: <link> at line {el.line} has no name")
            if el.attrs["name"] in links:
                raise ParseError(f"URDF {source}: link {el.attrs['name']!r} at line {el.line} "
                                 "is defined twice")
            links[el.attrs["name"]] = _inertial(el, source)
    joints: dict[str, _Joint] = {}
    for el in robot.children:
        if el.tag != "joint":
            continue
        name = el.attrs.get("name")
        if name in joints:
            raise ParseError(f"URDF {source}: joint {name!r} at line {el.line} is defined twice "
                             f"(first at line {joints[name].line})")
        parent, child = el.find("parent"), el.find("child")
        if name is None or parent is None or child is None:
            raise ParseError(
                f"URDF {source}: <joint> at line {el.line} needs a name, <parent> and <child>"
            )
        R, p = _pose(el.find("origin"), source)
        axis = _floats(el.find("axis"), "xyz", "1 0 0", 3, source)
        big = float(np.max(np.abs(axis)))
        axis = axis / big if big > 0 else axis  # 1e308 1e308 0: no overflow to a zero axis
        norm = float(np.linalg.norm(axis))
        if norm == 0 and el.attrs.get("type") in ("revolute", "continuous", "prismatic"):
            raise ParseError(f"URDF {source}: joint {name!r} at line {el.line} has a zero axis")
        joints[name] = _Joint(
            name, el.attrs.get("type", "?"), parent.attrs.get("link", ""),
            child.attrs.get("link", ""), R, p, axis / (norm or 1.0), el.line,
        )
    for j in joints.values():
        for role, link in (("parent", j.parent), ("child", j.child)):
            if link not in links:
                raise ParseError(
                    f"URDF {source}: joint {j.name!r} at line {j.line} names {role} link "
                    f"{link!r}, which is not a <link> of the file"
                )
    return links, joints


def resolve_urdf(source: str | os.PathLike) -> tuple[str, str]:
    """``(label, text)`` of a URDF given by path, ``example-robot-data:NAME`` or ``fracctl:NAME``.

    Raises
    ------
    ConfigError
        Unknown name, missing package or unreadable file.
    """
    key = os.fspath(source)
    if key.startswith("fracctl:"):
        name = key.split(":", 1)[1]
        if name not in BUNDLED:
            raise ConfigError(f"unknown bundled URDF {key!r}; bundled: {sorted(BUNDLED)}")
        return key, resources.files("fracctl").joinpath("data", BUNDLED[name]).read_text()
    path = _erd_path(key.split(":", 1)[1]) if key.startswith("example-robot-data:") else key
    return key, read_text(path, "URDF")


def _erd_path(name: str) -> Path:
    from importlib import metadata

    try:
        dist = metadata.distribution("example-robot-data")
    except metadata.PackageNotFoundError:
        raise ConfigError(
            f"URDF 'example-robot-data:{name}' needs the example-robot-data package "
            "(pip install 'fracctl[urdf]')"
        ) from None
    if not _ERD_NAME.fullmatch(name):
        raise ConfigError(
            f"URDF 'example-robot-data:{name}': a model name is letters, digits, '_' and '-' "
            f"(no path or pattern); known names: {sorted(_ERD_FILES)}"
        )
    # locate_file returns a pathlib.Path (typeshed: SimplePath)
    robots = Path(cast("os.PathLike[str]",
                       dist.locate_file("cmeel.prefix/share/example-robot-data/robots")))
    if name in _ERD_FILES:
        return robots / _ERD_FILES[name]
    found = sorted(robots.glob(f"*/urdf/{name}.urdf"))
    if len(found) > 1:
        raise ConfigError(
            f"example-robot-data has several URDFs {name!r}: "
            f"{[str(f.relative_to(robots)) for f in found]}; give one as a path"
        )
    if not found:
        raise ConfigError(
            f"example-robot-data has no URDF {name!r}; known names: {sorted(_ERD_FILES)} or "
            "any robots/*/urdf/NAME.urdf of the package"
        )
    return found[0]


@dataclass(frozen=True)
class URDFArm:
    """The rigid arm of a URDF with its actuated joints and tip (the ``links`` of an FJEDR).

    Parameters
    ----------
    source : str
        Where the URDF came from (path or ``package:name``).
    joints : tuple of str
        The actuated revolute joints, base to tip (the order of q).
    tip : str
        The link whose frame origin is the tip point X.
    task : str
        The tip coordinates the task-space loop controls, a subset of ``"xyz"`` in order
        (``"xyz"`` for a 3-D tip; ``"xz"`` for an arm moving in the vertical x-z plane).
    chain : fracctl.rigid_body.Chain
        The tree of moving bodies (inertias merged, base frame, gravity).
    home : tuple of float
        The home configuration [rad]: where the inverse kinematics of a path starts (it picks
        the branch) and the posture the null-space term of a redundant arm returns to.
    """

    source: str
    joints: tuple[str, ...]
    tip: str
    task: str
    chain: rb.Chain
    home: tuple[float, ...]

    def to_dict(self) -> dict:
        """The scenario's ``[robot.urdf]`` table: the arguments of :func:`from_urdf`."""
        return {"path": self.source, "joints": list(self.joints), "tip": self.tip,
                "task": self.task, "gravity": list(self.gravity), "home": list(self.home)}

    def numeric(self) -> _Numeric:
        """NumPy-callable ``fk``, ``jacobian`` and ``rigid_terms`` (compiled once per arm)."""
        num = _NUMERIC.get(self)
        if num is None:
            num = _NUMERIC[self] = _Numeric(self)
        return num

    @property
    def n(self) -> int:
        """Number of actuated joints."""
        return self.chain.n

    @property
    def gravity(self) -> tuple[float, float, float]:
        """Gravitational acceleration in the base frame [m/s^2]."""
        return self.chain.gravity

    def _rows(self) -> list[int]:
        return ["xyz".index(c) for c in self.task]

    def rigid_terms(self, q, qd, trig=None):
        """``(D(q), C(q, q_dot) q_dot, g(q))`` of eq (6), CasADi (``trig``: the joint angles'
        ``(cos, sin)``, when the caller has them)."""
        return rb.rigid_terms(self.chain, q, qd, trig)

    def tip_position(self, q):
        """The tip's position in the base frame, CasADi (3, 1)."""
        return rb.tip_position(self.chain, q)

    def forward_kinematics(self, q):
        """Task coordinates X = h(q) (eq 53 for this arm): the ``task`` rows of the tip."""
        return self.tip_position(q)[self._rows()]

    def jacobian(self, q):
        """J(q) = dh/dq of the task coordinates (eq 54 for this arm), CasADi (m, n)."""
        return rb.tip_jacobian(self.chain, q)[self._rows(), :]

    def potential_energy(self, q):
        """Gravitational potential energy of the links [J], CasADi."""
        return rb.potential_energy(self.chain, q)


class _Numeric:
    """NumPy evaluation of a :class:`URDFArm`'s task kinematics and rigid-body terms."""

    def __init__(self, arm: URDFArm):
        q, qd = ca.SX.sym("q", arm.n), ca.SX.sym("qd", arm.n)
        self._fk = ca.Function("fk", [q], [arm.forward_kinematics(q)])
        self._jac = ca.Function("J", [q], [arm.jacobian(q)])
        self._fk_jac = ca.Function("fkJ", [q], [ca.densify(arm.forward_kinematics(q)),
                                                 ca.densify(arm.jacobian(q))])
        self._q = np.zeros(arm.n)
        self._X = np.zeros(self._fk_jac.size1_out(0))
        self._J = np.zeros((arm.n, self._fk_jac.size1_out(1)))  # J^T: CasADi is column-major
        self._buf, self._eval = self._fk_jac.buffer()  # evaluation without conversions
        self._buf.set_arg(0, memoryview(self._q))  # type: ignore[arg-type]  # ndarray: __buffer__ typed for py>=3.12
        self._buf.set_res(0, memoryview(self._X))  # type: ignore[arg-type]  # ndarray: __buffer__ typed for py>=3.12
        self._buf.set_res(1, memoryview(self._J))  # type: ignore[arg-type]  # ndarray: __buffer__ typed for py>=3.12
        self._lock = threading.Lock()  # one buffer: Dask's threaded workers share this object
        self._rigid = ca.Function("rigid", [q, qd], list(arm.rigid_terms(q, qd)))

    def fk(self, q) -> np.ndarray:
        """Task coordinates X = h(q), (m,)."""
        return np.array(self._fk(np.asarray(q, dtype=float))).ravel()

    def jacobian(self, q) -> np.ndarray:
        """J(q), (m, n)."""
        return np.array(self._jac(np.asarray(q, dtype=float)))

    def fk_jacobian(self, q) -> tuple[np.ndarray, np.ndarray]:
        """``(X, J)`` in one evaluation (new arrays; safe across threads)."""
        with self._lock:
            self._q[:] = q
            self._eval()
            return self._X.copy(), self._J.T.copy()

    def rigid_terms(self, q, qd) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(D, C q_dot, g)`` as arrays."""
        D, c, g = self._rigid(np.asarray(q, dtype=float), np.asarray(qd, dtype=float))
        return np.array(D), np.array(c).ravel(), np.array(g).ravel()


_NUMERIC: dict[URDFArm, _Numeric] = {}


def _check_gravity(gravity) -> tuple[float, float, float]:
    try:
        g = tuple(float(v) for v in gravity)
    except (TypeError, ValueError):
        g = ()
    if len(g) != 3 or not all(np.isfinite(g)):
        raise ConfigError(f"gravity must be 3 finite numbers in the base frame; got {gravity!r}")
    return g


def _tree(links, joints, source):
    parent_joint: dict[str, _Joint] = {}
    for j in joints.values():
        if j.child in parent_joint:
            raise ParseError(
                f"URDF {source}: link {j.child!r} is the child of two joints "
                f"({parent_joint[j.child].name!r} and {j.name!r}); a URDF is a tree"
            )
        parent_joint[j.child] = j
    roots = [name for name in links if name not in parent_joint]
    if len(roots) != 1:
        raise ParseError(f"URDF {source}: expected one root link; got {roots}")
    reached = {roots[0]}
    for link in links:
        walk: list[str] = []
        while link not in reached:
            if link in walk:
                cycle = walk[walk.index(link):]
                raise ParseError(
                    f"URDF {source}: the joints {[parent_joint[k].name for k in cycle]} form "
                    f"a cycle through links {cycle}; a URDF is a tree"
                )
            walk.append(link)
            link = parent_joint[link].parent
        reached.update(walk)
    return parent_joint, roots[0]


def _path(parent_joint, root: str, tip: str) -> list:
    path, link = [], tip
    while link != root:
        j = parent_joint[link]
        path.append(j)
        link = j.parent
    return path[::-1]


def _select(joints, path, chosen, tip, source) -> list:
    movable = [j.name for j in joints.values() if j.type not in ("fixed",)]
    names = [j.name for j in path if j.type != "fixed"] if chosen is None else list(chosen)
    if len(set(names)) != len(names) or not names:
        raise ConfigError(f"joints must name distinct joints, at least one; got {names}")
    for name in names:
        if name not in joints:
            raise ConfigError(
                f"joint {name!r} is not in URDF {source}; its movable joints: {movable}"
            )
        kind = joints[name].type
        if kind != "revolute":
            raise ConfigError(
                f"joint {name!r} of URDF {source} is {kind}; the FJEDR model (eqs 6-8) needs "
                "revolute joints (lock it by leaving it out of joints=...)"
            )
    on_path = [j.name for j in path]
    for name in names:
        if name not in on_path:
            raise ConfigError(
                f"tip link {tip!r} is not downstream of joint {name!r} in URDF {source}; "
                f"joints from the base to the tip: {on_path}"
            )
    order = sorted(names, key=on_path.index)
    if order != names:
        raise ConfigError(f"joints must be listed from the base to the tip: {order}; got {names}")
    return names


def _t(a) -> tuple[float, ...]:
    return tuple(float(v) for v in np.ravel(a))


def _bodies(links, joints, root, selected):
    """Moving bodies (merged inertias) and, per link, (body, R, p) of its frame in the body."""
    frames = {root: (-1, np.eye(3), np.zeros(3))}
    children: dict[str, list] = {}
    for j in joints.values():
        children.setdefault(j.parent, []).append(j)
    raw, stack = [], [root]
    while stack:
        link = stack.pop(0)
        b, R, p = frames[link]
        for j in children.get(link, []):
            Rj, pj = R @ j.R, p + R @ j.p
            if j.name in selected:
                raw.append((j.name, b, Rj, pj, j.axis))
                frames[j.child] = (len(raw) - 1, np.eye(3), np.zeros(3))
            else:
                frames[j.child] = (b, Rj, pj)
            stack.append(j.child)
    mass = np.zeros(len(raw))
    first = np.zeros((len(raw), 3))
    for link, (b, R, p) in frames.items():
        m, c, _ = links[link]
        if b >= 0:
            mass[b] += m
            first[b] += m * (p + R @ c)
    com = [first[b] / mass[b] if mass[b] > 0 else np.zeros(3) for b in range(len(raw))]
    inertia = [np.zeros((3, 3)) for _ in raw]
    for link, (b, R, p) in frames.items():
        m, c, Ic = links[link]
        if b >= 0:
            d = p + R @ c - com[b]
            inertia[b] += R @ Ic @ R.T + m * (d @ d * np.eye(3) - np.outer(d, d))
    bodies = tuple(
        rb.Body(
            parent=par, rotation=_t(Rj), position=_t(pj), axis=_t(ax), mass=float(mass[i]),
            com=_t(com[i]), inertia=_t(inertia[i]),
        )
        for i, (_, par, Rj, pj, ax) in enumerate(raw)
    )
    return bodies, frames


def from_urdf(
    path: str | os.PathLike,
    joints: Sequence[str] | None = None,
    tip: str | None = None,
    *,
    task: str = "xyz",
    gravity: Sequence[float] = (0.0, 0.0, -9.81),
    home: Sequence[float] | None = None,
) -> URDFArm:
    """Build the rigid arm of eq (6) from a URDF.

    Parameters
    ----------
    path : str or path-like
        A URDF file, ``"example-robot-data:NAME"`` (e.g. ``ur5``, ``panda``) or
        ``"fracctl:NAME"`` (:data:`BUNDLED`).
    joints : sequence of str, optional
        The actuated joints, base to tip, all revolute; the others are locked at zero.
        Default: every non-fixed joint between the root link and the tip.
    tip : str, optional
        The link whose origin is the tip point; default the only leaf link, if there is one.
    task : str
        The tip coordinates of the task space, a subset of ``"xyz"`` in order.
    gravity : 3 floats
        Gravitational acceleration in the root link's frame [m/s^2] (URDF: z up).
    home : sequence of float, optional
        The home configuration, one angle per joint [rad] (default zeros; :class:`URDFArm`).

    Raises
    ------
    ParseError
        The file does not parse (with the line) or is not a tree of links.
    ConfigError
        An unknown joint or tip, a joint that is not revolute (saying which type), a tip that
        is not downstream of the joints, a bad ``task`` or ``gravity``.
    """
    source, text = resolve_urdf(path)
    links, all_joints = _read_model(text, source)
    parent_joint, root = _tree(links, all_joints, source)
    if tip is None:
        leaves = sorted(set(links) - {j.parent for j in all_joints.values()})
        if len(leaves) != 1:
            raise ConfigError(f"URDF {source} has several leaf links {leaves}; choose tip=...")
        tip = leaves[0]
    if tip not in links:
        raise ConfigError(f"tip link {tip!r} is not in URDF {source}; links: {sorted(links)}")
    if not task or any(c not in "xyz" for c in task) or "".join(sorted(task)) != task:
        raise ConfigError(f"task must be a subset of 'xyz' in order, e.g. 'xz'; got {task!r}")
    g = _check_gravity(gravity)
    path_joints = _path(parent_joint, root, tip)
    names = _select(all_joints, path_joints, joints, tip, source)
    bodies, frames = _bodies(links, all_joints, root, names)
    b, R, p = frames[tip]
    chain = rb.Chain(bodies, b, _t(R), _t(p), g)
    home_q = _home(home, len(names))
    return URDFArm(source=source, joints=tuple(names), tip=tip, task=task, chain=chain,
                   home=home_q)


def _home(home, n: int) -> tuple[float, ...]:
    if home is None:
        return (0.0,) * n
    try:
        vals = tuple(float(v) for v in home)
    except (TypeError, ValueError):
        vals = ()
    if len(vals) != n or not all(np.isfinite(vals)):
        raise ConfigError(
            f"robot.urdf.home must have {n} finite angles (one per joint); got {home!r}"
        )
    return vals
