"""``check_stability``: the decision (see the package docstring), from the located zeros and
the argument principle's count, with the degree limit checked before any root is computed."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np

from .._support.validate import positive
from ..errors import (
    CommensurateOrderError,
    ConfigError,
    OrderError,
    ResourceLimitError,
    UnknownOptionError,
)
from ..polynomial import FOPolynomial, as_polynomial
from .argument import cross_check
from .report import StabilityReport
from .sheets import commensurate, riemann_sheet
from .tracking import track
from .zeros import HALF_PI, Zeros, principal

__all__ = ["check_stability", "DEFAULTS", "MAX_ROOT_DEGREE"]

#: Documented default options of :func:`check_stability` (read-only).
DEFAULTS: Mapping[str, Any] = MappingProxyType(
    {
        # an order alpha is the fraction p/q (q <= max_sheets) when |alpha - p/q| <= rational_tol
        "rational_tol": 1e-9,
        # the largest m (number of Riemann sheets) the Riemann-sheet test accepts
        "max_sheets": 1000,
        # the largest degree of the w-polynomial rooted by the Riemann-sheet test
        "max_degree": 300,
        # relative coefficient perturbation that may move a zero onto the boundary: marginal
        "boundary_tol": 1e-9,
        # largest acceptable relative backward error |P(z)| / sum_k |a_k| |z^alpha_k| of a zero
        "residual_tol": 1e-10,
    }
)

#: The largest degree of a polynomial whose roots any path computes (a companion matrix of
#: that size: about a second); beyond it the work is refused before it starts.
MAX_ROOT_DEGREE = 500

_METHODS = ("auto", "riemann-sheet", "zero-tracking")


def _validated_options(options: dict) -> dict:
    unknown = set(options) - set(DEFAULTS) - {"sheets", "method"}
    if unknown:
        raise UnknownOptionError(
            f"unknown option(s) of check_stability: {', '.join(sorted(unknown))}; "
            f"expected {', '.join(sorted(set(DEFAULTS) | {'sheets', 'method'}))}"
        )
    opts = dict(DEFAULTS)
    opts.update({k: v for k, v in options.items() if k in DEFAULTS})
    for key in ("rational_tol", "boundary_tol", "residual_tol"):
        opts[key] = positive(key, opts[key])
    for key in ("max_sheets", "max_degree"):
        val = opts[key]
        if isinstance(val, bool) or not isinstance(val, int | np.integer) or val < 1:
            raise ConfigError(f"{key} must be an integer >= 1; got {val!r}")
        opts[key] = int(val)
    method = options.get("method", "auto")
    if method not in _METHODS:
        raise ConfigError(f"method must be one of {', '.join(_METHODS)}; got {method!r}")
    opts["method"] = method
    sheets = options.get("sheets")
    if sheets is not None and (
        isinstance(sheets, bool) or not isinstance(sheets, int | np.integer) or sheets < 1
    ):
        raise ConfigError(f"sheets must be an integer >= 1 or None; got {sheets!r}")
    opts["sheets"] = None if sheets is None else int(sheets)
    if sheets is not None and method == "zero-tracking":
        raise ConfigError(
            f"sheets = {sheets} asks for a commensurate form, which method='zero-tracking' "
            "does not use; drop one of the two"
        )
    return opts



def _root_limit(p: FOPolynomial, degree: float, how: str) -> None:
    """Refuse to root a polynomial of ``degree`` above :data:`MAX_ROOT_DEGREE`."""
    if degree <= MAX_ROOT_DEGREE:
        return
    n = float(min(degree, 10**300))  # an exact integer degree may exceed the float range
    capped = min(n, 1e30)  # the estimate only; no overflow
    seconds, gib = 8e-9 * capped**3, 32.0 * capped**2 / 2**30
    raise ResourceLimitError(
        f"locating the zeros of {_short(p)} needs the roots of a polynomial of degree "
        f"{n:.4g} ({how}): about {seconds:.2g} s and {gib:.2g} GiB; the limit is degree "
        f"{MAX_ROOT_DEGREE}; lower the degree or write the orders with a smaller denominator"
    )


def _short(p: FOPolynomial) -> str:
    text = str(p)
    return text if len(text) <= 60 else text[:57] + "..."


def _form(p: FOPolynomial, opts: dict):
    """The commensurate form ``(m, exponents)`` to use, or None (zero tracking)."""
    orders = p.orders
    # n distinct orders: any polynomial that carries them has degree >= n - 1
    if len(p.terms) - 1 > MAX_ROOT_DEGREE:
        _root_limit(p, len(p.terms) - 1, f"{len(p.terms)} terms")
    form = commensurate(tuple(orders.tolist()), opts["rational_tol"], opts["max_sheets"])
    listed = ", ".join(map(repr, orders.tolist()[:8])) + (" ..." if orders.size > 8 else "")
    if opts["sheets"] is not None:
        m_forced = opts["sheets"]
        if form is None or m_forced % form[0]:
            need = "no commensurate form" if form is None else f"m = {form[0]}"
            raise CommensurateOrderError(
                f"sheets = {m_forced} is not a commensurate form of the orders {listed} "
                f"({need}; sheets must be a multiple of the LCM of their denominators)"
            )
        form = (m_forced, [e * (m_forced // form[0]) for e in form[1]])
        _root_limit(p, max(form[1]), f"w = s^(1/{m_forced})")
        degree = max(form[1]) - min(form[1])
        if degree > opts["max_degree"]:
            _root_limit(p, degree, f"w = s^(1/{m_forced})")
            raise CommensurateOrderError(
                f"sheets = {m_forced} gives a w-polynomial of degree {degree} > max_degree = "
                f"{opts['max_degree']}; use a smaller sheets or raise max_degree"
            )
    usable = form is not None and max(form[1]) - min(form[1]) <= opts["max_degree"]
    if usable and opts["sheets"] is None and max(form[1]) > MAX_ROOT_DEGREE:
        usable = False  # a zero of order beyond the limit at s = 0: not listed root by root
    if opts["method"] == "riemann-sheet" and not usable:
        raise CommensurateOrderError(
            "the Riemann-sheet test needs a commensurate form with m <= max_sheets = "
            f"{opts['max_sheets']} and a w-polynomial of degree <= max_degree = "
            f"{opts['max_degree']}; the orders {listed} have "
            + ("none" if form is None else f"m = {form[0]}, degree {max(form[1])}")
            + f" (rational_tol = {opts['rational_tol']:g})"
        )
    if opts["method"] == "zero-tracking" or not usable:
        return None
    _root_limit(p, max(form[1]) - min(form[1]), f"w = s^(1/{form[0]})")
    return form


def _monomial(p: FOPolynomial, form, public_opts: dict) -> StabilityReport:
    """``a s^alpha``: only the zero at the origin."""
    m = None if form is None else form[0]
    n_zero = form[1][0] if form is not None else 0
    w_poly = None if form is None else FOPolynomial(((p.coefficients[0], float(form[1][0])),))
    return StabilityReport(
        polynomial=p, verdict="marginal", sheets=m, roots=np.zeros(n_zero, complex),
        margin=0.0, margin_s=0.0, method="structure", methods_agreed=("structure",),
        reason=f"P(s) = {p} has its only zero at s = 0 (no constant term)",
        poles=np.zeros(1, complex), root_abs_arg=np.full(n_zero, np.nan),
        root_sheet=np.zeros(n_zero, int), n_unstable=0, n_boundary=1, zero_at_origin=True,
        w_polynomial=w_poly, checks=(), options=public_opts,
    )


def _too_fine(p: FOPolynomial, opts: dict, detail: str) -> CommensurateOrderError:
    listed = ", ".join(map(repr, p.orders.tolist()[:8]))
    return CommensurateOrderError(
        f"the orders {listed} are too fine to decide: no commensurate form with m <= "
        f"{opts['max_sheets']} and degree <= {opts['max_degree']} (rational_tol = "
        f"{opts['rational_tol']:g}), and {detail}; round the orders or raise "
        "max_sheets/max_degree"
    )


@dataclass
class _Located:
    """The zeros one method found, and the roots the report lists."""

    zeros: Zeros
    m: int | None
    w_poly: FOPolynomial | None
    roots: np.ndarray
    root_arg: np.ndarray
    root_sheet: np.ndarray
    alpha_used: np.ndarray
    notes: list[str]


def _locate(p: FOPolynomial, coef, alpha, form, opts) -> _Located:
    """Run the Riemann-sheet test (with a form) or zero tracking (without, or as fallback)."""
    notes: list[str] = []
    if form is not None:
        m = form[0]
        expo_int = [e - min(form[1]) for e in form[1]]
        w_poly = FOPolynomial(tuple(zip(p.coefficients.tolist(), map(float, form[1]),
                                        strict=True)))
        zeros, v, w = riemann_sheet(coef, expo_int, m, opts)
        root_arg = np.abs(v.imag)
        root_sheet = np.where(
            principal(m * v.imag, m),
            0,
            np.maximum(1, np.nan_to_num(np.ceil((root_arg * m / math.pi - 1) / 2 - 1e-12), nan=1)),
        ).astype(int)
        # the orders as the fractions e_k/m that the w-polynomial uses (within rational_tol)
        located = _Located(zeros, m, w_poly, w, root_arg, root_sheet,
                           np.asarray(expo_int, dtype=float) / m, notes)
        if zeros.ok:
            return located
        notes.append(zeros.reason)
        if opts["method"] != "auto":
            return located
        fallback = track(coef, alpha, opts)
        if not fallback.ok:
            return located
        zeros = fallback
    else:
        zeros = track(coef, alpha, opts)
        if zeros.info.get("too_fine"):
            raise _too_fine(p, opts, zeros.reason)
    with np.errstate(over="ignore", invalid="ignore"):
        roots = np.exp(zeros.u) if zeros.u.size else np.zeros(0, complex)
    return _Located(zeros, None, None, roots, np.abs(zeros.u.imag), np.zeros(roots.size, int),
                    alpha, notes)


def _verdict(loc: _Located, origin: bool, agree: bool, why: str, margins) -> tuple[str, str]:
    """``(verdict, reason)`` from the counts of the located zeros and the cross-check."""
    zeros, m = loc.zeros, loc.m
    margin, margin_s = margins
    if not agree:
        return "inconclusive", "; ".join(loc.notes + ([why] if why not in loc.notes else []))
    n_u, n_b = zeros.counts()
    phi = zeros.phi
    with np.errstate(over="ignore", invalid="ignore"):
        poles = np.exp(zeros.u) if zeros.u.size else np.zeros(0, complex)
    if n_u:
        inside = np.flatnonzero(phi - HALF_PI < -zeros.reach)
        where = ", ".join(f"{z:.4g}" for z in poles[inside][:6])
        return "unstable", f"{n_u} zero(s) of P(s) in the right half-plane (s = {where}); {why}"
    if n_b or origin:
        parts = ["a zero at s = 0 (no constant term)"] if origin else []
        if n_b:
            on_axis = poles[np.abs(phi - HALF_PI) <= zeros.reach]
            parts.append(
                f"{n_b} zero(s) on the imaginary axis within boundary_tol "
                f"(s = {', '.join(f'{z:.4g}' for z in on_axis[:6])})"
            )
        return "marginal", f"{' and '.join(parts)}; {why}"
    if m is not None:
        return "stable", (f"all {loc.root_arg.size} roots satisfy |arg w| > pi/(2m) = "
                          f"{math.pi / (2 * m):.4f} (margin {margin:.4f}); {why}")
    n = int(np.sum(zeros.multiplicity))
    return "stable", (f"all {n} principal-sheet zero(s) have |arg s| > pi/2 "
                      f"(margin {margin_s:.4f}); {why}")


def _margins(loc: _Located, origin: bool) -> tuple[float, float]:
    """``(margin, margin_s)`` in radians (see the package docstring)."""
    phi = loc.zeros.phi
    margin_s = float(min(HALF_PI, float(np.min(phi - HALF_PI)) if phi.size else HALF_PI))
    margin = float(np.min(loc.root_arg - math.pi / (2 * loc.m))) if loc.m else margin_s
    if origin:
        margin, margin_s = min(margin, 0.0), min(margin_s, 0.0)
    return margin, margin_s


def check_stability(poly: Any, **options: Any) -> StabilityReport:
    """Decide the stability of ``1/P(s)`` for a fractional-order pseudo-polynomial ``P``.

    Parameters
    ----------
    poly : str, FOPolynomial or sequence of (coefficient, order)
        The characteristic equation, e.g. ``"70s^1.8+1400s+2000"`` (eq (55)).
    rational_tol : float, default 1e-9
        An order ``alpha`` is read as ``p/q`` (``q <= max_sheets``) when
        ``|alpha - p/q| <= rational_tol``; never a coarser grid.  With the defaults at most one
        fraction qualifies (``max_sheets**2 * rational_tol < 1/2``).
    max_sheets : int, default 1000
        Largest ``m`` accepted for the commensurate form ``w = s^(1/m)``.
    max_degree : int, default 300
        Largest degree of the w-polynomial the Riemann-sheet test roots; beyond it (or without
        a commensurate form) zero tracking is used.
    boundary_tol : float, default 1e-9
        A zero is on the boundary (``marginal``) when a relative coefficient perturbation of at
        most ``boundary_tol`` can move it onto ``|arg s| = pi/2``.
    residual_tol : float, default 1e-10
        Largest relative backward error ``|P(z)| / sum_k |a_k z^alpha_k|`` accepted for a
        computed zero; above it the method has failed.
    sheets : int, optional
        Force this ``m`` (a multiple of the orders' denominators), e.g. to write the same orders
        over a finer grid.
    method : {"auto", "riemann-sheet", "zero-tracking"}, default "auto"
        Force the method that locates the zeros (the argument principle always cross-checks).

    Returns
    -------
    StabilityReport
        ``verdict``, ``stable``, ``sheets``, ``roots``, ``margin``, ``margin_s``, ``method``,
        ``methods_agreed``, ``reason``, ``to_dict()``, and the paper-style table as ``str()``.

    Raises
    ------
    ParseError, OrderError, ConfigError
        Bad polynomial text, a negative order, a non-finite coefficient, the zero or a
        constant polynomial, an unknown option.
    CommensurateOrderError
        Orders too fine for any method: no commensurate form within ``max_sheets`` and
        ``max_degree``, and no approximation by multiples of ``1/m'`` (``m' deg P <= 120``) that
        keeps the orders distinct and the positive ones positive (e.g. orders 1.0000001 and 1,
        or 1e-10); also ``method="riemann-sheet"`` or ``sheets`` with no such form, or a
        ``sheets`` whose w-polynomial is beyond ``max_degree``.
    ResourceLimitError
        Zeros that would take too long to locate: a polynomial of degree above
        ``MAX_ROOT_DEGREE`` (500) to root, e.g. ``s^5000 + 1``; the message gives the estimate.

    Notes
    -----
    ``marginal``: a zero at ``s = 0`` (no constant term), or a zero within reach of the boundary
    ``|arg s| = pi/2``: a relative perturbation of the coefficients of at most ``boundary_tol``
    moves it onto the boundary.  The reach is estimated per zero from the Taylor coefficients of
    ``P`` (``min_j (j! eps S / |P^(j)|)^(1/j)`` in ``Log s``, which also covers multiple zeros),
    so the tolerance scales with the zero's conditioning.  ``inconclusive``: large residuals, a
    failed method, or two methods that disagree; ``reason`` says which.  ``unstable`` wins over
    ``marginal`` when both apply.

    ``margin`` (radians) is, with a commensurate form, ``min over all w-roots of |arg w| -
    pi/(2m)`` (the paper's rule, roots on every sheet; 0.3051 for eq (55)); without one it is the
    equivalent s-plane angle margin ``min over principal-sheet zeros of |arg s| - pi/2``, and
    ``pi/2`` when there are none.  ``margin_s`` is that s-plane margin in both cases (capped at
    ``pi/2``): it does not depend on ``m`` and is continuous in coefficients and orders, so it is
    the better tuning constraint.  A zero at ``s = 0`` gives margin 0.  Both are negative exactly
    when there is a zero in the open right half-plane.

    Examples
    --------
    >>> r = check_stability("70s^1.8+1400s+2000")       # eqs (55)-(57)
    >>> r.verdict, r.sheets, round(r.margin, 4)
    ('stable', 5, 0.3051)
    """
    p = as_polynomial(poly)
    opts = _validated_options(options)
    if p.is_zero:
        raise OrderError("the zero polynomial has no stability; got '0'")
    if p.degree == 0:
        raise OrderError(
            f"stability needs a term of positive order; got the constant polynomial '{p}'"
        )
    public_opts = {k: opts[k] for k in DEFAULTS}
    # the commensurate form on the original orders, so that e.g. 0.8 stays 4/5
    form = _form(p, opts)
    if len(p.terms) == 1:
        return _monomial(p, form, public_opts)
    if form is None:
        _root_limit(p, math.ceil(float(p.orders[0] - p.orders[-1])), "zero tracking")
    coef, origin = p.coefficients, bool(p.orders[-1] > 0)
    alpha = p.orders - float(p.orders[-1])
    loc = _locate(p, coef, alpha, form, opts)
    zeros = loc.zeros
    margins = _margins(loc, origin)
    checks: list[dict] = []
    if zeros.ok:
        agree, why, checks = cross_check(coef, loc.alpha_used, zeros, opts)
        if not agree and not checks[0]["ok"] and zeros.method == "zero-tracking":
            raise _too_fine(p, opts, f"the argument principle failed ({checks[0]['note']})")
    else:
        agree, why = False, zeros.reason
    verdict, reason = _verdict(loc, origin, agree, why, margins)
    n_u, n_b = zeros.counts()
    with np.errstate(over="ignore", invalid="ignore"):
        poles = np.exp(zeros.u) if zeros.u.size else np.zeros(0, complex)
    roots, root_arg, root_sheet = loc.roots, loc.root_arg, loc.root_sheet
    mult = None if loc.m is not None or not zeros.info.get("clustered") else zeros.mult
    if origin:
        n_b += 1
        poles = np.concatenate([poles, [0j]])
        if loc.m is not None:
            roots = np.concatenate([roots, np.zeros(form[1][-1], complex)])
            root_arg = np.concatenate([root_arg, np.full(roots.size - root_arg.size, np.nan)])
            root_sheet = np.concatenate([root_sheet, np.zeros(roots.size - root_sheet.size, int)])
    return StabilityReport(
        polynomial=p, verdict=verdict, sheets=loc.m, roots=roots, margin=margins[0],
        margin_s=margins[1], method=zeros.method,
        methods_agreed=(zeros.method, "argument-principle") if agree else (),
        reason=reason, poles=poles, root_abs_arg=root_arg, root_sheet=root_sheet,
        n_unstable=n_u, n_boundary=n_b, zero_at_origin=origin, w_polynomial=loc.w_poly,
        checks=tuple(checks) + ({"method": zeros.method, **zeros.info},),
        options=public_opts, root_multiplicity=mult,
    )
