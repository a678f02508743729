"""Read an FO transfer function written as text: ``"1/(0.8s^2.2+0.5s^0.9+1)"``.

Grammar (spaces anywhere between tokens)::

    expr   := term (('+' | '-') term)*
    term   := factor (('*' | '/')? factor)*        an omitted '*' multiplies: 0.8s^2.2, 2 exp(-s)
    factor := ('+' | '-') factor | atom (('^' | '**') power)?
    power  := number | '-' number | '(' number ('/' number)? ')'   e.g. s^2.2, s^-0.5, s^(9/5)
    atom   := number | 's' | 'exp' '(' expr ')' | '(' expr ')'

The result is built in the algebra of :mod:`fracctl.fotf.tf`, so ``exp(-0.1 s)`` is a delay and
the usual rules (no sum of different delays, no negative delay) apply with their messages.
Parsing takes time linear in the text: the polynomial terms of a sum are collected and
normalised once (adding them one by one cost O(n^2): 19 s for 2,500 terms); the text is at most
:data:`fracctl.polynomial.MAX_TEXT` characters (as for ``fracctl stability``) and nests at most
:data:`MAX_DEPTH` parentheses.
"""

from __future__ import annotations

import re
from typing import Any

from ..errors import FracctlError, ParseError

__all__ = ["parse_tf"]

#: deepest nesting of parentheses (and exp(...)) read
MAX_DEPTH = 100

_NUMBER = re.compile(r"(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?")
_EXAMPLE = "'1/(0.8s^2.2 + 0.5s^0.9 + 1)' or '(-2s^0.63 + 4)/(2s^3.501 + 1.5) exp(-0.1s)'"


def parse_tf(text: Any) -> Any:
    """The :class:`~fracctl.fotf.FOTransferFunction` written in ``text`` (module docstring).

    Raises
    ------
    ParseError
        Empty or malformed text, or text that reads but is no valid transfer function (a
        division by zero, a sum of different delays, a negative delay); the message gives the
        position of the offending character and the rule.
    """
    from ..polynomial import MAX_TEXT

    if not isinstance(text, str):
        raise ParseError(f"a transfer function must be given as text, e.g. {_EXAMPLE}; "
                         f"got {text!r:.200}")
    if len(text) > MAX_TEXT:
        raise ParseError(f"a transfer function text of {len(text)} characters; the limit is "
                         f"{MAX_TEXT} (fracctl.polynomial.MAX_TEXT)")
    return _Parser(text).parse()


