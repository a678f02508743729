"""Ctrl-C during a command: one interrupt that neither library code nor the interpreter loses.

While :func:`handling` is active (the command line runs every command inside it), SIGINT raises
:class:`Interrupted` at once and remembers that it did.  Code that swallows the exception (a
bare ``except:``, as some packages put around their optional imports) does not lose it:
:func:`checkpoint`, called at every unit of work of a long run (each progress update), raises it
again.  The subclass matters as well: CPython marks the process as killed by Ctrl-C when a plain
``KeyboardInterrupt`` leaves code run by ``exec()`` of a string (as imports of some packages do),
even if the exception is caught later, and then ends the process by SIGINT instead of with the
exit code the command returned (130); a subclass of ``KeyboardInterrupt`` is not marked.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator

__all__ = ["Interrupted", "handling", "checkpoint", "requested"]

_pending = threading.Event()


class Interrupted(KeyboardInterrupt):
    """Ctrl-C (SIGINT) during a command: a ``KeyboardInterrupt``, caught as one."""


def _on_sigint(signum: int, frame: object) -> None:
    _pending.set()
    raise Interrupted


@contextlib.contextmanager
def handling() -> Iterator[None]:
    """SIGINT raises :class:`Interrupted` (and is remembered for :func:`checkpoint`) inside
    the block; the previous handler is restored and the request cleared when it ends.

    Outside the main thread, or where SIGINT is ignored (a background job of a shell), the
    block runs with the signal handling as it is.
    """
    main = threading.current_thread() is threading.main_thread()
    previous = signal.getsignal(signal.SIGINT) if main else None
    install = main and previous not in (signal.SIG_IGN, None)  # None: set outside Python
    _pending.clear()
    if install:
        signal.signal(signal.SIGINT, _on_sigint)
    try:
        yield
    finally:
        if install:
            signal.signal(signal.SIGINT, previous)
        _pending.clear()


def requested() -> bool:
    """True once Ctrl-C was pressed inside :func:`handling` (until the block ends)."""
    return _pending.is_set()


def checkpoint() -> None:
    """Raise :class:`Interrupted` if Ctrl-C was pressed and the run is still going (its first
    exception was swallowed somewhere)."""
    if _pending.is_set():
        raise Interrupted
