"""Hardening table, options family: no option is silently ignored, no message misleads.

Every option a kind of run cannot use is refused with exit 2 and the reason (the table
``fracctl.commands._options.TUNE_RULES``); ``--out`` follows one rule in simulate, tune and
robust (an explicit directory holding a run is refused, the default one is numbered); paths
given to ``--plant`` and ``--out`` that are not what they should be are named as such; a plant
no FO-PID loop can be tested for is refused before the search; a plant run is reproduced by
``fracctl simulate DIR/tuned.toml`` and says how to resume when interrupted.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from _hardening import ROOT, Case, assert_clean, default_sigint, params

G = "1/(s+1)"
TUNE_PLANT = ("tune", "--plant", G, "--budget", "2", "--no-figures", "--no-progress",
              "--out", "{tmp}/t")
TUNE_ROBOT = ("tune", "--budget", "2", "--no-figures", "--no-progress", "--out", "{tmp}/t")


def _says(*words: str, absent: tuple[str, ...] = ()):
    def check(res, tmp):
        for word in words:
            if word not in res.err:
                return f"the message does not say {word!r}: {res.err.strip()!r}"
        for word in absent:
            if word in res.err:
                return f"the message says {word!r}: {res.err.strip()!r}"
        return None

    return check


def _refused(flag: str, kind: str = "tune --plant"):
    return _says(f"{flag} does not apply to {kind}")


def _file(name: str, text: str = ""):
    def setup(tmp):
        path = tmp / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)

    return setup


def _fifo(tmp):
    os.mkfifo(tmp / "fifo")


def _dangling(tmp):
    os.symlink(tmp / "nowhere", tmp / "dang")


ROBOT = "tune of a scenario"
_PLANT_RULES = [
    ("--delta", "0.1"), ("--delta-full", "0.1"), ("--margin", "s"), ("--nominal", None),
    ("--risk", "max"), ("--plant-set", "sampled"), ("--plant-samples", "3"),
    ("--scheduler", "local"), ("--certify", "5"), ("--certify-seed", "5"),
]
_ROBOT_RULES = [
    ("--controller", "pid"), ("--horizon", "5"), ("--samples", "100"), ("--filter", "50"),
    ("--saturation", "10"), ("--plant-uncertainty", "coefficients=10"),
]

CASES = [
    *(Case(f"plant{flag}", (*TUNE_PLANT, flag, *([v] if v else [])), check=_refused(flag),
           max_s=3.0) for flag, v in _PLANT_RULES),
    Case("plant-set-override", (*TUNE_PLANT, "--set", "sim.duration=1"), check=_refused("--set")),
    Case("plant-scenario", ("tune", "paper-sim2", *TUNE_PLANT[1:]), check=_refused("SCENARIO")),
    Case("plant-certify-seed-negative", (*TUNE_PLANT, "--plant-uncertainty", "coefficients=5",
                                         "--certify-seed", "-5"),
         check=_says("certify_seed", "-5")),
    *(Case(f"robot{flag}", (*TUNE_ROBOT, flag, v), check=_refused(flag, ROBOT), max_s=3.0)
      for flag, v in _ROBOT_RULES),
    *(Case(f"out-empty-{cmd}", (*argv, "--out", ""), check=_says("--out", "directory name"))
      for cmd, argv in (("tune", TUNE_PLANT[:3]), ("simulate", ("simulate", "paper-sim2")),
                        ("robust", ("robust", "paper-sim2", "--samples", "2")))),
    Case("space-name-twice", (*TUNE_ROBOT, "--space", "kd,kp,kd"), check=_says("kd", "twice")),
    Case("space-bounds-twice", (*TUNE_ROBOT, "--space", "kd=1:2,kd=3:4"),
         check=_says("kd", "twice")),
    Case("plant-uncertainty-twice", (*TUNE_PLANT, "--plant-uncertainty",
                                     "coefficients=5,orders=1,coefficients=6"),
         check=_says("coefficients", "twice")),
    # paths that are not plant files, and a dangling --out
    Case("plant-directory", ("tune", "--plant", "{tmp}", "--budget", "2"),
         check=_says("is a directory", absent=("expected a number",))),
    Case("plant-fifo", ("tune", "--plant", "{tmp}/fifo", "--budget", "2"), setup=_fifo,
         check=_says("not a regular file"), max_s=3.0),
    Case("plant-missing-file", ("tune", "--plant", "{tmp}/gone.toml", "--budget", "2"),
         check=_says("no such plant file")),
    Case("plant-not-toml", ("tune", "--plant", "{tmp}/p.txt"), setup=_file("p.txt", "1/(s+1)"),
         check=_says("not a .toml plant file")),
    *(Case(f"out-dangling-{cmd}", (*argv, "--out", "{tmp}/dang"), setup=_dangling,
           check=_says("symbolic link", absent=("File exists",)))
      for cmd, argv in (("tune", TUNE_PLANT[:3]), ("simulate", ("simulate", "paper-sim2")),
                        ("robust", ("robust", "paper-sim2", "--samples", "2")))),
    # one rule for an existing --out: refused by every command, naming --resume where it exists
    Case("out-holds-simulate", ("simulate", "paper-sim2", "--no-figures", "--out", "{tmp}/o"),
         setup=_file("o/result.json", "{}"), check=_says("already holds a run", "another --out")),
    Case("out-holds-tune", (*TUNE_ROBOT[:-1], "{tmp}/o"), setup=_file("o/history.jsonl"),
         check=_says("already holds a run", "--resume")),
    Case("out-holds-tune-plant", (*TUNE_PLANT[:-1], "{tmp}/o"), setup=_file("o/history.jsonl"),
         check=_says("already holds a run", "--resume")),
    Case("out-holds-robust", ("robust", "paper-sim2", "--samples", "2", "--out", "{tmp}/o"),
         setup=_file("o/study.json", "{}"), check=_says("already holds a run", "--resume")),
    # plants no FO-PID loop of which the stability test decides: refused before the search
    Case("plant-pure-delay", (*TUNE_PLANT[:2], "exp(-1s)", *TUNE_PLANT[3:]),
         check=_says("pure delay", absent=("widen",)), max_s=3.0),
    Case("plant-biproper", (*TUNE_PLANT[:2], "(s+2)/(s+1)", *TUNE_PLANT[3:]),
         check=_says("biproper", "--filter", absent=("widen",)), max_s=3.0),
    Case("plant-biproper-delay", (*TUNE_PLANT[:2], "(s+2)/(s+1) exp(-0.1s)", "--controller",
                                  "pi-lambda", *TUNE_PLANT[3:]),
         check=_says("biproper", "neutral", absent=("widen",)), max_s=3.0),
    Case("plant-improper", (*TUNE_PLANT[:2], "s^2+1", *TUNE_PLANT[3:]),
         check=_says("improper", absent=("widen",)), max_s=3.0),
    # no internal class names and no multi-line numpy warnings on stderr (exit 2: the plant's
    # coefficient is refused up front, fracctl.limits.MAX_PLANT_COEFFICIENT)
    Case("plant-overflow-names-no-class", (*TUNE_PLANT[:2], "1e300/(s+1)", "--budget", "2",
                                           "--certify", "0", *TUNE_PLANT[5:]), codes=(1, 2),
         check=lambda res, tmp: _one_line(res) or _says(
             "overflow", absent=("ExecutorError", "Warning"))(res, tmp)),
    # a string where a URDF scenario wants one number per joint
    Case("urdf-per-joint-text", ("simulate", "{tmp}/u.toml", "--no-figures"),
         setup=_file("u.toml", 'base = "ur5-ts"\n[robot.motors]\nK = "abc"\n'),
         check=_says("robot.motors.K", "'abc'", absent=("['a', 'b', 'c']",))),
]


def _one_line(res) -> str | None:
    lines = [ln for ln in res.err.splitlines() if ln.strip()]
    return None if len(lines) == 1 else f"{len(lines)} lines on stderr: {res.err[-400:]!r}"


@pytest.mark.parametrize("case", params(CASES))
def test_case(case, tmp_path):
    assert_clean(case, tmp_path)


def _fracctl(*argv: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "fracctl", *argv], cwd=cwd, text=True,
                          capture_output=True, env={**os.environ, "PYTHONPATH": str(ROOT)},
                          timeout=300)


def test_simulate_of_a_plant_runs_tuned_toml_reproduces_its_metrics(tmp_path):
    run = _fracctl("tune", "--plant", "(s+2)/(s+1)", "--controller", "pi-lambda", "--budget",
                   "4", "--no-figures", "--no-progress", "--out", "t", cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    sim = _fracctl("simulate", "t/tuned.toml", "--out", "s", "--json", cwd=tmp_path)
    assert sim.returncode == 0, sim.stderr
    tuned = json.loads((tmp_path / "t" / "tuning.json").read_text())["comparison"]["tuned"]
    again = json.loads(sim.stdout)["metrics"]
    for key in ("itae", "iae", "overshoot", "u_peak"):
        assert again[key] == pytest.approx(tuned["metrics"][key], rel=1e-12), key
    assert {"t", "y", "u"} <= set(__import__("numpy").load(tmp_path / "s" / "signals.npz"))


def test_default_out_is_numbered_and_explicit_out_is_never_overwritten(tmp_path):
    plant = tmp_path / "p.toml"
    from fracctl.lti import LTIPlant

    LTIPlant("1/(s+1)", "pi-lambda", name="p").write(plant)
    for _ in range(2):
        res = _fracctl("simulate", str(plant), "--no-figures", cwd=tmp_path)
        assert res.returncode == 0, res.stderr
    assert (tmp_path / "fracctl-out" / "p" / "result.json").is_file()
    assert (tmp_path / "fracctl-out" / "p-2" / "result.json").is_file()


def test_ctrl_c_of_a_plant_run_names_its_resume_command(tmp_path):
    argv = [sys.executable, "-m", "fracctl", "tune", "--plant", "1/(0.8s^2.2+0.5s^0.9+1)",
            "--budget", "5000", "--workers", "1", "--no-figures", "--no-progress", "--out",
            str(tmp_path / "run")]
    proc = subprocess.Popen(argv, env={**os.environ, "PYTHONPATH": str(ROOT)},
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, preexec_fn=default_sigint)
    log = tmp_path / "run" / "history.jsonl"
    deadline = time.time() + 120
    while time.time() < deadline and proc.poll() is None:
        if log.exists() and log.read_text().count("\n") >= 3:
            break
        time.sleep(0.1)
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert proc.returncode == 130 and len(lines) == 1, err
    assert f"continue with: fracctl tune --resume {tmp_path / 'run'}" in lines[0]


def test_scheduler_local_is_one_executor_in_tune_and_robust():
    import argparse

    from fracctl.commands._common import cli_scheduler, robust_tuning_options
    from fracctl.execution import DaskExecutor, make_executor

    args = argparse.Namespace(nominal=False, risk=None, plant_set=None, plant_samples=None,
                              scheduler="local", certify_seed=None, certify=None)
    name = robust_tuning_options(args)["executor"]
    assert name == cli_scheduler("local") == "dask:local"
    ex = make_executor(name)  # what tune builds; robust --scheduler local builds DaskExecutor
    assert isinstance(ex, DaskExecutor) and ex.address == "local"
    assert cli_scheduler(None) is None and cli_scheduler("tcp://h:1") == "tcp://h:1"


def test_an_option_that_acts_is_not_refused():
    import argparse

    from fracctl.commands._options import TUNE_RULES, check_options

    args = argparse.Namespace(scenario=None, overrides=[], delta=None, delta_full=None,
                              margin=None, nominal=True, risk="max", plant_set=None,
                              plant_samples=3, scheduler="local", certify=10,
                              certify_seed=4, plant_uncertainty="coefficients=5")
    check_options(args, TUNE_RULES, "plant")  # all act with --plant-uncertainty
    args.plant_uncertainty = None
    args._plant_header = {"scenario": {"uncertainty": {"coefficients": 0.05}}}  # resumed
    check_options(args, TUNE_RULES, "plant")
