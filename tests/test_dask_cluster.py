"""A real Dask cluster on 127.0.0.1: one ``dask scheduler`` and two ``dask worker`` processes
started here (no mocks).  A small robustness study of the paper's closed loop runs through them,
one worker is SIGKILLed after the first results arrive, and every sample must still complete
with exactly the local executor's results for the same seed."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

distributed = pytest.importorskip("distributed")

from fracctl.fjedr._robust_model import ScenarioModel  # noqa: E402
from fracctl.robustness import (  # noqa: E402
    DaskExecutor,
    FunctionModel,
    LocalExecutor,
    Uncertainty,
    robust,
)

pytestmark = pytest.mark.slow  # seconds per test (pytest -m 'not slow': the quick loop)

REPO = Path(__file__).resolve().parents[1]
STARTUP_TIMEOUT = 60.0


def _dask_command(kind: str) -> list[str]:
    exe = shutil.which("dask")
    if exe:
        return [exe, kind]
    return [sys.executable, "-m", f"distributed.cli.dask_{kind}"]


def _wait_for(predicate, timeout: float, what: str) -> None:
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        if predicate():
            return
        time.sleep(0.1)
    raise TimeoutError(f"timed out after {timeout:g} s waiting for {what}")


@pytest.fixture
def cluster(tmp_path):
    """Scheduler + two single-threaded workers (no nanny: a killed worker stays dead)."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(
        [str(REPO), str(REPO / "tests"), env.get("PYTHONPATH", "")]
    ).rstrip(os.pathsep)
    env["FRACCTL_CACHE"] = env.get("FRACCTL_CACHE", str(Path.home() / ".cache" / "fracctl"))
    sched_file = tmp_path / "scheduler.json"
    procs: list[subprocess.Popen] = []
    logs = []

    def start(args, name):
        log = open(tmp_path / f"{name}.log", "w")  # noqa: SIM115 - closed in the finalizer
        logs.append(log)
        p = subprocess.Popen(args, env=env, cwd=tmp_path, stdout=log, stderr=subprocess.STDOUT,
                             start_new_session=True)
        procs.append(p)
        return p

    try:
        start(_dask_command("scheduler") + ["--host", "127.0.0.1", "--port", "0",
                                            "--no-dashboard", "--scheduler-file",
                                            str(sched_file)], "scheduler")
        _wait_for(sched_file.exists, STARTUP_TIMEOUT, "the scheduler file")
        time.sleep(0.2)
        address = json.loads(sched_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        workers = [
            start(_dask_command("worker") + [address, "--nthreads", "1", "--no-nanny",
                                             "--host", "127.0.0.1", "--no-dashboard",
                                             "--name", f"w{i}", "--local-directory",
                                             str(tmp_path / f"w{i}")], f"worker{i}")
            for i in range(2)
        ]
        client = distributed.Client(address, timeout=10, set_as_default=False)
        try:
            _wait_for(lambda: len(client.scheduler_info()["workers"]) == 2, STARTUP_TIMEOUT,
                      "two workers")
        finally:
            client.close()
        yield {"address": address, "workers": workers, "dir": tmp_path}
    finally:
        # workers hold no state: kill them; then ask the scheduler to stop
        for p in procs[1:]:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
        if procs and procs[0].poll() is None:
            os.killpg(procs[0].pid, signal.SIGTERM)
        for p in procs:
            try:
                p.wait(timeout=5)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait(timeout=5)
        for log in logs:
            log.close()


SAMPLES = 120
SEED = 2026
SETTINGS = {"sim.duration": "1.0", "sim.t_ss": "0.5"}


def test_study_survives_a_killed_worker_and_matches_local(cluster, tmp_path):
    model = ScenarioModel.from_scenario("paper-sim2", overrides=SETTINGS)
    local = robust(model, 10.0, samples=SAMPLES, seed=SEED, executor=LocalExecutor(2),
                   batch_size=7, figures=False)

    out = tmp_path / "dask-study"
    victim = cluster["workers"][0]
    killed = threading.Event()
    done_at_kill: list[int] = []

    def kill_after_first_result():
        log = out / "samples.jsonl"
        t_end = time.monotonic() + 120
        while time.monotonic() < t_end:
            if log.exists() and log.read_text().count("\n") >= 1:
                os.kill(victim.pid, signal.SIGKILL)
                done_at_kill.append(log.read_text().count("\n"))
                killed.set()
                return
            time.sleep(0.005)

    killer = threading.Thread(target=kill_after_first_result, daemon=True)
    killer.start()
    ex = DaskExecutor(cluster["address"], connect_timeout=10)
    res = robust(model, 10.0, samples=SAMPLES, seed=SEED, executor=ex, batch_size=3, out=out,
                 figures=False)
    killer.join(timeout=5)
    assert killed.is_set(), "the worker must be killed while the study runs"
    assert done_at_kill[0] < SAMPLES // 2, f"killed too late: {done_at_kill[0]} samples done"
    victim.wait(timeout=10)
    assert victim.returncode == -signal.SIGKILL
    client = distributed.Client(cluster["address"], timeout=10, set_as_default=False)
    try:  # the scheduler saw the loss: one worker left
        assert len(client.scheduler_info()["workers"]) == 1
    finally:
        client.close()
    done_after = [json.loads(x)["index"] for x in (out / "samples.jsonl").read_text().splitlines()]
    assert sorted(done_after) == list(range(SAMPLES))
    assert [r["status"] for r in res.records] == [r["status"] for r in local.records]
    assert res.summary["counts"]["failed"] == 0
    # identical samples and identical simulation results on both executors
    assert res.records == local.records
    assert res.summary == local.summary


def slow_closed_form(p):
    """A closed form of the sampled parameters that takes 50 ms (to lose workers mid-study)."""
    import numpy as np

    time.sleep(0.05)
    return {"err": float(np.sum((np.asarray(p["R"]) / 1.6 - 1) ** 2))}


def test_losing_every_worker_reports_the_rest_failed_and_resume_completes(cluster, tmp_path):
    nominal = {"R": [1.6, 1.6]}
    model = FunctionModel("slow", nominal, slow_closed_form)
    unc = Uncertainty.uniform(10, ("R",))
    out = tmp_path / "lost"

    def kill_all():
        log = out / "samples.jsonl"
        t_end = time.monotonic() + 60
        while time.monotonic() < t_end:
            if log.exists() and log.stat().st_size > 0:
                for w in cluster["workers"]:
                    os.kill(w.pid, signal.SIGKILL)
                return
            time.sleep(0.01)

    killer = threading.Thread(target=kill_all, daemon=True)
    killer.start()
    ex = DaskExecutor(cluster["address"], connect_timeout=10, no_worker_timeout=2)
    res = robust(model, unc, samples=40, seed=3, executor=ex, batch_size=2, out=out,
                 figures=False)
    killer.join(timeout=5)
    counts = res.summary["counts"]
    assert counts["failed"] > 0 and counts["ok"] > 0 and counts["ok"] + counts["failed"] == 40
    assert all("no Dask worker connected for 2 s" in f["error"] for f in res.failed)
    # resume on the local executor: the failed samples are re-run, the result is complete
    done = robust(model, unc, samples=40, seed=3, executor="serial", resume=out,
                  figures=False)
    assert done.timings["simulated"] == counts["failed"]
    assert done.summary["counts"]["ok"] == 40
    for rec in done.records:
        r = np.asarray(rec["parameters"]["R"]) / 1.6
        assert rec["metrics"]["err"] == float(np.sum((r - 1) ** 2))
