"""What is baked into a compiled simulator, and the cache key that names its binary.

:class:`SimStructure` holds only what changes the shape of the computation (n, controller
space, measurement, the operator's tolerance/taps, h, the number of steps, the chunk size, the
RK4 sub-steps, whether a sinusoidal disturbance is built in); everything else is a numeric
input (:mod:`fracctl.simulation.layout`), the order gamma included: the operator's shape serves
every gamma in (0, 1) (:class:`fracctl.operators.SOEFamily`), so one binary runs them all.
:func:`cache_key` is the public name of a scenario's binary: a hash of the structure, the
CasADi version and the sources that build the step.
"""

from __future__ import annotations

import hashlib
from dataclasses import asdict, dataclass, replace
from functools import lru_cache
from pathlib import Path
from typing import Any

import casadi as ca

from .._urdf import URDFArm

__all__ = ["SimStructure", "cache_key", "BUILD_VERSION"]

#: Bumped when the generated code changes in a way the source hash cannot see.
BUILD_VERSION = "3"

_PACKAGE = Path(__file__).resolve().parent.parent.parent
#: Sources whose text names the binary (anything that shapes the generated code).
_SOURCES = ("fjedr/_integrators.py", "fjedr/_model.py", "fjedr/_controllers.py",
            "fjedr/_trajectories.py", "fjedr/_rigid_body.py", "fjedr/_redundancy.py")
_SOURCE_HASH: str | None = None


def _source_hash() -> str:
    global _SOURCE_HASH
    if _SOURCE_HASH is None:
        files = [_PACKAGE / f for f in _SOURCES]
        files += sorted((_PACKAGE / "fjedr" / "simulation").glob("*.py"))
        files += sorted((_PACKAGE / "operators").glob("*.py"))
        h = hashlib.sha256()
        for f in files:
            if f.exists():
                h.update(f.read_bytes())
        _SOURCE_HASH = h.hexdigest()[:16]
    return _SOURCE_HASH


@dataclass(frozen=True)
class SimStructure:
    """Everything that is baked into a compiled simulator (what names the cached binary).

    Parameters
    ----------
    n : int
        Joints.
    space : {"joint", "task"}
    measurement : {"external", "model"}
    op_tol : float
        Weight tolerance of the sum-of-exponentials operator (with ``op_recent`` and
        ``n_steps`` it fixes the operator's shape; gamma is a runtime input).
    op_recent : int
        Exact recent taps of the operator.
    h : float
        Step [s].
    n_steps : int
        Steps N per run (the operator is accurate over this horizon).
    chunk : int
        Steps per inner mapaccum.
    substeps : int
        RK4 sub-steps per sample.
    disturbance : bool
        Whether the sinusoidal part of phi(t) is built in (any nonzero amplitude); a binary with
        it also runs scenarios without (amplitude 0), not the other way round.
    arm : fracctl.urdf.URDFArm or None
        A URDF arm, whose rigid-body numbers are baked into the binary; None for the planar
        arm of eq (52), whose link parameters are inputs.
    """

    n: int
    space: str
    measurement: str
    op_tol: float
    op_recent: int
    h: float
    n_steps: int
    chunk: int
    substeps: int
    disturbance: bool = False
    arm: Any = None

    @property
    def m(self) -> int:
        """Task coordinates (2 for the planar arm)."""
        return 2 if self.arm is None else len(self.arm.task)

    @property
    def n_err(self) -> int:
        """Components of the outer loop's error: n joints, or m task coordinates."""
        return self.n if self.space == "joint" else self.m

    @classmethod
    def from_scenario(cls, sc: Any) -> SimStructure:
        """The structure of a scenario's closed loop."""
        c, s = sc.controller, sc.sim
        return cls(
            n=sc.robot.n,
            space=c.space,
            measurement=c.measurement,
            op_tol=float(c.operator_tol),
            op_recent=int(c.operator_recent),
            h=float(s.h),
            n_steps=int(s.n_steps),
            chunk=int(min(s.chunk, s.n_steps)),
            substeps=int(s.substeps),
            disturbance=any(a != 0 for a in sc.disturbance.amplitude),
            arm=sc.robot.links if isinstance(sc.robot.links, URDFArm) else None,
        )

    def runs(self, other: SimStructure) -> bool:
        """True if a binary of this structure can run scenarios of structure ``other``."""
        if self == other:
            return True
        return self.disturbance and not other.disturbance and (
            replace(other, disturbance=True) == self
        )

    def key(self) -> str:
        """Hash naming the cached binary (structure + CasADi version + builder sources)."""
        return _key(self)

    def family(self) -> Any:
        """The fixed-shape D^gamma operator of this structure (every gamma in (0, 1))."""
        from ...operators import SOEFamily

        return SOEFamily(self.h, tol=self.op_tol, n_steps=self.n_steps + 1,
                         recent=self.op_recent)


@lru_cache(maxsize=256)
def _key(st: SimStructure) -> str:
    """:meth:`SimStructure.key`, once per structure (a study asks for every sample's)."""
    text = repr(sorted(asdict(st).items())) + ca.__version__ + BUILD_VERSION + _source_hash()
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def cache_key(scenario: Any) -> str:
    """The name (hash) of the compiled binary that runs ``scenario``.

    Two scenarios with the same key run on the same binary; the key also changes with the
    CasADi version and the sources that generate the code.
    """
    if isinstance(scenario, SimStructure):
        return scenario.key()
    return SimStructure.from_scenario(scenario).key()
