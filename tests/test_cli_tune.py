"""``fracctl tune`` on the command line: exit codes, files, --resume, --json, Ctrl-C."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from fracctl._support.io import read_jsonl
from fracctl.cli import main

ROOT = Path(__file__).resolve().parents[1]
SHORT = ["--set", "sim.duration=2", "--set", "sim.t_ss=1"]
SPACE = ["--space", "kd=30:600,kp=300:5000,ki=500:5e4"]


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--budget", "0"], "budget must be >= 1"),
        (["--budget", "-2"], "budget must be >= 1"),
        (["--space", "kd=100:10"], "reversed"),
        (["--space", "kd=10:10"], "empty"),
        (["--space", "kq=1:2"], "unknown parameter"),
        (["--space", "kd=1"], "NAME=LO:HI"),
        (["--space", "kd=a:b"], "must be numbers"),
        (["--delta", "-0.1"], "delta"),
        (["paper-sim7"], "paper-sim7"),
        (["--set", "sim.nope=1"], "sim.nope"),
        (["--resume", "/nonexistent/dir"], "cannot resume"),
        (["--constraint", "u_peak_ss_V<3"], "METRIC<=LIMIT"),
        (["--constraint", "u_peak_ss_V<=high"], "must be a number"),
    ],
)
def test_bad_input_exits_2_with_one_line(argv, message, capsys, tmp_path):
    code = main(["tune", "--nominal", "--certify", "0",
                 "--out", str(tmp_path / "o"), "--no-progress", *argv])
    err = capsys.readouterr().err
    assert code == 2
    assert message in err and err.count("\n") == 1 and "Traceback" not in err


@pytest.mark.slow
def test_no_stable_candidate_exits_1_with_the_reason(capsys, tmp_path):
    out = tmp_path / "o"
    code = main(["tune", "--nominal", "--certify", "0",
                 "--budget", "5", "--delta", "1.5", "--out", str(out), "--no-progress",
                 "--no-figures", *SHORT, *SPACE])
    err = capsys.readouterr().err
    assert code == 1 and "no stable candidate" in err
    assert json.loads((out / "tuning.json").read_text())["status"] == "infeasible"


@pytest.mark.slow
def test_tune_json_resume_and_simulate_reproduces(capsys, tmp_path):
    out = tmp_path / "run"
    code = main(["tune", "--nominal", "--certify", "0",
                 "paper-sim2", "--budget", "16", "--seed", "4", "--out", str(out),
                 "--json", "--no-progress", "--no-figures", *SHORT, *SPACE])
    assert code == 0
    data = json.loads(capsys.readouterr().out)
    assert data["status"] == "completed" and data["counts"]["evaluated"] == 16
    assert data["comparison"]["tuned"]["feasible"] is True
    assert json.loads((out / "tuning.json").read_text())["params"] == data["params"]

    # `fracctl simulate DIR/tuned.toml`, in a fresh process as a user runs it, gives the
    # reported metrics exactly
    sim_out = tmp_path / "sim"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(ROOT), os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.run(
        [sys.executable, "-m", "fracctl", "simulate", str(out / "tuned.toml"), "--out",
         str(sim_out), "--json", "--no-figures"],
        capture_output=True, text=True, env=env, cwd=tmp_path, timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    sim = json.loads(proc.stdout)
    reported = data["comparison"]["tuned"]["metrics"]
    assert sim["metrics"] == reported  # every metric, bit for bit

    # --resume with a larger budget: the 16 candidates come from the history
    code = main(["tune", "--nominal", "--certify", "0",
                 "--resume", str(out), "--budget", "24", "--no-progress",
                 "--no-figures"])
    text = capsys.readouterr().out
    assert code == 0 and "16 from the history" in text and "tuned gains" in text
    recs = read_jsonl(out / "history.jsonl")
    assert len(recs) == 1 + 1 + 24  # header, reference, 24 distinct candidates
    assert len({r["key"] for r in recs[1:]}) == 25


@pytest.mark.slow
def test_ctrl_c_exits_130_and_keeps_the_history(monkeypatch, capsys, tmp_path):
    from fracctl.tuning import evaluate

    calls = {"n": 0}
    real = evaluate.BatchEvaluator.__call__

    def interrupted(self, cands):
        calls["n"] += 1
        if calls["n"] > 2:
            raise KeyboardInterrupt
        return real(self, cands)

    monkeypatch.setattr(evaluate.BatchEvaluator, "__call__", interrupted)
    out = tmp_path / "run"
    code = main(["tune", "--nominal", "--certify", "0",
                 "--budget", "40", "--out", str(out), "--no-progress", "--no-figures",
                 *SHORT, *SPACE])
    assert code == 130 and "interrupted" in capsys.readouterr().err
    data = json.loads((out / "tuning.json").read_text())
    assert data["status"] == "interrupted"
    recs = read_jsonl(out / "history.jsonl")
    assert recs[0]["type"] == "header" and len(recs) > 2


def test_a_constraint_nobody_meets_exits_1_naming_it(capsys, tmp_path):
    # holding the arm against gravity needs about 13 V (notes section 3): 10 V is impossible
    code = main(["tune", "--nominal", "--certify", "0",
                 "--budget", "6", "--out", str(tmp_path / "o"), "--no-progress",
                 "--no-figures", "--constraint", "u_peak_ss_V<=10", *SHORT, *SPACE])
    err = capsys.readouterr().err
    assert code == 1 and "no feasible candidate" in err and "u_peak_ss_V <= 10" in err


def test_default_directory_never_overwrites_an_earlier_run(monkeypatch, tmp_path):
    from fracctl.commands._common import DEFAULT_OUT_PARENT, fresh_default_dir

    monkeypatch.chdir(tmp_path)
    base = DEFAULT_OUT_PARENT / "tune-paper-sim2"
    assert fresh_default_dir(base) == base
    (tmp_path / base).mkdir(parents=True)
    (tmp_path / base / "history.jsonl").write_text("{}\n")
    assert fresh_default_dir(base) == base.with_name("tune-paper-sim2-2")
