"""A forked process that loads matplotlib while the simulation runs, then draws the figures.

Importing matplotlib and starting its fonts and mathtext takes about 0.5 s, as long as the
paper-sim2 simulation and its outputs together.  ``fracctl simulate`` therefore forks a
:class:`FigureWorker` before it simulates: the copy pays those costs beside the simulation,
waits for the finished run, then draws and saves the figures with
:func:`fracctl.plotting.save_figures` (which forks once more, so two processes render).

The worker is an optimisation only.  :meth:`FigureWorker.start` returns None where it cannot
run (no ``os.fork``, a single core, no process or file descriptor to spare), and when it fails
:meth:`FigureWorker.wait` returns False and the caller draws the figures itself, so an error
surfaces as it would without the worker.  The run reaches the worker through an anonymous
in-memory file opened before the fork (nothing is written into the output directory).  The
worker leads its own process group, ignores Ctrl-C (the parent handles it), writes nothing to
the terminal, is killed with its copy by :meth:`FigureWorker.close`, and kills its group
within 0.5 s of its parent's death.
"""

from __future__ import annotations

import os
import pickle
import signal
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from .._support.lifetime import die_with, usable_cores

#: how long :meth:`FigureWorker.wait` waits for the figures before it kills the worker (the
#: caller then draws them itself) [s]; paper-sim2's take about 0.6 s
TIMEOUT_S = 120.0


class FigureWorker:
    """A forked copy of this process that draws one run's figures (see the module docstring).

    Use :func:`figure_worker` to start one; :meth:`submit` hands it the run, :meth:`wait`
    returns whether it drew every figure, :meth:`close` stops it.
    """

    def __init__(self, pid: int, go_fd: int, job: Any) -> None:
        self.pid = pid
        self._go_fd = go_fd  # write end of the pipe that tells the worker the job is ready
        self._job = job  # the in-memory file the job is written to (shared with the worker)
        self._status: int | None = None

    @classmethod
    def start(cls) -> FigureWorker | None:
        """Fork a worker now.

        Returns
        -------
        FigureWorker or None
            None when this machine cannot use one: no ``os.fork``, a single core, or no
            process or file descriptor to spare.
        """
        if not hasattr(os, "fork") or usable_cores() < 2:
            return None
        try:
            job = _anonymous_file()
            read_fd, write_fd = os.pipe()
        except OSError:
            return None
        parent = os.getpid()
        try:
            pid = os.fork()
        except OSError:
            job.close()
            os.close(read_fd)
            os.close(write_fd)
            return None
        if pid == 0:  # pragma: no cover - the forked copy (its coverage is not collected)
            _serve(read_fd, write_fd, job, parent)
        os.close(read_fd)
        try:  # here as well as in the worker, so that close() can kill the group at once
            os.setpgid(pid, pid)
        except OSError:
            pass
        return cls(pid, write_fd, job)

    def submit(self, result: Any, out_dir: Path, *, fmt: str, dpi: int) -> None:
        """Hand the worker ``result`` to draw into ``out_dir`` as ``NAME.fmt`` at ``dpi``.

        Returns at once, also while the worker still loads matplotlib.  A run that cannot be
        handed over (it does not pickle, memory is short) stops the worker, and :meth:`wait`
        then returns False.
        """
        try:
            pickle.dump((_figure_data(result), Path(out_dir), fmt, int(dpi)), self._job,
                        protocol=5)
            self._job.flush()
            os.write(self._go_fd, b"\n")
        except Exception:  # noqa: BLE001 - the worker is an optimisation: the caller draws
            self.close()
            return
        self._close_pipe()

    def wait(self, timeout: float = TIMEOUT_S) -> bool:
        """Wait for the worker to exit (killing it after ``timeout`` seconds).

        Returns
        -------
        bool
            True when it drew every figure (exit code 0).
        """
        self._close_pipe()  # without a submitted job the worker exits at once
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
        """Kill the worker and its copy if they still run, reap it, free the job file."""
        self._close_pipe()
        if self._status is None:
            try:
                os.killpg(self.pid, signal.SIGKILL)  # the worker leads its own process group
            except OSError:
                os.kill(self.pid, signal.SIGKILL)
            self._status = os.waitstatus_to_exitcode(os.waitpid(self.pid, 0)[1])
        self._job.close()

    def _close_pipe(self) -> None:
        """Close the write end of the go pipe (once): the worker then stops waiting."""
        if self._go_fd >= 0:
            os.close(self._go_fd)
            self._go_fd = -1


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


