"""Tests of fracctl.figure_worker: the forked process that draws ``fracctl simulate``'s figures.

The worker's figures are compared byte for byte with the figures this process draws itself
(the independent method); its lifetime is checked in /proc.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from _hardening import ROOT, alive
from _synthetic import make_result

from fracctl import plotting, report
from fracctl.figure_worker import JOB_FILE, FigureWorker, figure_worker

N = 2001

pytestmark = pytest.mark.skipif(not hasattr(os, "fork") or len(os.sched_getaffinity(0)) < 2,
                                reason="the figure worker needs os.fork and two cores")


@pytest.fixture(scope="module")
def sim2():
    return make_result(name="paper-sim2", space="task", kappa=0.995, n=N)


def _drawn_here(result, out: Path) -> dict[str, bytes]:
    out.mkdir()
    paths = plotting.save_figures(plotting.paper_figure_builders(result), out, workers=1)
    return {name: path.read_bytes() for name, path in paths.items()}


def test_worker_draws_the_figures_this_process_draws(sim2, tmp_path):
    expected = _drawn_here(sim2, tmp_path / "here")
    out = tmp_path / "worker"
    out.mkdir()
    worker = FigureWorker.start()
    assert worker is not None
    worker.submit(sim2, out, fmt="png", dpi=110)
    assert worker.wait() is True
    assert sorted(p.name for p in out.iterdir()) == sorted(f"{n}.png" for n in expected)
    for name, data in expected.items():
        assert (out / f"{name}.png").read_bytes() == data, name
    assert not (out / JOB_FILE).exists() and not alive(worker.pid)


def test_unused_worker_is_killed_and_reaped_at_once(tmp_path):
    t0 = time.monotonic()
    with figure_worker() as worker:
        pid = worker.pid
        assert alive(pid)
    assert time.monotonic() - t0 < 5.0  # killed while it loads matplotlib, not waited for
    assert not alive(pid)
    with pytest.raises(ChildProcessError):
        os.waitpid(pid, os.WNOHANG)  # reaped: no zombie left behind
    with figure_worker(enabled=False) as none:
        assert none is None


def test_write_run_draws_the_figures_itself_when_the_worker_is_lost(sim2, tmp_path):
    expected = _drawn_here(sim2, tmp_path / "here")
    worker = FigureWorker.start()
    os.kill(worker.pid, signal.SIGKILL)
    files = report.write_run(sim2, tmp_path / "run", figure_worker=worker)
    for name, data in expected.items():
        assert files[f"{name}.png"].read_bytes() == data, name
    assert not (tmp_path / "run" / JOB_FILE).exists()


def test_worker_dies_with_its_parent(tmp_path):
    """A parent killed with SIGKILL cannot close its worker: the worker exits by itself."""
    code = ("import os, signal; from fracctl.figure_worker import FigureWorker; "
            "w = FigureWorker.start(); print(w.pid, flush=True); "
            "os.kill(os.getpid(), signal.SIGKILL)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=60, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    pid = int(proc.stdout.split()[0])
    deadline = time.monotonic() + 10.0
    while alive(pid) and time.monotonic() < deadline:
        time.sleep(0.05)
    if alive(pid):  # do not leave it running after the test either
        os.kill(pid, signal.SIGKILL)
        pytest.fail(f"figure worker {pid} outlived its parent")


def test_simulate_interrupted_leaves_no_process(tmp_path):
    """Ctrl-C during ``fracctl simulate``: exit 130, one line, no worker left running."""
    argv = [sys.executable, "-m", "fracctl", "simulate", "paper-sim2", "--no-progress",
            "--set", "sim.duration=400", "--out", str(tmp_path / "run")]
    proc = subprocess.Popen(argv, env={**os.environ, "PYTHONPATH": str(ROOT)},
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    kids: set[int] = set()
    deadline = time.monotonic() + 60
    while not kids and time.monotonic() < deadline and proc.poll() is None:
        kids = {int(p) for p in Path(f"/proc/{proc.pid}/task/{proc.pid}/children")
                .read_text().split()}
        time.sleep(0.05)
    time.sleep(0.5)  # into the simulation
    os.killpg(proc.pid, signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert kids, "no figure worker was started"
    assert proc.returncode == 130, err
    assert len(err.strip().splitlines()) == 1, err
    assert not any(alive(k) for k in kids)
    assert not (tmp_path / "run").exists()
