"""Tests of fracctl.plotting on closed-form SimResult-shaped runs (tests/_synthetic.py)."""

from __future__ import annotations

import math
import os
import struct
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest
from _synthetic import (
    A_JS,
    B_JS,
    CENTRE,
    RADIUS,
    TAU_JS,
    V0,
    closed_form_metrics,
    make_result,
)

from fracctl._support.io import write_npz
from fracctl.errors import ConfigError, DimensionError
from fracctl.fjedr import _plotting as plotting

N = 2001  # 1e-2 s samples over 20 s: enough for the closed forms, cheap to draw


@pytest.fixture(scope="module")
def sim1():
    return make_result(n=N)


@pytest.fixture(scope="module")
def sim2():
    return make_result(name="paper-sim2", space="task", kappa=0.995, n=N)


def _lines(ax):
    return {line.get_label(): line for line in ax.get_lines()}


def test_error_norms_match_closed_forms(sim1):
    e_ts = plotting.error_norm(sim1, "task")
    xd_norm = np.hypot(sim1.signals["X_d"][:, 0], sim1.signals["X_d"][:, 1])
    np.testing.assert_allclose(e_ts, (1 / 0.9 - 1) * xd_norm, rtol=1e-12)
    e_js = plotting.error_norm(sim1, "joint")
    np.testing.assert_allclose(e_js, A_JS + B_JS * np.exp(-sim1.t / TAU_JS), rtol=1e-12)
    # the steady-state maximum of the task error is (1/kappa - 1)(|c| + r), reached at t = 11.25
    expected = (1 / 0.9 - 1) * (math.hypot(*CENTRE) + RADIUS)
    assert e_ts[sim1.t >= 5].max() == pytest.approx(expected, rel=1e-6)
    with pytest.raises(ConfigError, match="space must be 'task' or 'joint'; got 'cartesian'"):
        plotting.error_norm(sim1, "cartesian")


def test_plot_error_norms_single_run(sim1):
    fig = plotting.plot_error_norms(sim1, space="task")
    ax = fig.axes[0]
    expected_max = closed_form_metrics(0.9, 5.0, 40.0, 20.0)["ts_error_max_ss_m"]
    (label,) = [k for k in _lines(ax) if k.startswith("paper-sim1")]
    assert f"{expected_max:.3g} m" in label and "t >= 5 s" in label
    line = _lines(ax)[label]
    np.testing.assert_allclose(line.get_ydata(), plotting.error_norm(sim1, "task"))
    hlines = [ln for ln in ax.get_lines() if ln.get_linestyle() == ":" and
              np.ptp(ln.get_ydata()) == 0 and ln.get_ydata()[0] > 0]
    assert hlines and hlines[0].get_ydata()[0] == pytest.approx(expected_max, rel=1e-6)
    assert ax.get_xlabel() == "time [s]"
    assert ax.get_ylabel().endswith("[m]")
    assert ax.get_ylim()[0] == 0.0
    assert fig._suptitle.get_text().startswith("Norm of tracking error in task space")


def test_plot_error_norms_overlays_labelled_runs(sim1):
    other = make_result(n=N, kappa=0.95)
    fig = plotting.plot_error_norms({"paper gains": sim1, "tuned": other}, space="joint",
                                    t_ss=2.0, logy=True)
    ax = fig.axes[0]
    labels = [k for k in _lines(ax) if not k.startswith("_")]
    assert [lab.split(" (")[0] for lab in labels] == ["paper gains", "tuned"]
    expected = A_JS + B_JS * math.exp(-2.0 / TAU_JS)  # the decaying profile peaks at t_ss
    assert all(f"{expected:.3g} rad" in lab for lab in labels)
    assert ax.get_yscale() == "log"
    assert ax.get_ylabel().endswith("[rad]")


def test_plot_task_tracking_kinds(sim1):
    fig = plotting.plot_task_tracking(sim1, kind="path")
    (ax,) = fig.axes
    lines = _lines(ax)
    np.testing.assert_array_equal(lines["desired $X_d$"].get_xydata(), sim1.signals["X_d"])
    np.testing.assert_array_equal(lines["paper-sim1"].get_xydata(), sim1.signals["X"])
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("x [m]", "y [m]")
    assert ax.get_aspect() == 1.0
    fig = plotting.plot_task_tracking([sim1, sim1], kind="components", labels=["a", "b"])
    ax_x, ax_y = fig.axes
    assert (ax_x.get_ylabel(), ax_y.get_ylabel(), ax_y.get_xlabel()) == ("x [m]", "y [m]",
                                                                         "time [s]")
    np.testing.assert_array_equal(_lines(ax_y)["b"].get_ydata(), sim1.signals["X"][:, 1])
    assert len(plotting.plot_task_tracking(sim1).axes) == 3
    with pytest.raises(ConfigError, match="kind must be"):
        plotting.plot_task_tracking(sim1, kind="polar")


