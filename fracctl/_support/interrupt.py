"""Ctrl-C during a command: one interrupt that neither library code nor the interpreter loses.

While :func:`handling` is active (the command line runs every command inside it), SIGINT raises
:class:`Interrupted` at once and remembers that it did.  Code that swallows the exception (a
bare ``except:``, as some packages put around their optional imports) does not lose it:
:func:`checkpoint`, called at every unit of work of a long run (each progress update), raises it
again.  The subclass matters as well: CPython marks the process as killed by Ctrl-C when a plain
``KeyboardInterrupt`` leaves code run by ``exec()`` of a string (as imports of some packages do),
even if the exception is caught later, and then ends the process by SIGINT instead of with the
exit code the command returned (130); a subclass of ``KeyboardInterrupt`` is not marked.
SIGTERM (``kill PID``, a batch system's stop) is handled the same way: the run stops cleanly
(its staging directories removed, its history saved) and the command exits 143 with one line.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator

__all__ = ["Interrupted", "handling", "checkpoint", "requested", "SIGNALS"]

_pending = threading.Event()


_signum = [int(signal.SIGINT)]
#: the signals :func:`handling` turns into :class:`Interrupted`
SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Interrupted(KeyboardInterrupt):
    """Ctrl-C (SIGINT) or SIGTERM during a command: a ``KeyboardInterrupt``, caught as one.

    ``signum`` is the signal, ``exit_code`` the command's exit code 128 + signum (130 for
    Ctrl-C, 143 for SIGTERM) and ``what`` says which ("interrupted", "terminated").
    """

    def __init__(self, signum: int = signal.SIGINT) -> None:
        super().__init__()
        self.signum = int(signum)
        self.exit_code = 128 + self.signum
        self.what = "terminated (SIGTERM)" if self.signum == signal.SIGTERM else "interrupted"


def _on_sigint(signum: int, frame: object) -> None:
    _signum[0] = signum
    _pending.set()
    raise Interrupted(signum)


@contextlib.contextmanager
def handling() -> Iterator[None]:
    """SIGINT and SIGTERM raise :class:`Interrupted` (remembered for :func:`checkpoint`)
    inside the block; the previous handler is restored and the request cleared when it ends.

    Outside the main thread, or where SIGINT is ignored (a background job of a shell), the
    block runs with the signal handling as it is.
    """
    main = threading.current_thread() is threading.main_thread()
    previous = {sig: signal.getsignal(sig) for sig in SIGNALS} if main else {}
    # None: set outside Python; SIG_IGN: a background job of a shell (nohup for SIGTERM)
    installed = [sig for sig, old in previous.items() if old not in (signal.SIG_IGN, None)]
    _pending.clear()
    for sig in installed:
        signal.signal(sig, _on_sigint)
    try:
        yield
    finally:
        for sig in installed:
            signal.signal(sig, previous[sig])
        _pending.clear()


def requested() -> bool:
    """True once Ctrl-C was pressed inside :func:`handling` (until the block ends)."""
    return _pending.is_set()


def checkpoint() -> None:
    """Raise :class:`Interrupted` if Ctrl-C was pressed and the run is still going (its first
    exception was swallowed somewhere)."""
    if _pending.is_set():
        raise Interrupted(_signum[0])
