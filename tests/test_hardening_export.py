"""Hardening table, export family: a rate too low for the inner loop or above 1 MHz, a state
budget no method meets, a target without a controller, a non-empty --out, no C compiler -
one line, exit 2 (or an export that says the C check was skipped), nothing half written."""

from __future__ import annotations

import pytest
from _export_targets import G2, write_g2
from _hardening import Case, assert_clean, params

pytestmark = pytest.mark.slow  # seconds per test (pytest -m 'not slow': the quick loop)


def _g2(tmp):
    write_g2(tmp / "g2")


def _bare(tmp):
    write_g2(tmp / "bare", controller=False)


def _full(tmp):
    write_g2(tmp / "g2")
    (tmp / "out").mkdir()
    (tmp / "out" / "keep.txt").write_text("mine")


def _nothing_in(sub):
    def check(res, tmp):
        left = list((tmp / sub).iterdir()) if (tmp / sub).exists() else []
        return f"{sub} holds {left}" if left else None
    return check


def _kept(res, tmp):
    if (tmp / "out" / "keep.txt").read_text() != "mine" or len(list((tmp / "out").iterdir())) != 1:
        return "the existing output directory was changed"
    return None


def _skipped(res, tmp):
    if "C check: no C compiler" not in res.out:
        return f"no 'C check ... skipped' line: {res.out[-300:]}"
    return None if (tmp / "o" / "fracctl_controller.c").is_file() else "nothing exported"


CASES = [
    Case("rate-below-mode", ("export", "paper-sim2", "--rate", "500", "--out", "{tmp}/o"),
         check=_nothing_in("o"), max_s=10),
    Case("rate-above-1MHz", ("export", "paper-sim2", "--rate", "2e6", "--out", "{tmp}/o"),
         max_s=5),
    Case("rate-zero", ("export", "paper-sim2", "--rate", "0")),
    Case("rate-nan", ("export", "paper-sim2", "--rate", "nan")),
    Case("rate-text", ("export", "paper-sim2", "--rate", "fast")),
    Case("max-states-unmet", ("export", "{tmp}/g2", "--rate", "100", "--max-states", "3",
                              "--out", "{tmp}/o"), setup=_g2, check=_nothing_in("o")),
    Case("bare-tf", ("export", G2, "--rate", "100", "--out", "{tmp}/o"),
         check=_nothing_in("o")),
    Case("bare-tf-toml", ("export", "{tmp}/bare", "--rate", "100"), setup=_bare),
    Case("unknown-target", ("export", "no-such-thing", "--rate", "100")),
    Case("dir-without-tuned", ("export", "{tmp}", "--rate", "100")),
    Case("out-not-empty", ("export", "{tmp}/g2", "--rate", "100", "--out", "{tmp}/out"),
         setup=_full, check=_kept, max_s=5),
    Case("out-proc", ("export", "{tmp}/g2", "--rate", "100", "--out", "/proc/fracctl-export"),
         setup=_g2, max_s=5),
    Case("out-is-file", ("export", "{tmp}/g2", "--rate", "100", "--out", "{tmp}/g2/tuned.toml"),
         setup=_g2, max_s=5),
    Case("urdf-arm", ("export", "ur5-ts", "--rate", "5000", "--out", "{tmp}/o"),
         check=_nothing_in("o")),
    Case("bad-method", ("export", "paper-sim2", "--rate", "5000", "--method", "tustin")),
    Case("no-compiler", ("export", "{tmp}/g2", "--rate", "400", "--out", "{tmp}/o"),
         setup=_g2, env={"PATH": "/nonexistent", "CC": ""}, codes=(0, 1), check=_skipped,
         subprocess=True, timeout=300),
]


@pytest.mark.parametrize("case", params(CASES))
def test_case(case, tmp_path):
    assert_clean(case, tmp_path)
