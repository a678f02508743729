"""Hardening table, inputs family: transfer-function texts and time-response arguments that
used to cost minutes or escape as raw exceptions (issue 27): 2,500-17,000-term plants, a
degree-1000 plant, 300 nested parentheses, ``1/(2s)^1e308``, gains of 1e308 in a plant file,
``step_response(G, 1e308)``, ``s^1e308``, an input of the wrong length, a sample count that
does not fit in memory; and plant files that are not UTF-8, nest too deeply or are FIFOs."""

from __future__ import annotations

import os
import time

import numpy as np
import pytest
from _hardening import Case, assert_clean, params

from fracctl.fotf import forced_response, step_response
from fracctl.fotf.parse import parse_tf
from fracctl.fotf.tf import FOTransferFunction, s


def _terms(n: int) -> str:
    return "1/(" + " + ".join(f"{k + 1}s^{k / 1000:g}" for k in range(n)) + ")"


TUNE = ("tune", "--budget", "4", "--certify", "0", "--no-figures", "--no-progress", "--out",
        "{tmp}/t", "--plant")


def _plant_file(text: str | bytes):
    def setup(tmp):
        data = text.encode() if isinstance(text, str) else text
        (tmp / "p.toml").write_bytes(data)

    return setup


def _fifo(tmp):
    os.mkfifo(tmp / "p.toml")


def _parse_linear(tmp):
    """5,000 terms parse in about a second (was more than 60 s: quadratic sums)."""
    t0 = time.perf_counter()
    G = parse_tf(_terms(5000))
    assert len(G.den.terms) == 5000
    assert time.perf_counter() - t0 < 10.0
    return G


CASES = [
    Case("tune-2500-terms", (*TUNE, _terms(2500)), max_s=5.0),
    Case("tune-17000-terms", (*TUNE, _terms(17000)), max_s=5.0),
    Case("tune-degree-1000", (*TUNE, "1/(s+1)^1000"), max_s=10.0),  # 1001 terms expanded
    Case("tune-nested-300", (*TUNE, "(" * 300 + "1/(s+1)" + ")" * 300), max_s=5.0),
    Case("tune-pow-1e308", (*TUNE, "1/(2s)^1e308"), max_s=5.0),
    Case("tune-gains-1e308", (*TUNE, "1e308/(s^1.5 - 1e308 s^0.5 + 1e308)"), max_s=5.0),
    Case("tune-gain-1e-308", (*TUNE, "1e-308/(s+1)"), max_s=5.0),
    Case("tune-plant-file-1e308", (*TUNE, "{tmp}/p.toml"), max_s=5.0,
         setup=_plant_file('[plant]\ntransfer_function = "1e308/(s^1.5 - 1e308 s^0.5 + '
                           '1e308)"\n')),
    Case("tune-plant-file-latin1", (*TUNE, "{tmp}/p.toml"),
         setup=_plant_file(b'[plant]\ntransfer_function = "1/(s+1)"\nname = "caf\xe9"\n')),
    Case("tune-plant-file-deep", (*TUNE, "{tmp}/p.toml"),
         setup=_plant_file('[plant]\ntransfer_function = "1/(s+1)"\nx = ' + "[" * 5000
                           + "]" * 5000 + "\n")),
    Case("tune-plant-fifo", (*TUNE, "{tmp}/p.toml"), setup=_fifo, max_s=5.0, timeout=30),
    Case("api-parse-5000-terms", api=_parse_linear, codes=(0,)),
    Case("api-parse-nested-300", api=lambda tmp: parse_tf("(" * 300 + "s" + ")" * 300)),
    Case("api-parse-unary-5000", api=lambda tmp: parse_tf("-" * 5000 + "s"), codes=(0,)),
    Case("api-step-s1e308", api=lambda tmp: step_response(1 / (s**1e308 + 1))),
    Case("api-step-horizon-1e308", api=lambda tmp: step_response(1 / (s + 1), 1e308)),
    Case("api-step-gains-1e308", api=lambda tmp: step_response(
        FOTransferFunction([(1e308, 0)], [(1, 1), (-1e308, 0.5), (1e308, 0)]), 10.0)),
    Case("api-step-2e7-samples", api=lambda tmp: step_response(1 / (s + 1), 10.0,
                                                                timepts_num=20_000_000),
         max_s=1.0),
    Case("api-forced-wrong-length", api=lambda tmp: forced_response(
        1 / (s + 1), np.linspace(0, 1, 10), np.ones(7))),
    Case("api-forced-2d", api=lambda tmp: forced_response(
        1 / (s + 1), np.linspace(0, 1, 10), np.ones((2, 10)))),
]


@pytest.mark.parametrize("case", params(CASES))
def test_case(case, tmp_path):
    assert_clean(case, tmp_path)


def test_unary_signs_and_sums_keep_their_values():
    # 5,000 minus signs: an even count is +s; a polynomial sum equals the term-by-term one
    assert str(parse_tf("-" * 5000 + "s")) == "s"
    G = parse_tf("2s^0.5 - s^0.5 + 3 - (1 + 2)")
    assert G.num.terms == ((1.0, 0.5),)


def test_forced_response_takes_a_siso_row():
    t = np.linspace(0, 1, 101)
    y1 = forced_response(1 / (s + 1), t, np.ones((1, 101))).outputs
    # the step response 1 - exp(-t) (BDF4 start-up error O(h^4 t^-3) before t = 0.2)
    np.testing.assert_allclose(y1[t >= 0.2], 1 - np.exp(-t[t >= 0.2]), atol=1e-6)
