"""The exceptions fracctl raises.

Every error a user can cause derives from :class:`FracctlError` *and* from the builtin
exception that matches it (``ValueError`` for bad values, ``RuntimeError`` for runs that
fail), so that ``except ValueError`` keeps working for callers that do not know fracctl.

Messages follow one pattern: what is wrong, the rule, what was given, and a hint, e.g.
``"gamma must be in (0, 2); got 2.3"``.  The command line prints ``str(err)`` on one line and
exits with ``err.exit_code``: 2 for bad input or configuration, 1 for a negative answer
(tuning found nothing feasible), 3 for a run that failed.
"""

from __future__ import annotations

__all__ = [
    "FracctlError",
    "ParseError",
    "OrderError",
    "CommensurateOrderError",
    "ConfigError",
    "UnknownOptionError",
    "DimensionError",
    "SimulationDiverged",
    "TuningError",
    "ExecutorError",
    "ResourceLimitError",
    "OutputError",
    "CacheError",
]


class FracctlError(Exception):
    """Base class of all errors raised by fracctl on purpose."""

    #: Exit code of the command line for this error.
    exit_code: int = 2


class ParseError(FracctlError, ValueError):
    """Text that cannot be read, e.g. a malformed pseudo-polynomial.

    Parameters
    ----------
    message : str
        What is wrong.
    text : str, optional
        The text that was parsed.
    position : int, optional
        Index of the offending character in ``text``; the message then shows it with a caret.
    """

    def __init__(self, message: str, text: str | None = None, position: int | None = None):
        self.text = text
        self.position = position
        if text is not None and position is not None:
            message = f"{message} at position {position}: {text!r}"
        super().__init__(message)

    def caret(self) -> str:
        """Return two lines: the text, and a caret under the offending character."""
        if self.text is None or self.position is None:
            return ""
        return f"{self.text}\n{' ' * self.position}^"


class OrderError(FracctlError, ValueError):
    """A fractional order outside the range an operation supports."""


class CommensurateOrderError(OrderError):
    """Orders with no commensurate form fine enough for the requested method."""


class ConfigError(FracctlError, ValueError):
    """A bad scenario, option or parameter value (unknown key, value out of range ...)."""


class UnknownOptionError(ConfigError, TypeError):
    """A keyword argument a function does not take (also a ``TypeError``, as Python raises for
    an unknown keyword, and a ConfigError: exit 2 on the command line)."""


class DimensionError(FracctlError, ValueError):
    """An array or matrix of the wrong shape ("nx = 5, got 4")."""


class SimulationDiverged(FracctlError, RuntimeError):
    """A simulation whose state became non-finite or ran away.

    Attributes
    ----------
    time : float or None
        Simulated time (s) at which divergence was detected.
    state : dict or None
        The offending state (names to values), when known.
    """

    exit_code = 3

    def __init__(self, message: str, time: float | None = None, state: dict | None = None):
        self.time = time
        self.state = state
        super().__init__(message)


class TuningError(FracctlError, RuntimeError):
    """Tuning found no candidate that meets every constraint (a negative answer: exit 1)."""

    exit_code = 1


class ExecutorError(FracctlError, RuntimeError):
    """A distributed run that failed beyond its retries (a worker lost, a task crashed)."""

    exit_code = 3


class ResourceLimitError(ConfigError):
    """Work too large to start (a run, a matrix, a file): the message gives the estimate and
    the limit, and the run is refused before it begins (exit 2)."""


class OutputError(ConfigError, OSError):
    """An output that cannot be written (a read-only or full disk, a parent that is a file, too
    long a name): one line naming the path and the cause (exit 2).  Also an ``OSError``."""


class CacheError(ConfigError):
    """A compiled-code cache that is unsafe to load from (owned by another user, writable by
    others) or cannot be created: one line and exit 2."""
