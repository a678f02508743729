"""The tuning history: one JSON line per evaluated candidate, written as the search goes.

The first line is a header describing the run (scenario, space, objective, delta, seed); every
other line is one evaluation record (:func:`fracctl.io.append_jsonl`, flushed and fsync'ed).
A torn last line (a crash in mid-write) is skipped on reading.  On ``--resume`` the header must
match the new run, and the records answer the optimiser's asks without re-simulating anything.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .._support.io import append_jsonl, read_jsonl, to_jsonable
from .._support.records import JsonRecord
from ..errors import ConfigError
from ..problem._objective import TIER_FAILED, TIER_INFEASIBLE, TIER_REJECTED

__all__ = ["History", "HISTORY_NAME", "EvalRecord", "read_header", "check_record",
           "run_lock"]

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
        self._lock: Any = None
        if self.path is None:
            return
        if self.path.is_symlink():
            raise ConfigError(
                f"{self.path} is a symbolic link (to {os.readlink(self.path)!r}); the history "
                "of a run is written only inside its directory: remove the link or choose "
                "another --out directory"
            )
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            from .._support.io import write_error

            raise write_error(self.path, exc) from None
        self._lock = run_lock(self.path.parent)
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
        scales: list[tuple[float, int]] = []
        for line, data in lines[1:]:
            where = f"cannot resume: {self.path}, line {line}"
            rec = check_record(EvalRecord.from_json(data, where), where, scales)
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


#: statuses of an evaluation record and the range [lo, hi] of the cost each gets
#: (:meth:`fracctl.tuning.objective.Objective.score`, :func:`~.objective.rejected_cost`)
_COST_RANGE = {
    "feasible": (0.0, 1.0),
    "infeasible": (TIER_INFEASIBLE, TIER_INFEASIBLE + 1e3),
    "diverged": (TIER_FAILED, TIER_FAILED),
    "failed": (TIER_FAILED, TIER_FAILED),
    "rejected": (TIER_REJECTED, TIER_REJECTED + 1e3),
}
_ROLES = ("reference", "search")


def check_record(rec: EvalRecord, where: str,
                 scales: list[tuple[float, int]] | None = None) -> EvalRecord:
    """``rec`` if it is a record the tuner could have written, else ConfigError at ``where``.

    A history read back on ``--resume`` answers the optimiser without simulating, so a line
    edited by hand must not become the tuned result: the status is one of the tuner's, the
    cost a finite number in that status's tier, the key that of the parameters (finite
    numbers), a feasible record has no violation and a finite objective, and every feasible
    search record implies the same cost scale ``j0 = j (1 - cost) / cost`` (cost = j / (j +
    j0); the reference is scored before the scale is known): ``scales`` collects them.
    """
    from ..problem._space import candidate_key

    def bad(why: str) -> ConfigError:
        return ConfigError(f"{where}: {why}; the record was not written by fracctl tune "
                           "(edited or corrupted): remove the line or start a new run")

    if rec.status not in _COST_RANGE:
        raise bad(f"status {rec.status!r} is none of {sorted(_COST_RANGE)}")
    if rec.role not in _ROLES:
        raise bad(f"role {rec.role!r} is none of {list(_ROLES)}")
    cost = rec.cost
    if isinstance(cost, bool) or not isinstance(cost, int | float) or not math.isfinite(cost):
        raise bad(f"cost {cost!r:.40} is not a finite number")
    lo, hi = _COST_RANGE[rec.status]
    if not lo <= cost <= hi or (rec.status == "feasible" and cost >= 1.0):
        raise bad(f"cost {cost!r} is outside the range [{lo:g}, {hi:g}] of a {rec.status} "
                  "candidate")
    values = rec.params.values()
    if not all(isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
               for v in values):
        raise bad("a parameter is not a finite number")
    if candidate_key(rec.params) != rec.key:
        raise bad(f"key {rec.key!r:.80} is not that of its parameters")
    if rec.status == "feasible":
        _check_feasible(rec, bad, scales)
    return rec


def _check_feasible(rec: EvalRecord, bad: Any, scales: list | None) -> None:
    j = rec.objective
    if isinstance(j, bool) or not isinstance(j, int | float) or not math.isfinite(j):
        raise bad(f"a feasible candidate's objective {j!r:.40} is not a finite number")
    viol = rec.violations or {}
    if not isinstance(viol, Mapping) or any(
            not isinstance(v, int | float) or v != 0 for v in viol.values()):
        raise bad("a feasible candidate has a constraint violation")
    j = max(float(j), 0.0)
    if scales is None or j <= 0 or rec.cost <= 0 or rec.role == "reference":
        return  # the reference is scored before its objective becomes the scale
    j0 = j * (1.0 - rec.cost) / rec.cost
    if scales and not math.isclose(j0, scales[0][0], rel_tol=1e-6):
        raise bad(f"its cost {rec.cost!r} does not follow from its objective {j!r} with the "
                  f"cost scale {scales[0][0]:.6g} of the other feasible records")
    scales.append((j0, 0))


#: directories whose run lock this process holds: realpath -> [fd, holders]
_LOCKS: dict[str, list[int]] = {}


def run_lock(directory: str | os.PathLike) -> Any:
    """Hold the run lock of ``directory`` while the returned handle lives (ConfigError when
    another process holds it: two ``tune --resume D`` at once would both append to D).

    An exclusive ``flock`` of the directory itself (no file is added to it), shared by the
    holders of this process and released when the last handle is collected.
    """
    import fcntl
    import weakref

    key = os.path.realpath(directory)
    if key not in _LOCKS:
        try:
            fd = os.open(key, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
        except OSError:
            return None  # not a directory one can open: its writes fail with their own error
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            raise ConfigError(
                f"another fracctl run is using {os.fspath(directory)!r} (its directory is "
                "locked): wait for it to finish, or choose another --out directory"
            ) from None
        _LOCKS[key] = [fd, 0]
    _LOCKS[key][1] += 1

    class _Handle:
        pass

    handle = _Handle()
    weakref.finalize(handle, _release, key)
    return handle


def _release(key: str) -> None:
    entry = _LOCKS.get(key)
    if entry is None:
        return
    entry[1] -= 1
    if entry[1] <= 0:
        del _LOCKS[key]
        os.close(entry[0])  # closing the descriptor releases the flock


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
