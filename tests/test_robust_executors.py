"""Executors give the serial executor's records exactly: a process pool (also when one of its
processes dies mid-study) and a Dask LocalCluster; the evaluator is built once per worker."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
from _standins import KILL_MARKER, NOMINAL, metrics_of, slow_metrics

from fracctl.errors import ConfigError
from fracctl.execution import DaskExecutor, check_address
from fracctl.robustness import (
    FunctionModel,
    LocalExecutor,
    Uncertainty,
    robust,
    sample_parameters,
)

UNC = Uncertainty.uniform(10, tuple(NOMINAL))


def model():
    return FunctionModel("closed-form", NOMINAL, metrics_of)


def test_check_address():
    assert check_address("tcp://127.0.0.1:8786") == "tcp://127.0.0.1:8786"
    for bad in ("127.0.0.1:8786", "tcp://host", "http://h:1", "tcp://h:99999", 5):
        with pytest.raises(ConfigError, match="scheduler"):
            check_address(bad)


def test_process_pool_matches_serial_and_survives_a_dead_worker(tmp_path, monkeypatch):
    serial = robust(model(), UNC, samples=48, seed=9, executor="serial", figures=False)
    marker = tmp_path / "killed"
    monkeypatch.setenv(KILL_MARKER, str(marker))
    ex = LocalExecutor(2)
    res = robust(model(), UNC, samples=48, seed=9, executor=ex, batch_size=4,
                 out=tmp_path / "pool", figures=False)
    assert marker.exists(), "the test must really kill a worker process"
    assert ex.restarts >= 1
    assert res.records == serial.records  # bitwise equal, every sample accounted for
    assert res.summary == serial.summary
    assert [r["status"] for r in res.records] == ["ok"] * 48


def test_dask_local_cluster_matches_serial():
    serial = robust(model(), UNC, samples=30, seed=4, executor="serial", figures=False)
    ex = DaskExecutor("local", workers=2)
    res = robust(model(), UNC, samples=30, seed=4, executor=ex, batch_size=5, figures=False)
    assert res.records == serial.records
    assert res.executor["name"] == "dask" and res.executor["slots"] == 2


@pytest.mark.slow
def test_unreachable_scheduler_fails_fast_and_writes_nothing(tmp_path):
    import socket
    import time

    with socket.socket() as s:  # a free port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    out = tmp_path / "never"
    t0 = time.perf_counter()
    with pytest.raises(ConfigError, match=rf"cannot reach Dask scheduler at tcp://127.0.0.1:{port}"):
        robust(model(), UNC, samples=4, executor=DaskExecutor(f"tcp://127.0.0.1:{port}",
                                                              connect_timeout=2), out=out)
    assert time.perf_counter() - t0 < 15
    assert not out.exists()


STUDY_SCRIPT = """
import sys
sys.path[:0] = {paths!r}
from fracctl.robustness import FunctionModel, LocalExecutor, Uncertainty, robust
from _standins import NOMINAL, slow_metrics

if __name__ == "__main__":
    model = FunctionModel("slow", NOMINAL, slow_metrics)
    robust(model, Uncertainty.uniform(10, tuple(NOMINAL)), samples=40, seed=12,
           executor=LocalExecutor(2), batch_size=2, out={out!r}, figures=False)
"""


@pytest.mark.slow
def test_interrupted_study_resumes_to_the_uninterrupted_result(tmp_path):
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "study"
    script = tmp_path / "study.py"
    here = str(Path(__file__).resolve().parent)
    script.write_text(STUDY_SCRIPT.format(paths=[str(Path(here).parent), here], out=str(out)))
    errlog = open(tmp_path / "stderr.txt", "w")  # noqa: SIM115 - closed below
    proc = subprocess.Popen([sys.executable, str(script)], stderr=errlog,
                            start_new_session=True)
    log = out / "samples.jsonl"
    try:
        t_end = time.monotonic() + 60
        while time.monotonic() < t_end and not (log.exists() and log.stat().st_size > 0):
            time.sleep(0.02)
        os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C: the driver and its workers
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        errlog.close()
    assert proc.returncode != 0, (tmp_path / "stderr.txt").read_text()  # it was interrupted
    done = len(log.read_text().splitlines())
    assert 0 < done < 40
    assert not (out / "robust.json").exists()  # the summary is written only at the end
    model = FunctionModel("slow", NOMINAL, slow_metrics)
    unc = Uncertainty.uniform(10, tuple(NOMINAL))
    res = robust(model, unc, samples=40, seed=12, executor="serial", resume=out,
                 figures=False)
    assert res.timings["simulated"] == 40 - done
    for i, rec in enumerate(res.records):  # every sample: its own (seed, index) draw, once
        p = sample_parameters(unc, model.nominal(), 12, i)
        assert rec["index"] == i and rec["parameters"]["R"] == p["R"].tolist()
        assert rec["metrics"]["err"] == float(np.sum(np.log(p["R"] / 1.6) ** 2))
    assert sorted(json.loads(x)["index"] for x in log.read_text().splitlines()) == list(range(40))
    assert (out / "robust.json").exists()
