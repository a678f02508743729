"""``fracctl robust``: bad input (exit 2, nothing written), a small study with --json, resume,
failed samples (exit 3) and the missing-dask message."""

from __future__ import annotations

import json
import socket
import sys

import numpy as np
import pytest

from fracctl.cli import main
from fracctl.errors import ConfigError

SHORT = ["--set", "sim.duration=1.0", "--set", "sim.t_ss=0.5"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
@pytest.mark.parametrize(
    ("extra", "match"),
    [
        (["--samples", "0"], "--samples must be a positive integer; got 0"),
        (["--samples", "-4"], "--samples must be a positive integer; got -4"),
        (["--percent", "100"], r"--percent must be in [0, 100); got 100"),
        (["--percent", "-0.5"], r"--percent must be in [0, 100); got -0.5"),
        (["--set", "robot.motors.Rx=2"], "unknown scenario key 'robot.motors.Rx'"),
        (["--scheduler", "localhost"], "scheduler must be 'local' or tcp://HOST:PORT; got"),
        (["--workers", "0"], "--workers must be a positive integer; got 0"),
        (["--uncertainty", "UNC"], "unknown uncertain parameter 'motors.Rx'"),
        (["--scheduler", "tcp://127.0.0.1:PORT", "--connect-timeout", "1"],
         "cannot reach Dask scheduler at tcp://127.0.0.1:"),
    ],
)
def test_bad_input_exit_2_and_nothing_written(tmp_path, capsys, extra, match):
    unc = tmp_path / "unc.toml"
    unc.write_text('[uncertainty]\nparameters = ["motors.R"]\n[uncertainty."motors.Rx"]\n'
                   'percent = 5\n')
    extra = [x.replace("UNC", str(unc)).replace("PORT", str(_free_port())) for x in extra]
    out = tmp_path / "study"
    rc = main(["robust", "paper-sim2", "--out", str(out), "--no-progress", *extra])
    err = capsys.readouterr().err
    assert rc == 2
    assert match in err and err.count("\n") == 1
    assert not out.exists()


def test_resume_needs_a_study(tmp_path, capsys):
    assert main(["robust", "--resume", str(tmp_path)]) == 2
    assert "no study.json" in capsys.readouterr().err
    assert main(["robust"]) == 2
    assert "give a SCENARIO" in capsys.readouterr().err


@pytest.mark.slow
def test_small_study_json_and_resume(tmp_path, capsys):
    out = tmp_path / "mc"
    rc = main(["robust", "paper-sim2", "--samples", "6", "--percent", "5", "--seed", "3",
               "--workers", "1", "--out", str(out), "--json", "--no-progress", *SHORT])
    assert rc == 0
    data = json.loads(capsys.readouterr().out)
    assert data["samples"] == 6 and data["seed"] == 3
    assert data["summary"]["counts"]["ok"] + data["summary"]["counts"]["diverged"] == 6
    assert data["uncertainty"]["motors.R"] == {"distribution": "uniform", "percent": 5.0}
    assert "links.com" not in data["uncertainty"]["parameters"]  # --percent: default list
    for name in ("study.json", "samples.jsonl", "robust.json", "summary.md",
                 "metrics_hist.png", "worst_tracking.png"):
        assert (out / name).exists(), name
    first = (out / "samples.jsonl").read_text().splitlines()
    # extend the study by two samples; the first six are not simulated again
    rc = main(["robust", "--resume", str(out), "--samples", "8", "--json", "--no-progress",
               "--no-figures"])
    assert rc == 0
    data2 = json.loads(capsys.readouterr().out)
    assert data2["timings"]["simulated"] == 2 and data2["samples"] == 8
    lines = (out / "samples.jsonl").read_text().splitlines()
    assert lines[:6] == first and len(lines) == 8
    # the scenario is taken from the study: giving another one is an error
    assert main(["robust", "paper-sim1", "--resume", str(out)]) == 2


@pytest.mark.slow
def test_failed_samples_are_reported_exit_3(tmp_path, capsys):
    # link lengths sampled on [0.28, 0.40] m: part of the circle (reach 0.65 m) is out of reach
    unc = tmp_path / "unc.toml"
    unc.write_text('[uncertainty]\nparameters = ["links.length"]\n'
                   '[uncertainty."links.length"]\ndistribution = "range"\nlow = 0.28\n'
                   'high = 0.40\n')
    out = tmp_path / "mc"
    rc = main(["robust", "paper-sim2", "--samples", "6", "--uncertainty", str(unc),
               "--workers", "1", "--out", str(out), "--no-progress", "--no-figures", *SHORT])
    captured = capsys.readouterr()
    assert rc == 3
    assert "samples failed" in captured.err and f"--resume {out}" in captured.err
    recs = [json.loads(x) for x in (out / "samples.jsonl").read_text().splitlines()]
    assert len(recs) == 6
    reach = 0.35 * 2**0.5 + 0.15  # farthest point of the circle from the shoulder
    for r in recs:
        total = sum(r["parameters"]["links.length"])
        if abs(total - reach) < 1e-3:
            continue
        assert (r["status"] == "failed") == (total < reach), (total, r["status"])
        if r["status"] == "failed":
            assert "outside the workspace" in r["error"] and r["metrics"] == {}
    assert any(r["status"] == "failed" for r in recs)
    assert any(r["status"] == "ok" for r in recs)
    assert "## Failed samples" in (out / "summary.md").read_text()


def test_missing_dask_is_a_config_error(monkeypatch):
    from fracctl.execution import DaskExecutor

    monkeypatch.setitem(sys.modules, "distributed", None)  # as if not installed
    with pytest.raises(ConfigError, match=r"needs dask.distributed.*pip install 'fracctl\[dask\]'"):
        DaskExecutor("local").connect()


@pytest.mark.slow
def test_scenario_uncertainty_table_is_the_default(tmp_path, capsys):
    """A scenario TOML whose [uncertainty] varies only motors.R on a range: the study samples
    R in that range, nothing else, and each sample is the nominal plant with that R."""
    from fracctl.fjedr._scenario import load_scenario
    from fracctl.fjedr.simulation import simulate

    path = tmp_path / "r-only.toml"
    path.write_text(
        'base = "paper-sim2"\nname = "r-only"\n[sim]\nduration = 1.0\nt_ss = 0.5\n'
        '[uncertainty]\nparameters = ["motors.R"]\n'
        '[uncertainty."motors.R"]\ndistribution = "range"\nlow = 1.5\nhigh = 1.7\n'
    )
    out = tmp_path / "mc"
    rc = main(["robust", str(path), "--samples", "4", "--seed", "2", "--workers", "1",
               "--out", str(out), "--json", "--no-progress", "--no-figures"])
    assert rc == 0
    data = json.loads(capsys.readouterr().out)
    assert data["uncertainty"]["parameters"] == ["motors.R"]
    assert data["uncertainty"]["motors.R"] == {"distribution": "range", "low": 1.5, "high": 1.7}
    assert list(data["nominal"]) == ["motors.R"]
    recs = [json.loads(x) for x in (out / "samples.jsonl").read_text().splitlines()]
    assert len(recs) == 4
    values = np.array([r["parameters"]["motors.R"] for r in recs])
    assert np.all((values >= 1.5) & (values <= 1.7)) and len(np.unique(values)) == 8
    assert all(set(r["parameters"]) == {"motors.R"} for r in recs)
    # every other parameter is nominal: sample 0 is the scenario with only R replaced
    scenario = load_scenario(str(path))
    direct = simulate(scenario.with_overrides({"robot.motors.R": list(values[0])}),
                      signals=False, on_divergence="return").metrics
    assert recs[0]["metrics"]["itae"] == pytest.approx(direct["itae"], rel=1e-12)
