"""Fractional-order pseudo-polynomials ``P(s) = sum_k a_k s^alpha_k``.

An :class:`FOPolynomial` is the characteristic equation of a fractional-order (FO) loop, such as
the paper's eq (55), ``70 s^1.8 + 1400 s + 2000``: a finite sum of terms with real
coefficients ``a_k`` and real orders ``alpha_k >= 0``.  It is immutable and hashable; arithmetic
(``+``, ``-``, ``*`` with another polynomial or a real number, ``**`` with a non-negative
integer) returns new polynomials, so that FO transfer functions can be built from it.  Text is
read by :meth:`FOPolynomial.parse`; evaluation uses the principal branch,
``s^alpha = exp(alpha * Log s)`` with ``-pi < arg s <= pi``: the Riemann sheet on which the
stability test of :mod:`fracctl.stability` (eqs (32)-(34)) looks for zeros.  The normal form
of the terms is described in :class:`FOPolynomial`.
"""

from __future__ import annotations

import cmath
import math
import re
from collections.abc import Iterable
from dataclasses import dataclass
from numbers import Real
from typing import Any

import numpy as np

from ._support.validate import real
from .errors import ConfigError, OrderError, ParseError, ResourceLimitError

__all__ = ["FOPolynomial", "as_polynomial"]

_EPS = float(np.finfo(float).eps)

#: The longest polynomial text :meth:`FOPolynomial.parse` reads (characters).
MAX_TEXT = 100_000
#: The most terms a product or power may produce (its cost is the product of the operands'
#: term counts); beyond it the arithmetic is refused before it starts.
MAX_TERMS = 100_000

_NUMBER = re.compile(r"(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?")

_EXAMPLE = "'70s^1.8 + 1400s + 2000'"


def _is_real_scalar(x: object) -> bool:
    return isinstance(x, Real | np.floating | np.integer) and not isinstance(x, bool | np.bool_)


def _canonical_order(a: float) -> float:
    """Return ``a`` written as a 12-digit decimal when it is within 4 ulp of one."""
    short = float(f"{a:.12g}")
    if abs(short - a) <= 4.0 * _EPS * max(abs(a), 1.0):
        return short
    return a


def _normalise(pairs: Iterable[tuple[float, float]]) -> tuple[tuple[float, float], ...]:
    """Sum repeated orders, drop zero coefficients, sort by descending order."""
    sums: dict[float, float] = {}
    mags: dict[float, float] = {}
    for c, a in pairs:
        a = _canonical_order(a)
        sums[a] = sums.get(a, 0.0) + c
        mags[a] = mags.get(a, 0.0) + abs(c)
    out = []
    for a in sorted(sums, reverse=True):
        c = sums[a]
        if c == 0.0 or abs(c) <= 8.0 * _EPS * mags[a]:
            continue
        if not math.isfinite(c):
            raise ConfigError(
                f"coefficient of s^{_fmt(a)} must be finite; got {c!r} (overflow in arithmetic)"
            )
        out.append((c, a))
    return tuple(out)


def _fmt(x: float) -> str:
    """Shortest text that reads back as the same float, without a trailing '.0'."""
    text = repr(float(x))
    if text.endswith(".0"):
        text = text[:-2]
    return text


