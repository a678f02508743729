"""Hardening table, signals family: SIGTERM during ``simulate`` or ``tune`` stops the run as
Ctrl-C does (exit 143, one line, nothing half-written kept); the ``.NAME.PID.XXXX.partial``
staging directory a SIGKILL leaves (27-37 MB) is removed by the next run into that
directory's folder, and only when its process is gone (issue 27: SIGTERM exited -15 without a
message and the staging directories stayed forever)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from _hardening import ROOT, Case, alive, assert_clean, default_sigint, params

from fracctl.fjedr._report import clean_stale_staging

SIM = ("simulate", "paper-sim2")
TUNE = ("tune", "--budget", "400", "--workers", "2", "--no-figures", "--no-progress",
        "--set", "sim.duration=2", "--set", "sim.t_ss=1")


def _partials(tmp: Path) -> list[Path]:
    return sorted(tmp.glob(".o.*.partial"))


def _start(argv, tmp: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "fracctl", *argv, "--out", str(tmp / "o")],
                            env={**os.environ, "PYTHONPATH": str(ROOT)}, cwd=tmp,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, preexec_fn=default_sigint)


def _when(proc: subprocess.Popen, ready, limit: float = 180.0) -> bool:
    deadline = time.time() + limit
    while time.time() < deadline and proc.poll() is None:
        if ready():
            return True
        time.sleep(0.01)
    return False


def _signal_simulate(sig: int):
    def call(tmp):
        proc = _start(SIM, tmp)
        caught = _when(proc, lambda: bool(_partials(tmp)))
        if caught:
            os.kill(proc.pid, sig)
        out, err = proc.communicate(timeout=60)
        return {"caught": caught, "code": proc.returncode, "err": err,
                "left": [p.name for p in _partials(tmp)]}

    return call


def _terminated_cleanly(res, tmp):
    v = res.value
    if not v["caught"]:
        return "the run ended before its staging directory appeared"
    lines = [ln for ln in v["err"].splitlines() if ln.strip()]
    if v["code"] != 143 or len(lines) != 1 or "terminated" not in lines[0]:
        return f"exit {v['code']}: {v['err'][-300:]!r}"
    return f"staging left: {v['left']}" if v["left"] else None


def _killed_then_cleaned(res, tmp):
    v = res.value
    if not v["caught"]:
        return "the run ended before its staging directory appeared"
    if not v["left"]:
        return "SIGKILL left no staging directory (the test did not test the cleaning)"
    proc = subprocess.run([sys.executable, "-m", "fracctl", *SIM, "--no-figures", "--set",
                           "sim.duration=0.05", "--set", "sim.t_ss=0.01", "--out",
                           str(tmp / "o")], env={**os.environ, "PYTHONPATH": str(ROOT)},
                          cwd=tmp, capture_output=True, text=True, timeout=120)
    if proc.returncode != 0:
        return f"the next run failed: {proc.stderr[-300:]!r}"
    left = _partials(tmp)
    return f"the next run left {[p.name for p in left]}" if left else None


def _sigterm_tune(tmp):
    proc = _start(TUNE, tmp)
    log = tmp / "o" / "history.jsonl"
    _when(proc, lambda: log.exists() and log.stat().st_size > 0)
    os.kill(proc.pid, signal.SIGTERM)
    try:
        out, err = proc.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, err = proc.communicate()
    return {"code": proc.returncode, "err": err}


def _tune_hint(res, tmp):
    v = res.value
    lines = [ln for ln in v["err"].splitlines() if ln.strip()]
    if v["code"] != 143 or len(lines) != 1:
        return f"exit {v['code']}: {v['err'][-300:]!r}"
    return None if f"--resume {tmp / 'o'}" in lines[0] else f"no resume hint: {lines[0]!r}"


CASES = [
    Case("sigterm-simulate", api=_signal_simulate(signal.SIGTERM), codes=(0,),
         check=_terminated_cleanly, timeout=300),
    Case("sigkill-simulate-then-next-run", api=_signal_simulate(signal.SIGKILL), codes=(0,),
         check=_killed_then_cleaned, timeout=300),
    Case("sigterm-tune", api=_sigterm_tune, codes=(0,), check=_tune_hint, timeout=300),
]


@pytest.mark.parametrize("case", params(CASES))
def test_case(case, tmp_path):
    assert_clean(case, tmp_path)


def test_only_stale_staging_of_gone_processes_is_removed(tmp_path):
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()
    running = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        names = {
            "dead": f".o.{gone.pid}.ab12.partial",
            "running": f".o.{running.pid}.cd34.partial",
            "mine": f".o.{os.getpid()}.ef56.partial",
            "no-pid": ".o.xyz.partial",
            "other-name": f".other.{gone.pid}.gh78.partial",
        }
        for name in names.values():
            (tmp_path / name).mkdir()
            (tmp_path / name / "signals.npz").write_bytes(b"x" * 100)
        link = tmp_path / f".o.{gone.pid}.link.partial"
        link.symlink_to(tmp_path / names["running"])
        file = tmp_path / f".o.{gone.pid}.file.partial"
        file.write_text("x")
        assert not alive(gone.pid)
        removed = clean_stale_staging(tmp_path / "o")
        assert [p.name for p in removed] == [names["dead"]]
        for key in ("running", "mine", "no-pid", "other-name"):
            assert (tmp_path / names[key] / "signals.npz").exists(), key
        assert link.is_symlink() and file.exists()
    finally:
        running.kill()
        running.wait()
