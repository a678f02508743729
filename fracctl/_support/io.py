"""Atomic file output: every file fracctl writes appears whole or not at all.

A file is written to a temporary name in the same directory, flushed and fsync'ed, then
renamed over the target (``os.replace`` is atomic on POSIX and Windows).  Append-only logs
(tuning histories, Monte-Carlo results) use :func:`append_jsonl`, which writes one complete
line per call and flushes it, so that an interrupted run loses at most the line in flight,
and :func:`read_jsonl` skips a torn last line.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

import numpy as np

__all__ = [
    "atomic_writer",
    "write_error",
    "probe_dir",
    "write_text",
    "write_bytes",
    "write_json",
    "write_npz",
    "append_jsonl",
    "read_jsonl",
    "read_text",
    "to_jsonable",
    "MAX_INPUT_BYTES",
]

#: The largest text input fracctl reads (scenario, uncertainty files): 16 MiB.
MAX_INPUT_BYTES = 16 * 2**20


@contextmanager
def atomic_writer(path: str | os.PathLike, mode: str = "w") -> Iterator[IO[Any]]:
    """Open a temporary file beside ``path``; on success rename it to ``path``.

    On an exception the temporary file is removed and ``path`` is left untouched.  An
    operating-system error (a read-only or full disk, a parent that is a file, too long a
    name) becomes a :class:`~fracctl.errors.OutputError` naming the path and the cause.
    """
    target = Path(path)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name[:200]}.",
                                   suffix=".tmp")
    except OSError as exc:
        raise write_error(target, exc) from None
    try:
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp creates 0600; give the usual permissions
        with os.fdopen(fd, mode) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except BaseException as exc:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        if isinstance(exc, OSError):
            raise write_error(target, exc) from None
        raise


def probe_dir(path: str | os.PathLike) -> Path:
    """Check that files can be created in directory ``path`` (creating it if needed): a probe
    file is made and removed, and directories this call created are removed again, so that
    nothing is left behind.  Raises :class:`~fracctl.errors.OutputError` otherwise."""
    target = Path(path)
    missing = []
    p = target
    while not p.exists() and p != p.parent:
        missing.append(p)
        p = p.parent
    created = []
    try:
        for d in reversed(missing):
            os.mkdir(d)
            created.append(d)
        fd, tmp = tempfile.mkstemp(dir=target, prefix=".fracctl-probe-")
        os.close(fd)
        os.unlink(tmp)
    except OSError as exc:
        raise write_error(target, exc) from None
    finally:
        for d in reversed(created):
            try:
                os.rmdir(d)
            except OSError:
                pass
    return target


def write_error(path: str | os.PathLike, exc: OSError) -> Exception:
    """A one-line :class:`~fracctl.errors.OutputError` for an OS error while writing ``path``."""
    from ..errors import OutputError

    shown = os.fspath(path)
    if len(shown) > 120:
        shown = shown[:60] + "..." + shown[-40:]
    return OutputError(f"cannot write {shown}: {exc.strerror or exc}")


def _umask() -> int:
    """Return the process umask (reading it requires setting it; restored at once)."""
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_text(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` to ``path`` atomically; return the path."""
    with atomic_writer(path, "w") as fh:
        fh.write(text)
    return Path(path)


