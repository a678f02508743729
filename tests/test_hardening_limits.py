"""Hardening table, limits family: work too large is refused before it starts, in under a
second, with the estimate and the limit (samples, steps, memory, input size)."""

from __future__ import annotations

import pytest
from _hardening import Case, assert_clean, params


def _names_limit(res, tmp):
    msg = res.err
    if "limit" not in msg or not any(ch.isdigit() for ch in msg):
        return f"the message gives no estimate and limit: {msg!r}"
    return None


def _names_memory_limit(res, tmp):
    msg = res.err
    if "steps" not in msg or "MEMORY_ERROR_PER_STEP" not in msg or "operator_tol" not in msg:
        return f"the message names no horizon, estimate and limit: {msg!r}"
    return None


def _names_memory_verification(res, tmp):
    msg = res.err
    if "sum-of-exponentials memory" not in msg or "5000001 steps" not in msg:
        return f"the message names no memory verification over the horizon: {msg!r}"
    return None


def test_memory_limit_is_tol_over_the_error_per_step():
    from fracctl._support.limits import MEMORY_ERROR_PER_STEP, check_memory
    from fracctl.errors import ResourceLimitError

    limit = 1e-10 / MEMORY_ERROR_PER_STEP  # 4e7 steps
    check_memory((limit - 2) * 2e-4, 2e-4, 1e-10)  # limit - 1 steps: the verification decides
    with pytest.raises(ResourceLimitError, match=r"= 5e\+07 steps.*at least 1\.3e-10.*4e\+07"):
        check_memory(1e4, 2e-4, 1e-10)
    check_memory(1e4, 2e-4, 1e-9)  # a looser tolerance reaches further


def _sim(*sets, cmd="simulate"):
    argv = [cmd, "paper-sim2"]
    for s in sets:
        argv += ["--set", s]
    return tuple(argv) + (("--no-figures", "--out", "{tmp}/out") if cmd == "simulate" else ())


def _api_gl(tmp):
    from fracctl.operators import gl_weights

    return gl_weights(0.5, 10**12)


def _api_margins(tmp):
    from fracctl.fotf import s

    return (1 / (s**1.5 + s + 1)).margins(n=10**10)


def _api_fracdiff_h(tmp):
    import numpy as np

    from fracctl.operators import fracdiff

    return fracdiff(np.linspace(0, 1, 10), 1.5, 1e-320)


def _api_simulate(over):
    def call(tmp):
        import fracctl

        sc = fracctl.load_scenario("paper-sim2").with_overrides(over)
        return fracctl.simulate(sc)

    return call


CASES = [
    Case("robust-samples-1e10", ("robust", "paper-sim2", "--samples", "10000000000",
                                 "--out", "{tmp}/r", "--no-figures"), max_s=1.0,
         check=_names_limit),
    Case("robust-samples-1e8", ("robust", "paper-sim2", "--samples", "100000000",
                                "--out", "{tmp}/r", "--no-figures"), max_s=1.0,
         check=_names_limit),
    Case("robust-long-horizon", ("robust", "paper-sim2", "--samples", "4", "--set",
                                 "sim.duration=1e6", "--out", "{tmp}/r", "--no-figures"),
         max_s=1.0, check=_names_limit),
    Case("tune-budget-1e12", ("tune", "--budget", "1000000000000", "--out", "{tmp}/t",
                              "--no-figures"), max_s=1.5, check=_names_limit),
    Case("tune-long-horizon", ("tune", "--budget", "8", "--set", "sim.duration=1e5",
                               "--out", "{tmp}/t", "--no-figures"), max_s=1.5,
         check=_names_limit),
    # 5e7 steps: below MAX_STEPS, but beyond what the operator's memory can reach
    # 5e6 steps: under the up-front bound, but the operator's own verification (in the driver,
    # at the starting order, before any worker) finds the memory short of operator_tol
    *[
        Case(f"{cmd[0]}-memory-verified-1000", (*cmd, "--set", "sim.duration=1000", "--out",
                                                "{tmp}/o", "--no-figures"), max_s=5.0,
             check=_names_memory_verification)
        for cmd in (("tune", "--budget", "8"), ("robust", "paper-sim2", "--samples", "4"))
    ],
    *[
        Case(f"{cmd[0]}-memory-horizon-{d}", (*cmd, "--set", f"sim.duration={d}", "--out",
                                              "{tmp}/o", "--no-figures"), max_s=1.0,
             check=_names_memory_limit)
        for cmd in (("tune", "--budget", "8"), ("robust", "paper-sim2", "--samples", "4"))
        for d in ("1e4", "2e4")
    ],
    *[
        Case(f"simulate-{s.replace('=', '-')}", _sim(s), max_s=1.0, check=_names_limit)
        for s in ("sim.duration=1000", "sim.duration=1e5", "sim.duration=1e9",
                  "sim.duration=1e300", "sim.h=1e-9", "sim.substeps=1000000")
    ],
    Case("simulate-h-1e-300", _sim("sim.h=1e-300"), max_s=1.0),
    Case("check-duration-1e300", _sim("sim.duration=1e300", cmd="check"), codes=(0, 1, 2),
         max_s=5.0),
    Case("api-simulate-duration-1e9", api=_api_simulate({"sim.duration": 1e9}), max_s=1.0,
         check=_names_limit),
    Case("api-simulate-substeps", api=_api_simulate({"sim.substeps": 10**6}), max_s=1.0,
         check=_names_limit),
    Case("api-gl-weights-1e12", api=_api_gl, max_s=1.0, check=_names_limit),
    Case("api-margins-1e10", api=_api_margins, max_s=1.0, check=_names_limit),
    Case("api-fracdiff-h-subnormal", api=_api_fracdiff_h, codes=(0, 2),
         check=lambda res, tmp: None if res.code or __import__("numpy").all(
             __import__("numpy").isfinite(res.value)) else "a non-finite result"),
    # input files: size limits (a device that never ends, a huge file)
    Case("simulate-dev-zero", ("simulate", "/dev/zero", "--out", "{tmp}/o"), max_s=2.0),
    Case("check-dev-stdin-zero", ("check", "/dev/stdin", "--no-plot"), stdin="/dev/zero",
         max_s=5.0),
    Case("simulate-dev-urandom", ("simulate", "/dev/urandom", "--out", "{tmp}/o"), max_s=2.0),
    Case("simulate-huge-file", ("simulate", "{tmp}/big.toml", "--out", "{tmp}/o"),
         setup=lambda tmp: (tmp / "big.toml").write_text(
             "base = 'paper-sim2'\n" + "#" * (64 * 2**20) + "\n") and None, max_s=2.0),
    Case("robust-uncertainty-dev-zero", ("robust", "paper-sim2", "--samples", "2",
                                         "--uncertainty", "/dev/zero", "--out", "{tmp}/r"),
         max_s=2.0),
]


@pytest.mark.parametrize("case", params(CASES))
def test_case(case, tmp_path):
    assert_clean(case, tmp_path)
