"""Hardening table, CLI errors family: values that used to end in a numpy, CasADi or Dask
traceback (singular matrices, overflow, subnormal numbers, a TLS scheduler ...) give one line
and exit 2, with a message that names the right key; plus fuzzing of every sub-command."""

from __future__ import annotations

import pytest
from _hardening import Case, _run_inprocess, assert_clean, params
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

SHORT = ("--set", "sim.duration=0.05", "--set", "sim.t_ss=0.01")


def _check(*sets, extra=()):
    argv = ["check", "paper-sim2", "--no-plot", *extra]
    for s in sets:
        argv += ["--set", s]
    return tuple(argv)


def _simulate(*sets):
    argv = ["simulate", "paper-sim2", *SHORT, "--no-figures", "--out", "{tmp}/o"]
    for s in sets:
        argv += ["--set", s]
    return tuple(argv)


def _mentions(word: str, absent: str | None = None):
    def check(res, tmp):
        if word not in res.err:
            return f"the message does not name {word!r}: {res.err.strip()!r}"
        if absent and absent in res.err:
            return f"the message blames {absent!r}: {res.err.strip()!r}"
        return None

    return check


def _uncertainty_file(text: str):
    def setup(tmp):
        (tmp / "u.toml").write_text(text)

    return setup


CASES = [
    Case("check-q-zero", _check(extra=("--q", "0,0")), codes=(0, 1, 2)),
    Case("check-q-singular-pi", _check(extra=("--q", "0,3.141592653589793")), codes=(0, 1, 2)),
    Case("check-q-nan", _check(extra=("--q", "nan,0"))),
    Case("check-q-text", _check(extra=("--q", "a,b"))),
    Case("check-q-one", _check(extra=("--q", "1"))),
    Case("check-kd-1e300", _check("controller.kd=1e300"), codes=(1, 2)),
    Case("check-kp-ki-1e308", _check("controller.kp=1e308", "controller.ki=1e308"),
         codes=(1, 2)),
    Case("check-kd-1e-320", _check("controller.kd=1e-320"), codes=(1, 2)),
    Case("check-h-1e-300", _check("sim.h=1e-300"), codes=(1, 2)),
    Case("check-min-damping-nan", _check(extra=("--min-damping", "nan"))),
    Case("check-min-damping-2", _check(extra=("--min-damping", "5"))),
    Case("check-gamma-0", _check("controller.gamma=0")),
    Case("check-R-zero", _check("robot.motors.R=0"), codes=(1, 2)),
    Case("check-L-1e-300", _check("robot.motors.L=1e-300"), codes=(1, 2)),
    Case("simulate-kd-1e300", _simulate("controller.kd=1e300"), codes=(0, 2, 3)),
    Case("simulate-kd-1e-320", _simulate("controller.kd=1e-320"), codes=(0, 2, 3)),
    Case("simulate-duration-1e4-message", _simulate("sim.duration=1e4", "sim.t_ss=1"),
         check=lambda res, tmp: (None if "duration" in res.err and "got 1e-10" not in res.err
                                 else f"does not name the horizon: {res.err.strip()!r}"),
         max_s=2.0),
    Case("mass-wrong-length", _simulate("robot.links.mass=[1,2,3]"),
         check=_mentions("mass", absent="robot.links.length")),
    Case("inertia-wrong-length", _simulate("robot.links.inertia=[1,2,3]"),
         check=_mentions("inertia", absent="robot.links.length")),
    Case("set-no-equals", _simulate("controller.kd")),
    Case("set-unknown-key", _simulate("controller.kdd=1")),
    Case("set-empty-value", _simulate("controller.kd=")),
    Case("set-int-huge", _simulate("sim.chunk=" + "9" * 400)),
    Case("set-chunk-float", _simulate("sim.chunk=2.5")),
    Case("robust-scheduler-tls", ("robust", "paper-sim2", "--samples", "2", "--scheduler",
                                  "tls://127.0.0.1:1", "--connect-timeout", "1",
                                  "--out", "{tmp}/r", "--no-figures"), max_s=10.0),
    Case("robust-scheduler-garbage", ("robust", "paper-sim2", "--samples", "2", "--scheduler",
                                      "ftp://x", "--out", "{tmp}/r")),
    Case("robust-scheduler-unreachable", ("robust", "paper-sim2", "--samples", "2",
                                          "--scheduler", "tcp://127.0.0.1:9",
                                          "--connect-timeout", "1", "--out", "{tmp}/r",
                                          "--no-figures"), codes=(2, 3), max_s=15.0),
    Case("robust-negative-R-range",
         ("robust", "paper-sim2", "--samples", "4", *SHORT, "--uncertainty", "{tmp}/u.toml",
          "--out", "{tmp}/r", "--no-figures", "--no-progress"),
         setup=_uncertainty_file('[uncertainty]\n"motors.R" = {range = [-2.0, -1.0]}\n')),
    Case("robust-R-range-through-zero",
         ("robust", "paper-sim2", "--samples", "4", *SHORT, "--uncertainty", "{tmp}/u.toml",
          "--out", "{tmp}/r", "--no-figures", "--no-progress"),
         setup=_uncertainty_file('[uncertainty]\n"motors.R" = {range = [-1.0, 2.0]}\n')),
    Case("robust-percent-100", ("robust", "paper-sim2", "--samples", "2", "--percent", "100",
                                "--out", "{tmp}/r")),
    Case("robust-workers-0", ("robust", "paper-sim2", "--samples", "2", "--workers", "0",
                              "--out", "{tmp}/r")),
    Case("robust-batch-neg", ("robust", "paper-sim2", "--samples", "2", "--batch-size", "-1",
                              "--out", "{tmp}/r")),
    Case("robust-seed-neg", ("robust", "paper-sim2", "--samples", "2", "--seed", "-1",
                             "--out", "{tmp}/r")),
    Case("tune-budget-0", ("tune", "--budget", "0", "--out", "{tmp}/t")),
    Case("tune-budget-text", ("tune", "--budget", "lots", "--out", "{tmp}/t")),
    Case("tune-constraint-garbage", ("tune", "--budget", "4", "--constraint", "u_peak<<3",
                                     "--out", "{tmp}/t")),
    Case("tune-objective-unknown", ("tune", "--budget", "4", "--objective", "speed",
                                    "--out", "{tmp}/t")),
    Case("tune-delta-nan", ("tune", "--budget", "4", "--delta", "nan", "--out", "{tmp}/t")),
    Case("tune-space-garbage", ("tune", "--budget", "4", "--space", "kd:1:0", "--out",
                                "{tmp}/t")),
    Case("tune-workers-huge", ("tune", "--budget", "4", "--workers", "100000", "--out",
                               "{tmp}/t"), codes=(0, 1, 2), max_s=20.0),
    Case("unknown-command", ("frobnicate",)),
]


