"""The progress reporter: plain lines off a terminal (timed by a fake clock), a bar on one."""

from __future__ import annotations

import io

import pytest

from fracctl._support.progress import BAR_FORMAT, MIN_BAR, ProgressReporter, format_duration


class Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


class Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_plain_lines_every_interval_with_counts_best_elapsed_and_eta():
    out, clock = io.StringIO(), Clock()
    rep = ProgressReporter(160, "tune paper-sim2", stream=out, interval=5.0, clock=clock)
    assert rep.mode == "lines"
    for _ in range(10):  # 10 units in 2 s: no line yet (interval 5 s)
        clock.t += 0.2
        rep.update()
    assert out.getvalue() == ""
    rep.set_best(0.012345, label="best itae")
    for _ in range(30):  # 30 more in 6 s: one line once 5 s have passed (at 25 units, 5 s)
        clock.t += 0.2
        rep.update()
    lines = out.getvalue().splitlines()
    assert lines == ["tune paper-sim2: 25/160 (16%), best itae 0.01235, elapsed 0:05, "
                     "ETA 0:27"]  # 25 units in 5 s: 5/s, 135 left
    rep.close()
    last = out.getvalue().splitlines()[-1]
    assert last == "tune paper-sim2: 40/160 (25%), best itae 0.01235, elapsed 0:08, ETA 0:24"
    rep.close()  # closing twice writes nothing more
    assert len(out.getvalue().splitlines()) == 2


def test_resumed_run_counts_rate_from_new_work_only():
    out, clock = io.StringIO(), Clock()
    with ProgressReporter(100, "robust", initial=60, stream=out, interval=1.0, clock=clock) as rep:
        clock.t += 10.0
        rep.update(20)  # 20 new in 10 s: 2/s, 20 left -> 10 s
    assert out.getvalue().splitlines() == ["robust: 80/100 (80%), elapsed 0:10, ETA 0:10"]


def test_finished_run_and_unknown_eta():
    out, clock = io.StringIO(), Clock()
    rep = ProgressReporter(4, "robust", stream=out, interval=0.0, clock=clock)
    assert rep.line() == "robust: 0/4 (0%), elapsed 0:00, ETA ?"
    clock.t += 3723
    rep.update(4)
    assert out.getvalue().splitlines() == ["robust: 4/4 (100%), elapsed 1:02:03, ETA 0:00"]


def test_disabled_writes_nothing_and_tty_gets_a_bar():
    out = io.StringIO()
    rep = ProgressReporter(10, "x", stream=out, enabled=False, interval=0.0)
    rep.update(10)
    rep.close()
    assert out.getvalue() == ""
    tty = Tty()
    rep = ProgressReporter(10, "tune paper-sim2", stream=tty)
    assert rep.mode == "bar"
    rep.set_best("0.0123 (paper 0.0456), 3 rejected", label="best itae")
    rep.update(5)
    rep.close()
    assert "5/10" in tty.getvalue()


@pytest.mark.parametrize("cols", [80, 70])
def test_bar_keeps_its_width_at_narrow_terminals(monkeypatch, cols):
    """The line tqdm draws at ``cols`` columns, with a long best-so-far text, still has a bar
    of at least MIN_BAR cells and fits the terminal."""
    import os

    from tqdm import tqdm

    monkeypatch.setattr("shutil.get_terminal_size",
                        lambda fallback=None: os.terminal_size((cols, 24)))
    rep = ProgressReporter(160, "tune paper-sim2", stream=Tty())
    rep.set_best("0.01234 (paper 0.04567), 12 rejected and a long tail of words", label="best")
    line = tqdm.format_meter(40, 160, 12.0, ncols=cols, prefix="tune paper-sim2",
                             bar_format=BAR_FORMAT, postfix=rep._postfix())
    rep.close()
    bar = line.split("|")[1]
    assert len(bar) >= MIN_BAR, line
    assert len(line) <= cols, line
    if cols >= 80:  # the best value stays in view at 80 columns
        assert "best 0.012" in line


def test_format_duration():
    assert [format_duration(s) for s in (0, 59.6, 61, 3600, float("inf"), -1)] == [
        "0:00", "1:00", "1:01", "1:00:00", "?", "?"]


def test_a_labelled_run_says_which_run_it_is():
    from fracctl._support.progress import labelled

    out, clock = io.StringIO(), Clock()
    with labelled("certify tuned"):
        rep = ProgressReporter(200, "robust", stream=out, interval=0.0, clock=clock)
    other = ProgressReporter(200, "robust", stream=out, interval=0.0, clock=clock)
    clock.t += 1.0
    rep.update(40)
    assert rep.line().startswith("robust [certify tuned]: 40/200")
    assert other.desc == "robust"  # outside the block: no label


def test_the_eta_follows_a_smoothed_rate_not_one_burst():
    from fracctl._support.progress import ETA_TIME_CONSTANT

    out, clock = io.StringIO(), Clock()
    rep = ProgressReporter(10_000, "robust", stream=out, interval=1e9, clock=clock)
    for _ in range(int(2 * ETA_TIME_CONSTANT)):  # 10 units/s for two time constants
        clock.t += 1.0
        rep.update(10)
    assert rep.line().endswith(f"ETA {format_duration((10_000 - rep.done) / 10.0)}")
    clock.t += 1.0
    rep.update(500)  # a batch of 500 lands at once: instant rate 500/s
    done = rep.done
    w = 1 - __import__("math").exp(-1.0 / ETA_TIME_CONSTANT)
    smoothed = 10.0 + w * (500.0 - 10.0)  # the exponential average's one step, by hand
    assert rep.line().endswith(f"ETA {format_duration((10_000 - done) / smoothed)}")
    assert (10_000 - done) / smoothed > 10 * (10_000 - done) / 500.0  # not the burst's rate
