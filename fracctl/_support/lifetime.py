"""Child processes that do not outlive their parent, and how many cores they may use.

:func:`die_with` is called first thing in a forked or spawned child (a pool worker of
:mod:`fracctl.execution`, the figure worker of :mod:`fracctl.figure_worker` and the copies
:func:`fracctl.plotting.save_figures` forks): the child exits as soon as its parent is gone,
even when the parent was killed with SIGKILL and could not shut its children down; SIGTERM
ends it at once (the default action, restored).
"""

from __future__ import annotations

import os
import signal
import threading
import time


def die_with(parent: int, period: float = 0.5, *, group: bool = False) -> None:
    """Exit this process within ``period`` seconds of ``parent`` exiting.

    A daemon thread watches the parent pid (an orphan is re-parented, so ``os.getppid()``
    changes).  Exits at once when the parent is already gone.

    Parameters
    ----------
    parent : int
        The pid of this process's parent.
    period : float
        Seconds between two looks.
    group : bool
        Kill this process's whole process group (this process leads it, with the children
        it forked) instead of exiting alone.
    """

    # SIGTERM ends a child at once: the parent's handler (fracctl.interrupt), inherited
    # through fork, would raise Interrupted in it instead
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, signal.SIG_DFL)

    def gone() -> None:  # pragma: no cover - in children
        if group:
            os.killpg(os.getpgid(0), signal.SIGKILL)
        os._exit(1)

    if os.getppid() != parent:
        gone()

    def watch() -> None:  # pragma: no cover - in children
        while True:
            time.sleep(period)
            if os.getppid() != parent:
                gone()

    threading.Thread(target=watch, name="fracctl-parent-watch", daemon=True).start()


def usable_cores() -> int:
    """The number of cores this process may run on (its CPU affinity where known)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1
