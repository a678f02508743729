"""Loop polynomials of one joint: the paper's test and the loops that are really there.

The paper's polynomial (eq 33), the rigid and flexible joint loops with an ideal inner loop
(``docs/paper-notes.md §4``), the full linearised loop with the inner loop, their loop
transfer functions, and :func:`true_loop`, which checks each with
:func:`fracctl.stability.check_stability` and reports its s-plane roots and margins.
Derivations: ``docs/methods-design-check.md``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ...errors import ConfigError
from ._inner_loop import _electrical
from ._models import InnerGains, JointPlant, Mode, OuterGains, modes_of


def paper_polynomial(outer: OuterGains):
    """The paper's characteristic polynomial K_d s^(1+gamma) + K_p s + K_I (eqs 33, 55)."""
    from ...polynomial import FOPolynomial

    o = outer
    return FOPolynomial.from_terms([(o.kd, 1.0 + o.gamma), (o.kp, 1.0), (o.ki, 0.0)])


def rigid_loop_polynomial(plant: JointPlant, outer: OuterGains):
    """r kappa (K_d s^(1+gamma) + K_p s + K_I) + s: ideal inner loop, rigid joint.

    ``docs/paper-notes.md §4``.
    """
    from ...polynomial import FOPolynomial

    o, g = outer, plant.r * outer.kappa
    return FOPolynomial.from_terms(
        [(g * o.kd, 1.0 + o.gamma), (g * o.kp + 1.0, 1.0), (g * o.ki, 0.0)]
    )


def flexible_loop_polynomial(plant: JointPlant, outer: OuterGains):
    """d s^3 + K r kappa K_d s^(1+gamma) + K (1 + r kappa K_p) s + K r kappa K_I.

    The flexible joint with an ideal inner loop (``docs/paper-notes.md §4``).
    """
    from ...polynomial import FOPolynomial

    o, p = outer, plant
    g = p.r * o.kappa
    return FOPolynomial.from_terms(
        [
            (p.d, 3.0),
            (p.K * g * o.kd, 1.0 + o.gamma),
            (p.K * (1.0 + g * o.kp), 1.0),
            (p.K * g * o.ki, 0.0),
        ]
    )


def _link_polynomials(plant: JointPlant, inner: InnerGains, h: float):
    """(den, n_d) of q/theta_d = k_m r K N_d / den, den = E (M (d s^2 + K) - r^2 K^2)
    + k_m N_theta (d s^2 + K)."""
    p = plant
    e_poly, n_theta, n_d = _electrical(plant, inner, h)
    mech = np.array([p.J_m, p.B_m, p.r**2 * p.K])
    link = np.array([p.d, 0.0, p.K])
    inner_mech = np.polysub(np.polymul(mech, link), [p.r**2 * p.K**2])
    den = np.polyadd(np.polymul(e_poly, inner_mech), p.k_m * np.polymul(n_theta, link))
    return den, n_d


def full_loop_polynomial(
    plant: JointPlant, inner: InnerGains, outer: OuterGains, h: float = 0.0
):
    """The whole linearised joint loop: inner SMC + motor + spring + link + outer law.

    See the module docstring (c): ``s den(s) + k_m r K kappa N_d(s) (K_d s^(1+gamma) + K_p s +
    K_I)`` with den, N_d of :func:`link_transfer_function`; with h > 0 the sampled controller's
    hold enters as a half-sample Pade delay (:func:`_electrical`); the discretisation of the
    outer law itself (GL operator, Euler sums) is not modelled. A pseudo-polynomial of degree 7
    (8 with the delay) with the fractional terms s^(k+gamma).
    """
    from ...polynomial import FOPolynomial

    p, o = plant, outer
    den, n_d = _link_polynomials(plant, inner, h)
    integer = np.polymul(den, [1.0, 0.0])
    deg = integer.size - 1
    terms = [(float(c), float(deg - i)) for i, c in enumerate(integer)]
    gain = p.k_m * p.r * p.K * o.kappa
    nd = n_d.size - 1
    for j, cd in enumerate(n_d):
        pw = float(nd - j)
        terms += [
            (gain * cd * o.kd, pw + 1.0 + o.gamma),
            (gain * cd * o.kp, pw + 1.0),
            (gain * cd * o.ki, pw),
        ]
    return FOPolynomial.from_terms([(c, a_) for c, a_ in terms if c != 0.0])


