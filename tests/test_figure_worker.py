"""Tests of fracctl.figure_worker: the forked process that draws ``fracctl simulate``'s figures.

The worker's figures are compared byte for byte with the figures this process draws itself
(the independent method); its lifetime is checked in /proc, with the worker's standard streams
never tied to a pipe the test waits on (a pipe would keep the test waiting until the worker has
gone, whatever the code under test does).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from _hardening import ROOT, alive, default_sigint
from _synthetic import make_result

from fracctl.figures._worker import FigureWorker, figure_worker
from fracctl.fjedr import _plotting as plotting
from fracctl.fjedr import _report as report

N = 2001

pytestmark = pytest.mark.skipif(not hasattr(os, "fork") or len(os.sched_getaffinity(0)) < 2,
                                reason="the figure worker needs os.fork and two cores")


@pytest.fixture(scope="module")
def sim2():
    return make_result(name="paper-sim2", space="task", kappa=0.995, n=N)


def _group(pgid: int) -> list[int]:
    """Live processes of process group ``pgid`` (from /proc)."""
    out = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / "stat").read_text().rpartition(")")[2].split()
        except OSError:
            continue
        if int(fields[2]) == pgid and fields[0] != "Z":
            out.append(int(entry.name))
    return out


def _gone_within(pids, seconds: float) -> bool:
    deadline = time.monotonic() + seconds
    while any(alive(p) for p in pids) and time.monotonic() < deadline:
        time.sleep(0.02)
    return not any(alive(p) for p in pids)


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


def test_write_run_with_a_worker_writes_exactly_the_outputs(sim2, tmp_path):
    expected = _drawn_here(sim2, tmp_path / "here")
    with figure_worker() as worker:
        files = report.write_run(sim2, tmp_path / "run", figure_worker=worker)
    assert worker._status == 0  # it drew them (exit 0), nothing was drawn twice
    names = sorted(p.name for p in (tmp_path / "run").iterdir())
    assert names == sorted(files) == sorted(
        [f"{n}.png" for n in expected] + ["result.json", "signals.npz", "summary.md"])
    for name, data in expected.items():
        assert files[f"{name}.png"].read_bytes() == data, name
    assert not list(tmp_path.glob(".run.*"))  # no staging directory left


def test_unused_worker_is_killed_at_once_and_reaped():
    with figure_worker() as worker:
        pid = worker.pid
        assert alive(pid)
    assert worker._status == -signal.SIGKILL  # killed while it loads matplotlib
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
    assert sorted(p.name for p in (tmp_path / "run").iterdir()) == sorted(files)


_ORPHAN = """
import os, signal, sys, time
sys.path.insert(0, sys.argv[2])
from _synthetic import make_result
from fracctl.figures import FigureWorker
run = make_result(name="paper-sim2", space="task", n=2001)
w = FigureWorker.start()
os.makedirs(sys.argv[1])
w.submit(run, sys.argv[1], fmt="png", dpi=1200)  # slow: the worker is busy drawing
time.sleep(2.0)
print(w.pid, flush=True)
os.kill(os.getpid(), signal.SIGKILL)
"""


def test_worker_and_its_copy_die_with_a_killed_parent(tmp_path):
    """A parent killed with SIGKILL while its worker draws cannot close it: the worker kills
    its process group (itself and its copy) within 0.5 s."""
    log = tmp_path / "stdout"
    with open(log, "w") as out:
        proc = subprocess.run([sys.executable, "-c", _ORPHAN, str(tmp_path / "figs"),
                               str(ROOT / "tests")], stdout=out, stderr=subprocess.DEVNULL,
                              timeout=120, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert proc.returncode == -signal.SIGKILL
    pid = int(log.read_text().split()[0])
    members = _group(pid)
    try:
        assert _gone_within(members + [pid], 2.0), f"{_group(pid)} outlived their parent"
    finally:
        for p in _group(pid):  # do not leave them running after the test either
            os.kill(p, signal.SIGKILL)
    assert len(members) == 2, members  # the worker and its copy were both drawing


def test_simulate_interrupted_leaves_no_process(tmp_path):
    """Ctrl-C during ``fracctl simulate``: exit 130, one line, no process of the command left
    once it has exited."""
    argv = [sys.executable, "-m", "fracctl", "simulate", "paper-sim2", "--no-progress",
            "--set", "sim.duration=400", "--out", str(tmp_path / "run")]
    with open(tmp_path / "err", "w") as err:
        proc = subprocess.Popen(argv, env={**os.environ, "PYTHONPATH": str(ROOT)},
                                stdout=subprocess.DEVNULL, stderr=err, start_new_session=True,
                                preexec_fn=default_sigint)
        kids: set[int] = set()
        deadline = time.monotonic() + 60
        while not kids and time.monotonic() < deadline and proc.poll() is None:
            kids = {int(p) for p in Path(f"/proc/{proc.pid}/task/{proc.pid}/children")
                    .read_text().split()}
            time.sleep(0.02)
        time.sleep(0.5)  # into the simulation
        os.killpg(proc.pid, signal.SIGINT)
        code = proc.wait(timeout=60)
    assert kids, "no figure worker was started"
    assert not [k for k in kids if alive(k)]  # closed before the command exited
    lines = (tmp_path / "err").read_text().strip().splitlines()
    assert code == 130 and len(lines) == 1, lines
    assert not (tmp_path / "run").exists()
