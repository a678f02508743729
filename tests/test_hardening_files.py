"""Hardening table, files family: outputs that cannot be written (read-only, full, invalid,
under a file, too long a name, stdout on /dev/full) and scenario files that cannot be read
(non-UTF-8, binary, a base naming itself, huge integers) - one line, exit 2, nothing half
written, and ``--out`` refused before any simulation."""

from __future__ import annotations

import subprocess

import pytest
from _hardening import Case, assert_clean, params

SHORT = ("--set", "sim.duration=0.05", "--set", "sim.t_ss=0.01")
RUNS = {
    "simulate": ("simulate", "paper-sim2", "--no-figures", *SHORT),
    "tune": ("tune", "--budget", "4", "--no-figures", "--no-progress", *SHORT),
    "check": ("check", "paper-sim2"),
    "robust": ("robust", "paper-sim2", "--samples", "2", "--no-figures", "--no-progress",
               *SHORT),
}


def _file(tmp):
    (tmp / "afile").write_text("x")


def _immutable(tmp):
    (tmp / "ro").mkdir()
    subprocess.run(["chattr", "+i", str(tmp / "ro")], check=True)


def _mutable(tmp):
    subprocess.run(["chattr", "-i", str(tmp / "ro")], check=False)


OUTS = {
    "under-file": ("{tmp}/afile/out", _file, None),
    "proc": ("/proc/fracctl-out", None, None),
    "sys": ("/sys/fracctl-out", None, None),
    "read-only": ("{tmp}/ro/out", _immutable, _mutable),
    "long-name": ("{tmp}/" + "n" * 300, None, None),
    "is-file": ("{tmp}/afile", _file, None),
}


def _nothing_ran(res, tmp):
    if (tmp / "fracctl-out").exists():
        return "something was written to ./fracctl-out"
    return None


def _scenario(text: bytes | str):
    def setup(tmp):
        data = text.encode() if isinstance(text, str) else text
        (tmp / "sc.toml").write_bytes(data)

    return setup


SCENARIO_FILES = {
    "latin1": b"base = 'paper-sim2'\n# caf\xe9\n",
    "binary": bytes(range(256)) * 8,
    "utf16": "base = 'paper-sim2'\n".encode("utf-16"),
    "self-base": "base = '{tmp}/sc.toml'\n",
    "self-base-rel": "base = 'sc.toml'\n",
    "int-400-digits": "base = 'paper-sim2'\n[controller]\nkd = " + "9" * 400 + "\n",
    "int-huge-chunk": "base = 'paper-sim2'\n[sim]\nchunk = " + "1" * 30 + "\n",
    "float-1e400": "base = 'paper-sim2'\n[controller]\nkd = 1e400\n",
    "nan": "base = 'paper-sim2'\n[controller]\nkd = nan\n",
    "base-number": "base = 5\n",
    "base-missing": "base = 'no-such-scenario'\n",
    "array-top": "[[controller]]\nkd = 1\n",
    "deep-nesting": "base = 'paper-sim2'\nx = " + "[" * 5000 + "]" * 5000 + "\n",
    "empty": "",
}


def _self_base(tmp):
    (tmp / "sc.toml").write_text(f"base = '{tmp}/sc.toml'\n")


def _loop_base(tmp):
    (tmp / "a.toml").write_text(f"base = '{tmp}/b.toml'\n")
    (tmp / "b.toml").write_text(f"base = '{tmp}/a.toml'\n")


def _warm(*argv):
    """Run ``argv`` once without limits (so the compiled simulator and its record exist)."""

    def setup(tmp):
        import os
        import sys

        from _hardening import ROOT

        subprocess.run([sys.executable, "-m", "fracctl", *argv, "--out", str(tmp / "warm")],
                       env={**os.environ, "PYTHONPATH": str(ROOT)}, capture_output=True,
                       timeout=300, check=False)

    return setup


CASES = [
    *[
        Case(f"out-{where}-{cmd}", (*argv, "--out", out), setup=setup, teardown=down,
             check=_nothing_ran, max_s=6.0)
        for cmd, argv in RUNS.items()
        for where, (out, setup, down) in OUTS.items()
        if not (cmd == "check" and where == "is-file")
    ],
    *[
        Case(f"scenario-{name}-{cmd}", (cmd, "{tmp}/sc.toml", *extra), setup=_scenario(data),
             max_s=5.0)
        for name, data in SCENARIO_FILES.items()
        if name not in ("self-base",)
        for cmd, extra in (("simulate", ("--out", "{tmp}/o")), ("check", ("--no-plot",)))
    ],
    Case("scenario-self-base-abs", ("simulate", "{tmp}/sc.toml", "--out", "{tmp}/o"),
         setup=_self_base, max_s=5.0),
    Case("scenario-base-loop", ("check", "{tmp}/a.toml", "--no-plot"), setup=_loop_base,
         max_s=5.0),
    Case("scenario-directory", ("simulate", "{tmp}", "--out", "{tmp}/o")),
    Case("scenario-missing", ("simulate", "{tmp}/nope.toml", "--out", "{tmp}/o")),
    Case("dpi-100000", ("simulate", "paper-sim2", *SHORT, "--dpi", "100000", "--out",
                        "{tmp}/o"), max_s=5.0, check=_nothing_ran),
    Case("dpi-0", ("simulate", "paper-sim2", *SHORT, "--dpi", "0", "--out", "{tmp}/o"),
         max_s=5.0),
    Case("check-dpi-neg", ("check", "paper-sim2", "--out", "{tmp}/o", "--dpi", "-5"),
         codes=(0, 1, 2)),
    # stdout that cannot be written
    Case("stdout-full-stability", ("stability", "70s^1.8+1400s+2000"), stdout="/dev/full"),
    Case("stdout-full-stability-json", ("stability", "s+1", "--json"), stdout="/dev/full"),
    Case("stdout-full-check-json", ("check", "paper-sim2", "--json", "--no-plot"),
         stdout="/dev/full"),
    Case("stdout-full-help", ("--help",), stdout="/dev/full", codes=(0, 2)),
    # a full disk while writing (the file-size limit of the process)
    Case("disk-full-simulate", ("simulate", "paper-sim2", *SHORT, "--out", "{tmp}/o"),
         setup=_warm("simulate", "paper-sim2", *SHORT, "--no-figures"), fsize=4096,
         codes=(2, 3), timeout=120),
    Case("disk-full-tune", ("tune", "--budget", "8", "--no-figures", "--no-progress", *SHORT,
                            "--out", "{tmp}/t"), setup=_warm(*RUNS["tune"]), fsize=2048,
         codes=(2, 3), timeout=240, slow=True),
    Case("disk-full-robust", ("robust", "paper-sim2", "--samples", "4", "--no-figures",
                              "--no-progress", *SHORT, "--out", "{tmp}/r"),
         setup=_warm(*RUNS["robust"]), fsize=1024, codes=(2, 3), timeout=240, slow=True),
]


@pytest.mark.parametrize("case", params(CASES))
def test_case(case, tmp_path):
    assert_clean(case, tmp_path)
