"""``fracctl check SCENARIO``: table, JSON, root map, exit codes."""

from __future__ import annotations

import json

import pytest

from fracctl.cli import main


def _json(capsys):
    return json.loads(capsys.readouterr().out)


@pytest.mark.slow
def test_check_json_and_outputs(tmp_path, capsys):
    rc = main(["check", "paper-sim1", "--json", "--out", str(tmp_path)])
    assert rc == 1  # the paper's own gains: poorly damped inner and flexible loops
    data = _json(capsys)
    assert data["scenario"] == "paper-sim1"
    inner = data["inner_loop"][0]
    em = inner["electromechanical"]["value"]
    # sampled at the scenario's h = 2e-4 s: 85 Hz, damping 0.057 (0.069 for a continuous law)
    assert data["h_s"] == 2e-4 and inner["h_s"] == 2e-4
    assert abs(complex(em["re"], em["im"])) / (2 * 3.14159265) == pytest.approx(85.3, abs=0.1)
    assert inner["electromechanical"]["damping"] == pytest.approx(0.0570, abs=5e-4)
    assert all(set(m) == {"re", "im"} for m in inner["modes"])
    assert len(inner["damping"]) == len(inner["modes"])
    true = data["true_loop"][0]
    assert true["polynomial"].startswith("12.98") and "s^1.8" in true["polynomial"]
    assert true["stability"]["verdict"] == "stable" and true["stability"]["sheets"] == 5
    root = min(true["roots_s"], key=lambda z: -z["im"])
    assert (root["re"], root["im"]) == (pytest.approx(-13.30, abs=0.01),
                                        pytest.approx(36.23, abs=0.01))
    assert data["paper_test"][0]["stability"]["verdict"] == "stable"
    assert not data["passed"] and data["warnings"]
    # files: the same JSON and a PNG root map
    assert json.loads((tmp_path / "check.json").read_text()) == data
    png = (tmp_path / "root_map.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000


def test_check_table_exact_motor_model_is_unstable(tmp_path, capsys):
    rc = main(["check", "paper-sim2", "--set", "controller.R_hat=1.6", "--out", str(tmp_path),
               "--no-plot"])
    out = capsys.readouterr().out
    assert rc == 1
    assert "inner loop UNSTABLE" in out and "although the paper's test passes" in out
    assert "full loop" in out and "unstable" in out
    assert not (tmp_path / "root_map.png").exists() and (tmp_path / "check.json").exists()


def test_check_passes_with_looser_thresholds(tmp_path, capsys):
    rc = main(["check", "paper-sim2", "--min-damping", "0.15", "--inner-min-damping", "0.05",
               "--out", str(tmp_path), "--no-plot"])
    assert rc == 0
    assert "all checks passed" in capsys.readouterr().out


@pytest.mark.parametrize(
    "argv, words",
    [
        (["check", "paper-sim2", "--min-damping", "2"], ["min_damping", "2"]),
        (["check", "no-such-scenario"], ["no-such-scenario"]),
        (["check", "paper-sim2", "--q", "0.1,x"], ["--q", "0.1,x"]),
        (["check", "paper-sim2", "--set", "controller.c1"], ["KEY=VALUE"]),
    ],
)
def test_check_bad_input_exit_2(argv, words, tmp_path, capsys):
    rc = main(argv + ["--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.count("\n") == 1 and "Traceback" not in err
    for word in words:
        assert word in err


def test_check_continuous_controller(tmp_path, capsys):
    rc = main(["check", "paper-sim1", "--continuous", "--json", "--no-plot", "--out",
               str(tmp_path)])
    data = _json(capsys)
    assert rc == 1 and data["h_s"] == 0.0
    em = data["inner_loop"][0]["electromechanical"]
    assert em["damping"] == pytest.approx(0.0693, abs=1e-4)  # c1 = 50, R_hat = 0.9 R
    assert abs(complex(em["value"]["re"], em["value"]["im"])) == pytest.approx(575.36, rel=1e-4)
