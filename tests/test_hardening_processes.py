"""Hardening table, processes family: killing ``fracctl robust`` or ``fracctl tune`` leaves no
worker behind; Ctrl-C ends in exit 130 with one line that says how to resume."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from _hardening import ROOT, Case, alive, assert_clean, default_sigint, params

LONG = ("--set", "sim.duration=2", "--set", "sim.t_ss=1")
RUNS = {
    "robust": ("robust", "paper-sim2", "--samples", "400", "--workers", "2", "--batch-size",
               "1", "--no-figures", "--no-progress", *LONG),
    "tune": ("tune", "--budget", "400", "--workers", "2", "--no-figures", "--no-progress",
             *LONG),
}


def _children(pid: int) -> set[int]:
    """Every descendant of ``pid`` (from /proc)."""
    kids: dict[int, list[int]] = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:
            continue
        ppid = int(stat.rpartition(")")[2].split()[1])
        kids.setdefault(ppid, []).append(int(entry.name))
    out, todo = set(), [pid]
    while todo:
        for child in kids.get(todo.pop(), []):
            if child not in out:
                out.add(child)
                todo.append(child)
    return out


def _start(cmd: str, tmp: Path):
    argv = [sys.executable, "-m", "fracctl", *RUNS[cmd], "--out", str(tmp / "run")]
    proc = subprocess.Popen(argv, env={**os.environ, "PYTHONPATH": str(ROOT)},
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, preexec_fn=default_sigint)
    # wait until the workers run and a first result is on disk
    log = tmp / "run" / ("samples.jsonl" if cmd == "robust" else "history.jsonl")
    deadline = time.time() + 180
    while time.time() < deadline and proc.poll() is None:
        if log.exists() and log.stat().st_size > 0 and len(_children(proc.pid)) >= 2:
            break
        time.sleep(0.1)
    return proc


def _kill(cmd: str):
    def call(tmp):
        proc = _start(cmd, tmp)
        workers = _children(proc.pid)
        proc.kill()
        proc.wait()
        deadline = time.time() + 15
        while time.time() < deadline and any(alive(p) for p in workers):
            time.sleep(0.2)
        left = [p for p in workers if alive(p)]
        for p in left:  # do not leave them running after the test either
            os.kill(p, signal.SIGKILL)
        return {"workers": len(workers), "left": left}

    return call


def _no_survivor(res, tmp):
    v = res.value
    if not v["workers"]:
        return "no worker was running when the parent was killed"
    return f"{len(v['left'])} of {v['workers']} processes survived" if v["left"] else None


def _interrupt(cmd: str):
    def call(tmp):
        proc = _start(cmd, tmp)
        os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C reaches the whole process group
        try:
            out, err = proc.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            proc.kill()
            out, err = proc.communicate()
        return {"code": proc.returncode, "err": err, "tmp": str(tmp)}

    return call


def _hint(res, tmp):
    v = res.value
    lines = [ln for ln in v["err"].splitlines() if ln.strip()]
    if v["code"] != 130:
        return f"exit {v['code']}: {v['err'][-300:]!r}"
    if len(lines) != 1:
        return f"{len(lines)} lines on stderr: {v['err'][-300:]!r}"
    if f"--resume {tmp / 'run'}" not in lines[0]:
        return f"no --resume DIR hint: {lines[0]!r}"
    return None


CASES = [
    Case("sigkill-robust", api=_kill("robust"), codes=(0,), check=_no_survivor),
    Case("sigkill-tune", api=_kill("tune"), codes=(0,), check=_no_survivor),
    Case("sigint-robust", api=_interrupt("robust"), codes=(0,), check=_hint),
    Case("sigint-tune", api=_interrupt("tune"), codes=(0,), check=_hint),
]


@pytest.mark.parametrize("case", params(CASES))
def test_case(case, tmp_path):
    assert_clean(case, tmp_path)
