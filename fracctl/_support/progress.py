"""One progress reporter for long runs (tune, robust, slow simulations).

On a terminal it draws a tqdm bar on stderr whose bar keeps at least :data:`MIN_BAR` columns
(the text after it is shortened, never the bar squeezed to nothing).  When stderr is not a
terminal (CI logs, ``nohup``, ``| tee``) it writes one plain line every ``interval`` seconds,
and a last one when the run ends::

    tune paper-sim2: 40/160 (25%), best 0.0123, elapsed 0:12, ETA 0:36

``progress=None`` (the default of every command) picks the form from ``stream.isatty()``;
``True`` forces a report, ``False`` silences it. ``with labelled("certify tuned"):`` names the
runs started inside (``robust [certify tuned]: 40/200``), so that two runs of the same kind
are told apart. The ETA divides the work left by a smoothed rate: an exponential average
over about :data:`ETA_TIME_CONSTANT` seconds (tqdm's own smoothing on a terminal), so that a
batch finishing at once does not make it jump.
"""

from __future__ import annotations

import math
import shutil
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from typing import Any, TextIO

from .interrupt import checkpoint

__all__ = ["ProgressReporter", "BAR_FORMAT", "MIN_BAR", "DEFAULT_INTERVAL", "ETA_TIME_CONSTANT",
           "format_duration", "labelled"]

#: Columns the bar keeps on a terminal whatever text follows it.
MIN_BAR = 20
#: Layout of the bar line (tqdm's fields).
BAR_FORMAT = "{l_bar}{bar}| {n_fmt}/{total_fmt} [{elapsed}<{remaining}]{postfix}"
#: Seconds between two plain lines when stderr is not a terminal.
DEFAULT_INTERVAL = 5.0
#: Time constant [s] of the exponential average of the rate behind the ETA.
ETA_TIME_CONSTANT = 30.0
#: tqdm's smoothing of its rate on a terminal (0: the overall average, 1: the last update).
BAR_SMOOTHING = 0.05

_LABEL: ContextVar[str | None] = ContextVar("fracctl_progress_label", default=None)


@contextmanager
def labelled(label: str) -> Iterator[None]:
    """Name every progress report started inside: ``robust [certify tuned]: 40/200``."""
    token = _LABEL.set(label)
    try:
        yield
    finally:
        _LABEL.reset(token)


def format_duration(seconds: float) -> str:
    """``H:MM:SS`` (or ``M:SS`` under an hour) for a non-negative duration; ``?`` if unknown."""
    if not math.isfinite(seconds) or seconds < 0:
        return "?"
    s = int(round(seconds))
    h, rest = divmod(s, 3600)
    m, sec = divmod(rest, 60)
    return f"{h}:{m:02d}:{sec:02d}" if h else f"{m}:{sec:02d}"