def test_plot_joint_tracking_one_panel_per_joint(sim1):
    fig = plotting.plot_joint_tracking(sim1)
    assert len(fig.axes) == 2
    for i, ax in enumerate(fig.axes):
        assert ax.get_ylabel() == f"$q_{i + 1}$ [rad]"
        np.testing.assert_array_equal(_lines(ax)["paper-sim1"].get_ydata(),
                                      sim1.signals["q"][:, i])
    assert fig.axes[-1].get_xlabel() == "time [s]"


def test_plot_voltages_limits(sim1):
    fig = plotting.plot_voltages(sim1)  # v_max from the scenario
    ax1 = fig.axes[0]
    limits = sorted(ln.get_ydata()[0] for ln in ax1.get_lines() if ln.get_linestyle() == "--")
    assert limits == [-40.0, 40.0]
    assert np.max(_lines(ax1)["paper-sim1"].get_ydata()) == 40.0  # the clipped start-up
    assert ax1.get_ylabel() == "$u_1$ [V]"
    fig = plotting.plot_voltages(sim1, v_max=24.0, show_demand=True)
    ax1 = fig.axes[0]
    assert ax1.get_ylim() == pytest.approx((-1.3 * 24.0, 1.3 * 24.0))
    assert np.max(_lines(ax1)["paper-sim1: demand v"].get_ydata()) == pytest.approx(V0)


def test_plot_voltage_demand_window_and_peak(sim1):
    fig = plotting.plot_voltage_demand(sim1, t_max=1.0)
    ax1 = fig.axes[0]
    (label,) = [k for k in _lines(ax1) if "demand" in k]
    assert f"peak {V0:.3g} V" in label
    assert np.max(_lines(ax1)[label].get_xdata()) <= 1.0
    assert ax1.get_yscale() == "symlog"


def _has_units(label: str) -> bool:
    return "[" in label and label.rstrip().endswith("]")


@pytest.mark.slow
@pytest.mark.parametrize("space", ["joint", "task"])
def test_paper_figures_names_titles_units(sim1, sim2, space):
    result = sim1 if space == "joint" else sim2
    figs = plotting.paper_figures(result)
    assert tuple(figs) == plotting.FIGURE_NAMES[space]
    for name, fig in figs.items():
        title = fig._suptitle.get_text()
        if name.startswith("fig"):
            num = int(name[3])
            assert title.startswith(f"Fig. {num}: {plotting.PAPER_FIGURES[num]}")
        assert result.scenario.name in title
        for ax in fig.axes:
            assert _has_units(ax.get_ylabel()), (name, ax.get_ylabel())
            assert ax.get_xlabel() == "" or _has_units(ax.get_xlabel())
        assert _has_units(fig.axes[-1].get_xlabel())


def test_save_figure_png_atomic(tmp_path, sim1):
    fig = plotting.plot_error_norms(sim1)
    path = plotting.save_figure(fig, tmp_path / "sub" / "e.png", dpi=50)
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = struct.unpack(">II", data[16:24])
    assert (width, height) == (round(8.0 * 50), round(4.8 * 50))
    assert [p.name for p in path.parent.iterdir()] == ["e.png"]  # no temporary left over
    with pytest.raises(ConfigError, match="figure format must be one of .*; got 'xyz'"):
        plotting.save_figure(fig, tmp_path / "e.xyz")
    with pytest.raises(ConfigError, match="needs a suffix"):
        plotting.save_figure(fig, tmp_path / "e")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sub"]


def test_runs_from_npz_and_labels(tmp_path, sim1):
    write_npz(tmp_path / "s.npz", t=sim1.t, **sim1.signals)
    with np.load(tmp_path / "s.npz") as data:
        np.testing.assert_array_equal(plotting.error_norm(data, "joint"),
                                      plotting.error_norm(sim1, "joint"))
        runs = plotting.as_runs([data, sim1, sim1])
    assert [r.label for r in runs] == ["run 1", "paper-sim1 #1", "paper-sim1 #2"]
    assert plotting.scenario_setting(sim1, "controller.v_max") == 40.0
    assert plotting.scenario_setting(sim1, "robot.R") == (1.6, 1.6)
    assert plotting.scenario_setting(sim1, "controller.nothing", "dflt") == "dflt"


