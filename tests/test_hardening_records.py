"""Hardening table, records family: what a run reads back from its directory is checked
(issue 27): a history line edited to status "weird", cost "abc" or a "feasible" cost of
-1e300 stops ``--resume`` (it became the tuned result of an exit-0 run); a dangling
``history.jsonl`` link in ``--out`` is not followed; a plant name with a newline or quotes
keeps the run's tuned.toml valid (and ``--resume`` working); a second ``tune --resume D``
while one runs is refused (D is locked)."""

from __future__ import annotations

import json
import subprocess
import sys
import time
import tomllib

import pytest
from _hardening import ROOT, Case, assert_clean, params

BASE = ("tune", "--plant", "1/(s+1)", "--budget", "6", "--certify", "0", "--no-figures",
        "--no-progress")
RESUME = ("tune", "--resume", "{tmp}/d", "--budget", "8", "--no-figures", "--no-progress")


def _run(tmp, *argv):
    import contextlib
    import io

    from fracctl.cli import main

    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        code = main([a.replace("{tmp}", str(tmp)) for a in argv])
    assert code == 0, code


def _tampered(edit):
    """A finished run in {tmp}/d whose last search record is changed by ``edit(record)``."""
    def setup(tmp):
        _run(tmp, *BASE, "--out", "{tmp}/d")
        path = tmp / "d" / "history.jsonl"
        lines = path.read_text().splitlines()
        idx = max(i for i, ln in enumerate(lines) if '"role": "search"' in ln)
        rec = json.loads(lines[idx])
        edit(rec)
        lines[idx] = json.dumps(rec)
        path.write_text("\n".join(lines) + "\n")

    return setup


def _set(**kv):
    return _tampered(lambda rec: rec.update(kv))


def _dangling(tmp):
    (tmp / "d").mkdir()
    (tmp / "d" / "history.jsonl").symlink_to(tmp / "outside.jsonl")


def _nothing_outside(res, tmp):
    return "the history was written through the link" if (tmp / "outside.jsonl").exists() \
        else None


def _odd_name(tmp):
    (tmp / "p.toml").write_text('[plant]\ntransfer_function = "1/(s+1)"\n'
                                'name = "line one\\nline \\"two\\" \\\\ end"\n')


def _tuned_toml_valid(res, tmp):
    data = tomllib.loads((tmp / "d" / "tuned.toml").read_text())
    name = json.dumps(data)
    if "line one\\nline \\\"two\\\"" not in name:
        return f"the plant's name did not survive: {name[:200]}"
    return None


def _odd_name_resume(tmp):
    _odd_name(tmp)
    _run(tmp, "tune", "--plant", "{tmp}/p.toml", *BASE[3:], "--out", "{tmp}/d")


_HOLDER: list[subprocess.Popen] = []


def _hold_lock(tmp):
    _run(tmp, *BASE, "--out", "{tmp}/d")
    code = ("import sys, time; from fracctl.tuning.history import run_lock; "
            "h = run_lock(sys.argv[1]); print('held', flush=True); time.sleep(60)")
    proc = subprocess.Popen([sys.executable, "-c", code, str(tmp / "d")], cwd=ROOT,
                            stdout=subprocess.PIPE, text=True)
    _HOLDER.append(proc)
    assert proc.stdout.readline().strip() == "held"


def _release_lock(tmp):
    while _HOLDER:
        proc = _HOLDER.pop()
        proc.kill()
        proc.wait(10)


def _locked(res, tmp):
    return None if "locked" in res.err else f"not refused as locked: {res.err!r}"


def _deep_history(tmp):
    _run(tmp, *BASE, "--out", "{tmp}/d")
    with open(tmp / "d" / "history.jsonl", "a") as fh:
        fh.write('{"type": "eval", "key": ' + "[" * 100_000 + "]" * 100_000 + "}\n")
        fh.write('{"type": "eval"}\n')


def _deep_tuning_json(tmp):
    _run(tmp, *BASE, "--out", "{tmp}/d")
    (tmp / "d" / "tuning.json").write_text("[" * 100_000 + "]" * 100_000)


def _zero_tuning_json(tmp):
    _run(tmp, *BASE, "--out", "{tmp}/d")
    (tmp / "d" / "tuning.json").unlink()
    (tmp / "d" / "tuning.json").symlink_to("/dev/zero")


def _deep_study(tmp):
    (tmp / "r").mkdir()
    (tmp / "r" / "study.json").write_text("[" * 100_000 + "]" * 100_000)


CASES = [
    Case("resume-deep-json-line", RESUME, setup=_deep_history),
    Case("resume-deep-tuning-json", RESUME, setup=_deep_tuning_json, codes=(0, 1)),
    Case("resume-tuning-json-dev-zero", RESUME, setup=_zero_tuning_json, codes=(0, 1),
         max_s=30.0),
    Case("robust-resume-deep-study-json", ("robust", "--resume", "{tmp}/r", "--no-figures",
                                           "--no-progress")),
    Case("resume-status-weird", RESUME, setup=_set(status="weird")),
    Case("resume-cost-abc", RESUME, setup=_set(cost="abc")),
    Case("resume-feasible-cost-1e300", RESUME, setup=_set(status="feasible", cost=-1e300)),
    Case("resume-feasible-cost-tiny", RESUME, setup=_set(status="feasible", cost=1e-12)),
    Case("resume-key-not-params", RESUME, setup=_tampered(
        lambda rec: rec["params"].update(kp=rec["params"]["kp"] * 2))),
    Case("resume-param-nan", RESUME, setup=_tampered(
        lambda rec: rec["params"].update(kp="nan"))),
    Case("resume-role-weird", RESUME, setup=_set(role="boss")),
    Case("out-dangling-history-link", (*BASE, "--out", "{tmp}/d"), setup=_dangling,
         check=_nothing_outside),
    Case("plant-name-newline", ("tune", "--plant", "{tmp}/p.toml", *BASE[3:], "--out",
                                "{tmp}/d"), setup=_odd_name, codes=(0, 1),
         check=_tuned_toml_valid),
    Case("plant-name-newline-resume", RESUME, setup=_odd_name_resume, codes=(0, 1)),
    Case("resume-while-locked", RESUME, setup=_hold_lock, teardown=_release_lock,
         check=_locked, max_s=10.0),
]


@pytest.mark.parametrize("case", params(CASES))
def test_case(case, tmp_path):
    assert_clean(case, tmp_path)


def test_a_clean_resume_still_runs(tmp_path):
    _run(tmp_path, *BASE, "--out", "{tmp}/d")
    t0 = time.perf_counter()
    _run(tmp_path, *RESUME)
    assert time.perf_counter() - t0 < 120
    lines = (tmp_path / "d" / "history.jsonl").read_text().splitlines()
    assert len(lines) >= 8