class ProgressReporter:
    """Progress of ``total`` units of work, as a bar on a terminal or plain lines elsewhere.

    Parameters
    ----------
    total : int
        Units of work (candidates, simulations, chunks).
    desc : str
        What runs (``"tune paper-sim2"``, ``"robust"``).
    unit : str
        Name of one unit, for the bar.
    initial : int
        Units already done (a resumed run).
    enabled : bool, optional
        None: report in the form that fits ``stream``; False: silent; True: report.
    stream : file, optional
        Where to write (default ``sys.stderr``).
    interval : float
        Seconds between plain lines (not a terminal).
    clock : callable
        Monotonic time source in seconds (tests pass a fake one).
    """

    def __init__(
        self,
        total: int,
        desc: str,
        *,
        unit: str = "it",
        initial: int = 0,
        enabled: bool | None = None,
        stream: TextIO | None = None,
        interval: float = DEFAULT_INTERVAL,
        clock: Any = time.monotonic,
    ) -> None:
        self.total = int(total)
        label = _LABEL.get()
        self.desc = f"{desc} [{label}]" if label else desc
        self.done = int(initial)
        self.stream = stream if stream is not None else sys.stderr
        self.interval = float(interval)
        self._clock = clock
        self._start = clock()
        self._initial = int(initial)
        self._last_line = self._start
        self._printed_done = self.done
        self._best: str | None = None
        self._closed = False
        self._rate: float | None = None  # the smoothed rate [units/s] (None: not yet known)
        self._rate_at = (self._start, self.done)
        tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.mode = "off" if enabled is False else ("bar" if tty else "lines")
        self._bar = self._make_bar(unit) if self.mode == "bar" else None

    def _make_bar(self, unit: str):
        from tqdm import tqdm

        return tqdm(
            total=self.total, initial=self.done, desc=self.desc[:24], unit=unit,
            file=self.stream, dynamic_ncols=True, leave=True,
            bar_format=BAR_FORMAT, smoothing=BAR_SMOOTHING,
        )

    # -- updates ---------------------------------------------------------------------------
    def set_best(self, value: float | str | None, label: str = "best") -> None:
        """The best value so far (shown after the counts); None clears it."""
        if value is None:
            self._best = None
        elif isinstance(value, str):
            self._best = f"{label} {value}"
        else:
            self._best = f"{label} {value:.4g}"
        if self._bar is not None:
            self._bar.set_postfix_str(self._postfix(), refresh=False)

    def update(self, n: int = 1) -> None:
        """``n`` more units done; raises :class:`fracctl.interrupt.Interrupted` if Ctrl-C was
        pressed and its first exception was swallowed (:func:`fracctl.interrupt.checkpoint`)."""
        checkpoint()
        self.done += int(n)
        self._smooth_rate()
        if self._bar is not None:
            self._bar.update(n)
        elif self.mode == "lines" and self._clock() - self._last_line >= self.interval:
            self._write_line()

    def _smooth_rate(self) -> None:
        """Fold the rate since the last fold into the exponential average (at most every
        second: a burst of updates at one instant is one sample)."""
        now = self._clock()
        t0, n0 = self._rate_at
        dt = now - t0
        if dt < 1.0 and self._rate is not None:
            return
        if dt <= 0:
            return
        inst = (self.done - n0) / dt
        if self._rate is None:
            self._rate = inst
        else:
            w = 1.0 - math.exp(-dt / ETA_TIME_CONSTANT)
            self._rate += w * (inst - self._rate)
        self._rate_at = (now, self.done)

    def close(self) -> None:
        """End the report (a last plain line if anything happened since the previous one)."""
        if self._closed:
            return
        self._closed = True
        if self._bar is not None:
            self._bar.close()
        elif self.mode == "lines" and self.done != self._printed_done:
            self._write_line()

    def __enter__(self) -> ProgressReporter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- text ------------------------------------------------------------------------------
    def _postfix(self) -> str:
        """The best-so-far text, cut so that the bar keeps :data:`MIN_BAR` columns."""
        text = self._best or ""
        cols = shutil.get_terminal_size((80, 24)).columns
        # l_bar (desc + ": 100%|") + "| n/total [mm:ss<mm:ss]" is about len(desc) + 35 columns
        room = cols - MIN_BAR - (min(len(self.desc), 24) + 8) - (2 * len(str(self.total)) + 17)
        room -= 2  # tqdm's ", " before the postfix
        if room <= 0:
            return ""
        return text if len(text) <= room else text[: max(room - 1, 0)] + "…"

    def line(self) -> str:
        """The plain progress line: done / total, best so far, elapsed, ETA."""
        elapsed = self._clock() - self._start
        new = self.done - self._initial
        pct = 100.0 * self.done / self.total if self.total else 100.0
        rate = new / elapsed if elapsed > 0 and new > 0 else 0.0
        if self._rate is not None and self._rate > 0 and elapsed >= ETA_TIME_CONSTANT:
            rate = self._rate  # the smoothed rate once it has a time constant of history
        eta = (self.total - self.done) / rate if rate > 0 else math.inf
        parts = [f"{self.desc}: {self.done}/{self.total} ({pct:.0f}%)"]
        if self._best:
            parts.append(self._best)
        parts.append(f"elapsed {format_duration(elapsed)}")
        parts.append(f"ETA {format_duration(eta) if self.done < self.total else '0:00'}")
        return ", ".join(parts)

    def _write_line(self) -> None:
        self._last_line = self._clock()
        self._printed_done = self.done
        print(self.line(), file=self.stream, flush=True)
