"""Child processes that do not outlive their parent.

:func:`die_with` is called first thing in a forked or spawned child (a pool worker, a figure
renderer): the child exits as soon as its parent is gone, even when the parent was killed with
SIGKILL and could not shut its children down.
"""

from __future__ import annotations

import os
import threading
import time


def die_with(parent: int, period: float = 0.5) -> None:  # pragma: no cover - in children
    """Exit this process within ``period`` seconds of ``parent`` (its parent's pid) exiting.

    A daemon thread watches the parent pid: an orphan is re-parented, so ``os.getppid()``
    changes.  Exits at once when the parent is already gone.
    """
    if os.getppid() != parent:
        os._exit(1)

    def watch() -> None:
        while True:
            time.sleep(period)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, name="fracctl-parent-watch", daemon=True).start()
