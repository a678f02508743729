"""Statistics of a Monte-Carlo study (pure functions on the per-sample records).

A record is ``{"index", "status", "parameters", "metrics", "error"}`` with status ``"ok"``,
``"diverged"`` or ``"failed"``.

Details: ``docs/methods-robustness.md``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any, TypeVar

import numpy as np

from ..problem import _metrics as mk
from ..problem._metrics import is_chattering
from ..problem._uncertainty import Uncertainty

_R = TypeVar("_R", bound=Mapping[str, Any])

__all__ = ["QUANTILES", "latest_records", "flags", "summarize", "relative_deviation"]

QUANTILES: tuple[float, ...] = (0.05, 0.25, 0.5, 0.75, 0.95)
_SATURATION_KEYS = (mk.SATURATED_FRACTION_SS, mk.SATURATED_FRACTION)


def latest_records(records: Iterable[_R]) -> dict[int, _R]:
    """Index -> the last record for that index (a resumed run re-runs failed samples)."""
    out: dict[int, _R] = {}
    for r in records:
        out[int(r["index"])] = r
    return out


def _num(x: Any) -> float | None:
    if isinstance(x, bool) or x is None:
        return None
    if isinstance(x, str):
        try:
            x = float(x)  # "nan" / "inf" as written by fracctl.io.to_jsonable
        except ValueError:
            return None
    if isinstance(x, int | float):
        return float(x)
    return None


def flags(record: Mapping[str, Any], uncertainty: Uncertainty) -> dict[str, bool]:
    """``diverged``, ``saturated`` and ``chattering`` flags of one completed record."""
    m = record.get("metrics", {}) or {}
    sat = None
    for key in _SATURATION_KEYS:
        if key in m:
            sat = _num(m[key])
            break
    chat = _num(m.get(mk.CHATTER))
    return {
        "diverged": record.get("status") == "diverged",
        "saturated": sat is not None and sat > uncertainty.saturation_threshold,
        "chattering": is_chattering(chat, uncertainty.chatter_threshold),
    }


def relative_deviation(
    parameters: Mapping[str, Any], nominal: Mapping[str, Any]
) -> dict[str, list[float] | None]:
    """``parameters / nominal - 1`` per parameter (None where the nominal value is zero)."""
    out: dict[str, list[float] | None] = {}
    for name, value in parameters.items():
        nom = np.atleast_1d(np.asarray(nominal.get(name, np.nan), dtype=float))
        val = np.atleast_1d(np.asarray(value, dtype=float))
        if np.any(nom == 0) or not np.all(np.isfinite(nom)):
            out[name] = None
        else:
            out[name] = (val / nom - 1.0).tolist()
    return out


def _metric_names(records: Sequence[Mapping[str, Any]]) -> list[str]:
    names: list[str] = []
    for r in records:
        for k, x in (r.get("metrics") or {}).items():
            if k not in names and _num(x) is not None:
                names.append(k)
    return names


def summarize(
    records: Iterable[Mapping[str, Any]],
    uncertainty: Uncertainty,
    *,
    samples: int,
    nominal: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Summary statistics of a study (see the module docstring).

    Parameters
    ----------
    records : iterable of dict
        Per-sample records (later records for an index replace earlier ones).
    uncertainty : Uncertainty
        For the saturation and chatter thresholds.
    samples : int
        The study's sample count; indices in ``range(samples)`` without a record are ``missing``.
    nominal : mapping, optional
        Nominal parameters, to express the worst cases as relative deviations.
    """
    by_index = latest_records(records)
    recs = [by_index[i] for i in sorted(by_index) if i < samples]
    missing = [i for i in range(samples) if i not in by_index]
    ok = [r for r in recs if r.get("status") == "ok"]
    diverged = [r for r in recs if r.get("status") == "diverged"]
    failed = [r for r in recs if r.get("status") == "failed"]
    completed = ok + diverged
    flagged = {r["index"]: flags(r, uncertainty) for r in completed}
    n_done = len(completed)

    def frac(key: str) -> float:
        if n_done == 0:
            return math.nan
        return sum(f[key] for f in flagged.values()) / n_done

    metrics: dict[str, Any] = {}
    for name in _metric_names(ok):
        vals, idx = [], []
        for r in ok:
            x = _num(r["metrics"].get(name))
            if x is not None and math.isfinite(x):
                vals.append(x)
                idx.append(int(r["index"]))
        if not vals:
            continue
        arr = np.asarray(vals)
        k = int(np.argmax(arr))
        worst = by_index[idx[k]]
        entry: dict[str, Any] = {
            "n": int(arr.size),
            "mean": float(arr.mean()),
            "std": float(arr.std(ddof=1)) if arr.size > 1 else 0.0,
            "min": float(arr.min()),
            **{f"q{round(q * 100):02d}": float(np.quantile(arr, q)) for q in QUANTILES},
            "max": float(arr.max()),
            "worst": float(arr[k]),
            "worst_index": idx[k],
            "worst_parameters": worst.get("parameters", {}),
        }
        if nominal is not None:
            entry["worst_deviation"] = relative_deviation(worst.get("parameters", {}), nominal)
        metrics[name] = entry

    return {
        "samples": int(samples),
        "counts": {
            "ok": len(ok),
            "diverged": len(diverged),
            "failed": len(failed),
            "missing": len(missing),
            "completed": n_done,
            "saturated": sum(f["saturated"] for f in flagged.values()),
            "chattering": sum(f["chattering"] for f in flagged.values()),
        },
        "fractions": {
            "diverged": frac("diverged"),
            "saturated": frac("saturated"),
            "chattering": frac("chattering"),
            "failed": len(failed) / samples if samples else math.nan,
        },
        "thresholds": {
            "saturation": uncertainty.saturation_threshold,
            "chatter": uncertainty.chatter_threshold,
        },
        "metrics": metrics,
        "diverged_indices": [int(r["index"]) for r in diverged],
        "chattering_indices": sorted(i for i, f in flagged.items() if f["chattering"]),
        "saturated_indices": sorted(i for i, f in flagged.items() if f["saturated"]),
        "failed": [{"index": int(r["index"]), "error": r.get("error")} for r in failed],
        "missing": missing,
    }
