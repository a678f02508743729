"""Tests of fracctl.report on closed-form SimResult-shaped runs (tests/_synthetic.py)."""

from __future__ import annotations

import json
import math
import os
import re
import stat

import numpy as np
import pytest
from _synthetic import A_V, CENTRE, RADIUS, TAU_V, V0, make_result, with_scenario
from scipy.optimize import brentq

from fracctl.errors import ConfigError
from fracctl.figures import _save as figure_saving
from fracctl.fjedr import _plotting as plotting
from fracctl.fjedr import _report as report

N = 2001


def _kinematic_max(kappa: float) -> float:
    return (1 / kappa - 1) * (math.hypot(*CENTRE) + RADIUS)


def _verdicts(claims):
    return [c.passed for c in claims]


def test_sim1_claims_pass_and_fail_at_the_paper_thresholds():
    ok = report.paper_claims(make_result(n=N))
    assert _verdicts(ok) == [True] * 5
    assert ok[0].ours == f"{100 * _kinematic_max(0.9):.2f} cm" == "7.17 cm"
    # kappa = 0.85: (1/0.85 - 1)(|c| + r) = 11.4 cm, outside [6, 8] cm
    far = report.paper_claims(make_result(n=N, kappa=0.85))
    assert far[0].passed is False and far[0].ours == "11.38 cm"
    # kappa = 0.93: 4.9 cm, also outside
    assert report.paper_claims(make_result(n=N, kappa=0.93))[0].passed is False
    js = report.paper_claims(make_result(n=N, js_error_max_ss_rad=7.2e-3))
    assert _verdicts(js)[1] is False
    sat = report.paper_claims(make_result(n=N, saturated_fraction_ss=0.01, u_peak_ss_V=40.0))
    assert sat[2].passed is False and "peak |u| (ss) 40 V of 40 V" in sat[2].ours
    unstable = report.paper_claims(make_result(n=N, verdict="unstable"))
    assert unstable[3].passed is False and unstable[3].ours.startswith("unstable")
    chat = report.paper_claims(make_result(n=N, chatter=170.0))
    assert chat[4].passed is False and chat[4].ours == "170 reversals/s"
    limit = report.CHATTER_LIMIT_PER_S  # the one chatter limit (fracctl.metrics)
    assert report.paper_claims(make_result(n=N, chatter=limit - 0.1))[4].passed is True
    assert report.paper_claims(make_result(n=N, chatter=limit + 0.1))[4].passed is False


def test_missing_metric_is_not_a_pass():
    result = make_result(n=N)
    del result.metrics["js_error_max_ss_rad"]
    claims = report.paper_claims(result)
    assert claims[1].passed is None and "not reported" in claims[1].ours


def test_sim2_claims_and_other_scenarios():
    sim2 = make_result(name="paper-sim2", space="task", kappa=0.995, n=N)
    claims = report.paper_claims(sim2)
    assert _verdicts(claims) == [True] * 4
    assert claims[0].ours == f"{1000 * _kinematic_max(0.995):.2f} mm" == "3.24 mm"
    cm = make_result(name="paper-sim2", space="task", kappa=0.98, n=N)  # 13 mm: not mm-level
    assert report.paper_claims(cm)[0].passed is False
    div = make_result(name="paper-sim2", space="task", kappa=0.995, n=N, diverged=True)
    assert report.paper_claims(div)[0].passed is False
    assert report.paper_claims(with_scenario(sim2, name="my-robot")) == []


def _table_rows(md: str, header_start: str) -> list[list[str]]:
    lines = md.splitlines()
    i = next(k for k, line in enumerate(lines) if line.startswith(header_start))
    rows = []
    for line in lines[i:]:
        if not line.startswith("|"):
            break
        rows.append([c.strip() for c in re.split(r"(?<!\\)\|", line)[1:-1]])
    return rows


def test_summary_tables_are_well_formed_and_show_the_numbers():
    result = make_result(n=N)
    md = report.summary_markdown(result, overrides={"controller.kd": "80"})
    claims = _table_rows(md, "| claim |")
    assert all(len(r) == 5 for r in claims) and len(claims) == 2 + 5
    assert claims[2][3] == "7.17 cm" and claims[2][4] == "**pass**"
    metrics = _table_rows(md, "| metric |")
    assert all(len(r) == 4 for r in metrics)  # the |...| in descriptions are escaped
    values = {r[0].strip("`"): r[2] for r in metrics[2:]}
    assert float(values["ts_error_max_ss_m"]) == pytest.approx(_kinematic_max(0.9), rel=1e-3)
    assert values["diverged"] == "no" and values["chatter"] == "0.2"
    assert "`controller.kd=80`" in md
    assert "5 of 5 claims reproduced" in md
    assert "## Figures" not in md
    other = report.summary_markdown(with_scenario(result, name="custom"))
    assert "## The paper's claims" not in other and "## Metrics" in other


