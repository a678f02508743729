"""Atomic file output: every file fracctl writes appears whole or not at all.

A file is written to a temporary name in the same directory, flushed and fsync'ed, then
renamed over the target (``os.replace`` is atomic on POSIX and Windows).  Append-only logs
(tuning histories, Monte-Carlo results) use :func:`append_jsonl`, which writes one complete
line per call and flushes it, so that an interrupted run loses at most the line in flight,
and :func:`read_jsonl` skips a torn last line.
"""

from __future__ import annotations

import io
import json
import os
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "atomic_writer",
    "write_text",
    "write_bytes",
    "write_json",
    "write_npz",
    "append_jsonl",
    "read_jsonl",
    "to_jsonable",
]


@contextmanager
def atomic_writer(path: str | os.PathLike, mode: str = "w") -> Iterator[io.IOBase]:
    """Open a temporary file beside ``path``; on success rename it to ``path``.

    On an exception the temporary file is removed and ``path`` is left untouched.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
    try:
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp creates 0600; give the usual permissions
        with os.fdopen(fd, mode) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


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
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return [to_jsonable(v) for v in obj.tolist()]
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
        (np.savez_compressed if compress else np.savez)(fh, **arrays)
    return Path(path)


def append_jsonl(path: str | os.PathLike, record: Any) -> None:
    """Append one JSON record as a line, flushed and fsync'ed before returning."""
    line = json.dumps(to_jsonable(record), allow_nan=False) + "\n"
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    with open(target, "a", encoding="utf-8") as fh:
        fh.write(line)
        fh.flush()
        os.fsync(fh.fileno())


def read_jsonl(
    path: str | os.PathLike, *, on_torn: Callable[[int], None] | None = None
) -> list[Any]:
    """Read the records of a JSON-lines file; a torn (incomplete) last line is skipped.

    A malformed line anywhere but at the end raises ``ValueError`` naming the line.
    """
    target = Path(path)
    if not target.exists():
        return []
    lines = target.read_text(encoding="utf-8").splitlines()
    out = []
    for i, line in enumerate(lines):
        if not line.strip():
            continue
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError as exc:
            if i == len(lines) - 1:
                if on_torn is not None:
                    on_torn(i + 1)
                break
            raise ValueError(f"{target}: line {i + 1} is not valid JSON ({exc.msg})") from exc
    return out
