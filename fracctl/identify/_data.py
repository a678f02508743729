"""Measured data for identification: read (CSV, NPZ), checked, made deviations from the
operating point.

A record is a time column, an input column and an output column. Its start is an operating
point, not a response: the fit sees ``u - u0`` and ``y - y0`` with ``u0 = u(0)`` and ``y0``
the mean of the output over the samples before the input first leaves ``u0`` (``y(0)`` when it
moves at the second sample; a mean of the rest period keeps one noisy first sample from
biasing the gain), unless the baselines are given. A step switched on at the first sample
needs ``input_baseline``, the value before the step. Time must increase strictly; samples may be
non-uniform (the model is then simulated on a uniform grid, :mod:`._simulate`).
"""

from __future__ import annotations

import csv
import io
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._support.io import MAX_INPUT_BYTES, read_text
from ..errors import ConfigError, DimensionError, ResourceLimitError

__all__ = ["IdentificationData", "read_table", "prepare", "columns"]

#: Relative spread of the time steps below which a record counts as uniformly sampled.
UNIFORM_TOL = 1e-3
#: Largest record fitted: a fit costs hundreds of model responses, each O(N log N) (about
#: 5 ms at N = 1000, 1 s at 2e5).
MAX_SAMPLES = 200_000


@dataclass(frozen=True, eq=False)
class IdentificationData:
    """A checked record: times ``t`` [s] and the deviations ``u``, ``y`` from the baselines.

    Attributes
    ----------
    t, u, y : ndarray
        Times (strictly increasing), input and output deviations.
    input_baseline, output_baseline : float
        The operating point subtracted (``u0``, ``y0``).
    uniform : bool
        True when the steps differ by less than :data:`UNIFORM_TOL` relative.
    dropped : int
        Rows dropped for non-finite samples (``dropna=True``).
    names : dict
        Column names of ``time``, ``input`` and ``output`` (for reports).
    """

    t: np.ndarray
    u: np.ndarray
    y: np.ndarray
    input_baseline: float
    output_baseline: float
    uniform: bool
    dropped: int = 0
    names: dict | None = None

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.t.size)

    def part(self, stop: int) -> IdentificationData:
        """The first ``stop`` samples (the estimation part of a split record)."""
        return IdentificationData(self.t[:stop], self.u[:stop], self.y[:stop],
                                  self.input_baseline, self.output_baseline, self.uniform,
                                  self.dropped, self.names)


def read_table(path: str | os.PathLike, limit: int = MAX_INPUT_BYTES) -> dict[str, np.ndarray]:
    """The columns of a CSV (header row) or NPZ file, by name, as float arrays.

    A first column with an empty name (the index that pandas-style exports write) is left
    out; an empty cell is NaN.

    Raises
    ------
    ResourceLimitError
        A file larger than ``limit`` bytes (:data:`fracctl._support.io.MAX_INPUT_BYTES`).
    ConfigError
        Unreadable, no header, a cell that is not a number, ragged rows, an NPZ entry that is
        not a 1-D numeric array.
    """
    p = Path(path)
    if p.suffix.lower() == ".npz":
        return _read_npz(p, limit)
    text = read_text(p, "data file", limit)
    return _parse_csv(text, os.fspath(p))


def _read_npz(p: Path, limit: int) -> dict[str, np.ndarray]:
    try:
        size = p.stat().st_size
    except OSError as exc:
        raise ConfigError(f"cannot read data file {os.fspath(p)!r}: {exc.strerror}") from None
    if size > limit:
        raise ResourceLimitError(f"data file {os.fspath(p)!r} is larger than the limit of "
                                 f"{limit} bytes ({limit / 2**20:g} MiB, "
                                 "fracctl.io.MAX_INPUT_BYTES)")
    try:
        with np.load(p, allow_pickle=False) as z:
            raw = {k: z[k] for k in z.files}
    except (OSError, ValueError, EOFError) as exc:
        raise ConfigError(f"data file {os.fspath(p)!r} is not a readable .npz: {exc}") from None
    out = {}
    for k, v in raw.items():
        if v.ndim != 1 or not np.issubdtype(v.dtype, np.number) or np.iscomplexobj(v):
            raise ConfigError(f"{os.fspath(p)!r}: entry {k!r} must be a 1-D real array; got "
                              f"shape {v.shape}, dtype {v.dtype}")
        out[k] = v.astype(float)
    return out


def _parse_csv(text: str, where: str) -> dict[str, np.ndarray]:
    rows = [r for r in csv.reader(io.StringIO(text)) if any(c.strip() for c in r)]
    if len(rows) < 2:
        raise ConfigError(f"{where!r} needs a header row and data rows; got {len(rows)} row(s)")
    header = [h.strip() for h in rows[0]]
    skip = 1 if header and header[0] == "" else 0
    names = header[skip:]
    if "" in names or len(set(names)) != len(names):
        raise ConfigError(f"{where!r}: every column needs a distinct name in the header; got "
                          f"{header}")
    data = np.empty((len(rows) - 1, len(names)))
    for i, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise ConfigError(f"{where!r} line {i}: {len(row)} cells, the header has "
                              f"{len(header)}")
        for j, cell in enumerate(row[skip:]):
            try:
                data[i - 2, j] = float(cell) if cell.strip() else np.nan
            except ValueError:
                raise ConfigError(f"{where!r} line {i}, column {names[j]!r}: {cell!r} is not "
                                  "a number") from None
    return {name: data[:, j] for j, name in enumerate(names)}


