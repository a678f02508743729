"""A forked process that loads matplotlib while the simulation runs, then draws the figures.

Importing matplotlib and starting its fonts and mathtext takes about 0.5 s, as long as the
paper-sim2 simulation and its outputs together.  ``fracctl simulate`` therefore forks a
:class:`FigureWorker` before it simulates: the copy pays those costs beside the simulation,
waits for the finished run, then draws and saves the figures with
:func:`fracctl.plotting.save_figures` (which forks once more, so two processes render).

The worker is an optimisation only.  When it cannot start (no ``os.fork``, one core) or fails,
:meth:`FigureWorker.wait` says so and the caller draws the figures itself, so an error surfaces
as it would without the worker.  The worker dies with its parent, ignores Ctrl-C (the parent
handles it) and is killed, with its own copy, by :meth:`FigureWorker.close`.
"""

from __future__ import annotations

import os
import pickle
import signal
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from .lifetime import die_with

#: how long :meth:`FigureWorker.wait` waits for the figures before it gives up [s]
TIMEOUT_S = 300.0

#: the job file the parent writes into the output's staging directory
JOB_FILE = ".figure-job.pickle"


class FigureWorker:
    """A forked copy of this process that draws one run's figures (see the module docstring).

    Use :func:`figure_worker` to start one; :meth:`submit` hands it the run, :meth:`wait`
    returns whether it drew every figure, :meth:`close` stops it.
    """

    def __init__(self, pid: int, job_fd: int) -> None:
        self.pid = pid
        self._job_fd = job_fd  # write end of the pipe the worker reads the job file's path from
        self._job: Path | None = None
        self._status: int | None = None

    @classmethod
    def start(cls) -> FigureWorker | None:
        """Fork a worker; None when this machine cannot use one (no fork, a single core)."""
        if not hasattr(os, "fork") or _usable_cores() < 2:
            return None
        read_fd, write_fd = os.pipe()
        parent = os.getpid()
        pid = os.fork()
        if pid == 0:  # pragma: no cover - the forked copy (its coverage is not collected)
            os.close(write_fd)
            _serve(read_fd, parent)
        os.close(read_fd)
        try:  # here as well as in the worker, so that close() can kill the group at once
            os.setpgid(pid, pid)
        except OSError:
            pass
        return cls(pid, write_fd)

    def submit(self, result: Any, out_dir: Path, *, fmt: str, dpi: int) -> None:
        """Hand the worker ``result`` to draw into ``out_dir`` as ``NAME.fmt`` at ``dpi``.

        The run goes through a file in ``out_dir`` (the pipe carries only its path), so this
        returns at once even while the worker is still loading matplotlib.
        """
        job = Path(out_dir) / JOB_FILE
        with open(job, "wb") as f:
            pickle.dump((_figure_data(result), Path(out_dir), fmt, int(dpi)), f, protocol=5)
        self._job = job
        try:
            os.write(self._job_fd, os.fsencode(job) + b"\n")
        except OSError:  # the worker is gone: wait() reports the failure
            pass
        self._close_pipe()

    def wait(self, timeout: float = TIMEOUT_S) -> bool:
        """Wait for the worker to exit; True when it drew every figure (exit code 0)."""
        deadline = time.monotonic() + timeout
        while self._status is None and time.monotonic() < deadline:
            done, status = os.waitpid(self.pid, os.WNOHANG)
            if done:
                self._status = os.waitstatus_to_exitcode(status)
            else:
                time.sleep(0.002)
        ok = self._status == 0
        self.close()
        return ok

    def close(self) -> None:
        """Stop the worker and its copy if they still run; remove the job file."""
        self._close_pipe()
        if self._status is None:
            try:
                os.killpg(self.pid, signal.SIGKILL)  # the worker leads its own process group
            except OSError:
                os.kill(self.pid, signal.SIGKILL)
            self._status = os.waitstatus_to_exitcode(os.waitpid(self.pid, 0)[1])
        if self._job is not None:
            self._job.unlink(missing_ok=True)

    def _close_pipe(self) -> None:
        if self._job_fd >= 0:
            os.close(self._job_fd)
            self._job_fd = -1


@contextmanager
def figure_worker(enabled: bool = True) -> Iterator[FigureWorker | None]:
    """``with figure_worker(enabled) as worker:`` a started :class:`FigureWorker` (None when
    not ``enabled`` or not possible), closed on leaving the block."""
    worker = FigureWorker.start() if enabled else None
    try:
        yield worker
    finally:
        if worker is not None:
            worker.close()


def _figure_data(result: Any) -> Any:
    """``result`` as the :class:`fracctl.runs.Run` its figures draw: only those signals (half
    of paper-sim2's 20 MB) and the scenario as a plain dict, so that the worker unpickles it
    without importing the simulator."""
    from .plotting import PAPER_FIGURE_SIGNALS
    from .runs import Run, as_runs

    run = as_runs(result)[0]
    scenario = getattr(run.source, "scenario", None)
    source = scenario.to_dict() if hasattr(scenario, "to_dict") else run.source
    signals = {k: v for k, v in run.signals.items() if k in PAPER_FIGURE_SIGNALS}
    return Run(run.label, run.t, signals, source)


def _usable_cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def _serve(read_fd: int, parent: int) -> None:  # pragma: no cover - in the forked copy
    """The worker: load matplotlib, read the job's path, draw and save; never returns."""
    code = 1
    try:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        os.setpgid(0, 0)
        die_with(parent)
        _warm_up()
        with os.fdopen(read_fd, "rb") as pipe:
            line = pipe.readline().strip()
        if line:
            with open(os.fsdecode(line), "rb") as f:
                run, out_dir, fmt, dpi = pickle.load(f)
            from . import plotting

            plotting.save_figures(plotting.paper_figure_builders(run), out_dir, fmt=fmt, dpi=dpi)
        code = 0
    except BaseException:  # noqa: BLE001 - reported by the exit code; the parent redraws
        code = 1
    finally:
        os._exit(code)


def _warm_up() -> None:  # pragma: no cover - in the forked copy
    """Import matplotlib's figure and Agg canvas and draw a small figure with a tick label
    and a mathtext label, so that the fonts and the mathtext parser are loaded too."""
    import io

    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from . import plotting  # noqa: F401 - and what the job needs to unpickle

    fig = Figure(figsize=(1, 1))
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    ax.set_ylabel("$v_1$ [V]")
    fig.savefig(io.BytesIO(), format="png", dpi=20)
