"""The task every executor runs: a batch of evaluations through a spec built once per process.

An *evaluator spec* is a small picklable object with a ``key`` (identifying what it builds) and
``build()``, which returns a callable ``evaluate(parameters: list[dict]) -> list[dict]`` mapping
each entry (a sampled plant, a tuning candidate) to an outcome ``{"status", "metrics",
"error"}``. Workers keep built specs in a per-process cache keyed by ``spec.key``, so an
expensive build (the compiled simulator) happens once per process. :func:`run_batch` never lets
one bad entry take down the batch: when the batch call raises, the entries are re-evaluated one
by one. Statuses: ``"ok"``; ``"diverged"`` (the closed loop ran away: a finding, not an error);
``"failed"`` (the evaluation raised, or the worker was lost beyond its retries).
"""

from __future__ import annotations

import traceback
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from ..errors import SimulationDiverged
from ..problem._metrics import DIVERGED

__all__ = [
    "describe_error",
    "Batch",
    "EvaluatorSpec",
    "CallableEvaluator",
    "run_batch",
    "outcome_ok",
    "outcome_failed",
    "build_cached",
]

Outcome = dict[str, Any]
Evaluate = Callable[[Sequence[Mapping[str, np.ndarray]]], list[Outcome]]


@dataclass(frozen=True)
class Batch:
    """A task: sample indices and their parameters (same order)."""

    batch_id: int
    indices: tuple[int, ...]
    parameters: tuple[dict[str, np.ndarray], ...]

    def __len__(self) -> int:
        return len(self.indices)


@runtime_checkable
class EvaluatorSpec(Protocol):
    """A picklable description of an evaluator (see the module docstring)."""

    @property
    def key(self) -> str:
        """The evaluator's identity (read-only: frozen dataclasses implement it)."""
        ...

    def build(self) -> Evaluate:
        """The evaluator itself, built where it runs (a worker process or this one)."""
        ...


def _clean(val: Any) -> Any:
    if val is None or isinstance(val, str):
        return val
    if isinstance(val, bool | np.bool_):
        return bool(val)
    if isinstance(val, int | float | np.integer | np.floating):
        return float(val)
    if isinstance(val, Mapping):
        return {str(k): _clean(x) for k, x in val.items()}
    if isinstance(val, list | tuple | np.ndarray):
        return [_clean(x) for x in (val.tolist() if isinstance(val, np.ndarray) else val)]
    return val


def outcome_ok(metrics: Mapping[str, Any]) -> Outcome:
    """Outcome of a finished simulation; ``"diverged"`` when ``metrics["diverged"]`` is set."""
    m = {str(k): _clean(x) for k, x in metrics.items()}
    diverged = bool(m.get(DIVERGED, False))
    return {"status": "diverged" if diverged else "ok", "metrics": m, "error": None}


def outcome_failed(error: str) -> Outcome:
    """Outcome of a sample whose evaluation could not finish."""
    return {"status": "failed", "metrics": {}, "error": error}


#: What a user reads for Python's arithmetic errors (not the class name).
_ARITHMETIC = {OverflowError: "a numerical overflow (a value beyond 1.8e308)",
               ZeroDivisionError: "a division by zero",
               FloatingPointError: "a floating-point error"}


def describe_error(exc: BaseException) -> str:
    """One line for a user: ``Class: message``, Python's arithmetic errors in words."""
    text = str(exc).strip() or traceback.format_exception_only(type(exc), exc)[-1].strip()
    for kind, words in _ARITHMETIC.items():
        if isinstance(exc, kind):
            detail = exc.args[-1] if exc.args and isinstance(exc.args[-1], str) else text
            return f"{words} in the evaluation ({detail})"
    return f"{type(exc).__name__}: {text}"


@dataclass(frozen=True)
class CallableEvaluator:
    """Evaluate each sample with ``func(parameters) -> metrics`` (a picklable function).

    Injectable work for studies whose model is not the compiled simulator (and for testing the
    executors).  ``SimulationDiverged`` raised by ``func`` gives a ``"diverged"`` outcome; any
    other exception a ``"failed"`` one.
    """

    func: Callable[[Mapping[str, np.ndarray]], Mapping[str, Any]]
    key: str = ""

    def __post_init__(self) -> None:
        if not self.key:
            name = getattr(self.func, "__qualname__", repr(self.func))
            module = getattr(self.func, "__module__", "")
            object.__setattr__(self, "key", f"callable:{module}.{name}")

    def build(self) -> Evaluate:
        """An evaluator that calls ``func`` once per parameter set and records its metrics."""
        func = self.func

        def evaluate(parameters: Sequence[Mapping[str, np.ndarray]]) -> list[Outcome]:
            out = []
            for p in parameters:
                try:
                    out.append(outcome_ok(func(p)))
                except SimulationDiverged as exc:
                    o = outcome_ok({DIVERGED: True})
                    o["error"] = describe_error(exc)
                    out.append(o)
                except Exception as exc:  # noqa: BLE001 - recorded, never dropped
                    out.append(outcome_failed(describe_error(exc)))
            return out

        return evaluate


#: per-process cache of built evaluators (spec.key -> evaluate)
_CACHE: dict[str, Evaluate] = {}
#: how many times this process built an evaluator (for tests and benchmarks)
BUILD_COUNT: dict[str, int] = {}


_CACHE_SIZE = 8


def build_cached(spec: EvaluatorSpec) -> Evaluate:
    """Build ``spec`` once per process and return the cached evaluator."""
    fn = _CACHE.get(spec.key)
    if fn is None:
        fn = spec.build()
        while len(_CACHE) >= _CACHE_SIZE:
            _CACHE.pop(next(iter(_CACHE)))
        _CACHE[spec.key] = fn
        BUILD_COUNT[spec.key] = BUILD_COUNT.get(spec.key, 0) + 1
    return fn


def run_batch(spec: EvaluatorSpec, batch: Batch) -> list[dict[str, Any]]:
    """Evaluate a batch; return one record per sample (index, status, metrics, error).

    Parameters are not echoed back (the driver has them).  If building the evaluator or the
    batch call raises, each sample is retried alone so that the failure lands on the sample(s)
    that cause it.
    """
    try:
        evaluate = build_cached(spec)
    except Exception as exc:  # noqa: BLE001 - every sample is reported as failed
        msg = f"building the evaluator failed: {describe_error(exc)}"
        return [{"index": i, **outcome_failed(msg)} for i in batch.indices]
    try:
        outcomes = evaluate(list(batch.parameters))
        if len(outcomes) != len(batch):
            raise RuntimeError(
                f"evaluator returned {len(outcomes)} outcomes for {len(batch)} samples"
            )
    except Exception:  # noqa: BLE001 - isolate the culprit sample by sample
        outcomes = []
        for p in batch.parameters:
            try:
                (one,) = evaluate([p])
            except Exception as exc:  # noqa: BLE001
                one = outcome_failed(describe_error(exc))
            outcomes.append(one)
    return [{"index": int(i), **o} for i, o in zip(batch.indices, outcomes, strict=True)]
