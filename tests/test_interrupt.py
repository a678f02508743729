"""Ctrl-C during a command (fracctl.interrupt): raised at once as Interrupted, raised again at the
next progress update when library code swallowed it, and the exit code the command returns
(130) even when the interrupt passed through ``exec()`` of a string."""

from __future__ import annotations

import io
import os
import signal
import subprocess
import sys
import textwrap
import threading
from pathlib import Path

import pytest
from _hardening import default_sigint

from fracctl._support import interrupt
from fracctl._support.progress import ProgressReporter

ROOT = Path(__file__).resolve().parents[1]
main_thread_only = pytest.mark.skipif(
    threading.current_thread() is not threading.main_thread(),
    reason="signal handlers are set in the main thread",
)


@pytest.fixture(autouse=True)
def _ctrl_c_not_ignored():
    """A test run started in the background of a shell inherits SIGINT ignored (and Python then
    keeps it ignored, as fracctl does): give these tests Python's usual Ctrl-C."""
    ignored = signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    if ignored and threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    if ignored and threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)


def _ctrl_c_then_spin():
    """Send SIGINT to this process; the handler runs at the loop's next iteration."""
    os.kill(os.getpid(), signal.SIGINT)
    for _ in range(10**7):
        pass


@main_thread_only
def test_sigint_raises_interrupted_and_the_handler_is_restored():
    before = signal.getsignal(signal.SIGINT)
    with pytest.raises(interrupt.Interrupted), interrupt.handling():
        _ctrl_c_then_spin()
    assert isinstance(interrupt.Interrupted(), KeyboardInterrupt)
    assert signal.getsignal(signal.SIGINT) is before
    assert not interrupt.requested()


@main_thread_only
def test_a_swallowed_interrupt_is_raised_again_at_the_next_progress_update():
    bar = ProgressReporter(10, "run", enabled=False, stream=io.StringIO())
    with interrupt.handling():
        try:  # a library with a bare except around an import
            _ctrl_c_then_spin()
        except BaseException:  # noqa: BLE001 - what such a library does
            pass
        assert interrupt.requested()
        with pytest.raises(interrupt.Interrupted):
            bar.update(1)
    assert bar.done == 0
    bar.update(1)  # outside the block: nothing pending
    assert bar.done == 1


def test_checkpoint_does_nothing_without_ctrl_c():
    bar = ProgressReporter(3, "run", enabled=False, stream=io.StringIO())
    with interrupt.handling():
        interrupt.checkpoint()
        assert not interrupt.requested()
        bar.update(2)  # no pending Ctrl-C: the update counts
    interrupt.checkpoint()
    assert bar.done == 2 and not interrupt.requested()


SCRIPT = """
import sys
from fracctl import interrupt

def main():
    with interrupt.handling():
        try:  # an import that runs exec() of a string, Ctrl-C inside it
            exec("import os, signal\\nos.kill(os.getpid(), signal.SIGINT)\\n"
                 "for _ in range(10**7):\\n    pass\\n", {})
        except KeyboardInterrupt:
            print("interrupted", file=sys.stderr)
            return 130
    return 0

sys.exit(main())
"""


def test_interrupt_inside_exec_still_exits_with_the_code_returned(tmp_path):
    """``python -m``: CPython ends the process by SIGINT (exit -2) when a plain KeyboardInterrupt
    has left code run by exec() of a string, even if it was caught; Interrupted is not marked."""
    (tmp_path / "ctrl_c_cmd.py").write_text(textwrap.dedent(SCRIPT))
    proc = subprocess.run([sys.executable, "-m", "ctrl_c_cmd"], capture_output=True, text=True,
                          cwd=tmp_path, timeout=60, preexec_fn=default_sigint,
                          env={**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path),
                                                                            str(ROOT)])})
    assert (proc.returncode, proc.stderr) == (130, "interrupted\n")
