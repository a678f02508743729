"""Where every number sits in the compiled loop's vectors: parameters, loop state, signals.

:class:`ParamLayout` is derived from the scenario's dataclass fields: every ``float`` or
``tuple[float, ...]`` field of ``robot.links``, ``robot.motors``, ``controller``,
``disturbance`` and ``sim`` that is not structural (:data:`STRUCTURAL_KEYS`) is one block of
the parameter vector ``p``, named by its dotted scenario key; the reference circle enters as
``trajectory.vector`` (centre, radius, angular rate, phase), and the runtime parameters of
D^gamma (taps, decay factors and coefficients for the scenario's gamma) as
``operator.gamma``. :class:`StateLayout` is the loop state ``xs`` = [plant | controller |
metric accumulators]; :func:`signal_layout` the rows of the per-sample signal output.
"""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace
from typing import Any

import numpy as np

from ...errors import DimensionError
from .._controllers import ControllerConfig
from .._model import LinkParams, MotorParams
from .._scenario import Disturbance, SimSettings

__all__ = [
    "STRUCTURAL_KEYS",
    "ParamLayout",
    "StateLayout",
    "SIGNALS",
    "PLANT_SIGNALS",
    "signal_layout",
    "check_dims",
    "layouts",
]

#: Scenario keys baked into the compiled binary (they change the shape of the computation);
#: every other numeric field is an input of the binary, ``controller.gamma`` included: a
#: search may move it continuously without a new compile.
STRUCTURAL_KEYS: frozenset[str] = frozenset({
    "controller.operator_tol", "controller.operator_recent",
    "sim.h", "sim.duration", "sim.chunk", "sim.substeps",
})

#: (dotted prefix, dataclass) of the sections whose numeric fields are parameters
_SECTIONS: tuple[tuple[str, type], ...] = (
    ("robot.links", LinkParams),
    ("robot.motors", MotorParams),
    ("controller", ControllerConfig),
    ("trajectory", type(None)),  # the circle enters as one derived block, see ParamLayout
    ("disturbance", Disturbance),
    ("sim", SimSettings),
)
_VECTOR = ("tuple[float, ...]",)
_SCALAR = ("float",)


def _contiguous(blocks: list[tuple[str, int]]) -> tuple[dict[str, slice], int]:
    """Slices of consecutive named blocks of the given sizes in one flat vector, and its size."""
    slices: dict[str, slice] = {}
    i = 0
    for name, size in blocks:
        slices[name] = slice(i, i + size)
        i += size
    return slices, i


def _numeric_fields(prefix: str, cls: type, n: int) -> list[tuple[str, int, bool]]:
    """``(key, size, is_vector)`` of the non-structural numeric fields of a section."""
    out = []
    for f in dataclasses.fields(cls):
        key = f"{prefix}.{f.name}"
        if key in STRUCTURAL_KEYS:
            continue
        ann = str(f.type)
        if ann in _VECTOR:
            out.append((key, n, True))
        elif ann in _SCALAR:
            out.append((key, 1, False))
    return out


