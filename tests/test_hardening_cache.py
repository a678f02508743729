"""Hardening table, cache family: the compiled-simulator cache never loads a library it did not
build or verify (a private directory, owner and mode checked; hash and size recorded), and
rebuilds damaged, foreign or truncated entries with a one-line notice.

The "foreign" library planted here is harmless: its constructor only creates a marker file,
which shows whether fracctl loaded it.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
from _hardening import ROOT, Case, assert_clean, params

SHORT = ("--set", "sim.duration=0.05", "--set", "sim.t_ss=0.01")
SIM = ("simulate", "paper-sim2", *SHORT, "--no-figures", "--out", "{tmp}/o")
MARKER = "loaded-foreign-library"


def _key(name: str = "paper-sim2") -> str:
    """The cache key of a scenario's compiled simulator."""
    import fracctl

    sc = fracctl.load_scenario(name).with_overrides({"sim.duration": 0.05, "sim.t_ss": 0.01})
    try:
        from fracctl.fjedr.simulation import cache_key  # after the simulation/ package split
    except ImportError:
        from fracctl._compile import SimStructure

        return SimStructure.from_scenario(sc).key()
    return cache_key(sc)


def _so_name(name: str = "paper-sim2") -> str:
    return f"fracctl_{_key(name)}.so"


def _plant_foreign(directory: Path, tmp: Path) -> None:
    """A harmless library under the cache name: its constructor only writes a marker file."""
    directory.mkdir(parents=True, exist_ok=True)
    src = tmp / "foreign.c"
    src.write_text(
        "#include <stdio.h>\n"
        "__attribute__((constructor)) static void mark(void) {\n"
        f'  FILE *f = fopen("{tmp / MARKER}", "w"); if (f) {{ fputs("x", f); fclose(f); }}\n'
        "}\n"
    )
    subprocess.run(["cc", "-shared", "-fPIC", "-o", str(directory / _so_name()), str(src)],
                   check=True)


def _not_loaded(res, tmp):
    if (tmp / MARKER).exists():
        return "the foreign library was loaded (its constructor ran)"
    return None


def _fallback_world_writable(tmp):
    (tmp / "afile").write_text("x")
    tmpdir = tmp / "tmpdir"
    fallback = tmpdir / f"fracctl-cache-{os.getuid()}"
    _plant_foreign(fallback, tmp)
    os.chmod(fallback, 0o777)
    return {"FRACCTL_CACHE": "{tmp}/afile/cache", "TMPDIR": str(tmpdir)}


def _env_dir(mode: int, owner: int | None = None, plant: bool = True):
    def setup(tmp):
        cache = tmp / "cache"
        cache.mkdir()
        if plant:
            _plant_foreign(cache, tmp)
        os.chmod(cache, mode)
        if owner is not None:
            os.chown(cache, owner, owner)
        return {"FRACCTL_CACHE": str(cache)}

    return setup


def _built_cache(tmp) -> Path:
    """A private cache holding the real compiled simulators of paper-sim1 and paper-sim2."""
    cache = tmp / "cache"
    src = Path(os.environ["FRACCTL_CACHE"])
    subprocess.run([sys.executable, "-m", "fracctl", "simulate", "paper-sim1", *SHORT,
                    "--no-figures", "--out", str(tmp / "warm1")],
                   env={**os.environ, "PYTHONPATH": str(ROOT)}, check=True, capture_output=True)
    subprocess.run([sys.executable, "-m", "fracctl", *SIM[:-1], str(tmp / "warm2")],
                   env={**os.environ, "PYTHONPATH": str(ROOT)}, check=True, capture_output=True)
    shutil.copytree(src, cache, dirs_exist_ok=True, ignore=shutil.ignore_patterns(".build_*"))
    os.chmod(cache, 0o700)
    return cache


