"""The design check of many joints at once: :func:`check_joints`, the verdicts of
:func:`~fracctl.fjedr.design.check_joint` for a batch of (plant, inner gains, outer gains).

Robust design asks the same question of many plants (the tuner's gate, its plant set, a
certification): does the joint pass ``fracctl check``?  Per joint, the check looks at the inner
loop's modes (q frozen) and at the principal-sheet zeros of the paper's, the rigid, the
flexible and the full loop pseudo-polynomials (docs/methods-design-check.md).  Here each of
them is computed for the whole batch together:

* the inner-loop modes: the eigenvalues of the stacked state matrices
  (:func:`~fracctl.fjedr.design.inner_loop_matrices`), one LAPACK call for the batch;
* each loop: its polynomial per plant (:mod:`fracctl.fjedr.design.loops`, the same coefficients),
  the commensurate form ``w = s^(1/m)`` of the orders (eq (56); one m for the batch, whose
  orders are the same), the roots of every plant's w-polynomial from the eigenvalues of the
  stacked companion matrices, the principal sheet ``|arg w| < pi/m`` mapped to ``s = w^m``;
  stable when no principal-sheet zero has ``|arg s| <= pi/2`` (eq (32));
* cross-checked, as the scalar test is, by the argument principle: the phase of ``P(j w)``
  along a log-spaced frequency grid, unwrapped for the batch, must turn by
  ``(a_n / 2 - N) pi`` with N the number of located right-half-plane zeros.

A joint is decided here only when nothing is near a decision boundary: every principal-sheet
zero at least ``tol`` from the imaginary axis and from the sheet's edge, no zero whose real or
complex nature is in doubt, no root near the split at half the electromechanical frequency, the
damping criteria at least ``tol`` from their thresholds, and the two methods agree.  Every
other joint (and a batch whose orders have no commensurate form of degree <= 120) is decided by
:func:`~fracctl.fjedr.design.check_joint` itself, so the verdicts are those of ``fracctl check``
(tested on 1,000 random plants of the uncertainty box).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from ._inner_loop import _sample_period, inner_loop_matrices
from ._loops import (
    LOOP_MAX_DEGREE,
    flexible_loop_polynomial,
    full_loop_polynomial,
    paper_polynomial,
    rigid_loop_polynomial,
)
from ._models import (
    DEFAULT_INNER_MIN_DAMPING,
    DEFAULT_MIN_DAMPING,
    InnerGains,
    JointPlant,
    OuterGains,
    electromechanical_frequency,
)

__all__ = ["check_joints", "DECISION_TOL"]

#: distance from every decision boundary (angles in radians, dampings, relative imaginary
#: parts and frequencies) below which a joint goes to the scalar check
DECISION_TOL = 1e-6
_REAL_TOL = 1e-9  # |Im s| <= 1e-9 max(|s|, 1): a real zero (fracctl.fjedr.design.models.modes_of)
_GRID = 1500  # frequencies of the argument-principle check


def check_joints(joints: Sequence[tuple[JointPlant, InnerGains, OuterGains]], *,
                 h: float = 0.0, min_damping: float = DEFAULT_MIN_DAMPING,
                 inner_min_damping: float = DEFAULT_INNER_MIN_DAMPING) -> list[dict[str, Any]]:
    """The design check of many joints (module docstring).

    Parameters
    ----------
    joints : sequence of (JointPlant, InnerGains, OuterGains)
        E.g. the rows of :func:`~fracctl.fjedr.design.joint_models` of many sampled plants, or one
        plant under many candidates' gains.
    h, min_damping, inner_min_damping : float
        As in :func:`~fracctl.fjedr.design.check_joint` (``h``: the controller's sample period).

    Returns
    -------
    list of dict
        Per joint, in order: ``stable`` (the paper's test, every loop and the inner-loop
        modes stable), ``outer`` (least damping of the complex slow roots of the rigid,
        flexible and full loops, 1.0 when none), ``inner`` (least damping of the complex
        inner-loop modes and of the full loop's roots at or above half the electromechanical
        frequency), ``passed`` (``stable and outer >= min_damping and inner >=
        inner_min_damping``: exactly when ``check_joint`` has no warning) and ``route``
        (``"batch"``, or ``"scalar"`` when ``check_joint`` decided it).  The keys and
        meanings of :func:`fracctl.fjedr.design_margins`; values agree with it
        to about 1e-9 (roots not Newton-polished), verdicts exactly.
    """
    hh = _sample_period(h)
    zmin, zin = float(min_damping), float(inner_min_damping)
    n = len(joints)
    if n == 0:
        return []
    res = {"stable": np.ones(n, bool), "outer": np.ones(n), "inner": np.ones(n),
           "doubt": np.zeros(n, bool)}
    _inner_modes(joints, hh, res)
    w_fast = np.array([0.5 * electromechanical_frequency(p) for p, _, _ in joints])
    builders = {
        "paper": lambda p, i, o: paper_polynomial(o),
        "rigid": lambda p, i, o: rigid_loop_polynomial(p, o),
        "flexible": lambda p, i, o: flexible_loop_polynomial(p, o),
        "full": lambda p, i, o: full_loop_polynomial(p, i, o, hh),
    }
    for model, build in builders.items():
        polys = [build(*j) for j in joints]
        groups: dict[tuple, list[int]] = {}
        for k, poly in enumerate(polys):
            groups.setdefault(tuple(float(a) for _, a in poly.terms), []).append(k)
        for orders, idx in groups.items():
            coef = np.array([[c for c, _ in polys[k].terms] for k in idx])
            _loop(model, orders, coef, np.asarray(idx), w_fast, res)
    out = []
    for k, (plant, inner, outer) in enumerate(joints):
        doubt = res["doubt"][k] or (
            res["stable"][k] and (abs(res["outer"][k] - zmin) < DECISION_TOL
                                  or abs(res["inner"][k] - zin) < DECISION_TOL))
        if doubt:
            out.append(_scalar(plant, inner, outer, hh, zmin, zin, k + 1))
            continue
        st, o, i = bool(res["stable"][k]), float(res["outer"][k]), float(res["inner"][k])
        out.append({"stable": st, "outer": o, "inner": i,
                    "passed": st and o >= zmin and i >= zin, "route": "batch"})
    return out


def _scalar(plant: JointPlant, inner: InnerGains, outer: OuterGains, h: float, zmin: float,
            zin: float, joint: int) -> dict[str, Any]:
    """One joint by :func:`~fracctl.fjedr.design.check_joint` (near a boundary, or no batch
    form)."""
    from ._check import check_joint, design_margins

    jc = check_joint(plant, inner, outer, joint=joint, min_damping=zmin,
                     inner_min_damping=zin, h=h, margins=False)
    m = design_margins(jc)
    return {**m, "passed": jc.passed, "route": "scalar"}


def _inner_modes(joints: Sequence[tuple], h: float, res: dict) -> None:
    """The inner loop (q frozen) of every joint: its eigenvalues, stability and damping."""
    mats = [inner_loop_matrices(p, i, "frozen", h)[0] for p, i, _ in joints]
    shapes: dict[tuple, list[int]] = {}
    for k, a in enumerate(mats):
        shapes.setdefault(a.shape, []).append(k)
    for idx in shapes.values():
        ev = np.linalg.eigvals(np.stack([mats[k] for k in idx]))
        wn = np.abs(ev)
        scale = np.maximum(wn, 1.0)
        im = np.abs(ev.imag) / scale
        complex_ = im > _REAL_TOL
        zeta = np.where(wn > 0, -ev.real / np.where(wn > 0, wn, 1.0), 1.0)
        ids = np.asarray(idx)
        res["stable"][ids] &= np.all(ev.real < 0, axis=1)
        res["inner"][ids] = np.minimum(res["inner"][ids],
                                       np.min(np.where(complex_, zeta, 1.0), axis=1))
        unsure = (np.abs(ev.real) < DECISION_TOL * scale) | (
            (im > 0.01 * _REAL_TOL) & (im < 100 * _REAL_TOL))
        res["doubt"][ids] |= np.any(unsure, axis=1) | ~np.all(np.isfinite(ev), axis=1)


def _loop(model: str, orders: tuple, coef: np.ndarray, idx: np.ndarray, w_fast: np.ndarray,
          res: dict) -> None:
    """One loop model for the joints ``idx`` whose polynomials have the same ``orders``."""
    from ...stability.check import DEFAULTS
    from ...stability.sheets import commensurate

    form = commensurate(orders, DEFAULTS["rational_tol"], DEFAULTS["max_sheets"])
    if (form is None or orders[-1] != 0.0 or max(form[1]) > LOOP_MAX_DEGREE
            or not np.all(np.isfinite(coef)) or np.any(coef == 0)):
        res["doubt"][idx] = True  # zero tracking, a zero at s = 0, or no numbers: scalar
        return
    m, expo = form[0], np.asarray(form[1])
    s, sure = _principal_zeros(coef, expo, m)
    phi = np.abs(np.angle(s))
    rhp = np.nansum(np.where(np.isfinite(phi), phi < math.pi / 2, False), axis=1)
    unsure = ~sure | np.any(np.abs(phi - math.pi / 2) < DECISION_TOL, axis=1)
    unsure |= rhp != _winding(coef, np.asarray(orders), s)
    res["stable"][idx] &= rhp == 0
    if model != "paper":
        wn = np.abs(s)
        scale = np.maximum(wn, 1.0)
        im = s.imag / scale
        cplx = np.isfinite(s) & (im > _REAL_TOL)
        unsure |= np.any(np.isfinite(s) & (np.abs(im) > 0.01 * _REAL_TOL)
                         & (np.abs(im) < 100 * _REAL_TOL), axis=1)
        zeta = np.where(wn > 0, -s.real / np.where(wn > 0, wn, 1.0), 1.0)
        fast = wn >= w_fast[idx, None] if model == "full" else np.zeros(s.shape, bool)
        if model == "full":
            unsure |= np.any(cplx & (np.abs(wn / w_fast[idx, None] - 1) < DECISION_TOL), axis=1)
        for key, sel in (("outer", cplx & ~fast), ("inner", cplx & fast)):
            least = np.min(np.where(sel, zeta, 1.0), axis=1)
            res[key][idx] = np.minimum(res[key][idx], least)
    res["doubt"][idx] |= unsure


def _principal_zeros(coef: np.ndarray, expo: np.ndarray, m: int) -> tuple[np.ndarray, np.ndarray]:
    """The s-plane zeros on the principal sheet of each row's w-polynomial ``sum_k coef_k
    w^expo_k`` (NaN padded), and whether each row's roots are finite numbers."""
    degree = int(expo.max())
    # scale w so that the first and last coefficients have equal size (as the scalar test's
    # second attempt), then the companion matrices of all rows in one eigenvalue call
    lead, last = coef[:, np.argmax(expo)], coef[:, np.argmin(expo)]
    log_rho = (np.log(np.abs(last)) - np.log(np.abs(lead))) / degree
    lc = np.log(np.abs(coef)) + expo[None, :] * log_rho[:, None]
    c = np.zeros((coef.shape[0], degree + 1))
    c[:, degree - expo] = np.sign(coef) * np.exp(lc - lc.max(axis=1, keepdims=True))
    comp = np.zeros((coef.shape[0], degree, degree))
    comp[:, 0, :] = -c[:, 1:] / c[:, :1]
    comp[:, np.arange(1, degree), np.arange(degree - 1)] = 1.0
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        z = np.linalg.eigvals(comp)
        v = np.log(z.astype(complex)) + log_rho[:, None]
        edge = np.abs(m * v.imag)
        s = np.where(edge < math.pi + DECISION_TOL, np.exp(m * v), complex(np.nan, np.nan))
        # the sheet's edge is the negative real s axis: a zero there is real (both copies of
        # it, at arg w = +-pi/m, may be kept: neither counts in the right half-plane nor has
        # a damping below 1)
        s = np.where(np.abs(edge - math.pi) < DECISION_TOL, -np.abs(s), s)
    return s, np.all(np.isfinite(v), axis=1)


def _winding(coef: np.ndarray, orders: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Right-half-plane zeros on the principal sheet by the argument principle: the phase of
    ``P(j w)`` from far below to far above every zero turns by ``(a_n / 2 - N) pi``."""
    with np.errstate(invalid="ignore"):
        mag = np.abs(s[np.isfinite(s)])
    lo = max(float(mag.min()) if mag.size else 1.0, 1e-12) * 1e-4
    hi = max(float(mag.max()) if mag.size else 1.0, 1e-12) * 1e4
    w = np.geomspace(lo, hi, _GRID)
    # (j w)^a on the principal branch for every order and frequency: P(j w) of all rows is
    # one matrix product
    basis = np.exp(0.5j * math.pi * orders)[:, None] * w[None, :] ** orders[:, None]
    phase = np.unwrap(np.angle(coef.astype(complex) @ basis), axis=1)
    turn = (phase[:, -1] - phase[:, 0]) / math.pi
    return np.rint(orders.max() / 2 - turn).astype(int)
