"""tune()'s settings: at most ten parameters, grouped in frozen descriptions with one type per
field, built by the command line from its options."""

from __future__ import annotations

import dataclasses
import inspect
import types
import typing

import pytest

import fracctl
from fracctl.errors import ConfigError
from fracctl.tuning import Certification, Gates, RobustSet, Search

GROUPS = (Search, Gates, RobustSet, Certification)


def test_tune_takes_at_most_ten_parameters():
    params = inspect.signature(fracctl.tune).parameters
    assert len(params) <= 10, list(params)
    assert all(p.kind is not p.VAR_KEYWORD for p in params.values())


@pytest.mark.parametrize("group", GROUPS, ids=lambda g: g.__name__)
def test_a_group_is_frozen_and_each_field_has_one_type(group):
    assert dataclasses.is_dataclass(group) and group.__dataclass_params__.frozen
    hints = typing.get_type_hints(group)
    for field in dataclasses.fields(group):
        hint = hints[field.name]
        args = typing.get_args(hint) if isinstance(hint, types.UnionType) else (hint,)
        kinds = [a for a in args if a is not type(None)]
        assert len(kinds) == 1, f"{group.__name__}.{field.name}: {hint}"
    with pytest.raises(dataclasses.FrozenInstanceError):
        group().__setattr__(dataclasses.fields(group)[0].name, 1)


def test_a_setting_outside_its_group_is_a_type_error_before_anything_runs(tmp_path):
    with pytest.raises(TypeError, match="budget"):
        fracctl.tune("paper-sim2", budget=3, out=tmp_path / "t")
    with pytest.raises(ConfigError, match="search must be a fracctl.tuning.Search; got dict"):
        fracctl.tune("paper-sim2", search={"budget": 3}, out=tmp_path / "t")
    assert not (tmp_path / "t").exists()


def test_the_command_line_builds_the_groups_from_its_options():
    from fracctl.cli import build_parser
    from fracctl.commands._common import robust_tuning_options, search_options

    args = build_parser().parse_args(
        ["tune", "--budget", "7", "--seed", "3", "--popsize", "6", "--workers", "2",
         "--no-progress", "--risk", "max", "--plant-samples", "5", "--certify", "11",
         "--certify-seed", "9", "--scheduler", "serial"])
    assert search_options(args, args.budget) == Search(budget=7, seed=3, popsize=6, workers=2,
                                                       progress=False, figures=True)
    assert robust_tuning_options(args) == {
        "robust": RobustSet(risk="max", plant_samples=5),
        "certification": Certification(samples=11, seed=9), "executor": "serial"}
