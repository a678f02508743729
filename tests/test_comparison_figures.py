"""Comparison figures (fracctl.comparison) and the tuning convergence figure
(fracctl.tuning.figures): no curve hides another, and the drawn data are the runs' own."""

from __future__ import annotations

import numpy as np
import pytest

from fracctl.errors import ConfigError
from fracctl.fjedr import _plotting as plotting
from fracctl.fjedr._comparison import plot_tracking_comparison, plot_voltage_comparison
from fracctl.tuning.figures import plot_history


def _runs():
    t = np.linspace(0.0, 8.0, 8001)
    base = np.column_stack([10 + np.sin(t), -2 + 0.1 * np.cos(t)])
    bump = np.where(t < 0.2, 3.0 * np.exp(-t / 0.02), 0.0)  # differs only at start-up
    chatter = 0.5 * np.sign(np.sin(2 * np.pi * 85 * t))  # a busy curve
    xd = np.column_stack([0.35 + 0.15 * np.cos(t), 0.35 + 0.15 * np.sin(t)])
    smooth = {"t": t, "u": base, "X": xd + 1e-3, "X_d": xd}
    busy = {"t": t, "u": base + np.column_stack([bump, chatter]), "X": xd + 1e-4, "X_d": xd}
    return {"smooth": smooth, "busy": busy}, bump, chatter


def test_voltage_comparison_draws_whole_run_start_up_and_difference():
    runs, bump, chatter = _runs()
    fig = plot_voltage_comparison(runs, v_max=40.0, startup=0.3, t_ss=1.0)
    assert plotting.figure_problems(fig) == []
    axes = fig.axes
    assert len(axes) == 6  # 2 joints + difference, whole run | start-up
    zoom = axes[1]
    assert zoom.get_xlim() == pytest.approx((0.0, 0.3))
    assert axes[0].get_ylim() == zoom.get_ylim()  # the zoom shares the voltage axis
    diff_whole = axes[4]
    (d1, d2) = [ln for ln in diff_whole.get_lines() if ln.get_label().startswith("joint")]
    t = runs["smooth"]["t"]
    x1 = np.asarray(d1.get_xdata())
    assert np.allclose(d1.get_ydata(), np.interp(x1, t, bump), atol=1e-12)  # samples of t
    assert np.max(np.abs(d2.get_ydata())) == pytest.approx(0.5)
    # the busy run of joint 2 is drawn behind the smooth one
    lines = {ln.get_label(): ln for ln in axes[2].get_lines()}
    assert lines["busy"].get_zorder() < lines["smooth"].get_zorder()
    # +-40 V lies far outside 10 +- 4 V: no limit line squashes the curves
    assert not any("limit" in ln.get_label() for ln in axes[0].get_lines())


def test_comparison_needs_two_runs():
    runs, _, _ = _runs()
    with pytest.raises(ConfigError, match="at least 2 runs"):
        plot_voltage_comparison({"one": runs["smooth"]})


def test_tracking_comparison_has_a_log_error_axis():
    runs, _, _ = _runs()
    fig = plot_tracking_comparison(runs, t_ss=1.0)
    assert plotting.figure_problems(fig) == []
    assert fig.axes[1].get_yscale() == "log"


def test_log_error_axis_has_a_floor_two_decades_below_the_smallest_steady_state_max():
    runs, _, _ = _runs()
    for r in runs.values():  # both runs start on the path: an error of 1e-16 at t = 0
        r["X"] = r["X"].copy()
        r["X"][0] = r["X_d"][0] + 1e-16
    fig = plot_tracking_comparison(runs, t_ss=1.0)
    bottom, top = fig.axes[1].get_ylim()
    # steady-state maxima: sqrt(2) * 1e-3 and sqrt(2) * 1e-4 (offsets of 1e-3, 1e-4 on x and y)
    assert bottom == pytest.approx(np.sqrt(2) * 1e-4 * 1e-2, rel=1e-9)
    assert top > np.sqrt(2) * 1e-3
    assert plotting.figure_problems(fig) == []


def test_log_floor_skips_levels_that_are_not_positive_and_finite():
    from fracctl.figures._rules import log_floor

    assert log_floor([2e-3, 0.0, np.nan, np.inf, 5e-4], decades=3) == pytest.approx(5e-7)
    assert log_floor([0.0, np.nan]) is None


def _records():
    recs = [{"type": "header"},
            {"type": "eval", "role": "reference", "generation": -1, "status": "rejected",
             "objective": 0.4}]
    objs = [None, 0.9, 0.5, None, 0.7, 0.3, 2.0, None, 0.35, 0.1]
    status = ["rejected", "feasible", "feasible", "rejected", "infeasible", "feasible",
              "feasible", "rejected", "feasible", "feasible"]
    gens = [0, 0, 0, 1, 1, 1, 2, 2, 2, 3]
    for o, s, g in zip(objs, status, gens, strict=True):
        recs.append({"type": "eval", "role": "search", "generation": g, "status": s,
                     "objective": o})
    return recs


def test_history_figure_shows_best_so_far_rejections_and_the_start():
    fig = plot_history(_records(), objective="itae")
    assert plotting.figure_problems(fig) == []
    ax = fig.axes[0]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "feasible candidates (6)" in labels
    assert "simulated, a constraint broken (1)" in labels
    assert "rejected by the stability test, not simulated (3)" in labels
    assert "starting gains (0.4)" in labels
    best = next(ln for ln in ax.get_lines() if ln.get_label().startswith("best so far"))
    # running minimum of the feasible objectives, from the first feasible candidate (no. 2)
    assert list(best.get_xdata()) == [2, 3, 4, 5, 6, 7, 8, 9, 10]
    assert list(best.get_ydata()) == [0.9, 0.5, 0.5, 0.5, 0.3, 0.3, 0.3, 0.3, 0.1]
    assert ax.get_yscale() == "log"


def test_history_figure_refuses_an_empty_history():
    with pytest.raises(ConfigError, match="no candidates"):
        plot_history([{"type": "header"}])


def test_figures_of_a_tuning_run_pass_the_house_rule(tmp_path, monkeypatch):
    from fracctl.problem._registry import as_plant

    checked = {}
    save = plotting.save_figure

    def checking_save(fig, path, **kw):
        checked[path.name] = plotting.figure_problems(fig)
        return save(fig, path, **kw)

    monkeypatch.setattr(plotting, "save_figure", checking_save)
    runs, _, _ = _runs()
    plant = as_plant("paper-sim2")
    pair = plotting.as_runs({"paper gains": runs["smooth"], "tuned gains": runs["busy"]})
    files = plant.write_figures({r.label: r for r in pair}, tmp_path)
    assert set(files.values()) == {"error_norm.png", "voltages.png"}
    checking_save(plot_history(_records()), tmp_path / "history.png")
    assert checked == {"error_norm.png": [], "voltages.png": [], "history.png": []}