def _anonymous_file():
    """A read-write binary file without a name: in memory where Linux offers it."""
    if hasattr(os, "memfd_create"):
        return os.fdopen(os.memfd_create("fracctl-figure-job"), "w+b")
    return tempfile.TemporaryFile()  # pragma: no cover - not Linux


def _figure_data(result: Any) -> Any:
    """``result`` as the :class:`fracctl.runs.Run` its figures draw: only those signals (half
    of paper-sim2's 20 MB) and the scenario as a plain dict, so that the worker unpickles it
    without importing the simulator."""
    from ..fjedr._plotting import PAPER_FIGURE_SIGNALS
    from ..fjedr._runs import Run, as_runs

    run = as_runs(result)[0]
    scenario: Any = getattr(run.source, "scenario", None)
    source = scenario.to_dict() if hasattr(scenario, "to_dict") else run.source
    signals = {k: v for k, v in run.signals.items() if k in PAPER_FIGURE_SIGNALS}
    return Run(run.label, run.t, signals, source)


def _serve(read_fd: int, write_fd: int, job: Any, parent: int) -> None:  # pragma: no cover
    """The worker: load matplotlib, wait for the job, draw and save; never returns."""
    code = 1
    try:
        os.close(write_fd)
        _detach(parent)
        _warm_up()
        with os.fdopen(read_fd, "rb") as pipe:
            ready = pipe.readline()
        if ready:  # an empty read: the parent closed the pipe without a job
            job.seek(0)
            run, out_dir, fmt, dpi = pickle.load(job)
            from ..fjedr import _plotting as plotting

            plotting.save_figures(plotting.paper_figure_builders(run), out_dir, fmt=fmt, dpi=dpi)
        code = 0
    except BaseException:  # noqa: BLE001 - reported by the exit code; the parent redraws
        code = 1
    finally:
        os._exit(code)


def _detach(parent: int) -> None:  # pragma: no cover - in the forked copy
    """Lead a process group of its own, stay off the terminal (Ctrl-C, job control, output)
    and kill the group when ``parent`` dies."""
    for sig in (signal.SIGINT, signal.SIGTTOU, signal.SIGTTIN, signal.SIGTSTP):
        signal.signal(sig, signal.SIG_IGN)
    os.setpgid(0, 0)
    devnull = os.open(os.devnull, os.O_RDWR)
    for fd in (0, 1, 2):
        os.dup2(devnull, fd)
    os.close(devnull)
    die_with(parent, group=True)


def _warm_up() -> None:  # pragma: no cover - in the forked copy
    """Import matplotlib's figure and Agg canvas and draw a small figure with a tick label
    and a mathtext label, so that the fonts and the mathtext parser are loaded too."""
    import io

    _skip_set_docstrings()
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from ..fjedr import _plotting as plotting  # noqa: F401 - and what the job needs to unpickle

    fig = Figure(figsize=(1, 1))
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    ax.set_ylabel("$v_1$ [V]")
    fig.savefig(io.BytesIO(), format="png", dpi=20)


def _skip_set_docstrings() -> None:  # pragma: no cover - in the forked copy
    """Import matplotlib without writing the signature and docstring of each Artist class's
    ``set()``: a third of its import time, for help texts the worker never shows.

    ``set()`` works as before (each class's ``set`` still calls ``Artist.set``); the test
    suite checks that the worker's figures are byte for byte those drawn without this.
    """
    from matplotlib import artist

    if hasattr(artist.Artist, "_update_set_signature_and_docstring"):
        artist.Artist._update_set_signature_and_docstring = classmethod(lambda cls: None)