@dataclass(frozen=True)
class FOPolynomial:
    """A fractional-order pseudo-polynomial ``P(s) = sum_k a_k s^alpha_k``.

    Parameters
    ----------
    terms : tuple of (float, float)
        ``(coefficient, order)`` pairs with finite real coefficients and finite real orders
        ``>= 0``.  They are brought to normal form on construction (orders distinct and sorted
        in descending order, repeated orders summed, zero coefficients dropped), so that equal
        polynomials compare equal.  Use :meth:`parse` for text and :meth:`from_terms` for any
        iterable of pairs.

    Notes
    -----
    Normal form (the invariant of :attr:`terms`): orders distinct and sorted in descending
    order; terms whose coefficients sum to zero dropped.  An order within 4 units in the last
    place of a 12-significant-digit decimal is written as that decimal (so that
    ``s^0.1 * s^0.2 == s^0.3`` although ``0.1 + 0.2 != 0.3`` in floating point); a sum of
    coefficients smaller than ``8 * eps`` times the sum of their magnitudes is cancellation noise
    and counts as zero.

    Examples
    --------
    >>> p = FOPolynomial.parse("70s^1.8+1400s+2000")        # eq (55) of the paper
    >>> str(p)
    '70s^1.8 + 1400s + 2000'
    >>> p.degree
    1.8
    >>> str(p * FOPolynomial.parse("s^0.2") - 2000)
    '70s^2 + 1400s^1.2 + 2000s^0.2 - 2000'
    """

    terms: tuple[tuple[float, float], ...] = ()

    def __post_init__(self) -> None:
        raw = self.terms
        if isinstance(raw, str):
            raise ConfigError(
                f"FOPolynomial(terms) takes (coefficient, order) pairs; got the string {raw!r}. "
                "Use FOPolynomial.parse(text)"
            )
        checked = []
        try:
            items = list(raw)
        except TypeError as exc:
            raise ConfigError(
                f"terms must be a sequence of (coefficient, order) pairs; got {raw!r}"
            ) from exc
        for i, item in enumerate(items):
            try:
                c, a = item
            except (TypeError, ValueError) as exc:
                raise ConfigError(
                    f"term {i} must be a (coefficient, order) pair; got {item!r}"
                ) from exc
            c = real(f"coefficient of term {i}", c, ConfigError)
            a = real(f"order of term {i}", a, OrderError)
            if a < 0:
                raise OrderError(
                    f"order of term {i} must be >= 0; got {a!r} (an FO polynomial has no "
                    "negative powers of s)"
                )
            checked.append((c, a))
        object.__setattr__(self, "terms", _normalise(checked))

    # ----------------------------------------------------------------- construction
    @classmethod
    def from_terms(cls, pairs: Iterable[tuple[float, float]]) -> FOPolynomial:
        """Build a polynomial from ``(coefficient, order)`` pairs; repeated orders are summed.

        Raises
        ------
        ConfigError
            A pair that is not two real numbers, or a non-finite coefficient.
        OrderError
            A negative or non-finite order.
        """
        if isinstance(pairs, str):
            raise ConfigError(
                f"from_terms takes (coefficient, order) pairs; got the string {pairs!r}. "
                "Use FOPolynomial.parse(text)"
            )
        return cls(tuple(pairs))

    @classmethod
    def parse(cls, text: str) -> FOPolynomial:
        """Read a pseudo-polynomial written as text.

        Terms are ``[coefficient][*]s[^order]`` or a constant, joined by ``+`` or ``-``; the
        power may be written ``^`` or ``**``, the order as a number or a fraction in parentheses
        (``s^(9/5)``), the ``*`` may be left out (``1e3 s^0.5``) and spaces may go anywhere
        between tokens.  Repeated orders are summed.  For example::

            70s^1.8+1400s+2000        70*s^1.8 + 1400*s + 2000      s^(9/5)      s**1.8
            1e3 s^0.5                 -s^2 + 3                       2.5*s

        Raises
        ------
        ParseError
            Empty or malformed text; the message gives the position of the offending character
            (and :meth:`~fracctl.errors.ParseError.caret` draws it).
        ResourceLimitError
            Text longer than :data:`MAX_TEXT` characters.
        OrderError
            A negative order, e.g. ``s^-1``.
        """
        if not isinstance(text, str):
            raise ParseError(f"a polynomial must be given as text, e.g. {_EXAMPLE}; got {text!r}")
        if len(text) > MAX_TEXT:
            raise ResourceLimitError(
                f"polynomial text of {len(text)} characters; the limit is {MAX_TEXT} "
                "(fracctl.polynomial.MAX_TEXT)"
            )
        return cls(tuple(_Parser(text).parse()))

    # ----------------------------------------------------------------- properties
    @property
    def orders(self) -> np.ndarray:
        """Orders ``alpha_k`` (descending), float ndarray."""
        return np.array([a for _, a in self.terms], dtype=float)

    @property
    def coefficients(self) -> np.ndarray:
        """Coefficients ``a_k`` in the order of :attr:`orders`, float ndarray."""
        return np.array([c for c, _ in self.terms], dtype=float)

    @property
    def degree(self) -> float:
        """The largest order (``-inf`` for the zero polynomial)."""
        return self.terms[0][1] if self.terms else -math.inf

    @property
    def is_zero(self) -> bool:
        """True for the zero polynomial (no terms)."""
        return not self.terms

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form: the text and the ``[coefficient, order]`` pairs."""
        return {"text": str(self), "terms": [[c, a] for c, a in self.terms]}

    # ----------------------------------------------------------------- evaluation
    def __call__(self, s: Any) -> complex | np.ndarray:
        """Evaluate ``P(s)`` on the principal branch, ``s^a = exp(a Log s)``.

        ``0^a`` is 0 for ``a > 0`` and 1 for ``a = 0``.  A scalar gives a complex number, an
        array a complex ndarray of the same shape.
        """
        if np.ndim(s) == 0:
            z = complex(s)
            if z == 0:
                return complex(sum(c for c, a in self.terms if a == 0))
            log_z = cmath.log(z)
            total = 0j
            for c, a in self.terms:
                total += c * (1.0 if a == 0 else cmath.exp(a * log_z))
            return complex(total)
        zs = np.asarray(s, dtype=complex)
        out = np.zeros(zs.shape, dtype=complex)
        nonzero = zs != 0
        log_zs = np.log(np.where(nonzero, zs, 1.0))
        for c, a in self.terms:
            if a == 0:
                out += c
            else:
                out += c * np.where(nonzero, np.exp(a * log_zs), 0.0)
        return out

    # ----------------------------------------------------------------- arithmetic
    @staticmethod
    def _coerce(other: Any) -> FOPolynomial | None:
        if isinstance(other, FOPolynomial):
            return other
        if _is_real_scalar(other):
            value = real("scalar", other, ConfigError)
            return FOPolynomial(((value, 0.0),))
        return None

    def __add__(self, other: Any) -> FOPolynomial:
        q = self._coerce(other)
        if q is None:
            return NotImplemented
        return FOPolynomial(self.terms + q.terms)

    __radd__ = __add__

    def __neg__(self) -> FOPolynomial:
        return FOPolynomial(tuple((-c, a) for c, a in self.terms))

    def __pos__(self) -> FOPolynomial:
        return self

    def __sub__(self, other: Any) -> FOPolynomial:
        q = self._coerce(other)
        if q is None:
            return NotImplemented
        return FOPolynomial(self.terms + tuple((-c, a) for c, a in q.terms))

    def __rsub__(self, other: Any) -> FOPolynomial:
        q = self._coerce(other)
        if q is None:
            return NotImplemented
        return q - self

    def __mul__(self, other: Any) -> FOPolynomial:
        q = self._coerce(other)
        if q is None:
            return NotImplemented
        pairs = len(self.terms) * len(q.terms)
        if pairs > 10 * MAX_TERMS:
            raise ResourceLimitError(
                f"multiplying polynomials of {len(self.terms)} and {len(q.terms)} terms forms "
                f"{pairs} products; the limit is {10 * MAX_TERMS}"
            )
        return FOPolynomial(
            tuple((c1 * c2, a1 + a2) for c1, a1 in self.terms for c2, a2 in q.terms)
        )

    __rmul__ = __mul__

    def __truediv__(self, other: Any) -> FOPolynomial:
        if not _is_real_scalar(other):
            return NotImplemented
        value = real("divisor", other, ConfigError)
        if value == 0:
            raise ConfigError("cannot divide a polynomial by zero")
        return FOPolynomial(tuple((c / value, a) for c, a in self.terms))

    def __pow__(self, n: Any) -> FOPolynomial:
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 0:
            raise ConfigError(f"a polynomial can be raised to an integer power >= 0; got {n!r}")
        k = len(self.terms)
        if k > 1 and n > 1:
            # the number of distinct sums of n orders out of k: at most C(n + k - 1, k - 1)
            bound = math.comb(int(n) + k - 1, k - 1) if n < 10**6 else math.inf
            if bound > MAX_TERMS:
                shown = f"{float(bound):.3g}" if bound < 1e300 else "more than 1e300"
                raise ResourceLimitError(
                    f"({self})**{n} could have {shown} terms; the limit is {MAX_TERMS} "
                    "(fracctl.polynomial.MAX_TERMS)"
                )
        out = FOPolynomial(((1.0, 0.0),))
        base = self
        k = int(n)
        while k:
            if k & 1:
                out = out * base
            base = base * base
            k >>= 1
        return out

    # ----------------------------------------------------------------- text
    def __str__(self) -> str:
        return self._text(_fmt)

    def __format__(self, spec: str) -> str:
        """``f"{p:.4g}"`` formats the coefficients with ``spec`` (orders stay exact), for
        display; ``str(p)`` (an empty spec) is exact and reads back through :meth:`parse`."""
        if not spec:
            return str(self)
        return self._text(lambda c: _fmt(float(format(c, spec))))

    def _text(self, coef: Any) -> str:
        if not self.terms:
            return "0"
        parts = []
        for i, (c, a) in enumerate(self.terms):
            sign = "-" if c < 0 else "+"
            mag = abs(c)
            if a == 0:
                body = coef(mag)
            else:
                power = "s" if a == 1 else f"s^{_fmt(a)}"
                body = power if mag == 1 else f"{coef(mag)}{power}"
            if i == 0:
                parts.append(("-" if sign == "-" else "") + body)
            else:
                parts.append(f" {sign} {body}")
        return "".join(parts)

    def __repr__(self) -> str:
        return f"FOPolynomial.parse({str(self)!r})"


def as_polynomial(obj: Any) -> FOPolynomial:
    """Return ``obj`` as an :class:`FOPolynomial`.

    Accepts an ``FOPolynomial`` (returned as is), text (read by :meth:`FOPolynomial.parse`),
    a real number (a constant) or a sequence of ``(coefficient, order)`` pairs.
    """
    if isinstance(obj, FOPolynomial):
        return obj
    if isinstance(obj, str):
        return FOPolynomial.parse(obj)
    if _is_real_scalar(obj):
        return FOPolynomial(((real("constant polynomial", obj, ConfigError), 0.0),))
    if isinstance(obj, dict) or not isinstance(obj, Iterable):
        raise ConfigError(
            "a polynomial must be text such as "
            f"{_EXAMPLE}, an FOPolynomial or a sequence of (coefficient, order) pairs; "
            f"got {obj!r}"
        )
    return FOPolynomial.from_terms(obj)


class _Parser:
    """Recursive-descent reader of ``term (('+'|'-') term)*`` with positions for errors."""

    def __init__(self, text: str):
        self.text = text
        self.pos = 0

    # helpers
    def _peek(self) -> str:
        return self.text[self.pos] if self.pos < len(self.text) else ""

    def _skip_ws(self) -> None:
        while self.pos < len(self.text) and self.text[self.pos].isspace():
            self.pos += 1

    def _error(self, message: str, position: int | None = None) -> ParseError:
        return ParseError(
            message, text=self.text, position=self.pos if position is None else position
        )

    def _describe(self) -> str:
        ch = self._peek()
        return "the end of the text" if ch == "" else repr(ch)

    def _number(self) -> float | None:
        match = _NUMBER.match(self.text, self.pos)
        if match is None:
            return None
        start = self.pos
        self.pos = match.end()
        value = float(match.group())
        if not math.isfinite(value):
            raise self._error(
                f"number {match.group()} must be finite (it overflows a float)", start
            )
        return value

    # grammar
    def parse(self) -> list[tuple[float, float]]:
        self._skip_ws()
        if self.pos == len(self.text):
            raise ParseError(
                f"polynomial is empty; expected terms such as {_EXAMPLE}",
                text=self.text,
                position=self.pos,
            )
        terms = []
        first = True
        while True:
            self._skip_ws()
            sign = 1.0
            ch = self._peek()
            if ch in ("+", "-"):
                sign = -1.0 if ch == "-" else 1.0
                self.pos += 1
                self._skip_ws()
            elif not first:
                hint = ""
                if (ch.isdigit() or ch == "(") and self.text[self.pos - 1] in ("s", "S"):
                    hint = " (write powers as s^2 or s**2)"
                raise self._error(
                    f"expected '+' or '-' between terms, found {self._describe()}{hint}"
                )
            c, a = self._term()
            terms.append((sign * c, a))
            first = False
            self._skip_ws()
            if self.pos == len(self.text):
                return terms

    def _term(self) -> tuple[float, float]:
        start = self.pos
        coef = self._number()
        self._skip_ws()
        if coef is not None and self._peek() == "*" and not self.text.startswith("**", self.pos):
            self.pos += 1
            self._skip_ws()
            if self._peek() not in ("s", "S"):
                raise self._error(f"expected 's' after '*', found {self._describe()}")
        if self._peek() in ("s", "S"):
            self.pos += 1
            order = 1.0
            save = self.pos
            self._skip_ws()
            if self._peek() == "^" or self.text.startswith("**", self.pos):
                self.pos += 2 if self._peek() == "*" else 1
                self._skip_ws()
                order = self._exponent()
            else:
                self.pos = save
        elif coef is None:
            raise self._error(
                f"expected a number or 's' at the start of a term, found {self._describe()}",
                start,
            )
        else:
            order = 0.0
        return (1.0 if coef is None else coef), order

    def _signed_number(self, what: str) -> float:
        negative = False
        if self._peek() in ("+", "-"):
            negative = self._peek() == "-"
            self.pos += 1
            self._skip_ws()
        start = self.pos
        value = self._number()
        if value is None:
            raise self._error(f"expected {what}, found {self._describe()}", start)
        return -value if negative else value

    def _exponent(self) -> float:
        start = self.pos
        if self._peek() == "(":
            self.pos += 1
            self._skip_ws()
            num = self._signed_number("a number in the order")
            self._skip_ws()
            if self._peek() == "/":
                self.pos += 1
                self._skip_ws()
                den_pos = self.pos
                den = self._signed_number("a denominator")
                if den == 0:
                    raise self._error("the denominator of an order must not be zero", den_pos)
                value = num / den
                self._skip_ws()
            else:
                value = num
            if self._peek() != ")":
                raise self._error(f"expected ')' to close the order, found {self._describe()}")
            self.pos += 1
        else:
            value = self._signed_number("an order after '^'")
            self._skip_ws()
            if self._peek() == "/":
                raise self._error("write a fractional order in parentheses, e.g. s^(9/5)")
        if value < 0:
            raise OrderError(
                f"orders must be >= 0; got s^{_fmt(value)} at position {start}: {self.text!r} "
                "(an FO polynomial has no negative powers of s)"
            )
        return value
