"""The result of :func:`fracctl.check_stability`: :class:`StabilityReport`, its JSON form and
the paper-style root table (57)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, cast

import numpy as np

from .._support.io import to_jsonable
from ..errors import ConfigError
from ..polynomial import FOPolynomial
from .zeros import HALF_PI

__all__ = ["StabilityReport", "VERDICTS"]

VERDICTS = ("stable", "unstable", "marginal", "inconclusive")
_VERDICTS = VERDICTS


@dataclass(frozen=True, eq=False)
class StabilityReport:
    """The verdict of :func:`check_stability` and the evidence for it.

    Attributes
    ----------
    polynomial : FOPolynomial
        The characteristic pseudo-polynomial ``P(s)`` that was checked.
    verdict : str
        ``"stable"``, ``"unstable"``, ``"marginal"`` or ``"inconclusive"``.
    stable : bool
        ``verdict == "stable"``.
    sheets : int or None
        ``m``, the number of Riemann sheets of the commensurate form ``w = s^(1/m)``; None when
        no commensurate form was used (zero tracking).
    roots : ndarray of complex
        With a commensurate form: every root of the w-polynomial (eq (56)), in the order of
        ``numpy.roots``, zero roots (from a zero at ``s = 0``) last.  Without one: the zeros of
        ``P`` on the principal sheet in the s-plane (``w = s``).
    margin : float
        Radians; see the module docstring.  0.3051 for eq (55).
    margin_s : float
        s-plane angle margin ``min |arg s| - pi/2`` over principal-sheet zeros, capped at
        ``pi/2``; independent of ``m`` and continuous.
    method : str
        The method that located the zeros: ``"riemann-sheet"``, ``"zero-tracking"`` or
        ``"structure"`` (a monomial ``a s^alpha``: only the zero at the origin).
    methods_agreed : tuple of str
        The methods whose results agree with the verdict (two for every stable/unstable verdict).
    reason : str
        Why the verdict was reached, in one or two sentences.
    poles : ndarray of complex
        Zeros of ``P`` on the principal sheet in the s-plane (the poles of ``1/P``), ``s = w^m``.
    root_abs_arg : ndarray
        ``|arg|`` of each entry of ``roots`` (``nan`` for a zero root).
    root_sheet : ndarray of int
        Riemann sheet of each root: 0 principal (``|arg w| <= pi/m``), ``k`` for
        ``(2k-1) pi/m < |arg w| <= (2k+1) pi/m``.
    n_unstable, n_boundary : int
        Principal-sheet zeros strictly inside the right half-plane, and within reach of its
        boundary (``s = 0`` counted in ``n_boundary``).
    zero_at_origin : bool
        ``P(0) = 0`` (no constant term).
    w_polynomial : FOPolynomial or None
        The integer polynomial in ``w`` (eq (56)); None without a commensurate form.
    checks : tuple of dict
        What each method found (method, sector angle, counts, notes).
    options : dict
        The tolerances used.
    root_multiplicity : ndarray of int or None
        Multiplicity of each entry of ``roots`` when near-multiple zeros were tracked as one
        (each zero then appears once); None when every entry is one root.
    """

    polynomial: FOPolynomial
    verdict: str
    sheets: int | None
    roots: np.ndarray
    margin: float
    margin_s: float
    method: str
    methods_agreed: tuple[str, ...]
    reason: str
    poles: np.ndarray
    root_abs_arg: np.ndarray
    root_sheet: np.ndarray
    n_unstable: int
    n_boundary: int
    zero_at_origin: bool
    w_polynomial: FOPolynomial | None
    checks: tuple[dict, ...] = ()
    options: dict = field(default_factory=dict)
    root_multiplicity: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.verdict not in _VERDICTS:
            raise ConfigError(
                f"verdict must be one of {', '.join(_VERDICTS)}; got {self.verdict!r}"
            )
        names: tuple[str, ...] = ("roots", "poles", "root_abs_arg", "root_sheet")
        if self.root_multiplicity is not None:
            names += ("root_multiplicity",)
        for name in names:
            arr = np.array(getattr(self, name))
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @property
    def stable(self) -> bool:
        """True iff the verdict is ``"stable"``."""
        return self.verdict == "stable"

    @property
    def threshold(self) -> float:
        """The angle of the stability condition: ``pi/(2m)`` in the w-plane, else ``pi/2``."""
        return math.pi / (2 * self.sheets) if self.sheets else HALF_PI

    def to_dict(self) -> dict[str, Any]:
        """A JSON-able dict (complex numbers as ``{"re", "im"}``)."""
        return to_jsonable(
            {
                "polynomial": str(self.polynomial),
                "terms": [[c, a] for c, a in self.polynomial.terms],
                "verdict": self.verdict,
                "stable": self.stable,
                "sheets": self.sheets,
                "w_polynomial": None if self.w_polynomial is None else _in_w(self.w_polynomial),
                "threshold": self.threshold,
                "roots": [complex(z) for z in self.roots],
                "root_abs_arg": [float(x) for x in self.root_abs_arg],
                "root_sheet": [int(k) for k in self.root_sheet],
                "poles": [complex(z) for z in self.poles],
                "margin": self.margin,
                "margin_s": self.margin_s,
                "method": self.method,
                "methods_agreed": list(self.methods_agreed),
                "reason": self.reason,
                "n_unstable": self.n_unstable,
                "n_boundary": self.n_boundary,
                "zero_at_origin": self.zero_at_origin,
                "checks": list(self.checks),
                "options": dict(self.options),
                "root_multiplicity": None if self.root_multiplicity is None
                else [int(k) for k in self.root_multiplicity],
            }
        )

    def __str__(self) -> str:
        return _format_report(self)

    def __repr__(self) -> str:
        from .._support.display import stability_repr

        return stability_repr(self)

    def _repr_html_(self) -> str:
        from .._support.display import stability_html

        return stability_html(self)



# --------------------------------------------------------------------------- table
def _in_w(poly: FOPolynomial) -> str:
    """The w-polynomial written in the variable w."""
    return str(poly).replace("s", "w")


def _fmt_complex(z: complex, pair: bool) -> str:
    re_, im_ = z.real, abs(z.imag)
    if pair:
        return f"{re_:8.4f} ± {im_:.4f}i"
    return (
        f"{re_:8.4f}"
        if abs(z.imag) < 5e-5
        else f"{re_:8.4f} {'+' if z.imag > 0 else '-'} {im_:.4f}i"
    )


def _unique(z: np.ndarray, mult: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, list]:
    """Entries of ``z`` with near-equal ones (relative 1e-6) shown once: (values, fold, index
    of the first entry of each)."""
    if mult is not None:
        return z, np.asarray(mult), list(range(z.size))
    values, fold, first = [], [], []
    used = np.zeros(z.size, bool)
    for i in range(z.size):
        if used[i]:
            continue
        with np.errstate(invalid="ignore"):
            same = ~used & (np.abs(z - z[i]) <= 1e-6 * max(1.0, abs(z[i])))
        same[i] = True
        used |= same
        values.append(z[i])
        fold.append(int(same.sum()))
        first.append(i)
    return np.asarray(values, complex), np.asarray(fold, int), first


def _group_pairs(z: np.ndarray) -> list[list[int]]:
    groups, i = [], 0
    while i < z.size:
        if (
            i + 1 < z.size
            and abs(z[i].imag) > 1e-12 * max(1.0, abs(z[i]))
            and abs(z[i] - np.conj(z[i + 1])) <= 1e-8 * max(1.0, abs(z[i]))
        ):
            groups.append([i, i + 1])
            i += 2
        else:
            groups.append([i])
            i += 1
    return groups


def _root_lines(r: StabilityReport, name: str) -> list[str]:
    """One line per root (a conjugate pair on one line, a k-fold root once)."""
    lines, k = [], 1
    keep = r.roots != 0
    nonzero = r.roots[keep]
    mult = None if r.root_multiplicity is None else np.asarray(r.root_multiplicity)[keep]
    values, fold, first = _unique(nonzero, mult)
    sheets = np.asarray(r.root_sheet)[keep]
    args = np.asarray(r.root_abs_arg)[keep]
    for group in _group_pairs(values):
        z = values[group[0]]
        pair = len(group) == 2
        n = int(fold[group[0]])
        label = f"{name}{k},{k + 1}" if pair else f"{name}{k}"
        k += len(group) * n
        sheet = int(sheets[first[group[0]]])
        sheet_txt = "0 principal" if sheet == 0 else (f"±{sheet}" if pair else f"{sheet}")
        arg = float(args[first[group[0]]])
        value = _fmt_complex(z, pair) + (f" ({n}-fold)" if n > 1 else "")
        lines.append(f"  {label:<8}{value:<24}{arg:9.4f}   {sheet_txt}")
    n_zero = r.roots.size - nonzero.size
    if n_zero:
        label = f"{name}{k}" if n_zero == 1 else f"{name}{k}..{k + n_zero - 1}"
        fold_txt = "" if n_zero == 1 else f" ({n_zero}-fold)"
        lines.append(f"  {label:<8}{'0' + fold_txt:<24}{'-':>9}   s = 0: a zero at the origin")
    if r.roots.size == 0:
        lines.append("  (none)")
    return lines


def _format_report(r: StabilityReport) -> str:
    """The paper-style table (57): roots, sheets, poles, margin, verdict and reason."""
    lines = [f"characteristic equation: {r.polynomial} = 0"]
    m = r.sheets
    if m is not None:
        lines.append(f"commensurate form: w = s^(1/{m}), m = {m} Riemann sheets")
        w_poly = cast(FOPolynomial, r.w_polynomial)  # set whenever sheets is (see docstring)
        lines.append(f"w-polynomial: {_in_w(w_poly)} = 0")
        lines.append(
            f"principal sheet: |arg w| < pi/m = {math.pi / m:.4f}; stability condition (32): "
            f"|arg w| > pi/(2m) = {math.pi / (2 * m):.4f} for every root"
        )
        name = "w"
    else:
        lines.append(
            "no commensurate form used: zeros of P(s) on the principal sheet (|arg s| <= pi), "
            "located directly"
        )
        lines.append("stability condition: |arg s| > pi/2 for every zero")
        name = "s"
    lines.append("")
    lines.append(f"  {'root':<8}{name:<24}{'|arg ' + name + '|':>9}   sheet")
    lines += _root_lines(r, name)
    lines.append("")
    if r.poles.size:
        vals, fold, _ = _unique(r.poles, None)
        shown = [
            ("0" if vals[g[0]] == 0 else _fmt_complex(vals[g[0]], len(g) == 2).strip())
            + (f" ({fold[g[0]]}-fold)" if fold[g[0]] > 1 else "")
            for g in _group_pairs(vals)
        ]
        via = f"s = w^{m}" if m is not None else "located directly"
        lines.append(f"s-plane poles (principal sheet, {via}): {', '.join(shown)}")
    else:
        lines.append("s-plane poles: none on the principal sheet")
    if r.zero_at_origin:
        lines.append(f"margin: {r.margin:.4f} rad (a zero at s = 0 is on the boundary)")
    elif m is not None:
        finite = r.root_abs_arg[np.isfinite(r.root_abs_arg)]
        smallest = float(finite.min()) if finite.size else float("nan")
        lines.append(
            f"margin: min |arg w| - pi/(2m) = {smallest:.4f} - {math.pi / (2 * m):.4f} = "
            f"{r.margin:.4f} rad (s-plane: {r.margin_s:.4f} rad)"
        )
    else:
        lines.append(f"margin: min |arg s| - pi/2 = {r.margin:.4f} rad")
    if len(r.methods_agreed) > 1:
        agreed = f"  [{' + '.join(r.methods_agreed)} agree]"
    elif r.methods_agreed:
        agreed = f"  [{r.methods_agreed[0]}]"
    else:
        agreed = "  [no two methods agree]"
    lines.append(f"verdict: {r.verdict}{agreed}")
    lines.append(f"reason: {r.reason}")
    return "\n".join(lines)
