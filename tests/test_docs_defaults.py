"""What the docs say a default is, the code's default is: each documented number is found by a
pattern in its page and compared with the constant the code uses."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from fracctl.commands.tune_plant import PLANT_BUDGET
from fracctl.lti import DEFAULT_HORIZON
from fracctl.tuning.certify import DEFAULT_CERTIFY
from fracctl.tuning.core import DEFAULT_BUDGET, DEFAULT_DELTA, DEFAULT_ROBUST_BUDGET

ROOT = Path(__file__).resolve().parent.parent


def _number(page: str, pattern: str) -> float:
    text = " ".join((ROOT / page).read_text(encoding="utf-8").split())
    found = re.search(pattern, text)
    assert found, f"{page}: no match for {pattern!r} (the page changed: update this test)"
    return float(found.group(1))


DOCUMENTED = [
    ("docs/guide/tune.md", r"candidates \(default (\d+) for the robust design",
     DEFAULT_ROBUST_BUDGET),
    ("docs/guide/tune.md", r"(\d+) with `--nominal`", DEFAULT_BUDGET),
    ("docs/guide/tune.md", r"(\d+) with `--plant`\)", PLANT_BUDGET),
    ("docs/guide/tune.md", r"`--delta`, default ([\d.]+) rad", DEFAULT_DELTA),
    ("docs/guide/tune.md", r"certifies with (\d+) fresh plants", DEFAULT_CERTIFY),
    ("docs/methods-robust-tuning.md", r"defaults \((\d+) candidates", DEFAULT_ROBUST_BUDGET),
    ("docs/guide/fopid.md", r"`--budget`, default (\d+)", PLANT_BUDGET),
    ("docs/guide/fopid.md", r"`--horizon`, default ([\d.]+) s", DEFAULT_HORIZON),
    ("docs/guide/fopid.md", r"`--certify`, default (\d+)", DEFAULT_CERTIFY),
    ("fracctl/commands/tune.py", r"--certify (\d+) samples", DEFAULT_CERTIFY),
]


@pytest.mark.parametrize(("page", "pattern", "value"), DOCUMENTED,
                         ids=[f"{p}:{v}" for p, _, v in DOCUMENTED])
def test_documented_default_is_the_codes(page, pattern, value):
    assert _number(page, pattern) == pytest.approx(value)


def test_every_page_quotes_one_virtual_machine_slowdown():
    """README, getting started and the simulation methods give the same factor (measured:
    14-21x for paper-sim2's run under a load of 12 on 2 cores, 2.3-2.5 s vs 0.12-0.17 s)."""
    pattern = r"virtual machine[^.]*?about (\d+)x"
    quoted = {page: _number(page, pattern) for page in
              ("README.md", "docs/getting-started.md")}
    quoted["docs/methods-simulation.md"] = _number("docs/methods-simulation.md",
                                                   r"functions \(about (\d+)x slower\)")
    assert len(set(quoted.values())) == 1, quoted
