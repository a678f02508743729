"""Run a ``fracctl`` command with wall-clock timers on its stages (for the benchmarks).

``python scripts/_stage_timer.py OUT.json -m fracctl tune ...`` wraps, in this process, the
functions each stage of robust tuning goes through, runs the command as ``python -m fracctl``
would, and at exit writes ``{stage: {"s": seconds, "calls": n}}`` to ``OUT.json``.  Nested
stages are not double counted (only the outermost timed call of a stage counts).  A function
that does not exist in the checkout (another layout) is skipped: its stage reports no calls.
"""

from __future__ import annotations

import atexit
import functools
import importlib
import json
import runpy
import sys
import time

#: stage -> (module, attribute path) of the functions timed
STAGES = {
    "gate: stability tests": [("fracctl.fjedr._gates", "StabilityTests.__call__")],
    "gate: design check on the box": [("fracctl.fjedr._plantset", "LinearGate.__call__")],
    "simulation: plant set": [("fracctl.tuning.plant_eval", "PlantEvaluator.__call__")],
    "simulation: nominal": [("fracctl.tuning.evaluate", "BatchEvaluator.__call__")],
    "certification": [("fracctl.tuning.certify", "certify"), ("fracctl.tuning.core", "certify")],
    "figures": [("fracctl.fjedr._plant", "FJEDRPlant.write_figures"),
                ("fracctl.tuning.figures", "plot_history")],
}
_TOTALS: dict[str, dict[str, float]] = {k: {"s": 0.0, "calls": 0} for k in STAGES}
_ACTIVE: dict[str, int] = {k: 0 for k in STAGES}


def _wrap(stage: str, fn):
    if getattr(fn, "_fracctl_stage", None):
        return fn

    @functools.wraps(fn)
    def timed(*args, **kwargs):
        outer = _ACTIVE[stage] == 0
        _ACTIVE[stage] += 1
        t0 = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            _ACTIVE[stage] -= 1
            if outer:
                _TOTALS[stage]["s"] += time.perf_counter() - t0
                _TOTALS[stage]["calls"] += 1

    timed._fracctl_stage = stage  # type: ignore[attr-defined]
    return timed


def install() -> None:
    """Wrap every function of :data:`STAGES` that exists."""
    for stage, targets in STAGES.items():
        for module, path in targets:
            try:
                owner = importlib.import_module(module)
            except ImportError:
                continue
            *parents, name = path.split(".")
            for p in parents:
                owner = getattr(owner, p, None)
            if owner is not None and callable(getattr(owner, name, None)):
                setattr(owner, name, _wrap(stage, getattr(owner, name)))


def main() -> None:
    out, flag, module, *rest = sys.argv[1:]
    if flag != "-m":
        raise SystemExit("usage: _stage_timer.py OUT.json -m MODULE [ARGS ...]")
    install()

    def dump() -> None:
        with open(out, "w", encoding="utf-8") as fh:
            json.dump(_TOTALS, fh)

    atexit.register(dump)
    sys.argv = [module, *rest]
    runpy.run_module(module, run_name="__main__", alter_sys=True)


if __name__ == "__main__":
    main()
