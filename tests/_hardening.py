"""The hardening tables: bad inputs and faults, each run the way a user meets it.

Every ``tests/test_hardening_<family>.py`` holds a table ``CASES`` of :class:`Case` rows and
runs each through :func:`run_case` (in-process ``fracctl.cli.main``, or ``python -m fracctl``
where a redirection, a signal or an environment is needed) and :func:`failure`, which says
what was not handled cleanly: a traceback or another exception, the wrong exit code, more than
one line on stderr, too slow a refusal, or a case-specific check.

``python tests/_hardening.py`` runs every table, each case in its own process under a
memory and a time limit, and prints "tried / handled cleanly" per family
(``--json`` for machine-readable output; ``--family NAME`` for one table).
"""

from __future__ import annotations

import contextlib
import importlib
import io
import json
import os
import subprocess
import sys
import tempfile
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

HERE = Path(__file__).resolve().parent
# the compiled simulators of the test suite (shared with test_simulate.py)
os.environ.setdefault(
    "FRACCTL_CACHE", os.path.join(tempfile.gettempdir(), f"fracctl-test-cache-{os.getuid()}")
)
ROOT = HERE.parent
#: a refusal must come within ``max_s`` times this factor (the measured times are in the table;
#: the factor keeps a busy CI machine from failing a refusal that takes 1.1 s instead of 0.2 s)
SLACK = float(os.environ.get("FRACCTL_HARDEN_SLACK", "5"))
#: every hardening table: the ``tests/test_hardening_<family>.py`` files (found, not listed, so
#: that a new table needs no edit here)
FAMILIES = tuple(sorted(p.stem.removeprefix("test_hardening_")
                        for p in HERE.glob("test_hardening_*.py")))


@dataclass(frozen=True)
class Case:
    """One bad input or fault and what handling it cleanly means.

    ``argv`` is a command line (``{tmp}`` is replaced by the case's scratch directory);
    ``api`` instead calls Python (``api(tmp)``): clean when it raises a FracctlError, or, with
    ``codes=(0,)``, when it returns.  ``codes`` are the acceptable exit codes; for exit codes 2
    and 3 (and 130) stderr must be exactly one line.  ``setup(tmp)`` prepares files and may
    return extra environment variables; ``check(result, tmp)`` returns a failure text or None.
    """

    id: str
    argv: tuple[str, ...] = ()
    api: Callable[[Path], object] | None = None
    codes: tuple[int, ...] = (2,)
    setup: Callable[[Path], dict | None] | None = None
    check: Callable[[Result, Path], str | None] | None = None
    subprocess: bool = False
    stdin: str | None = None
    stdout: str | None = None
    env: dict = field(default_factory=dict)
    max_s: float | None = None
    timeout: float = 120.0
    slow: bool = False
    fsize: int | None = None  # RLIMIT_FSIZE of the process (bytes): a disk that fills up
    teardown: Callable[[Path], None] | None = None


@dataclass
class Result:
    code: int | None
    out: str
    err: str
    exc: str | None  # an exception other than a FracctlError (with its traceback), or None
    elapsed: float
    value: object = None


def _fill(text: str, tmp: Path) -> str:
    return text.replace("{tmp}", str(tmp))


def _run_inprocess(argv: list[str]) -> tuple[int | None, str, str, str | None]:
    from fracctl.cli import main

    out, err = io.StringIO(), io.StringIO()
    code, exc = None, None
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as stop:
            code = stop.code if isinstance(stop.code, int) else (0 if stop.code is None else 2)
        except BaseException:  # noqa: BLE001 - the point is to see every escape
            exc = traceback.format_exc()
    return code, out.getvalue(), err.getvalue(), exc


def _run_subprocess(case: Case, argv: list[str], tmp: Path, env: dict) -> Result:
    full_env = {**os.environ, "PYTHONPATH": str(ROOT), **env}
    preexec = None
    if case.fsize is not None:
        def preexec():
            import resource
            import signal

            signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
            resource.setrlimit(resource.RLIMIT_FSIZE, (case.fsize, case.fsize))

    stdin = open(_fill(case.stdin, tmp), "rb") if case.stdin else subprocess.DEVNULL  # noqa: SIM115
    stdout = open(_fill(case.stdout, tmp), "wb") if case.stdout else subprocess.PIPE  # noqa: SIM115
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(
            [sys.executable, "-m", "fracctl", *argv], stdin=stdin, stdout=stdout,
            stderr=subprocess.PIPE, env=full_env, timeout=case.timeout, cwd=tmp,
            preexec_fn=preexec,
        )
    except subprocess.TimeoutExpired:
        return Result(None, "", "", f"still running after {case.timeout:g} s", case.timeout)
    finally:
        for fh in (stdin, stdout):
            if hasattr(fh, "close"):
                fh.close()
    elapsed = time.perf_counter() - t0
    err = proc.stderr.decode("utf-8", "replace")
    out = proc.stdout.decode("utf-8", "replace") if proc.stdout else ""
    exc = err if "Traceback (most recent call last)" in err else None
    code = proc.returncode if proc.returncode >= 0 else 128 - proc.returncode
    return Result(code, out, err, exc, elapsed)


def run_case(case: Case, tmp: Path) -> Result:
    """Run one case with ``tmp`` as its scratch directory (and working directory)."""
    tmp = Path(tmp)
    try:
        return _run_case(case, tmp)
    finally:
        if case.teardown is not None:
            case.teardown(tmp)


