"""The design check of the paper's two-loop controller, joint by joint (``fracctl check``).

The paper checks only ``K_d s^(1+gamma) + K_p s + K_I`` (eq 33), which cannot fail for
positive gains and 0 < gamma < 1 (``docs/paper-notes.md §1``). This package checks the loops
that are really there, per joint::

    models.py      JointPlant, InnerGains, OuterGains, Mode: the frozen descriptions
    inner_loop.py  the linearised inner sliding-mode loop (eqs 7-8, 13, 20), its sweep
    loops.py       the paper's, rigid, flexible and full loop polynomials; true_loop
    check.py       check_joint, joint_models, analyse -> DesignCheck (text, JSON, root map)
    batch.py       check_joints: the same verdicts for many joints at once (vectorised)

Derivations, assumptions and limits: ``docs/methods-design-check.md``.
"""

from __future__ import annotations

from ._batch import check_joints
from ._check import DesignCheck, JointCheck, analyse, check_joint, joint_models
from ._inner_loop import (
    SWEEP_PARAMETERS,
    InnerLoop,
    InnerSweep,
    inner_loop,
    inner_loop_matrices,
    inner_loop_polynomial,
    inner_loop_sweep,
    inner_loop_tf,
)
from ._loops import (
    LOOP_MODELS,
    LoopCheck,
    flexible_loop_polynomial,
    full_loop_polynomial,
    link_transfer_function,
    outer_controller,
    paper_polynomial,
    rigid_loop_polynomial,
    s_plane_roots,
    true_loop,
    true_loop_open,
)
from ._models import (
    DEFAULT_INNER_MIN_DAMPING,
    DEFAULT_MIN_DAMPING,
    InnerGains,
    JointPlant,
    Mode,
    OuterGains,
    electromechanical_frequency,
    modes_of,
)

__all__ = [
    "check_joints",
    "JointPlant",
    "InnerGains",
    "OuterGains",
    "Mode",
    "InnerLoop",
    "InnerSweep",
    "LoopCheck",
    "JointCheck",
    "DesignCheck",
    "electromechanical_frequency",
    "modes_of",
    "inner_loop_matrices",
    "inner_loop",
    "inner_loop_polynomial",
    "inner_loop_tf",
    "inner_loop_sweep",
    "paper_polynomial",
    "rigid_loop_polynomial",
    "flexible_loop_polynomial",
    "full_loop_polynomial",
    "outer_controller",
    "true_loop_open",
    "true_loop",
    "check_joint",
    "joint_models",
    "analyse",
    "DEFAULT_MIN_DAMPING",
    "DEFAULT_INNER_MIN_DAMPING",
    "LOOP_MODELS",
    "SWEEP_PARAMETERS",
    "link_transfer_function",
    "s_plane_roots",
]