def link_transfer_function(plant: JointPlant, inner: InnerGains, h: float = 0.0) -> Any:
    """q(s)/theta_d(s) of the inner loop with the coupled link, theta_d_dot = s theta_d.

    ``k_m r K N_d / (E (M (d s^2 + K) - r^2 K^2) + k_m N_theta (d s^2 + K))``, M = J_m s^2 +
    B_m s + r^2 K (module docstring (c), :func:`_electrical`), as a
    :class:`control.TransferFunction`.
    """
    import control

    den, n_d = _link_polynomials(plant, inner, h)
    return control.tf(plant.k_m * plant.r * plant.K * n_d, den)


def outer_controller(outer: OuterGains):
    """kappa (K_d s^gamma + K_p + K_I/s) as an FOTransferFunction (eq 21)."""
    from ...fotf import s

    o = outer
    return o.kappa * (o.kd * s**o.gamma + o.kp + o.ki / s)


#: Models of the joint loop checked by :func:`true_loop`.
LOOP_MODELS = ("paper", "rigid", "flexible", "full")


def true_loop_open(
    plant: JointPlant,
    outer: OuterGains,
    model: str = "flexible",
    inner: InnerGains | None = None,
    h: float = 0.0,
):
    """Loop transfer function L(s) of the joint (module docstring (b), (c)).

    ``"rigid"``: r C(s); ``"flexible"``: C(s) K r / (d s^2 + K); ``"full"``: C(s) q(s)/theta_d(s)
    with the real inner loop (needs ``inner``; ``h`` as in :func:`full_loop_polynomial`).
    C(s) = :func:`outer_controller`.
    """
    from ...fotf import as_fotf, s

    c = outer_controller(outer)
    if model == "rigid":
        return plant.r * c
    if model == "flexible":
        return c * (plant.K * plant.r / (plant.d * s**2 + plant.K))
    if model == "full":
        if inner is None:
            raise ConfigError("the full loop needs the inner-loop gains (inner=InnerGains(...))")
        return c * as_fotf(link_transfer_function(plant, inner, h))
    raise ConfigError(f"model must be one of rigid, flexible, full; got {model!r}")


def _polish(poly: Any, roots: np.ndarray) -> np.ndarray:
    """Newton-polish s-plane roots of a pseudo-polynomial on the principal branch."""
    terms = poly.terms
    out = []
    for z in roots:
        z0 = complex(z)
        best, best_res = z0, abs(poly(z0))
        for _ in range(30):
            if z0 == 0:
                break
            p0 = poly(z0)
            dp = sum(c * a * z0 ** (a - 1) for c, a in terms if a != 0)
            if dp == 0:
                break
            z0 = z0 - p0 / dp
            res = abs(poly(z0))
            if res < best_res:
                best, best_res = z0, res
            if res <= 1e-14 * sum(abs(c) * abs(z0) ** a for c, a in terms):
                break
        out.append(best if abs(best - complex(z)) < 0.1 * max(abs(complex(z)), 1e-9) else z)
    return np.array(out, dtype=complex)


def s_plane_roots(poly: Any, report: Any) -> np.ndarray:
    """Zeros of ``poly`` on the principal sheet, in the s-plane, from a StabilityReport.

    The report's ``poles`` when it has them; otherwise, with m sheets (w = s^(1/m)), the
    principal sheet is |arg w| < pi/m and s = w^m. The roots are Newton-polished on ``poly``
    itself. Without a commensurate form the report's roots are taken as s-plane roots.
    """
    poles = getattr(report, "poles", None)
    if poles is not None:
        sr = np.asarray(poles, dtype=complex).ravel()
        return _polish(poly, sr) if sr.size else sr
    w = np.asarray(report.roots, dtype=complex).ravel()
    m = report.sheets
    if m is None or m == 1:
        sr = w
    else:
        keep = np.abs(np.angle(w)) < math.pi / m * (1 - 1e-12)
        sr = w[keep] ** m
    return _polish(poly, sr) if sr.size else sr


