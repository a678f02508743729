"""Hardening table, resume family: damaged, truncated or foreign run directories handed to
``--resume`` give one line and exit 2; a history without its trailing newline is repaired;
a resume never replaces a better finished result with a worse one."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest
from _hardening import ROOT, Case, assert_clean, params

SHORT = ("--set", "sim.duration=0.05", "--set", "sim.t_ss=0.01")
TUNE = ("tune", "--no-figures", "--no-progress", *SHORT)
ROBUST = ("robust", "paper-sim2", "--no-figures", "--no-progress", *SHORT)
# a resume takes the scenario and its settings from the run directory
TUNE_R = ("tune", "--no-figures", "--no-progress")
ROBUST_R = ("robust", "--no-figures", "--no-progress")
_TEMPLATES: dict[str, Path] = {}


def _template(kind: str) -> Path:
    """A finished run (made once per process): tune --budget 6 or robust --samples 3."""
    if kind not in _TEMPLATES:
        root = Path(tempfile.mkdtemp(prefix=f"fracctl-{kind}-"))
        argv = (*TUNE, "--budget", "6") if kind == "tune" else (*ROBUST, "--samples", "3")
        subprocess.run([sys.executable, "-m", "fracctl", *argv, "--out", str(root / "run")],
                       env={**os.environ, "PYTHONPATH": str(ROOT)}, capture_output=True,
                       check=False, timeout=300)
        _TEMPLATES[kind] = root / "run"
    return _TEMPLATES[kind]


def _copy(kind: str, edit=None):
    def setup(tmp):
        shutil.copytree(_template(kind), tmp / "run")
        if edit is not None:
            edit(tmp / "run")

    return setup


def _replace_line(name: str, index: int, text: str):
    def edit(run):
        path = run / name
        lines = path.read_text().splitlines()
        lines[index] = text
        path.write_text("\n".join(lines) + "\n")

    return edit


def _write(name: str, text: str):
    return lambda run: (run / name).write_text(text)


def _strip_newline(name: str):
    def edit(run):
        path = run / name
        path.write_bytes(path.read_bytes().rstrip(b"\n"))

    return edit


def _lines_parse(name: str, again: tuple[str, ...]):
    """Every line of ``name`` is JSON, and a second resume accepts the file."""

    def check(res, tmp):
        for i, line in enumerate((tmp / "run" / name).read_text().splitlines()):
            try:
                json.loads(line)
            except ValueError:
                return f"line {i + 1} of {name} is not JSON: {line[:120]!r}"
        proc = subprocess.run([sys.executable, "-m", "fracctl", *again, "--resume",
                               str(tmp / "run")], env={**os.environ, "PYTHONPATH": str(ROOT)},
                              capture_output=True, text=True, timeout=300)
        if proc.returncode not in (0, 1):
            return f"the next resume exits {proc.returncode}: {proc.stderr.strip()[-200:]}"
        return None

    return check


def _unchanged(*names):
    def check(res, tmp):
        for name in names:
            now = (tmp / "run" / name).read_bytes()
            if now != (_template("tune") / name).read_bytes():
                return f"{name} was rewritten by a smaller resume"
        return None

    return check


HEADERS = {
    "list": "[1, 2, 3]",
    "string": '"str"',
    "bare-type": '{"type": "header"}',
    "empty-object": "{}",
    "scenario-number": '{"type": "header", "scenario": 5}',
    "scenario-bad": '{"type": "header", "scenario": {"name": "x", "sim": {"h": -1}}}',
    "space-bad": '{"type": "header", "space": {"parameters": 7}}',
    "not-json": "{not json",
    "null": "null",
}
STUDY = {
    "not-json": "{",
    "list": "[]",
    "string": '"x"',
    "empty": "",
    # the real manifest, edited by _study_edit
    "samples-text": None,
    "samples-negative": None,
    "samples-missing": None,
    "model-list": None,
}


def _study_edit(key):
    def edit(run):
        path = run / "study.json"
        data = json.loads(path.read_text())
        if key == "samples-missing":
            del data["samples"]
        elif key == "model-list":
            data["model"] = [1, 2]
        else:
            data["samples"] = "many" if key == "samples-text" else -5
        path.write_text(json.dumps(data))

    return edit


SAMPLE_LINES = {
    "garbage-middle": (0, "{garbage"),
    "list": (0, "[1, 2]"),
    "index-text": (0, '{"index": "x", "status": "ok"}'),
    "index-huge": (0, '{"index": 1000000000000, "status": "ok"}'),
    "no-index": (0, '{"status": "ok"}'),
    "number": (0, "5"),
}

CASES = [
    *[
        Case(f"tune-header-{name}", (*TUNE_R, "--budget", "8", "--resume", "{tmp}/run"),
             setup=_copy("tune", _replace_line("history.jsonl", 0, text)), max_s=10)
        for name, text in HEADERS.items()
    ],
    Case("tune-history-empty", (*TUNE_R, "--budget", "8", "--resume", "{tmp}/run"),
         setup=_copy("tune", _write("history.jsonl", ""))),
    Case("tune-history-binary", (*TUNE_R, "--budget", "8", "--resume", "{tmp}/run"),
         setup=_copy("tune", lambda run: (run / "history.jsonl").write_bytes(b"\xff\xfe\x00"))),
    Case("tune-record-garbage", (*TUNE_R, "--budget", "8", "--resume", "{tmp}/run"),
         setup=_copy("tune", _replace_line("history.jsonl", 1, "{garbage"))),
    Case("tune-record-list", (*TUNE_R, "--budget", "8", "--resume", "{tmp}/run"),
         setup=_copy("tune", _replace_line("history.jsonl", 1, "[1]")), codes=(0, 1, 2)),
    Case("tune-no-newline", (*TUNE_R, "--budget", "8", "--resume", "{tmp}/run"),
         setup=_copy("tune", _strip_newline("history.jsonl")), codes=(0, 1),
         check=_lines_parse("history.jsonl", (*TUNE_R, "--budget", "10"))),
    Case("tune-resume-smaller-budget", (*TUNE_R, "--budget", "2", "--resume", "{tmp}/run"),
         setup=_copy("tune"), codes=(0, 1, 2), check=_unchanged("tuning.json")),
    Case("tune-resume-missing", (*TUNE_R, "--resume", "{tmp}/nope")),
    Case("tune-resume-file", (*TUNE_R, "--resume", "{tmp}/f"),
         setup=lambda tmp: (tmp / "f").write_text("x") and None),
    *[
        Case(f"robust-study-{name}", (*ROBUST_R, "--samples", "4", "--resume", "{tmp}/run"),
             setup=_copy("robust", _write("study.json", text) if text is not None
                         else _study_edit(name)))
        for name, text in STUDY.items()
    ],
    *[
        Case(f"robust-samples-{name}", (*ROBUST_R, "--samples", "4", "--resume", "{tmp}/run"),
             setup=_copy("robust", _replace_line("samples.jsonl", i, text)),
             codes=(0, 2) if name in ("no-index",) else (2,))
        for name, (i, text) in SAMPLE_LINES.items()
    ],
    Case("robust-no-newline", (*ROBUST_R, "--samples", "4", "--resume", "{tmp}/run"),
         setup=_copy("robust", _strip_newline("samples.jsonl")), codes=(0,),
         check=_lines_parse("samples.jsonl", (*ROBUST_R, "--samples", "5"))),
    Case("robust-shrink", (*ROBUST_R, "--samples", "2", "--resume", "{tmp}/run"),
         setup=_copy("robust")),
    Case("robust-resume-missing", (*ROBUST_R, "--resume", "{tmp}/nope")),
]


@pytest.mark.parametrize("case", params(CASES))
def test_case(case, tmp_path):
    assert_clean(case, tmp_path)