@pytest.mark.parametrize("case", params(CASES))
def test_case(case, tmp_path):
    assert_clean(case, tmp_path)


# --------------------------------------------------------------------------- fuzzing
class _Reached(Exception):
    """Raised in place of the work: the arguments passed every check up front."""


FUZZ = settings(max_examples=40, deadline=None, suppress_health_check=list(HealthCheck))
_KEYS = ["controller.kd", "controller.kp", "controller.ki", "controller.gamma", "sim.h",
         "sim.duration", "sim.substeps", "sim.chunk", "robot.motors.R", "robot.links.mass",
         "controller.v_max", "controller.R_hat", "sim.t_ss", "robot.links.length", "nope.x",
         "controller", "sim..h", ""]
_VALUES = st.one_of(
    st.sampled_from(["nan", "inf", "-inf", "-1", "0", "1e-320", "1e308", "1e309", "[1,2,3]",
                     "[]", "[nan, 1]", "x", "", "1e400", "9" * 400, "true", "[[1]]", "0x10",
                     "1_0", "--", "=", "\x00", "é"]),
    st.floats(allow_nan=True).map(repr),
    st.text(max_size=12),
)


#: where the work starts (before and after the package splits); patched to raise _Reached
_WORK = ("fracctl._compile.compile_functions", "fracctl.fjedr.simulation.simulate",
         "fracctl.fjedr.simulation._cache.compile_functions",
         "fracctl.fjedr.simulation._codegen.compile_functions",
         "fracctl.tuning.core.tune", "fracctl.tuning.tune", "fracctl.robustness.study.robust",
         "fracctl.robustness.robust")


def _fuzz_run(argv, monkeypatch):
    """Run ``argv`` in-process with the simulations replaced by :class:`_Reached`."""
    import importlib

    def reached(*a, **k):
        raise _Reached

    for target in _WORK:
        mod, _, attr = target.rpartition(".")
        try:
            module = importlib.import_module(mod)
        except ImportError:
            continue
        if hasattr(module, attr):
            monkeypatch.setattr(module, attr, reached)
    code, out, err, exc = _run_inprocess(argv)
    if exc is not None and "_Reached" in exc:
        return None
    assert exc is None, exc
    assert code in (0, 1, 2, 3), (code, err)
    if code == 2:
        assert len([ln for ln in err.splitlines() if ln.strip()]) == 1, err
    return code


@FUZZ
@given(items=st.lists(st.tuples(st.sampled_from(_KEYS), _VALUES), min_size=1, max_size=3),
       cmd=st.sampled_from(["check", "simulate"]))
def test_fuzz_set_overrides(items, cmd, tmp_path_factory):
    with pytest.MonkeyPatch.context() as mp:
        tmp = tmp_path_factory.mktemp("fz")
        argv = [cmd, "paper-sim2"]
        argv += ["--no-plot"] if cmd == "check" else ["--no-figures", "--out", str(tmp / "o")]
        for key, value in items:
            argv += ["--set", f"{key}={value}"]
        _fuzz_run(argv, mp)


_OPTS = {
    "robust": ["--samples", "--seed", "--percent", "--workers", "--batch-size",
               "--connect-timeout", "--scheduler"],
    "tune": ["--budget", "--seed", "--delta", "--delta-s", "--popsize", "--workers",
             "--objective", "--constraint", "--space", "--margin"],
    "check": ["--q", "--min-damping", "--inner-min-damping"],
    "stability": ["--sheets", "--rational-tol", "--boundary-tol", "--residual-tol", "--method"],
}


@FUZZ
@given(drawn=st.sampled_from(sorted(_OPTS)).flatmap(
    lambda cmd: st.tuples(st.just(cmd), st.lists(
        st.tuples(st.sampled_from(_OPTS[cmd]), _VALUES), min_size=1, max_size=3))))
def test_fuzz_options(drawn, tmp_path_factory):
    cmd, items = drawn
    tmp = tmp_path_factory.mktemp("fz")
    argv = [cmd, "s+1" if cmd == "stability" else "paper-sim2"]
    if cmd in ("robust", "tune"):
        argv += ["--out", str(tmp / "o"), "--no-figures"]
    if cmd == "check":
        argv += ["--no-plot"]
    for opt, value in items:
        argv += [f"{opt}={value}"]
    with pytest.MonkeyPatch.context() as mp:
        _fuzz_run(argv, mp)