def test_bad_runs_raise_named_errors(sim1):
    with pytest.raises(ConfigError, match=r"one entry per run \(1\); got 2"):
        plotting.as_runs(sim1, labels=["a", "b"])
    with pytest.raises(ConfigError, match="empty"):
        plotting.as_runs([])
    with pytest.raises(ConfigError, match="expected a SimResult"):
        plotting.as_runs(42)
    with pytest.raises(ConfigError, match="needs a 't' entry"):
        plotting.plot_joint_tracking([{"q": np.zeros((3, 2))}])
    no_v = {"t": sim1.t, "u": sim1.signals["u"]}
    with pytest.raises(ConfigError, match="has no signal 'v'; it has: u"):
        plotting.plot_voltage_demand(no_v)
    short = {"t": sim1.t, "q": sim1.signals["q"][:-1], "q_d": sim1.signals["q_d"]}
    with pytest.raises(DimensionError, match=rf"shape \({N}, n\); got \({N - 1}, 2\)"):
        plotting.plot_joint_tracking(short)
    three = {"t": sim1.t, "q": np.zeros((N, 3)), "q_d": np.zeros((N, 3))}
    with pytest.raises(DimensionError, match="same number of joints"):
        plotting.plot_joint_tracking([sim1, three])


@pytest.mark.slow
def test_lazy_matplotlib_and_no_pyplot():
    code = (
        "import sys; import fracctl.fjedr._plotting as p; assert 'matplotlib' not in sys.modules;"
        "import numpy as np; t = np.linspace(0, 1, 11); z = np.zeros((11, 2));"
        "f = p.plot_voltages({'t': t, 'u': z}, v_max=1.0); p.save_figure(f, sys.argv[1]);"
        "assert 'matplotlib.pyplot' not in sys.modules; print('ok')"
    )
    env = {k: v for k, v in os.environ.items() if k not in ("MPLBACKEND", "DISPLAY")}
    with tempfile.TemporaryDirectory() as tmp:
        out = subprocess.run([sys.executable, "-c", code, f"{tmp}/f.png"], capture_output=True,
                             text=True, timeout=60, env=env, cwd=str(Path(__file__).parents[1]))
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr


def test_plot_overview_panels(sim1):
    other = make_result(n=N, kappa=0.95)
    fig = plotting.plot_overview({"paper gains": sim1, "tuned": other})
    assert len(fig.axes) == 2 + 1 + 2  # path, TS error | JS error, u_1, u_2
    assert [ax.get_ylabel() for ax in fig.axes] == [
        "y [m]", r"$\|X_d - X\|$ [m]", r"$\|q_d - q\|$ [rad]", "$u_1$ [V]", "$u_2$ [V]"]
    ts = fig.axes[1]
    (tuned,) = [k for k in _lines(ts) if k.startswith("tuned")]
    assert f"{(1 / 0.95 - 1) * (math.hypot(*CENTRE) + RADIUS):.3g} m" in tuned
    assert fig._suptitle.get_text() == "Closed-loop overview"


def test_thin_minmax_keeps_extremes_and_ends():
    # a 170 Hz square-ish chatter burst on a slow sine: the envelope must keep every extreme
    t = np.linspace(0.0, 20.0, 100_001)
    y = 10 * np.sin(2 * np.pi * t / 10) + np.where((t > 3) & (t < 3.5),
                                                     5 * np.sign(np.sin(2 * np.pi * 170 * t)), 0)
    tt, yy = plotting.thin_minmax(t, y, 4000)
    assert len(tt) <= 4000 and tt[0] == 0.0 and tt[-1] == 20.0
    assert yy.max() == y.max() and yy.min() == y.min()
    burst = (tt > 3) & (tt < 3.5)
    assert yy[burst].max() == y[(t > 3) & (t < 3.5)].max()  # the burst is still drawn
    assert np.all(np.diff(tt) > 0)
    short_t, short_y = plotting.thin_minmax(t[:100], y[:100], 4000)
    assert short_t is not None and len(short_y) == 100
    # a long run is drawn thinned: the error-norm line has at most MAX_POINTS points
    long = {"t": t, "X": np.zeros((t.size, 2)), "X_d": np.stack([y, y], axis=1) * 1e-3}
    fig = plotting.plot_error_norms(long, t_ss=5.0)
    (line,) = [ln for ln in fig.axes[0].get_lines() if ln.get_label().startswith("run 1")]
    assert len(line.get_ydata()) <= plotting.MAX_POINTS
    expected = np.sqrt(2) * 1e-3 * np.abs(y[t >= 5]).max()
    assert f"{expected:.3g} m" in line.get_label()