def write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; return the path."""
    with atomic_writer(path, "wb") as fh:
        fh.write(data)
    return Path(path)


def to_jsonable(obj: Any) -> Any:
    """Convert numpy scalars/arrays, complex numbers, tuples and paths to JSON types.

    Complex numbers become ``{"re": x, "im": y}``.  Non-finite floats become the strings
    ``"nan"``, ``"inf"`` and ``"-inf"`` so that every file is strict JSON.  Objects with a
    ``to_dict()`` method are converted through it.
    """
    if isinstance(obj, Mapping):  # dicts and typed records (fracctl.records)
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):  # tolist(): nested lists, or a scalar for a 0-d array
        return to_jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        return to_jsonable(obj.item())
    if isinstance(obj, complex):
        return {"re": to_jsonable(obj.real), "im": to_jsonable(obj.imag)}
    if isinstance(obj, float):
        if obj != obj:
            return "nan"
        if obj in (float("inf"), float("-inf")):
            return "inf" if obj > 0 else "-inf"
        return obj
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    if hasattr(obj, "to_dict") and callable(obj.to_dict):
        return to_jsonable(obj.to_dict())
    return obj


def write_json(path: str | os.PathLike, data: Any, *, indent: int = 2) -> Path:
    """Write ``data`` (converted by :func:`to_jsonable`) as strict JSON, atomically."""
    text = json.dumps(to_jsonable(data), indent=indent, allow_nan=False) + "\n"
    return write_text(path, text)


def write_npz(path: str | os.PathLike, *, compress: bool = True, **arrays: np.ndarray) -> Path:
    """Write arrays to an ``.npz`` atomically (zlib-compressed unless ``compress=False``)."""
    with atomic_writer(path, "wb") as fh:
        # numpy's stubs type **kwds so that a key could be taken for allow_pickle (bool)
        if compress:
            np.savez_compressed(fh, **arrays)  # type: ignore[arg-type]
        else:
            np.savez(fh, **arrays)  # type: ignore[arg-type]
    return Path(path)


def append_jsonl(path: str | os.PathLike, record: Any) -> None:
    """Append one JSON record as a line, flushed and fsync'ed before returning.

    A file whose last line lacks its newline (written by another tool, or cut short) gets
    one first, so that the new record starts a line of its own."""
    line = json.dumps(to_jsonable(record), allow_nan=False) + "\n"
    target = Path(path)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        # never through a symbolic link: a log stays inside its run's directory
        fd = os.open(target, os.O_RDWR | os.O_APPEND | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0),
                     0o666)
        with os.fdopen(fd, "a+b") as fh:
            if fh.tell() > 0:
                fh.seek(-1, os.SEEK_END)
                if fh.read(1) != b"\n":
                    line = "\n" + line
            fh.write(line.encode("utf-8"))
            fh.flush()
            os.fsync(fh.fileno())
    except OSError as exc:
        raise write_error(target, exc) from None


def _open_input(path: str | os.PathLike):
    """A binary file object of ``path`` opened without waiting for a writer (a named pipe with
    no writer would block ``open`` forever; opened non-blocking, then read blocking, it reads
    as empty).  Raises OSError, or ValueError for an embedded NUL."""
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    try:
        if hasattr(os, "set_blocking"):
            os.set_blocking(fd, True)
        return os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise


def read_text(path: str | os.PathLike, what: str = "file",
              limit: int = MAX_INPUT_BYTES) -> str:
    """The UTF-8 text of ``path``, read without ever holding more than ``limit`` bytes.

    Works on pipes and devices (``/dev/stdin``); a device that never ends is refused at the
    limit, and a named pipe without a writer reads as empty instead of waiting for one.

    Raises
    ------
    ResourceLimitError
        More than ``limit`` bytes.
    ConfigError
        Unreadable (missing, a directory, no permission, a NUL in the path) or not UTF-8 text.
    """
    from ..errors import ConfigError, ResourceLimitError

    try:
        with _open_input(path) as fh:
            data = fh.read(limit + 1)
    except ValueError as exc:  # an embedded NUL character
        raise ConfigError(f"cannot read {what} {os.fspath(path)!r:.120}: {exc}") from None
    except OSError as exc:
        raise ConfigError(f"cannot read {what} {os.fspath(path)!r}: "
                          f"{exc.strerror or exc}") from None
    if len(data) > limit:
        raise ResourceLimitError(
            f"{what} {os.fspath(path)!r} is larger than the limit of {limit} bytes "
            f"({limit / 2**20:g} MiB, fracctl.io.MAX_INPUT_BYTES)"
        )
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(
            f"{what} {os.fspath(path)!r} is not UTF-8 text (byte {exc.start}: "
            f"{data[exc.start:exc.start + 1]!r}); save it as UTF-8"
        ) from None


def read_jsonl(
    path: str | os.PathLike, *, on_torn: Callable[[int], None] | None = None,
    numbered: bool = False,
) -> list[Any]:
    """Read the records of a JSON-lines file; a torn (incomplete) last line is skipped.

    A malformed line anywhere but at the end raises ``ValueError`` naming the line.
    ``numbered=True`` returns ``(line number, record)`` pairs (blank lines are skipped).
    """
    from .limits import MAX_JSONL_BYTES

    target = Path(path)
    if not target.exists():
        return []
    out: list[Any] = []
    try:
        with _open_input(target) as fh:
            lines = list(_raw_lines(fh, target, MAX_JSONL_BYTES))
    except OSError as exc:
        raise ValueError(f"{target}: cannot read: {exc.strerror or exc}") from None
    for i, raw in enumerate(lines):
        try:
            line = raw.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise ValueError(f"{target}: line {i + 1}, byte {exc.start} is not UTF-8 "
                             "text") from None
        if not line.strip():
            continue
        try:
            value = json.loads(line)
        except RecursionError:
            raise ValueError(f"{target}: line {i + 1} nests too deeply") from None
        except json.JSONDecodeError as exc:
            if i == len(lines) - 1:
                if on_torn is not None:
                    on_torn(i + 1)
                break
            raise ValueError(f"{target}: line {i + 1} is not valid JSON ({exc.msg})") from exc
        lines[i] = b""  # keep one copy of the file: its records
        out.append((i + 1, value) if numbered else value)
    return out


#: longest line of a JSON-lines file read back (a record is about 1 kB)
MAX_LINE_BYTES = 16 * 2**20


def _raw_lines(fh: Any, target: Path, limit: int) -> Iterator[bytes]:
    """The lines of ``fh`` (bytes, without their newline), at most ``limit`` bytes in all
    and :data:`MAX_LINE_BYTES` per line (a file with no newline, e.g. /dev/zero, is refused at
    that length); ValueError beyond either."""
    total = 0
    while True:
        raw = fh.readline(MAX_LINE_BYTES + 1)
        if not raw:
            return
        total += len(raw)
        if total > limit:
            raise ValueError(f"{target} is larger than the limit of {limit} bytes "
                             f"({limit / 2**30:g} GiB, fracctl.limits.MAX_JSONL_BYTES)")
        if len(raw) > MAX_LINE_BYTES:
            raise ValueError(f"{target} has a line longer than {MAX_LINE_BYTES} bytes "
                             "(fracctl.io.MAX_LINE_BYTES): not a JSON-lines log")
        yield raw.rstrip(b"\r\n")