class ParamLayout:
    """Order and sizes of the numeric parameter vector ``p`` for ``n`` joints.

    ``entries`` lists ``(dotted key, size)``; ``slices[key]`` is where the key sits in ``p``.
    ``family`` (:class:`fracctl.operators.SOEFamily`) adds the block ``operator.gamma``, the
    operator's parameters of the scenario's gamma.  With ``urdf_task`` (the task coordinates
    of a URDF arm, e.g. ``"xyz"``) the link parameters and ``controller.link_lengths`` are not
    inputs (the URDF's numbers are baked in) and a 3-D circle takes 12 numbers
    (:meth:`fracctl.trajectories.Circle.vector`).
    """

    def __init__(self, n: int, family: Any = None, urdf_task: str | None = None):
        self.n = n
        self.family = family
        fields: list[tuple[str, int, bool]] = []
        for prefix, cls in _SECTIONS:
            if prefix == "trajectory":
                three = urdf_task is not None and len(urdf_task) == 3
                fields.append(("trajectory.vector", 12 if three else 5, True))
            elif urdf_task is not None and prefix == "robot.links":
                continue
            else:
                fields += [f for f in _numeric_fields(prefix, cls, n)
                           if urdf_task is None or f[0] != "controller.link_lengths"]
        if family is not None:
            fields.append(("operator.gamma", family.n_params, True))
        self._fields = fields
        self._paths = {key: tuple(key.split(".")) for key, _, _ in fields}
        self.entries = [(key, size) for key, size, _ in fields]
        self.slices, self.size = _contiguous(self.entries)

    def pack(self, sc: Any) -> np.ndarray:
        """The parameter vector of a scenario."""
        p = np.empty(self.size)
        for key, _, _ in self._fields:
            if key == "trajectory.vector":
                value = sc.trajectory.vector()
            elif key == "operator.gamma":
                value = self.family.params(sc.controller.gamma)
            else:  # the keys are the sections' own fields (checked when the layout was made)
                value = sc
                for part in self._paths[key]:
                    value = getattr(value, part)
            p[self.slices[key]] = value
        return p

    def unpack(self, p: Any) -> SimpleNamespace:
        """Symbolic (or numeric) views of ``p`` grouped like the scenario (``P.controller.kd``,
        ``P.robot.motors.R`` (a list, one per joint), ``P.trajectory.vector``, ...)."""
        root = SimpleNamespace()
        for key, _, vector in self._fields:
            sl = self.slices[key]
            vals = [p[i] for i in range(sl.start, sl.stop)]
            *path, leaf = key.split(".")
            node = root
            for part in path:
                if not hasattr(node, part):
                    setattr(node, part, SimpleNamespace())
                node = getattr(node, part)
            setattr(node, leaf, vals if vector else vals[0])
        return root


class StateLayout:
    """Layout of the loop state ``xs`` = [plant | controller | accumulators]."""

    SCALAR_ACC = (
        "k", "f_ts", "itae_ts", "f_js", "itae_js", "ts_max", "ts_max_ss", "ts_sq", "ts_sq_ss",
        "js_max", "js_max_ss", "js_sq", "js_sq_ss", "n_ss", "sat_any", "sat_any_ss",
        "diverged", "div_time",
    )
    VECTOR_ACC = (
        "u_peak", "u_peak_ss", "v_peak", "v_peak_ss", "sat", "sat_ss", "hyst_lo", "hyst_hi",
        "hyst_dir", "reversals",
    )

    def __init__(self, n: int, op_size: int, n_err: int | None = None, urdf: bool = False):
        self.n = n
        self.op_size = op_size
        self.n_err = n if n_err is None else n_err
        blocks: list[tuple[str, int]] = [("plant", 5 * n), ("zeta", n), ("W", n),
                                         ("y_prev", self.n_err)]
        blocks += [(f"op{i}", op_size) for i in range(self.n_err)]
        if urdf:  # the closed-loop inverse kinematics q_d of a URDF arm
            blocks.append(("q_ref", n))
        blocks += [(a, 1) for a in self.SCALAR_ACC]
        blocks += [(a, n) for a in self.VECTOR_ACC]
        self.slices, self.size = _contiguous(blocks)
        self.acc_start = self.slices["k"].start

    def get(self, xs: Any, name: str) -> Any:
        """The block ``name`` of a loop-state vector."""
        return xs[self.slices[name]]


SIGNALS = ("q_d", "theta_d", "u", "v", "S", "X", "X_d")
PLANT_SIGNALS = ("q", "q_dot", "theta", "theta_dot", "current")


def signal_layout(n: int, m: int = 2) -> dict[str, slice]:
    """Rows of the per-sample signal output: the plant state, then :data:`SIGNALS` (X and
    X_d with the m task coordinates)."""
    blocks = [(name, n) for name in PLANT_SIGNALS]
    blocks += [(name, m if name in ("X", "X_d") else n) for name in SIGNALS]
    return _contiguous(blocks)[0]


def check_dims(name: str, arr: np.ndarray, size: int) -> np.ndarray:
    """``arr`` as a float (size, B) array, or DimensionError naming ``name``."""
    arr = np.asarray(arr, dtype=float)
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.shape[0] != size:
        raise DimensionError(f"{name} must have {size} rows; got {arr.shape[0]}")
    return arr


def layouts(st: Any, family: Any) -> tuple[ParamLayout, StateLayout]:
    """The parameter and loop-state layouts of a :class:`~.structure.SimStructure` whose
    D^gamma operator is ``family``."""
    task = None if st.arm is None else st.arm.task
    return (ParamLayout(st.n, family, task),
            StateLayout(st.n, family.state_size, st.n_err, st.arm is not None))