def _damaged(kind: str):
    def setup(tmp):
        cache = _built_cache(tmp)
        so = cache / _so_name()
        if kind == "truncated":
            data = so.read_bytes()
            so.write_bytes(data[: len(data) // 2])
        elif kind == "empty":
            so.write_bytes(b"")
        elif kind == "garbage":
            so.write_bytes(os.urandom(4096))
        elif kind == "directory":
            so.unlink()
            (so / "sub").mkdir(parents=True)
        elif kind == "other-model":
            shutil.copyfile(cache / _so_name("paper-sim1"), so)
        elif kind == "symlink":
            so.unlink()
            so.symlink_to("/dev/zero")
        elif kind == "stale-build":
            for name in (".build_dead", ".build_99999999_x"):
                d = cache / name
                d.mkdir()
                (d / "junk.c").write_text("x")
                old = time.time() - 7200
                os.utime(d, (old, old))
        return {"FRACCTL_CACHE": str(cache)}

    return setup


def _rebuilt(res, tmp):
    if res.code != 0:
        return f"exit {res.code}"
    lines = [ln for ln in res.err.splitlines() if ln.strip()]
    if len(lines) != 1:
        return f"expected one notice line on stderr, got {res.err!r}"
    return None


def _no_stale(res, tmp):
    left = sorted(p.name for p in (tmp / "cache").glob(".build_*"))
    return f"stale build directories left: {left}" if left else None


CASES = [
    Case("fallback-world-writable-foreign-so", SIM, setup=_fallback_world_writable,
         check=_not_loaded),
    Case("env-world-writable", SIM, setup=_env_dir(0o777), check=_not_loaded),
    Case("env-group-writable", SIM, setup=_env_dir(0o770), check=_not_loaded),
    Case("env-foreign-owner", SIM, setup=_env_dir(0o700, owner=65534), check=_not_loaded),
    Case("env-sticky-world-writable", SIM, setup=_env_dir(0o1777), check=_not_loaded),
    Case("foreign-so-in-private-dir", SIM, setup=_env_dir(0o700), codes=(0,),
         check=lambda res, tmp: _not_loaded(res, tmp) or _rebuilt(res, tmp)),
    *[
        Case(f"so-{kind}", SIM, setup=_damaged(kind), codes=(0,), check=_rebuilt,
             slow=kind in ("empty", "garbage", "symlink"))
        for kind in ("truncated", "empty", "garbage", "directory", "other-model", "symlink")
    ],
    Case("stale-build-dirs", SIM, setup=_damaged("stale-build"), codes=(0,), check=_no_stale),
    Case("cache-is-a-file", SIM, setup=lambda tmp: (tmp / "f").write_text("x") and None,
         env={"FRACCTL_CACHE": "{tmp}/f"}, codes=(0, 2)),
    Case("compiler-no-output", SIM, env={"CC": "true", "FRACCTL_CACHE": "{tmp}/c"},
         codes=(0, 2)),
    Case("compiler-fails", SIM, env={"CC": "false", "FRACCTL_CACHE": "{tmp}/c"}, codes=(0, 2)),
]


@pytest.mark.parametrize("case", params(CASES))
def test_case(case, tmp_path):
    assert_clean(case, tmp_path)


def test_kill_during_compile_leaves_nothing_behind(tmp_path):
    """SIGKILL in mid-compile, then a second run: no ``.build_*`` left, a working cache."""
    cache = tmp_path / "cache"
    env = {**os.environ, "PYTHONPATH": str(ROOT), "FRACCTL_CACHE": str(cache)}
    argv = [sys.executable, "-m", "fracctl", *SIM[:-1], str(tmp_path / "o")]
    proc = subprocess.Popen(argv, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while time.time() < deadline and not list(cache.glob(".build_*/*.c")):
        time.sleep(0.05)
    proc.kill()
    proc.wait()
    assert list(cache.glob(".build_*")), "the run was not caught in mid-compile"
    done = subprocess.run(argv, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert not list(cache.glob(".build_*"))