@dataclass(frozen=True, eq=False)
class LoopCheck:
    """Stability of one model of a joint's loop.

    Attributes
    ----------
    model : str
        ``"paper"`` (eq 33), ``"rigid"``, ``"flexible"`` (docs/paper-notes.md §4) or ``"full"``.
    polynomial : FOPolynomial
    report : StabilityReport
        :func:`fracctl.stability.check_stability` of the polynomial.
    roots : tuple of Mode
        s-plane zeros on the principal sheet (Im >= 0 of each pair).
    margins : Margins or None
        Gain/phase margins of the loop transfer function from its exact response
        (not for ``"paper"``, which is not a loop).
    """

    model: str
    polynomial: Any
    report: Any
    roots: tuple[Mode, ...]
    margins: Any = None

    @property
    def stable(self) -> bool:
        """The report's verdict is "stable"."""
        return bool(self.report.stable)

    @property
    def min_damping(self) -> float:
        """Least damping ratio of the principal-sheet roots (nan if there are none)."""
        return min((m.damping for m in self.roots), default=math.nan)

    @property
    def dominant(self) -> Mode | None:
        """The least damped principal-sheet root."""
        return min(self.roots, key=lambda m: m.damping, default=None)

    def to_dict(self) -> dict:
        """JSON-ready dict: polynomial, stability report, s-plane roots, damping, margins."""
        return {
            "model": self.model,
            "polynomial": str(self.polynomial),
            "terms": [[c, a] for c, a in self.polynomial.terms],
            "stability": self.report.to_dict(),
            "roots_s": [m.value for m in self.roots],
            "damping": [m.damping for m in self.roots],
            "natural_frequency_rad_s": [m.natural_frequency for m in self.roots],
            "min_damping": self.min_damping,
            "margins": None if self.margins is None else self.margins.to_dict(),
        }


#: Largest w-polynomial the design check roots by the Riemann-sheet test; a loop whose
#: commensurate form is larger (gamma = 0.69: m = 100, degree 300 to 869) is decided by zero
#: tracking, cross-checked by the argument principle like every verdict. Both locate the same
#: s-plane zeros, and the design check judges only those (damping, frequency), never m, so the
#: route changes the cost (a few ms for any gamma, instead of up to a second) and not the result.
LOOP_MAX_DEGREE = 120


def _loop_check(model: str, poly: Any, loop: Any = None, **options: Any) -> LoopCheck:
    from ...stability import check_stability

    if "sheets" not in options and options.get("method", "auto") == "auto":
        options.setdefault("max_degree", LOOP_MAX_DEGREE)
    report = check_stability(poly, **options)
    roots = modes_of(s_plane_roots(poly, report))
    margins = None
    if loop is not None:
        margins = loop.margins()
    return LoopCheck(model, poly, report, roots, margins)


def true_loop(
    plant: JointPlant,
    outer: OuterGains,
    inner: InnerGains | None = None,
    *,
    models: Sequence[str] = LOOP_MODELS,
    margins: bool = True,
    h: float = 0.0,
    **options: Any,
) -> dict[str, LoopCheck]:
    """Check the paper's polynomial and the true joint loops (module docstring (b), (c)).

    Parameters
    ----------
    plant, outer : JointPlant, OuterGains
    inner : InnerGains, optional
        Needed for the ``"full"`` model.
    models : sequence of str
        Any of ``"paper"``, ``"rigid"``, ``"flexible"``, ``"full"``.
    margins : bool
        Also compute gain/phase margins from the exact loop response.
    h : float
        Controller sample period [s] for the full loop (0: continuous).
    **options
        Passed to :func:`fracctl.stability.check_stability`.

    Returns
    -------
    dict of str to LoopCheck
    """
    out: dict[str, LoopCheck] = {}
    for model in models:
        if model == "paper":
            out[model] = _loop_check(model, paper_polynomial(outer), **options)
            continue
        if model == "rigid":
            poly = rigid_loop_polynomial(plant, outer)
        elif model == "flexible":
            poly = flexible_loop_polynomial(plant, outer)
        elif model == "full":
            if inner is None:
                raise ConfigError("the full loop needs the inner-loop gains (inner=...)")
            poly = full_loop_polynomial(plant, inner, outer, h)
        else:
            raise ConfigError(f"model must be one of {', '.join(LOOP_MODELS)}; got {model!r}")
        loop = true_loop_open(plant, outer, model, inner, h) if margins else None
        out[model] = _loop_check(model, poly, loop, **options)
    return out


# =========================================================================== (d) design check

