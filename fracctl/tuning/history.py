"""The tuning history: one JSON line per evaluated candidate, written as the search goes.

The first line is a header describing the run (scenario, space, objective, delta, seed); every
other line is one evaluation record (:func:`fracctl.io.append_jsonl`, flushed and fsync'ed).
A torn last line (a crash in mid-write) is skipped on reading.  On ``--resume`` the header must
match the new run, and the records answer the optimiser's asks without re-simulating anything.
"""

from __future__ import annotations

import os
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .._support.io import append_jsonl, read_jsonl, to_jsonable
from .._support.records import JsonRecord
from ..errors import ConfigError

__all__ = ["History", "HISTORY_NAME", "EvalRecord", "read_header"]

#: File name of the history inside a tuning directory.
HISTORY_NAME = "history.jsonl"

_HEADER_KEYS = ("scenario", "space", "objective", "delta", "margin", "delta_s", "delta_full",
                "seed", "popsize", "sigma0", "initial", "robust")


@dataclass(frozen=True)
class EvalRecord(JsonRecord):
    """One evaluated candidate: a line ``{"type": "eval", ...}`` of ``history.jsonl``.

    Attributes
    ----------
    key : str
        The candidate's key (:func:`fracctl.tuning.space.candidate_key`).
    role : {"reference", "search"}
    generation : int
        -1 for the reference, 0 for the initial design, then CMA-ES generations.
    params : dict
        The candidate's values.
    status : {"feasible", "infeasible", "rejected", "diverged", "failed"}
    cost : float or str
        What CMA-ES minimises (non-finite values spelt "nan", "inf" in the file).
    objective : float, str or None
        The objective's value (None when not evaluated).
    margins : dict
        Per gate: verdict, margin, criteria and ``passed``.
    metrics, violations : dict or None
        The recorded metrics and each constraint's violation (None when not evaluated).
    reason : str or None
        Why the candidate was rejected, infeasible or failed (left out of the line if None).
    """

    _TYPE = "eval"
    _OMIT_NONE = ("reason",)

    key: str
    role: str
    generation: int
    params: dict
    status: str
    cost: Any
    objective: Any
    margins: Any
    metrics: Any
    violations: Any
    reason: str | None = None


class History:
    """Append-only record of evaluated candidates, keyed by candidate.

    Parameters
    ----------
    path : path or None
        The JSONL file; ``None`` keeps the history in memory only.
    header : dict
        Description of the run; written as the first line of a new file, compared with the
        first line of an existing one (keys in ``_HEADER_KEYS``).
    resume : bool
        When the file exists: ``True`` reads it and checks the header, ``False`` raises
        (never overwrite a previous run's history silently).
    """

    def __init__(self, path: str | os.PathLike | None, header: Mapping[str, Any],
                 *, resume: bool = False) -> None:
        self.path = None if path is None else Path(path)
        self.header = to_jsonable(dict(header))
        self._records: dict[str, EvalRecord] = {}
        self._order: list[str] = []
        self.n_loaded = 0
        self.torn_line: int | None = None
        if self.path is None:
            return
        if self.path.exists() and self.path.stat().st_size > 0:
            if not resume:
                raise ConfigError(
                    f"{self.path} already exists; use --resume {self.path.parent} to continue "
                    "that run or choose another --out directory"
                )
            self._load()
        else:
            append_jsonl(self.path, {"type": "header", **self.header})

    def _on_torn(self, line: int) -> None:
        self.torn_line = line

    def _load(self) -> None:
        assert self.path is not None
        try:
            lines = read_jsonl(self.path, on_torn=self._on_torn, numbered=True)
        except ValueError as exc:
            raise ConfigError(f"cannot resume: {exc}") from exc
        if not lines or not isinstance(lines[0][1], dict) or lines[0][1].get("type") != "header":
            raise ConfigError(f"cannot resume: {self.path} does not start with a header line")
        old = lines[0][1]
        for key in _HEADER_KEYS:
            if key in self.header and old.get(key) != self.header.get(key):
                raise ConfigError(
                    f"cannot resume from {self.path}: its {key} differs from this run's "
                    f"({old.get(key)!r} != {self.header.get(key)!r}); resume with the same "
                    "scenario, space, objective, delta and seed"
                )
        for line, data in lines[1:]:
            rec = EvalRecord.from_json(data, f"cannot resume: {self.path}, line {line}")
            if rec.key not in self._records:
                self._order.append(rec.key)
            self._records[rec.key] = rec
        self.n_loaded = len(self._records)
        if self.torn_line is not None:
            # cut the torn line so that appends start on a fresh line
            text = self.path.read_text(encoding="utf-8")
            keep = text.splitlines(keepends=True)[: self.torn_line - 1]
            from .._support.io import write_text

            write_text(self.path, "".join(keep))

    def __contains__(self, key: str) -> bool:
        return key in self._records

    def __len__(self) -> int:
        return len(self._records)

    def get(self, key: str) -> EvalRecord | None:
        """The record of a candidate key, or None."""
        return self._records.get(key)

    def add(self, record: EvalRecord) -> EvalRecord:
        """Append one evaluation record to memory and to the file; return it as stored (its
        values as the file holds them: lists, "nan")."""
        line = to_jsonable(record.to_json())
        rec = EvalRecord.from_json(line)
        if rec.key not in self._records:
            self._order.append(rec.key)
        self._records[rec.key] = rec
        if self.path is not None:
            append_jsonl(self.path, line)
        return rec

    def records(self) -> Iterator[EvalRecord]:
        """Records in the order they were first added."""
        for key in self._order:
            yield self._records[key]


def read_header(directory: str | os.PathLike) -> dict:
    """The header line of ``directory``'s history (what ``--resume DIR`` restores).

    Raises
    ------
    ConfigError
        When the directory has no history, the file does not parse, or its first line is not
        a header.
    """
    path = Path(directory) / HISTORY_NAME
    if not path.is_file():
        raise ConfigError(f"cannot resume: no {HISTORY_NAME} in {str(directory)!r}")
    try:
        lines = read_jsonl(path)
    except ValueError as exc:
        raise ConfigError(f"cannot resume: {exc}") from exc
    if not lines or not isinstance(lines[0], dict) or lines[0].get("type") != "header":
        raise ConfigError(f"cannot resume: {path} does not start with a header line")
    return lines[0]
