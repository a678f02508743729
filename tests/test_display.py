"""What a user sees: short reprs and HTML tables, the files a command lists, the starting gains'
name, and scenarios written with the decimals they mean (fracctl._display, commands._common)."""

from __future__ import annotations

import dataclasses
import re
import time

import numpy as np
import pytest

import fracctl
from fracctl.commands._common import snapshot, written_line
from fracctl.fjedr.simulation import SimResult
from fracctl.tuning.result import TuningResult, comparison_table, starting_label


def test_scenario_repr_is_one_short_line_with_the_gains():
    sc = fracctl.load_scenario("paper-sim1")
    text = repr(sc)
    assert text == ("Scenario('paper-sim1': joint space, 2 joints, kd=70, kp=1400, ki=2000, "
                    "gamma=0.8, c1=50, h=0.0002 s, 20 s)")
    html = sc._repr_html_()
    assert html.startswith("<table>") and "controller.kd" in html
    assert "<td style='text-align:left'>70<" in html


def test_stability_report_repr_and_root_table():
    rep = fracctl.check_stability("70s^1.8+1400s+2000")
    assert repr(rep) == "StabilityReport('70s^1.8 + 1400s + 2000': stable, m=5, margin 0.3051 rad)"
    html = rep._repr_html_()
    assert html.count("<tr>") == 1 + 9  # header + the nine roots of eq (57)
    assert "0.8842 + 0.6303i" in html and "principal" in html


def _sim_result():
    sc = fracctl.load_scenario("paper-sim1")
    t = np.linspace(0.0, 20.0, 5)
    metrics = {"ts_error_max_ss_m": 0.070846, "js_error_max_ss_rad": 0.0064326,
               "u_peak_V": 19.937, "chatter": 0.2, "diverged": False,
               "chatter_per_joint": [0.2, 0.0]}
    return SimResult(sc, t, {"u": np.zeros((5, 2))}, metrics,
                     fracctl.check_stability("70s^1.8+1400s+2000"))


def test_simresult_repr_names_the_key_metrics():
    res = _sim_result()
    assert repr(res) == ("SimResult('paper-sim1', 20 s, ts_error_max_ss_m=0.07085, "
                         "js_error_max_ss_rad=0.006433, u_peak_V=19.94, chatter=0.2, "
                         "outer loop stable)")
    html = res._repr_html_()
    assert "ts_error_max_ss_m" in html and "<td style='text-align:left'>m<" in html
    assert "chatter_per_joint" not in html  # lists stay out of the table


def _tuning_result(reference):
    row = {"gains": {"kd": 90.0, "kp": 1000.0}, "metrics": {"itae": 0.41}, "feasible": False}
    tuned = {"gains": {"kd": 812.2, "kp": 343.2}, "metrics": {"itae": 0.0045}, "feasible": True}
    return TuningResult(scenario=reference, reference_scenario=reference,
                        params={"kd": 812.2, "kp": 343.2}, gains={}, ratio=0.0045 / 0.41,
                        comparison={"paper": row, "tuned": tuned}, status="completed",
                        counts={"evaluated": 480}, settings={}, timings={})


def test_starting_gains_are_the_papers_only_for_a_paper_scenario():
    paper = fracctl.load_scenario("paper-sim2")
    assert starting_label(paper) == "paper gains"
    assert starting_label(paper.with_overrides({"sim.duration": 10})) == "paper gains"
    assert starting_label(paper.with_overrides({"controller.kd": 80})) == "starting gains"
    assert starting_label(dataclasses.replace(paper, name="my-robot")) == "starting gains"
    assert starting_label(object()) == "starting gains"
    res = _tuning_result(paper.with_overrides({"controller.kd": 80}))
    assert res.table().splitlines()[0].split() == ["starting", "gains", "tuned", "gains"]
    assert "starting gains" in res._repr_html_()
    assert repr(res) == ("TuningResult('paper-sim2', completed, tuned/starting objective "
                         "0.01098, kd=812.2, kp=343.2, 480 candidates)")
    assert comparison_table(res.comparison, starting="paper gains").startswith("  ")


def test_written_line_lists_exactly_the_files_a_run_wrote(tmp_path):
    (tmp_path / "old.txt").write_text("left by an earlier run")
    before = snapshot(tmp_path)
    time.sleep(0.01)
    (tmp_path / "b.png").write_bytes(b"x")
    (tmp_path / "a.json").write_text("{}")
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "c.npz").write_bytes(b"y")
    assert written_line(tmp_path, before) == f"wrote {tmp_path}/: a.json, b.png, sub/c.npz"
    assert written_line(tmp_path) == f"wrote {tmp_path}/: a.json, b.png, old.txt, sub/c.npz"
    assert snapshot(tmp_path / "missing") == {}


@pytest.mark.parametrize("name", ["paper-sim1", "paper-sim2"])
def test_scenario_toml_holds_the_decimals_the_paper_means(name, tmp_path):
    sc = fracctl.load_scenario(name)
    path = sc.to_toml(tmp_path / "s.toml")
    text = path.read_text()
    assert "1.44" in text and "1.4400000000000002" not in text  # R_hat = 0.9 R
    long_floats = [f for f in re.findall(r"\d+\.\d+(?:e[-+]?\d+)?", text)
                   if len(f.split("e")[0].replace(".", "").strip("0")) > 12]
    assert long_floats == []
    assert fracctl.load_scenario(path) == sc  # and it round-trips exactly