def _run_case(case: Case, tmp: Path) -> Result:
    env = dict(case.env)
    if case.setup is not None:
        env.update(case.setup(tmp) or {})
    env = {k: _fill(v, tmp) for k, v in env.items()}
    if case.api is not None:
        from fracctl.errors import FracctlError

        t0 = time.perf_counter()
        try:
            value = case.api(tmp)
            code, exc = 0, None
        except FracctlError as err:
            value, code, exc = err, err.exit_code, None
        except BaseException:  # noqa: BLE001
            value, code, exc = None, None, traceback.format_exc()
        return Result(code, "", str(value) if code else "", exc, time.perf_counter() - t0, value)
    argv = [_fill(a, tmp) for a in case.argv]
    if case.subprocess or case.stdin or case.stdout or env or case.fsize:
        return _run_subprocess(case, argv, tmp, env)
    cwd = os.getcwd()
    os.chdir(tmp)
    t0 = time.perf_counter()
    try:
        code, out, err, exc = _run_inprocess(argv)
    finally:
        os.chdir(cwd)
    return Result(code, out, err, exc, time.perf_counter() - t0)


def failure(case: Case, res: Result, tmp: Path) -> str | None:
    """What was not handled cleanly (None: handled cleanly)."""
    if res.exc is not None:
        last = res.exc.strip().splitlines()[-1] if res.exc.strip() else "?"
        return f"escaped: {last}"
    if res.code not in case.codes:
        return f"exit {res.code}, expected {case.codes}; stderr: {res.err.strip()[-300:]!r}"
    lines = [ln for ln in res.err.splitlines() if ln.strip()]
    if res.code not in (0, 1) and case.api is None and len(lines) != 1:
        return f"{len(lines)} lines on stderr: {res.err.strip()[-300:]!r}"
    if res.code != 0 and case.api is not None and "\n" in res.err.strip():
        return f"a message of several lines: {res.err!r}"
    if case.max_s is not None and res.elapsed > case.max_s * SLACK:
        return f"took {res.elapsed:.2f} s > {case.max_s:g} s x {SLACK:g}"
    if case.check is not None:
        return case.check(res, tmp)
    return None


def assert_clean(case: Case, tmp: Path) -> Result:
    """Run ``case`` and fail the test with the reason when it is not handled cleanly."""
    res = run_case(case, tmp)
    why = failure(case, res, tmp)
    assert why is None, f"{case.id}: {why}"
    return res


def params(cases: list[Case]):
    """``pytest.param`` rows of a table (slow cases marked)."""
    import pytest

    return [
        pytest.param(c, id=c.id, marks=[pytest.mark.slow] if c.slow else []) for c in cases
    ]


# ---------------------------------------------------------------------------- the table script
def _child(family: str, case_id: str, tmp: str) -> None:
    """Run one case (in a process of its own) and print its verdict as JSON."""
    sys.path.insert(0, str(HERE))
    mod = importlib.import_module(f"test_hardening_{family}")
    case = next(c for c in mod.CASES if c.id == case_id)
    res = run_case(case, Path(tmp))
    why = failure(case, res, Path(tmp))
    print("\n@@RESULT@@" + json.dumps({"ok": why is None, "why": why, "s": res.elapsed}))


def _limit_memory() -> None:
    import resource

    cap = 3 * 2**30
    resource.setrlimit(resource.RLIMIT_AS, (cap, cap))


def table(families=FAMILIES, timeout: float = 60.0, verbose: bool = False) -> dict:
    """Run every case in a child process (3 GiB, ``timeout`` s); return counts per family."""
    sys.path.insert(0, str(HERE))
    out = {}
    for fam in families:
        mod = importlib.import_module(f"test_hardening_{fam}")
        rows = []
        for case in mod.CASES:
            with tempfile.TemporaryDirectory(prefix="fracctl-harden-") as tmp:
                try:
                    proc = subprocess.run(
                        [sys.executable, __file__, "--child", fam, case.id, tmp],
                        capture_output=True, text=True, timeout=timeout,
                        preexec_fn=_limit_memory, env={**os.environ, "PYTHONPATH": str(ROOT)},
                    )
                    tail = proc.stdout.rpartition("@@RESULT@@")[2]
                    verdict = json.loads(tail) if tail.strip() else {
                        "ok": False, "why": f"child died ({proc.returncode}): "
                        f"{proc.stderr.strip()[-200:]}", "s": None}
                except subprocess.TimeoutExpired:
                    verdict = {"ok": False, "why": f"still running after {timeout:g} s",
                               "s": timeout}
            rows.append({"id": case.id, **verdict})
            if verbose:
                mark = "ok  " if verdict["ok"] else "FAIL"
                print(f"  {mark} {fam}/{case.id}: {verdict['why'] or ''}", file=sys.stderr)
        out[fam] = {"tried": len(rows), "clean": sum(r["ok"] for r in rows), "cases": rows}
    return out


def _main(argv: list[str]) -> int:
    if argv[:1] == ["--child"]:
        _child(*argv[1:4])
        return 0
    fams = FAMILIES
    if "--family" in argv:
        fams = (argv[argv.index("--family") + 1],)
    res = table(fams, verbose="-v" in argv)
    if "--json" in argv:
        print(json.dumps(res, indent=1))
        return 0
    print(f"{'family':<12}{'tried':>7}{'clean':>7}")
    for fam, r in res.items():
        print(f"{fam:<12}{r['tried']:>7}{r['clean']:>7}")
    print(f"{'total':<12}{sum(r['tried'] for r in res.values()):>7}"
          f"{sum(r['clean'] for r in res.values()):>7}")
    return 0


if __name__ == "__main__":
    sys.exit(_main(sys.argv[1:]))


def alive(pid: int) -> bool:
    """True while process ``pid`` runs (a zombie, dead but not yet reaped, does not count)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()[0]
    except OSError:
        return False
    return state != "Z"


def default_sigint() -> None:
    """``preexec_fn`` of a child that must see Ctrl-C: SIGINT back to its default (a test run
    started in the background of a shell leaves it ignored, and so would the child)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_DFL)
