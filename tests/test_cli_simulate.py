"""End-to-end tests of ``fracctl simulate`` (bad input, divergence, outputs, the paper's claims)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from _synthetic import make_result

from fracctl.cli import main
from fracctl.commands.simulate import default_out_dir, parse_overrides
from fracctl.errors import ConfigError, SimulationDiverged
from fracctl.fjedr import _plotting as plotting
from fracctl.fjedr import _report as report


def _run(argv, capsys):
    code = main(["simulate", *argv])
    out, err = capsys.readouterr()
    return code, out, err


def _one_line_error(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("fracctl simulate: error: ")
    return lines[0]


@pytest.fixture
def occupied(tmp_path):
    """An output directory holding an earlier file that a failed run must not touch (not a
    result.json: a directory holding a run is refused up front)."""
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("earlier")
    return out


def _untouched(out):
    assert [p.name for p in out.iterdir()] == ["notes.txt"]
    assert (out / "notes.txt").read_text() == "earlier"
    assert [p.name for p in out.parent.iterdir()] == [out.name]


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["paper-sim2", "--set", "controller.kd"], "--set expects KEY=VALUE"),
        (["paper-sim2", "--set", "=3"], "--set expects KEY=VALUE"),
        (["paper-sim2", "--set", "controller.nope=1"], "nope"),
        (["paper-sim2", "--set", "controller.kd=abc"], "controller.kd"),
        (["paper-sim9"], "unknown scenario 'paper-sim9'"),
        (["paper-sim2", "--dpi", "0"], "--dpi must be > 0; got 0"),
    ],
)
def test_bad_input_exits_2_and_leaves_out_untouched(argv, message, occupied, capsys):
    code, out, err = _run([*argv, "--out", str(occupied)], capsys)
    assert code == 2 and out == ""
    assert message in _one_line_error(err)
    _untouched(occupied)


def test_bad_toml_files_exit_2(tmp_path, occupied, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("name = \n[controller\n")
    code, _, err = _run([str(bad), "--out", str(occupied)], capsys)
    assert code == 2 and "not valid TOML" in _one_line_error(err)
    code, _, err = _run([str(tmp_path / "missing.toml"), "--out", str(occupied)], capsys)
    assert code == 2 and "cannot read scenario file" in _one_line_error(err)
    bad.unlink()
    _untouched(occupied)


def test_out_that_is_a_file_exits_2(tmp_path, capsys):
    target = tmp_path / "f"
    target.write_text("x")
    code, _, err = _run(["paper-sim2", "--out", str(target)], capsys)
    assert code == 2 and "--out must be a directory" in _one_line_error(err)
    assert target.read_text() == "x"


def test_parse_overrides_and_default_dir():
    assert parse_overrides(["controller.kd=80", " sim.h = 1e-4", "controller.kd=90"]) == {
        "controller.kd": "90", "sim.h": "1e-4"}
    with pytest.raises(ConfigError, match="got 'x'"):
        parse_overrides(["x"])
    assert str(default_out_dir("paper-sim1")) == "fracctl-out/paper-sim1"
    assert str(default_out_dir("my run/../x")) == "fracctl-out/my_run_.._x"


def test_divergence_exits_3_naming_time_and_state(tmp_path, monkeypatch, capsys):
    import fracctl.fjedr.simulation

    def diverging(scenario, **kw):
        raise SimulationDiverged("state became non-finite", time=1.25,
                                 state={"q": [math.nan, 0.1]})

    monkeypatch.setattr(fracctl.fjedr.simulation, "simulate", diverging)
    out = tmp_path / "run"
    code, stdout, err = _run(["paper-sim2", "--out", str(out)], capsys)
    line = _one_line_error(err)
    assert code == 3 and stdout == ""
    assert "t = 1.25 s" in line and "q = [nan, 0.1]" in line
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_diverged_metric_exits_3_without_writing(tmp_path, monkeypatch, capsys):
    import fracctl.fjedr.simulation

    monkeypatch.setattr(fracctl.fjedr.simulation, "simulate",
                        lambda scenario, **kw: make_result(n=201, diverged=True))
    out = tmp_path / "run"
    code, _, err = _run(["paper-sim1", "--out", str(out)], capsys)
    assert code == 3 and "diverged" in _one_line_error(err)
    assert list(tmp_path.iterdir()) == []


def test_json_output_equals_result_json_synthetic(tmp_path, monkeypatch, capsys):
    import fracctl.fjedr.simulation

    seen = {}

    def fake(scenario, **kw):
        seen["scenario"] = scenario
        return make_result(n=201)

    monkeypatch.setattr(fracctl.fjedr.simulation, "simulate", fake)
    out = tmp_path / "run"
    code, stdout, err = _run(["paper-sim1", "--out", str(out), "--json", "--no-figures",
                              "--set", "controller.kd=80"], capsys)
    assert code == 0, err
    assert seen["scenario"].controller.kd == 80.0  # --set went through with_overrides
    assert stdout == (out / "result.json").read_text()
    assert json.loads(stdout)["claims"][0]["ours"] == "7.17 cm"
    assert "`controller.kd=80`" in (out / "summary.md").read_text()


# ----------------------------------------------------------------------------------------------
# The real simulator: the paper's two simulations (about a second each once compiled)
# ----------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def sim_runs(tmp_path_factory):
    """Run ``fracctl simulate paper-sim1`` and ``paper-sim2 --json`` once for the module."""
    import contextlib
    import io

    runs = {}
    for name in ("paper-sim1", "paper-sim2"):
        out = tmp_path_factory.mktemp(name) / "out"
        buf, errbuf = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(errbuf):
            code = main(["simulate", name, "--out", str(out), "--json", "--no-progress",
                         "--dpi", "60"])
        runs[name] = (code, buf.getvalue(), errbuf.getvalue(), out)
    return runs


@pytest.mark.slow
@pytest.mark.parametrize("name", ["paper-sim1", "paper-sim2"])
def test_real_run_outputs(sim_runs, name):
    code, stdout, err, out = sim_runs[name]
    assert code == 0, err
    space = "joint" if name == "paper-sim1" else "task"
    expected = {f"{n}.png" for n in plotting.FIGURE_NAMES[space]} | set(report.OUTPUT_FILES)
    assert {p.name for p in out.iterdir()} == expected
    assert stdout == (out / "result.json").read_text()
    data = json.loads(stdout)
    assert {"scenario", "metrics", "stability", "timings", "claims"} <= set(data)
    for key in ("ts_error_max_ss_m", "js_error_max_ss_rad", "u_peak_V", "saturated_fraction",
                "chatter", "diverged", "v_demand_peak_V"):
        assert key in data["metrics"], key
    assert {"compile_s", "run_s", "total_s", "report_s"} <= set(data["timings"])
    assert data["scenario"]["name"] == name
    with np.load(out / "signals.npz") as z:
        n = z["t"].shape[0]
        assert z["X"].shape == (n, 2) and z["q"].shape == (n, 2) and z["u"].shape == (n, 2)
        # the error norm drawn in the figures agrees with the simulator's metric
        ss = z["t"] >= data["scenario"]["sim"]["t_ss"]
        e = plotting.error_norm(z, "task")[ss].max()
        assert e == pytest.approx(data["metrics"]["ts_error_max_ss_m"], rel=1e-6)
    md = (out / "summary.md").read_text()
    assert all(f"]({f})" in md for f in expected if f.endswith(".png"))


def test_paper_sim1_reproduces_the_claims(sim_runs):
    _, stdout, _, _ = sim_runs["paper-sim1"]
    data = json.loads(stdout)
    m = data["metrics"]
    assert 0.06 <= m["ts_error_max_ss_m"] <= 0.08
    assert m["js_error_max_ss_rad"] < 7e-3
    assert m["saturated_fraction_ss"] == 0.0
    # the matched initial state (notes section 3) leaves no start-up spike: the limiter is idle
    assert m["saturated_fraction"] == 0.0 and m["u_peak_V"] == m["v_demand_peak_V"] < 40.0
    assert [c["passed"] for c in data["claims"]] == [True] * len(data["claims"])


def test_paper_sim2_converges_to_millimetres(sim_runs):
    _, stdout, _, _ = sim_runs["paper-sim2"]
    data = json.loads(stdout)
    m = data["metrics"]
    assert m["ts_error_max_ss_m"] < 0.01 and not m["diverged"]
    assert m["saturated_fraction_ss"] == 0.0
    assert [c["passed"] for c in data["claims"]] == [True] * len(data["claims"])


def test_real_divergence_exits_3_and_writes_nothing(occupied, capsys):
    # a runaway bound below the holding current (about 7.5 A on joint 1) trips at the first step
    code, stdout, err = _run(["paper-sim2", "--out", str(occupied), "--no-progress",
                              "--set", "sim.current_bound=1"], capsys)
    line = _one_line_error(err)
    assert code == 3 and stdout == ""
    assert "diverged at t = " in line and "current = [" in line
    _untouched(occupied)
