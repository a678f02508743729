"""``fracctl stability``: the table, --json, exit codes, one-line errors."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from fracctl.cli import main


def test_table_of_eq57_and_exit_0(capsys):
    assert main(["stability", "70s^1.8+1400s+2000"]) == 0
    out = capsys.readouterr().out
    assert "m = 5 Riemann sheets" in out
    assert "w5,6      0.8842 ± 0.6303i         0.6193   0 principal" in out
    assert "w9       -1.0608                   3.1416" in out
    assert "verdict: stable" in out


def test_json_is_report_to_dict(capsys):
    assert main(["stability", "90s^1.6 + 1000*s + 2000", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["verdict"] == "stable" and d["stable"] is True and d["sheets"] == 5
    principal = [z for z, k in zip(d["roots"], d["root_sheet"], strict=True) if k == 0]
    assert sorted((round(z["re"], 4), round(z["im"], 4)) for z in principal) == [
        (0.9519, -0.6522),
        (0.9519, 0.6522),
    ]
    assert d["methods_agreed"] == ["riemann-sheet", "argument-principle"]


@pytest.mark.parametrize(
    ("poly", "verdict"),
    [("s^2.5 + 1", "unstable"), ("s^2 + s", "marginal"), ("s^(4/3) - s^(2/3) + 1", "marginal")],
)
def test_not_stable_exits_1(poly, verdict, capsys):
    assert main(["stability", poly, "--json"]) == 1
    assert json.loads(capsys.readouterr().out)["verdict"] == verdict


def test_inconclusive_exits_1(capsys):
    assert main(["stability", "s^2 + 3s + 2", "--residual-tol", "1e-30"]) == 1
    assert "verdict: inconclusive" in capsys.readouterr().out


def test_options_reach_check_stability(capsys):
    assert main(["stability", "70s^1.8+1400s+2000", "--sheets", "10", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["sheets"] == 10
    assert main(["stability", "70s^1.8+1400s+2000", "--method", "zero-tracking", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["method"] == "zero-tracking"


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["stability", ""], "polynomial is empty"),
        (["stability", "70s^1.8 + @"], "position 10"),
        (["stability", "s^-1 + 1"], "orders must be >= 0"),
        (["stability", "7"], "constant polynomial"),
        (["stability", "s+1", "--boundary-tol", "0"], "boundary_tol must be > 0"),
        (["stability", "s^1.8+1", "--sheets", "3"], "sheets = 3 is not a commensurate form"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(argv, match, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert match in err and len(err.strip().splitlines()) == 1
    assert "Traceback" not in err


def test_help_shows_an_example():
    proc = subprocess.run(
        [sys.executable, "-m", "fracctl", "stability", "--help"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 0
    assert 'fracctl stability "70s^1.8+1400s+2000"' in proc.stdout
    assert "exit codes: 0 stable" in proc.stdout


def test_leading_minus_after_double_dash(capsys):
    assert main(["stability", "--", "-s^2+3"]) == 1
    assert "verdict: unstable" in capsys.readouterr().out