def test_notes_report_the_hidden_demand_with_its_window():
    result = make_result(n=N)
    md = report.summary_markdown(result)
    # the last sample with |v_1| > v_max: v_1 = V0 exp(-t/tau) + A sin(2 pi t) crosses 40 V at t*
    t_star = brentq(lambda t: V0 * math.exp(-t / TAU_V) + A_V * math.sin(2 * math.pi * t) - 40,
                    0.0, 0.2)
    h = result.t[1]
    last = math.floor(t_star / h) * h
    assert f"peaks at {V0:.4g} V against v_max = 40 V" in md
    assert f"between t = 0 s and {last:.4g} s" in md
    assert "WARNING" not in md
    warn = report.summary_markdown(make_result(n=N, chatter=170.0, saturated_fraction_ss=0.02))
    assert "WARNING: the applied voltage chatters (170 reversals/s)" in warn
    assert "at the limit for 2 % of the steady state" in warn


@pytest.mark.slow
def test_write_run_outputs(tmp_path):
    result = make_result(n=N)
    out = tmp_path / "run"
    paths = report.write_run(result, out, dpi=40)
    expected = {f"{n}.png" for n in plotting.FIGURE_NAMES["joint"]} | set(report.OUTPUT_FILES)
    assert set(paths) == expected
    assert {p.name for p in out.iterdir()} == expected
    assert [p.name for p in tmp_path.iterdir()] == ["run"]  # no staging directory left
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(out.stat().st_mode) == 0o777 & ~umask
    assert stat.S_IMODE((out / "result.json").stat().st_mode) == 0o666 & ~umask
    data = json.loads((out / "result.json").read_text())
    assert set(data) == {"scenario", "metrics", "stability", "timings", "claims"}
    assert data["metrics"]["ts_error_max_ss_m"] == result.metrics["ts_error_max_ss_m"]
    assert data["timings"]["compile_s"] == 0.5 and data["timings"]["report_s"] > 0
    assert [c["passed"] for c in data["claims"]] == [True] * 5
    assert data["stability"]["paper"]["roots"][0] == {"re": 0.8842, "im": 0.6303}
    with np.load(out / "signals.npz") as z:
        assert set(z.files) == {"t", *result.signals}
        np.testing.assert_array_equal(z["t"], result.t)
        np.testing.assert_array_equal(z["X"], result.signals["X"])
    md = (out / "summary.md").read_text()
    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", md)
    assert sorted(links) == sorted(f"{n}.png" for n in plotting.FIGURE_NAMES["joint"])
    assert all((out / link).is_file() for link in links)
    assert f"| `report_s` | {data['timings']['report_s']:.4g} |" in md


@pytest.mark.slow
def test_write_run_failure_leaves_out_dir_untouched(tmp_path, monkeypatch):
    result = make_result(n=N)
    calls = []

    def failing(fig, path, **kw):
        calls.append(path)
        if len(calls) == 3:
            raise OSError("disk full")
        return real(fig, path, **kw)

    real = figure_saving.save_figure
    monkeypatch.setattr(figure_saving, "save_figure", failing)
    with pytest.raises(OSError, match="disk full"):
        report.write_run(result, tmp_path / "new", dpi=30)
    assert list(tmp_path.iterdir()) == []  # neither the directory nor a staging area
    old = tmp_path / "old"
    old.mkdir()
    (old / "result.json").write_text("previous")
    calls.clear()
    with pytest.raises(OSError, match="disk full"):
        report.write_run(result, old, dpi=30)
    assert [p.name for p in tmp_path.iterdir()] == ["old"]
    assert [p.name for p in old.iterdir()] == ["result.json"]
    assert (old / "result.json").read_text() == "previous"


@pytest.mark.slow
def test_write_run_replaces_an_earlier_run(tmp_path):
    out = tmp_path / "run"
    report.write_run(make_result(n=N), out, dpi=30)
    (out / "my-notes.txt").write_text("keep me")
    sim2 = make_result(name="paper-sim2", space="task", kappa=0.995, n=N)
    report.write_run(sim2, out, dpi=30, figures=True)
    names = {p.name for p in out.iterdir()}
    assert names == ({f"{n}.png" for n in plotting.FIGURE_NAMES["task"]}
                     | set(report.OUTPUT_FILES) | {"my-notes.txt"})
    assert json.loads((out / "result.json").read_text())["scenario"]["name"] == "paper-sim2"
    report.write_run(sim2, out, figures=False)
    assert {p.name for p in out.iterdir()} == set(report.OUTPUT_FILES) | {"my-notes.txt"}
    assert "## Figures" not in (out / "summary.md").read_text()


def test_out_must_be_a_directory(tmp_path):
    target = tmp_path / "file"
    target.write_text("x")
    with pytest.raises(ConfigError, match="--out must be a directory"):
        report.write_run(make_result(n=N), target, figures=False)
    assert target.read_text() == "x" and [p.name for p in tmp_path.iterdir()] == ["file"]


def test_summary_layout_and_idle_limiter_note():
    md = report.summary_markdown(make_result(n=N, v_demand_peak_V=19.9),
                                 figures={"fig3_task_error_norm": "fig3_task_error_norm.png"})
    heads = ("## Key settings", "## The paper's claims", "## Metrics", "## Stability",
             "## Timings", "## Notes", "## Figures", "## All other settings")
    order = [md.index(h) for h in heads]
    assert order == sorted(order)
    assert "never engages: the unclipped demand peaks at 19.9 V < v_max = 40 V" in md
    key = md.split("## Key settings")[1].split("## The paper")[0]
    assert "`controller.kd` | 70 |" in key and "`sim.t_ss` | 5 |" in key
    assert "`robot.R` | [1.6, 1.6] |" in md.split("## All other settings")[1]
