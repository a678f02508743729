"""Runs: one view of what the figures draw, from a SimResult, a mapping of signals (with
``"t"``) or an ``.npz`` file, with its label and the settings it came from.

:func:`as_runs` normalises one run, a sequence or a ``{label: run}`` mapping;
:func:`scenario_setting` reads a dotted scenario key from whatever the run was made of;
:func:`error_norm` is the tracking-error norm of the paper's Figs 3, 4 and 8.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import ConfigError, DimensionError
from ..problem._metrics import error_norm as metrics_error_norm

__all__ = ["Run", "as_runs", "scenario_setting", "error_norm", "flatten_settings"]


@dataclass(frozen=True)
class Run:
    """One run's time base and signals, with the label it is drawn under.

    Parameters
    ----------
    label : str
        Legend entry.
    t : ndarray, shape (N + 1,)
        Time, s.
    signals : Mapping[str, ndarray]
        Signal arrays with ``N + 1`` rows (see the module docstring).
    source : object
        The object the run was made from (a SimResult, a mapping ...), for settings look-ups.
    """

    label: str
    t: np.ndarray
    signals: Mapping[str, np.ndarray]
    source: Any = None

    def signal(self, name: str) -> np.ndarray:
        """Return signal ``name`` as a 2-D float array with ``len(t)`` rows.

        Raises
        ------
        ConfigError
            If the run has no such signal.
        DimensionError
            If its number of rows differs from ``len(t)``.
        """
        if name not in self.signals:
            have = ", ".join(sorted(k for k in self.signals if k != "t")) or "none"
            raise ConfigError(f"run {self.label!r} has no signal {name!r}; it has: {have}")
        arr = np.asarray(self.signals[name], dtype=float)
        if arr.ndim == 1:
            arr = arr[:, None]
        if arr.ndim != 2 or arr.shape[0] != self.t.shape[0]:
            raise DimensionError(
                f"signal {name!r} of run {self.label!r} must have shape ({self.t.shape[0]}, n); "
                f"got {arr.shape}"
            )
        return arr


def flatten_settings(d: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """``{"a": {"b": 1}}`` as ``{"a.b": 1}`` (the dotted keys of a scenario's ``to_dict()``)."""
    out: dict[str, Any] = {}
    for key, value in d.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(flatten_settings(value, name + "."))
        else:
            out[name] = value
    return out


def scenario_setting(obj: Any, key: str, default: Any = None) -> Any:
    """Return a scenario setting by dotted key (``"controller.v_max"``), or ``default``.

    ``obj`` is a Scenario, a SimResult (its ``scenario`` is used), a :class:`Run`, or a mapping
    as returned by ``Scenario.to_dict()``.  Attribute access is tried first, then the flattened
    ``to_dict()``.
    """
    if isinstance(obj, Run):
        obj = obj.source
    scenario = getattr(obj, "scenario", obj)
    if scenario is None:
        return default
    node: Any = scenario
    for part in key.split("."):
        if isinstance(node, Mapping):
            if part not in node:
                node = None
                break
            node = node[part]
        elif hasattr(node, part):
            node = getattr(node, part)
        else:
            node = None
            break
    if node is not None:
        return node
    to_dict = getattr(scenario, "to_dict", None)
    if callable(to_dict):
        return flatten_settings(to_dict()).get(key, default)
    return default


def _label_of(obj: Any, i: int) -> str:
    name = scenario_setting(obj, "name")
    return str(name) if name else f"run {i + 1}"


def _as_run(obj: Any, label: str) -> Run:
    if isinstance(obj, Run):
        return Run(label, obj.t, obj.signals, obj.source)
    if hasattr(obj, "t") and hasattr(obj, "signals"):
        t, signals = obj.t, obj.signals
    elif isinstance(obj, Mapping) or hasattr(obj, "files"):  # dict or numpy NpzFile
        if "t" not in obj:
            raise ConfigError("a run given as a mapping needs a 't' entry (time, s)")
        t, signals = obj["t"], obj
    else:
        raise ConfigError(
            "expected a SimResult, a mapping of signals with 't', or a sequence/mapping of "
            f"those; got {type(obj).__name__}"
        )
    t = np.asarray(t, dtype=float).ravel()
    if t.size < 2:
        raise DimensionError(f"run {label!r} needs at least 2 time samples; got {t.size}")
    return Run(label, t, signals, obj)


def as_runs(results: Any, labels: Sequence[str] | None = None) -> list[Run]:
    """Normalise one run, a sequence of runs or a mapping ``{label: run}`` to a list of Runs.

    Labels come from ``labels`` (one per run), the mapping's keys, or the scenario names
    (``"run i"`` when there is none); repeated labels get a ``" #k"`` suffix.
    """
    if isinstance(results, Mapping) and "t" not in results:
        items: list[tuple[str | None, Any]] = [(str(k), v) for k, v in results.items()]
    elif isinstance(results, Sequence) and not isinstance(results, str | bytes):
        items = [(None, v) for v in results]
    else:
        items = [(None, results)]
    if not items:
        raise ConfigError("no runs to plot; got an empty collection")
    if labels is not None:
        labels = list(labels)
        if len(labels) != len(items):
            raise ConfigError(
                f"labels must have one entry per run ({len(items)}); got {len(labels)}"
            )
        items = [(str(lab), v) for lab, (_, v) in zip(labels, items, strict=True)]
    names = [lab if lab is not None else _label_of(v, i) for i, (lab, v) in enumerate(items)]
    seen: dict[str, int] = {}
    unique = []
    for name in names:
        k = seen.get(name, 0)
        seen[name] = k + 1
        unique.append(name if names.count(name) == 1 else f"{name} #{k + 1}")
    return [_as_run(v, name) for name, (_, v) in zip(unique, items, strict=True)]


def error_norm(run: Any, space: str = "task") -> np.ndarray:
    """Euclidean norm of the tracking error at every sample.

    ``space="task"``: ``||X_d - X||`` (m), the quantity of the paper's Figs 3 and 8;
    ``space="joint"``: ``||q_d - q||`` (rad), Fig. 4.
    """
    run = run if isinstance(run, Run) else as_runs(run)[0]
    if space == "task":
        err = run.signal("X_d") - run.signal("X")
    elif space == "joint":
        err = run.signal("q_d") - run.signal("q")
    else:
        raise ConfigError(f"space must be 'task' or 'joint'; got {space!r}")
    return metrics_error_norm(err)