class _Parser:
    def __init__(self, text: str) -> None:
        self.text = text
        self.pos = 0
        self.depth = 0

    # ---------------------------------------------------------------- helpers
    def _ws(self) -> None:
        while self.pos < len(self.text) and self.text[self.pos].isspace():
            self.pos += 1

    def _peek(self) -> str:
        self._ws()
        return self.text[self.pos] if self.pos < len(self.text) else ""

    def _error(self, what: str) -> ParseError:
        found = f"{self.text[self.pos]!r}" if self.pos < len(self.text) else "the end"
        return ParseError(f"{what}, found {found} (e.g. {_EXAMPLE})", self.text, self.pos)

    def _expect(self, ch: str) -> None:
        if self._peek() != ch:
            raise self._error(f"expected {ch!r}")
        self.pos += 1

    def _number(self) -> float:
        self._ws()
        m = _NUMBER.match(self.text, self.pos)
        if not m:
            raise self._error("expected a number")
        self.pos = m.end()
        return float(m.group())

    # ---------------------------------------------------------------- grammar
    def parse(self) -> Any:
        if not self.text.strip():
            raise ParseError(f"the transfer function is empty; expected e.g. {_EXAMPLE}",
                             self.text, 0)
        value = self._expr()
        if self._peek():
            raise self._error("expected an operator or the end of the text")
        return value

    def _expr(self) -> Any:
        terms = [self._term()]
        while self._peek() in ("+", "-"):
            op = self.text[self.pos]
            self.pos += 1
            rhs = self._term()
            terms.append(self._apply("*", rhs, -1.0) if op == "-" else rhs)
        return self._sum(terms)

    def _sum(self, terms: list) -> Any:
        """The sum of ``terms``: the polynomials (no denominator, no delay) in one
        normalisation, then the others one by one."""
        from ..polynomial import FOPolynomial
        from .tf import FOTransferFunction

        if len(terms) == 1:
            return terms[0]
        poly = [t for t in terms if t.delay == 0 and t.den.terms == ((1.0, 0.0),)]
        rest = [t for t in terms if not (t.delay == 0 and t.den.terms == ((1.0, 0.0),))]
        pairs = [pair for t in poly for pair in t.num.terms]
        try:
            value = FOTransferFunction(FOPolynomial(tuple(pairs))) if poly else rest.pop(0)
        except FracctlError as exc:
            raise ParseError(str(exc), self.text, self.pos) from None
        except (OverflowError, ValueError, ZeroDivisionError) as exc:
            raise ParseError(f"a coefficient overflows ({exc})", self.text, self.pos) from None
        for t in rest:
            value = self._apply("+", value, t)
        return value

    def _term(self) -> Any:
        value = self._factor()
        while True:
            ch = self._peek()
            if ch == "*" and self.text[self.pos : self.pos + 2] != "**":
                self.pos += 1
                value = self._apply("*", value, self._factor())
            elif ch == "/":
                self.pos += 1
                value = self._apply("/", value, self._factor())
            elif ch and (ch.isdigit() or ch in ".(" or self._at_word()):
                value = self._apply("*", value, self._factor())  # implicit product
            else:
                return value

    def _at_word(self) -> bool:
        return self.text[self.pos] in "sS" or self.text.startswith("exp", self.pos)

    def _factor(self) -> Any:
        negate = False
        while self._peek() in ("+", "-"):
            negate ^= self.text[self.pos] == "-"
            self.pos += 1
        base = self._atom()
        self._ws()
        if self.text.startswith("**", self.pos) or self._peek() == "^":
            self.pos += 2 if self.text.startswith("**", self.pos) else 1
            start = self.pos
            power = self._power()
            try:
                base = base**power
            except FracctlError as exc:
                raise ParseError(str(exc), self.text, start) from None
            except (OverflowError, ValueError, ZeroDivisionError):
                raise ParseError(f"the power {power:g} makes a coefficient overflow", self.text,
                                 start) from None
        return self._apply("*", base, -1.0) if negate else base

    def _power(self) -> float:
        ch = self._peek()
        if ch == "-":
            self.pos += 1
            return -self._number()
        if ch == "(":
            self.pos += 1
            neg = self._peek() == "-"
            if neg:
                self.pos += 1
            num = self._number()
            if self._peek() == "/":
                self.pos += 1
                den = self._number()
                if den == 0:
                    raise self._error("a fractional power needs a non-zero denominator")
                num /= den
            self._expect(")")
            return -num if neg else num
        return self._number()

    def _atom(self) -> Any:
        from .tf import FOTransferFunction, exp, s

        ch = self._peek()
        if ch == "(":
            self.pos += 1
            value = self._nested()
            self._expect(")")
            return value
        if self.text.startswith("exp", self.pos):
            self.pos += 3
            self._expect("(")
            start = self.pos
            arg = self._nested()
            self._expect(")")
            try:
                return exp(arg)
            except FracctlError as exc:
                raise ParseError(str(exc), self.text, start) from None
        if ch in ("s", "S"):
            self.pos += 1
            return s
        if ch and (ch.isdigit() or ch == "."):
            return FOTransferFunction(((self._number(), 0.0),))
        raise self._error("expected a number, s, exp(...) or '('")

    def _nested(self) -> Any:
        if self.depth >= MAX_DEPTH:
            raise self._error(f"more than {MAX_DEPTH} nested parentheses (fracctl.fotf.parse."
                              "MAX_DEPTH)")
        self.depth += 1
        try:
            return self._expr()
        finally:
            self.depth -= 1

    def _apply(self, op: str, a: Any, b: Any) -> Any:
        try:
            if op == "+":
                return a + b
            if op == "-":
                return a - b
            if op == "*":
                return a * b
            return a / b
        except FracctlError as exc:
            raise ParseError(str(exc), self.text, self.pos) from None
        except (OverflowError, ValueError, ZeroDivisionError) as exc:
            raise ParseError(f"a coefficient overflows ({exc})", self.text, self.pos) from None
