"""Stability of fractional-order characteristic equations ``P(s) = sum_k a_k s^alpha_k = 0``.

``check_stability(poly)`` decides whether ``1/P(s)`` is BIBO stable: whether ``P`` has no zero
with ``|arg s| <= pi/2`` on the principal Riemann sheet (``-pi < arg s <= pi``), including
``s = 0``.  It answers ``"stable"``, ``"unstable"``, ``"marginal"`` or ``"inconclusive"``, and
every ``stable``/``unstable`` answer has been reached by two independent methods:

* :mod:`.sheets`: the paper's Riemann-sheet test (eqs (32)-(34)) on a commensurate form;
* :mod:`.tracking`: zero tracking, for orders without a usable commensurate form;
* :mod:`.argument`: the argument principle, the cross-check of either (no roots, no fractions).

:mod:`.check` makes the decision (and refuses polynomials too large to root before any work);
:mod:`.report` holds :class:`StabilityReport` and the paper-style root table (57).
"""

from __future__ import annotations

from .check import DEFAULTS, MAX_ROOT_DEGREE, check_stability
from .report import StabilityReport

__all__ = ["check_stability", "StabilityReport", "DEFAULTS", "MAX_ROOT_DEGREE"]
