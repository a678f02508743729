"""FO-PID figures: the effort of an ideal derivative is drawn (band-limited, and said so), a
short tuned transient gets a zoom, each design keeps its colour, the history has the plant's
units."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.colors as mcolors  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from _tuning import flat_tune  # noqa: E402

from fracctl.figures import STARTING_COLOR, TUNED_COLOR  # noqa: E402
from fracctl.lti import (  # noqa: E402
    LTIPlant,  # noqa: E402
    plot_bode,
    plot_effort,
    plot_nyquist,
    plot_step,
)


@pytest.fixture(scope="module")
def runs():
    """A slow starting FO-PID and a fast tuned one (ideal derivatives: an improper effort)."""
    start = LTIPlant("1/(0.01s^1.5+1)", "fopid")
    fast = start.with_parameters({"kp": 5.0, "ki": 20.0, "lambda": 1.0, "kd": 0.05, "mu": 0.8})
    return {"starting gains": start.simulate(), "tuned gains": fast.simulate()}


def _colour(line) -> str:
    return mcolors.to_hex(line.get_color())


def test_an_ideal_derivatives_effort_is_drawn_band_limited_and_said_so(runs):
    assert not np.any(np.isfinite(runs["tuned gains"].u))  # C / (1 + C G) is improper
    fig = plot_effort(runs)
    ax = fig.axes[0]
    assert "band-limited" in ax.get_title() or "omega_f" in ax.get_title()
    for line in ax.get_lines():
        u = np.asarray(line.get_ydata(), dtype=float)
        assert u.size == runs["tuned gains"].t.size and np.all(np.isfinite(u))
        # an integrating loop with G(0) = 1 ends at the effort 1 / G(0) = 1 (closed form)
        assert u[-1] == pytest.approx(1.0, abs=0.02)
    plt.close(fig)


def test_a_short_tuned_transient_gets_a_zoom(runs):
    ts = runs["tuned gains"].metrics["settling_time"]
    assert ts < 0.1 * runs["tuned gains"].t[-1]
    fig = plot_step(runs)
    assert len(fig.axes) == 2
    assert fig.axes[1].get_xlim() == pytest.approx((0.0, 3 * ts))
    plt.close(fig)
    slow = {"starting gains": runs["starting gains"], "tuned gains": runs["starting gains"]}
    fig = plot_step(slow)  # a transient over most of the horizon: one panel
    assert len(fig.axes) == 1
    plt.close(fig)


def test_each_design_keeps_its_colour_in_every_figure(runs):
    for draw in (plot_step, plot_effort, plot_bode, plot_nyquist):
        fig = draw(runs)
        lines = [ln for ln in fig.axes[0].get_lines() if ln.get_label().endswith(
            tuple("0123456789")) or ":" in ln.get_label()]
        by_label = {ln.get_label().split(":")[0]: _colour(ln) for ln in lines}
        assert by_label["starting controller"] == mcolors.to_hex(STARTING_COLOR), draw.__name__
        assert by_label["tuned controller"] == mcolors.to_hex(TUNED_COLOR), draw.__name__
        plt.close(fig)


def test_the_history_of_a_plant_run_has_the_plants_units(tmp_path):

    plant = LTIPlant("1/(s+1)", "pi-lambda")
    result = flat_tune(plant=plant, budget=3, out=tmp_path / "t", certify=0, figures=False,
                          progress=False)
    fig = result.plot("history")
    label = fig.axes[0].get_ylabel()
    assert label.endswith("[s^2]") and "rad" not in label
    ref = [ln for ln in fig.axes[0].get_lines() if ln.get_label().startswith("starting")]
    assert ref and _colour(ref[0]) == mcolors.to_hex(STARTING_COLOR)
    plt.close(fig)
