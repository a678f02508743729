"""Hardening table, delay family: the delayed loop's right-half-plane zero count
(:func:`fracctl.fotf.loop.rhp_zero_count`) holds for any delay, and a loop it cannot resolve is
"inconclusive", never "stable" (issue 27: ``exp(-1e5 s)/(s+1)`` was tuned "stable", every
constraint met, with a loop that encircles -1)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from _hardening import Case, assert_clean, params

from fracctl.fotf.loop import rhp_zero_count
from fracctl.polynomial import FOPolynomial


def _never_stable(res, tmp):
    path = tmp / "d" / "tuning.json"
    if res.code == 0 and path.exists():
        text = path.read_text()
        if '"stable"' in text and "unstable" not in text:
            return "a delayed loop was reported stable"
    return None


PLANT = ("tune", "--plant")
QUIET = ("--certify", "0", "--no-figures", "--no-progress", "--out", "{tmp}/d")
CASES = [
    Case("tune-delay-1e5", (*PLANT, "exp(-1e5s)/(s+1)", "--budget", "6", *QUIET),
         codes=(1, 2), check=_never_stable, timeout=120),
    Case("tune-delay-1e3", (*PLANT, "exp(-1e3s)/(s+1)", "--budget", "6", *QUIET),
         codes=(1, 2), check=_never_stable, timeout=120),
    Case("api-unresolved-gain", api=lambda tmp: _unresolved(), codes=(0,)),
]


def _unresolved():
    rep = rhp_zero_count(FOPolynomial.parse("s + 1"), FOPolynomial.parse("1e6 s^0.99"), 1.0)
    assert not rep.resolved and rep.verdict == "inconclusive" and not rep.stable
    json.dumps(rep.to_dict())
    return rep


@pytest.mark.parametrize("case", params(CASES))
def test_case(case, tmp_path):
    assert_clean(case, tmp_path)


def _zeros_closed_form(k: float, delay: float) -> int:
    """RHP zeros of s + 1 + k exp(-L s), k > 1: a pair crosses the axis at w = sqrt(k^2 - 1)
    each time L passes (arccos(-1/k) + 2 pi n) / w."""
    if abs(k) <= 1:
        return 0
    wc = math.sqrt(k * k - 1)
    first = math.acos(-1 / k) / wc
    return 0 if delay <= first else 2 * (int((delay - first) * wc / (2 * math.pi)) + 1)


@pytest.mark.parametrize("k", [0.99, 2.0, 2.3, 5.0])
@pytest.mark.parametrize("delay", [1.0, 1.21, 10.0, 1e3, 1e5, 1e7])
def test_count_follows_the_delay(k, delay):
    rep = rhp_zero_count(FOPolynomial.parse("s + 1"), FOPolynomial.parse(f"{k}"), delay)
    assert rep.resolved
    assert rep.unstable_zeros == _zeros_closed_form(k, delay)


def test_small_gain_distance_is_the_bound():
    # |k| < 1: stable for every delay; min |1 + k e^{-j theta}| / (1 + k) = (1 - k) / (1 + k)
    rep = rhp_zero_count(FOPolynomial.parse("s + 1"), FOPolynomial.parse("0.99"), 1e5)
    assert rep.stable
    assert rep.distance == pytest.approx(0.01 / 1.99, rel=1e-3)


def test_fractional_pid_loop_with_large_delay_is_unstable():
    # the loop: kp = 15.96 with an integrator and L = 1e5 s is far beyond its delay
    # margin; the zeros are those of a spiral of radius > 1 over w < ~16 rad/s: thousands
    a = FOPolynomial.parse("s^1.7 + s^0.7")
    b = FOPolynomial.parse("15.96 s^0.7 + 0.08024 + 0.3083 s^1.52")
    rep = rhp_zero_count(a, b, 1e5)
    assert rep.resolved and not rep.stable
    assert rep.unstable_zeros > 1e5


def _dense_count(a, b, delay, top, n):
    """The argument principle on a plain dense grid (linear to ``top``, log beyond), for
    a loop whose phase that grid resolves (independent of the band joining)."""
    w = np.unique(np.concatenate([np.linspace(0.0, top, n)[1:], np.geomspace(1e-9, 1e9, 200_000)]))
    chi = a(1j * w) + b(1j * w) * np.exp(-1j * w * delay)
    steps = np.angle(chi[1:] / chi[:-1])
    assert np.abs(steps).max() < 0.1  # resolved
    return a.degree / 2 - steps.sum() / math.pi


def test_resonance_beyond_the_small_gain_probes():
    # 1/(0.364 s^1.97 + 1) under an FO-PID, L = 0.163 s: a lightly damped plant whose
    # resonance (w = 1.8) lies between the probes of the small-gain frequency R = 0.64; the
    # old count (fine grid up to R only) called this loop stable
    a = FOPolynomial(((0.36376215660796907, 2.5858818082320774), (1.0, 0.6147760085302194)))
    b = FOPolynomial(((0.029454112438308134, 0.6147760085302194), (0.25757010354889737, 0.0),
                      (0.05153393939272077, 1.3150677466342615)))
    rep = rhp_zero_count(a, b, 0.1632967104316248)
    dense = _dense_count(a, b, 0.1632967104316248, 200.0, 1_000_000)
    assert rep.resolved and rep.unstable_zeros == round(dense) == 2
    assert abs(dense - 2) < 1e-3
    assert rep.distance > 0.2  # |chi| / (|a| + |b|) >= 0.2101 on the dense grid