def test_figure_problems_names_what_is_missing():
    from matplotlib.figure import Figure

    good = Figure()
    ax = good.subplots()
    ax.plot([0, 1])
    ax.set_title("t")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("u [V]")
    assert plotting.figure_problems(good) == []
    bad = Figure()
    ax = bad.subplots(1, 2, sharey=True)
    ax[0].set_ylabel("u [V]")  # shared y: the right panel needs no label of its own
    ax[1].set_xlabel("time")
    assert plotting.figure_problems(bad) == [
        "axes 1 (untitled): no title (axes title or figure suptitle)",
        "axes 1 (untitled): x label '' missing or has no [unit]",
        "axes 2 (untitled): no title (axes title or figure suptitle)",
        "axes 2 (untitled): x label 'time' missing or has no [unit]",
    ]


@pytest.mark.slow
@pytest.mark.parametrize("space", ["joint", "task"])
def test_every_paper_figure_passes_the_house_rule(sim1, sim2, space):
    result = sim1 if space == "joint" else sim2
    for name, fig in plotting.paper_figures(result).items():
        assert plotting.figure_problems(fig) == [], name


def test_thinned_path_keeps_every_extreme_of_both_coordinates():
    """The x-y path is thinned by the min/max envelope of each coordinate: a one-sample
    excursion in x or in y (a glitch a stride would skip) survives."""
    from fracctl.fjedr._plotting import MAX_POINTS, _path_indices

    n = 100_001
    a = np.linspace(0, 4 * np.pi, n)
    P = np.column_stack([np.cos(a), np.sin(a)])
    P[12_345, 0] = 3.0
    P[67_891, 1] = -2.5
    idx = _path_indices(P)
    assert idx.size <= MAX_POINTS + 2
    assert {12_345, 67_891} <= set(idx.tolist())
    for j in range(2):  # the extremes of each coordinate
        assert P[idx, j].max() == P[:, j].max() and P[idx, j].min() == P[:, j].min()
    assert np.array_equal(_path_indices(P[:3000]), np.arange(3000))  # short paths: every point


@pytest.mark.parametrize("space", ["joint", "task"])
def test_grid_layout_gives_the_axes_the_room_constrained_layout_gives(sim1, sim2, space,
                                                                     tmp_path):
    """place_grid lays out every paper figure without a text at the edge or overlapping, and
    leaves the axes at least 90 % of the area constrained layout (the independent method)
    gives them; the figure is drawn once and keeps its layout, in PNG and in SVG."""
    from fracctl.figures._layout import layout_problems, placed

    result = sim1 if space == "joint" else sim2
    for name, build in plotting.paper_figure_builders(result).items():
        fig = build()
        assert placed(fig), name
        plotting.save_figure(fig, tmp_path / f"{name}.svg")
        plotting.save_figure(fig, tmp_path / f"{name}.png")
        assert fig.get_layout_engine() is None, name  # no fallback needed
        fig.set_dpi(110)
        fig.draw(fig.canvas.get_renderer())
        assert layout_problems(fig, fig.canvas.get_renderer()) == [], name
        ours = sum(ax.get_position().width * ax.get_position().height for ax in fig.axes)
        ref = build()
        ref.set_layout_engine("constrained")
        ref.draw_without_rendering()
        theirs = sum(ax.get_position().width * ax.get_position().height for ax in ref.axes)
        assert ours >= 0.9 * theirs, (name, ours / theirs)


def test_layout_problems_and_the_constrained_fallback(tmp_path):
    """Tick labels wider than place_grid plans for run off the figure's edge: layout_problems
    names them and save_figure draws the figure again under constrained layout."""
    from matplotlib.layout_engine import ConstrainedLayoutEngine

    from fracctl.figures._layout import layout_problems

    t = np.linspace(0.0, 1.0, 11)
    wide = {"t": t, "u": np.stack([1.0e9 * t, -t], axis=1)}
    fig = plotting.plot_voltages(wide, v_max=1.0)
    ax = fig.axes[0]
    ax.ticklabel_format(axis="y", style="plain")  # "1000000000": wider than planned for
    fig.set_dpi(110)
    fig.draw(fig.canvas.get_renderer())
    problems = layout_problems(fig, fig.canvas.get_renderer())
    assert any("1000000000" in p and "edge" in p for p in problems), problems
    path = plotting.save_figure(fig, tmp_path / "f.png")
    assert isinstance(fig.get_layout_engine(), ConstrainedLayoutEngine)
    assert path.exists() and plotting.figure_problems(fig) == []
