"""The error hierarchy, the shared validators and atomic output."""

from __future__ import annotations

import json

import numpy as np
import pytest

from fracctl import errors
from fracctl._support import io
from fracctl._support import validate as v


@pytest.mark.parametrize(
    ("cls", "builtin", "code"),
    [
        (errors.ParseError, ValueError, 2),
        (errors.OrderError, ValueError, 2),
        (errors.CommensurateOrderError, ValueError, 2),
        (errors.ConfigError, ValueError, 2),
        (errors.DimensionError, ValueError, 2),
        (errors.SimulationDiverged, RuntimeError, 3),
        (errors.TuningError, RuntimeError, 1),
        (errors.ExecutorError, RuntimeError, 3),
    ],
)
def test_hierarchy(cls, builtin, code):
    assert issubclass(cls, errors.FracctlError)
    assert issubclass(cls, builtin)
    assert cls.exit_code == code


def test_parse_error_points_at_character():
    err = errors.ParseError("unexpected '#'", text="70s^1.8#", position=7)
    assert "position 7" in str(err)
    assert err.caret().splitlines()[1] == " " * 7 + "^"


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: v.real("kp", "abc"), "kp must be a real number; got 'abc'"),
        (lambda: v.real("kp", True), "kp must be a real number"),
        (lambda: v.real("kp", float("nan")), "kp must be finite"),
        (lambda: v.positive("h", 0.0), r"h must be > 0; got 0.0"),
        (lambda: v.in_range("gamma", 2.3, 0, 2), r"gamma must be in \(0, 2\); got 2.3"),
        (lambda: v.in_range("pct", 100, 0, 100, lo_closed=True), r"pct must be in \[0, 100\)"),
        (lambda: v.finite_array("x", [1.0, np.inf]), r"x must be finite; got inf at index \(1,\)"),
        (lambda: v.shape("q0", np.zeros(3), (2,)), r"q0 must have shape \(2,\); got \(3,\)"),
    ],
)
def test_validators_name_value_and_rule(call, match):
    with pytest.raises(errors.FracctlError, match=match):
        call()


def test_in_range_accepts_inside_and_closed_ends():
    assert v.in_range("g", 0.5, 0, 1) == 0.5
    assert v.in_range("g", 1, 0, 1, hi_closed=True) == 1.0


def test_atomic_write_leaves_target_untouched_on_error(tmp_path):
    target = tmp_path / "result.json"
    io.write_json(target, {"a": 1})
    with pytest.raises(RuntimeError):
        with io.atomic_writer(target) as fh:
            fh.write("{partial")
            raise RuntimeError("crash mid-write")
    assert json.loads(target.read_text()) == {"a": 1}
    assert [p.name for p in tmp_path.iterdir()] == ["result.json"]


def test_json_is_strict_and_converts_numpy_and_complex(tmp_path):
    target = io.write_json(
        tmp_path / "r.json",
        {"x": np.float64(1.5), "v": np.arange(2), "z": 1 + 2j, "bad": float("nan")},
    )
    assert json.loads(target.read_text()) == {
        "x": 1.5,
        "v": [0, 1],
        "z": {"re": 1.0, "im": 2.0},
        "bad": "nan",
    }


def test_jsonl_skips_torn_last_line(tmp_path):
    log = tmp_path / "history.jsonl"
    io.append_jsonl(log, {"i": 0})
    io.append_jsonl(log, {"i": 1})
    with open(log, "a") as fh:
        fh.write('{"i": 2')  # a crash in the middle of a write
    torn = []
    assert io.read_jsonl(log, on_torn=torn.append) == [{"i": 0}, {"i": 1}]
    assert torn == [3]


def test_jsonl_raises_on_corruption_in_the_middle(tmp_path):
    log = tmp_path / "history.jsonl"
    log.write_text('{"i": 0}\nnot json\n{"i": 2}\n')
    with pytest.raises(ValueError, match="line 2"):
        io.read_jsonl(log)


def test_atomic_files_get_umask_permissions(tmp_path):
    import os
    import stat

    mask = os.umask(0o022)
    try:
        target = io.write_text(tmp_path / "summary.md", "x")
    finally:
        os.umask(mask)
    assert stat.S_IMODE(target.stat().st_mode) == 0o644