def _column(table: dict[str, np.ndarray], name: str, role: str) -> np.ndarray:
    if name not in table:
        raise ConfigError(f"no column {name!r} (the {role}) in the data; the columns are "
                          f"{', '.join(repr(k) for k in table)}")
    return np.asarray(table[name], dtype=float)


def _finite_rows(cols: dict[str, np.ndarray], dropna: bool) -> tuple[np.ndarray, int]:
    bad = ~np.all([np.isfinite(c) for c in cols.values()], axis=0)
    if not bad.any():
        return np.ones(bad.size, bool), 0
    if dropna:
        return ~bad, int(bad.sum())
    parts = []
    for name, c in cols.items():
        idx = np.flatnonzero(~np.isfinite(c))
        if idx.size:
            rows = ", ".join(str(k + 1) for k in idx[:5]) + (", ..." if idx.size > 5 else "")
            parts.append(f"{name!r} {idx.size} (data rows {rows})")
    raise ConfigError(f"{int(bad.sum())} row(s) with NaN or infinite samples: "
                      f"{'; '.join(parts)}; drop them with --dropna (dropna=True)")


def _check_time(t: np.ndarray) -> bool:
    d = np.diff(t)
    if np.any(d <= 0):
        k = int(np.flatnonzero(d <= 0)[0])
        raise ConfigError(f"time must increase strictly; sample {k + 2} (t = {t[k + 1]:g}) "
                          f"does not follow sample {k + 1} (t = {t[k]:g})")
    return bool(np.ptp(d) <= UNIFORM_TOL * d.mean())


def _rest_level(u: np.ndarray, y: np.ndarray, u0: float) -> float:
    """The output's operating point: the mean of the samples before the input first leaves
    ``u0`` (the record's rest period), ``y(0)`` when the input moves at once."""
    moved = np.flatnonzero(u != u0)
    k = int(moved[0]) if moved.size else 1
    return float(np.mean(y[: max(k, 1)]))


def prepare(t: Any, u: Any, y: Any, *, input_baseline: float | None = None,
            output_baseline: float | None = None, dropna: bool = False,
            names: dict | None = None) -> IdentificationData:
    """Check a record and subtract the operating point (module docstring).

    Raises
    ------
    DimensionError
        Columns of different lengths or not 1-D.
    ConfigError
        Non-finite samples (unless ``dropna``), time not strictly increasing, fewer than
        3 samples, an input that never changes (nothing to identify), an output that never
        moves.
    """
    names = names or {"time": "t", "input": "u", "output": "y"}
    cols = {names[k]: np.asarray(v, dtype=float) for k, v in
            (("time", t), ("input", u), ("output", y))}
    if any(c.ndim != 1 for c in cols.values()) or len({c.size for c in cols.values()}) != 1:
        raise DimensionError("t, u and y must be 1-D arrays of one length; got shapes "
                             + ", ".join(f"{k} {c.shape}" for k, c in cols.items()))
    keep, dropped = _finite_rows(cols, dropna)
    tt, uu, yy = (c[keep] for c in cols.values())
    if tt.size < 3:
        raise ConfigError(f"identification needs at least 3 samples; got {tt.size}")
    if tt.size > MAX_SAMPLES:
        raise ResourceLimitError(
            f"{tt.size} samples is more than the {MAX_SAMPLES} a fit takes (it costs hundreds "
            "of model responses of O(N log N) each); decimate the record (e.g. every "
            f"{-(-tt.size // MAX_SAMPLES)}th sample) or fit a part of it")
    uniform = _check_time(tt)
    u0 = float(uu[0]) if input_baseline is None else float(input_baseline)
    y0 = float(output_baseline) if output_baseline is not None else _rest_level(uu, yy, u0)
    du, dy = uu - u0, yy - y0
    scale = max(np.abs(uu).max(), 1e-300)
    if np.all(np.abs(du) <= 1e-12 * scale):
        raise ConfigError(
            f"the input {names['input']!r} never changes (u = {uu[0]:g} throughout, baseline "
            f"{u0:g}): it excites nothing, so nothing can be identified; for a step switched "
            "on at the first sample give the value before it with --input-baseline")
    if np.ptp(yy) <= 1e-12 * max(np.abs(yy).max(), 1e-300):
        raise ConfigError(f"the output {names['output']!r} never moves (y = {yy[0]:g} "
                          "throughout): the input has no visible effect to identify")
    return IdentificationData(tt, du, dy, u0, y0, uniform, dropped, names)


def columns(path: str | os.PathLike, *names: str, roles: tuple[str, ...] = ()
            ) -> list[np.ndarray]:
    """The named columns of a CSV or NPZ file (:func:`read_table`); a missing or misspelt
    name is a ConfigError that lists the file's columns."""
    table = read_table(path)
    roles = roles or tuple(f"column {i + 1}" for i in range(len(names)))
    return [_column(table, n, r) for n, r in zip(names, roles, strict=True)]
