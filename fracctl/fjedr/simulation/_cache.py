"""The compiled-simulator cache on disk: a private directory, and binaries loaded only when
they are the ones this user built.

The directory is ``$FRACCTL_CACHE`` (default ``~/.cache/fracctl``), created 0700; when it
cannot be created or written, ``$TMPDIR/fracctl-cache-<uid>``.  Either is refused (one line,
exit 2) when it is not owned by the user or is group- or world-writable: another local user
could otherwise plant a library whose constructor runs inside this process.  Every binary has
a record ``<name>.json`` (its key, size and SHA-256) written after it was built; a binary is
loaded only when its record matches, so a truncated, damaged or foreign file is rebuilt (with
a one-line notice) instead of crashing the process.  Build directories ``.build_<pid>_*`` of
processes that no longer run are removed.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import stat
import sys
import tempfile
import time
from pathlib import Path

from ..._support.io import write_bytes, write_json
from ...errors import CacheError

__all__ = ["cache_dir", "private_cache_dir", "verified", "record", "clean_stale_builds",
           "build_dir", "remove_entry", "install", "notice"]

#: build directories older than this (seconds) are stale even if their pid is alive (reused)
STALE_BUILD_S = 3600.0


def cache_dir() -> Path:
    """``$FRACCTL_CACHE`` or ``~/.cache/fracctl`` (not created, not checked)."""
    env = os.environ.get("FRACCTL_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "fracctl"


def notice(text: str) -> None:
    """One line on stderr."""
    print(f"fracctl: {text}", file=sys.stderr)


def _check_private(d: Path) -> None:
    """Refuse ``d`` unless it is a directory owned by this user and not group/world-writable."""
    st = os.lstat(d)
    if stat.S_ISLNK(st.st_mode):
        st = os.stat(d)
    if not stat.S_ISDIR(st.st_mode):
        raise NotADirectoryError(str(d))
    uid = os.getuid()
    if st.st_uid != uid:
        raise CacheError(
            f"cache directory {d} belongs to uid {st.st_uid}, not to you (uid {uid}); "
            "refusing to load compiled code from it: set FRACCTL_CACHE to a directory of yours"
        )
    if st.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
        raise CacheError(
            f"cache directory {d} is writable by others (mode {stat.S_IMODE(st.st_mode):04o}); "
            f"refusing to load compiled code from it: chmod 700 {d} or set FRACCTL_CACHE"
        )


def _make_private(d: Path) -> Path:
    """Create ``d`` (0700) if missing, check it, and check that it can be written."""
    if not d.exists():
        d.parent.mkdir(parents=True, exist_ok=True)
        try:
            os.mkdir(d, 0o700)
        except FileExistsError:
            pass
    _check_private(d)
    if not os.access(d, os.W_OK | os.X_OK):
        raise PermissionError(str(d))
    return d


def private_cache_dir() -> Path:
    """The cache directory, created 0700 and checked (see the module docstring).

    Raises
    ------
    CacheError
        The directory (or the fallback) belongs to another user or is writable by others.
    """
    d = cache_dir()
    try:
        return _make_private(d)
    except OSError:
        pass
    fallback = Path(tempfile.gettempdir()) / f"fracctl-cache-{os.getuid()}"
    try:
        out = _make_private(fallback)
    except OSError as exc:
        raise CacheError(
            f"no usable cache directory: {d} and {fallback} cannot be created or written "
            f"({exc.strerror or exc}); set FRACCTL_CACHE to a directory of yours"
        ) from None
    notice(f"cache directory {d} is not writable; using {fallback} (set FRACCTL_CACHE)")
    return out


def _digest(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _record_path(so: Path) -> Path:
    return so.with_name(so.name + ".json")


def record(so: Path, key: str) -> None:
    """Write the record of a binary this process just built (key, size, SHA-256)."""
    write_json(_record_path(so), {"key": key, "size": so.stat().st_size, "sha256": _digest(so)})


def verified(so: Path, key: str) -> str | None:
    """None when ``so`` is a regular file of this user matching its record; else the reason
    it may not be loaded (``"missing"`` when there is nothing at all)."""
    try:
        st = os.lstat(so)
    except FileNotFoundError:
        return "missing"
    if not stat.S_ISREG(st.st_mode):
        return "not a regular file"
    if st.st_uid != os.getuid():
        return f"owned by uid {st.st_uid}"
    try:
        rec = json.loads(_record_path(so).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return "no record of its build"
    if not isinstance(rec, dict) or rec.get("key") != key:
        return "its record is for another model"
    if rec.get("size") != st.st_size:
        return f"size {st.st_size} bytes, built with {rec.get('size')}"
    if rec.get("sha256") != _digest(so):
        return "its content differs from the build"
    return None


def remove_entry(so: Path) -> None:
    """Remove whatever is at ``so`` (file, link or directory) and its record."""
    for p in (so, _record_path(so)):
        try:
            if p.is_dir() and not p.is_symlink():
                shutil.rmtree(p)
            else:
                p.unlink()
        except FileNotFoundError:
            pass


def build_dir(parent: Path) -> tempfile.TemporaryDirectory:
    """A temporary build directory named with this process's pid (so that a killed build can
    be recognised as stale)."""
    return tempfile.TemporaryDirectory(dir=parent, prefix=f".build_{os.getpid()}_")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def clean_stale_builds(parent: Path) -> None:
    """Remove ``.build_<pid>_*`` directories of processes that no longer run, and any
    ``.build_*`` directory older than an hour."""
    now = time.time()
    for d in parent.glob(".build_*"):
        parts = d.name.split("_")
        pid = int(parts[1]) if len(parts) > 2 and parts[1].isdigit() else None
        try:
            old = now - d.lstat().st_mtime > STALE_BUILD_S
        except FileNotFoundError:
            continue
        if old or (pid is not None and pid != os.getpid() and not _alive(pid)):
            shutil.rmtree(d, ignore_errors=True)


def install(name: str, data: bytes) -> None:
    """Put a binary shipped by the driver (which built or verified it) into this process's
    cache under ``name`` (``fracctl_<key>.so``), with its record, unless a verified copy is
    already there."""
    so = private_cache_dir() / name
    key = name.removeprefix("fracctl_").removesuffix(".so")
    if verified(so, key) is None:
        return
    remove_entry(so)
    write_bytes(so, data)
    record(so, key)
