"""Typed JSON-lines records: the tune history's EvalRecord and the robust SampleRecord.

Their lines keep the key names of the files (history.jsonl, samples.jsonl); a line with an
unknown or a missing key is refused with a message naming the key and the file's line.
"""

from __future__ import annotations

import json

import pytest

from fracctl._support.io import append_jsonl
from fracctl.errors import ConfigError
from fracctl.problem import candidate_key
from fracctl.robustness.study import SampleRecord, _read_log
from fracctl.tuning.history import EvalRecord, History

# a key as the tuner makes it (a resumed history checks that the key is its parameters')
KEY_80 = candidate_key({"kd": 80.0})
EVAL_LINE = {"type": "eval", "key": KEY_80, "role": "search", "generation": 0,
             "params": {"kd": 80.0}, "status": "infeasible", "cost": 1.5, "objective": 0.2,
             "margins": {"paper": {"verdict": "stable", "margin": 0.3, "passed": True}},
             "metrics": {"itae": 0.2}, "violations": {"u_peak_ss_V": 0.1},
             "reason": "violates u_peak_ss_V"}
SAMPLE_LINE = {"index": 3, "status": "ok", "parameters": {"motors.R": [1.0, 1.1]},
               "metrics": {"itae": 0.01}, "error": None}


def test_eval_record_round_trip_keeps_the_file_keys():
    rec = EvalRecord.from_json(EVAL_LINE)
    assert rec.to_json() == EVAL_LINE and list(rec.to_json()) == list(EVAL_LINE)
    assert rec.status == "infeasible" and rec["status"] == "infeasible" and dict(rec) == EVAL_LINE
    feasible = {k: v for k, v in EVAL_LINE.items() if k != "reason"}
    assert "reason" not in EvalRecord.from_json(feasible).to_json()  # absent, as before


def test_sample_record_round_trip_keeps_the_file_keys():
    rec = SampleRecord.from_json(SAMPLE_LINE)
    assert rec.to_json() == SAMPLE_LINE and rec.index == 3 and rec["error"] is None


@pytest.mark.parametrize(("cls", "line"), [(EvalRecord, EVAL_LINE), (SampleRecord, SAMPLE_LINE)])
def test_unknown_and_missing_keys_name_the_key_and_the_place(cls, line):
    with pytest.raises(ConfigError, match=r"f.jsonl, line 7: unknown key 'bogus' in a "):
        cls.from_json({**line, "bogus": 1}, "f.jsonl, line 7")
    short = {k: v for k, v in line.items() if k != "status"}
    with pytest.raises(ConfigError, match=r"f.jsonl, line 2: missing key 'status' in a "):
        cls.from_json(short, "f.jsonl, line 2")
    with pytest.raises(ConfigError, match=r"expected a .* \(a JSON object\); got list"):
        cls.from_json([1, 2])


def test_history_with_a_damaged_record_names_its_line(tmp_path):
    path = tmp_path / "history.jsonl"
    History(path, {"seed": 1})
    append_jsonl(path, EVAL_LINE)
    append_jsonl(path, {**EVAL_LINE, "key": candidate_key({"kd": 90.0}),
                        "params": {"kd": 90.0}, "cost_typo": 1.0})
    with pytest.raises(ConfigError, match=r"history.jsonl, line 3: unknown key 'cost_typo'"):
        History(path, {"seed": 1}, resume=True)
    lines = path.read_text().splitlines()
    path.write_text("\n".join(lines[:2]) + "\n")
    h = History(path, {"seed": 1}, resume=True)
    assert h.get(KEY_80) == EvalRecord.from_json(EVAL_LINE)


def test_sample_log_with_a_damaged_record_names_its_line(tmp_path):
    path = tmp_path / "samples.jsonl"
    path.write_text(json.dumps(SAMPLE_LINE) + "\n\n"
                    + json.dumps({k: v for k, v in SAMPLE_LINE.items() if k != "metrics"}) + "\n")
    with pytest.raises(ConfigError, match=r"samples.jsonl, line 3: missing key 'metrics'"):
        _read_log(path, samples=10)


@pytest.mark.parametrize(("cls", "line", "key", "bad"), [
    (EvalRecord, EVAL_LINE, "key", [1]), (EvalRecord, EVAL_LINE, "params", 3),
    (EvalRecord, EVAL_LINE, "generation", True), (EvalRecord, EVAL_LINE, "reason", 5),
    (SampleRecord, SAMPLE_LINE, "index", "3"), (SampleRecord, SAMPLE_LINE, "metrics", [1]),
])
def test_a_value_of_the_wrong_type_names_the_key_and_the_place(cls, line, key, bad):
    with pytest.raises(ConfigError, match=rf"f.jsonl, line 4: key '{key}' of a \w+ must be "):
        cls.from_json({**line, key: bad}, "f.jsonl, line 4")
