"""``fracctl.export``: build, verify and write the discrete controller of a design."""

from __future__ import annotations

import json
import math
import os
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._support.io import probe_dir, to_jsonable, write_error
from ..errors import ConfigError
from ._c import c_sources, find_compiler, self_check
from ._memory import METHODS
from ._python import load_python, python_source
from ._target import Target, load_target
from ._verify import degraded, lowest_safe_rate, sweep_rates

__all__ = ["export", "ExportResult", "MAX_RATE_HZ", "FILES", "MAX_OPERATOR_ERROR"]

#: the highest sample rate an export accepts [Hz]
MAX_RATE_HZ = 1e6
#: the files an export writes
FILES = ("fracctl_controller.h", "fracctl_controller.c", "controller.py", "test_vectors.csv",
         "export.json")
#: the operator error a method must reach to be picked under --max-states
MAX_OPERATOR_ERROR = 0.05
#: relative agreement required between the C code, the Python code and the test vectors
AGREEMENT = 1e-12


@dataclass(frozen=True, eq=False)
class ExportResult:
    """What :func:`export` built: ``report`` (the content of export.json), the files' texts
    and, when written, ``directory``."""

    report: dict[str, Any]
    files: dict[str, str] = field(repr=False)
    directory: Path | None = None

    def to_dict(self) -> dict[str, Any]:
        """The content of export.json."""
        return self.report


def _check_rate(rate: Any) -> float | str:
    if isinstance(rate, str) and rate == "auto":
        return rate
    try:
        r = float(rate)
    except (TypeError, ValueError):
        raise ConfigError(f"--rate must be a sample rate in Hz or 'auto'; got {rate!r}") from None
    if not (r > 0 and math.isfinite(r)):
        raise ConfigError(f"--rate must be > 0 Hz; got {rate!r}")
    if r > MAX_RATE_HZ:
        raise ConfigError(f"--rate must be at most {MAX_RATE_HZ:.0e} Hz (1 MHz); got {r:g}")
    return r


def _check_out(out: Any, force: bool) -> Path | None:
    if out is None:
        return None
    p = Path(out)
    if p.exists() and not p.is_dir():
        raise ConfigError(f"--out must be a directory; {str(p)!r} is a file")
    if p.is_dir() and any(p.iterdir()) and not force:
        raise ConfigError(f"output directory {str(p)!r} exists and is not empty; choose "
                          f"another --out or pass --force to replace its export files")
    probe_dir(p)  # writable (OutputError naming the cause), nothing left behind
    return p


def _spec(tg: Target, method: str, rate: float, window: int | None, omega_f: Any):
    if tg.kind == "fopid":
        from ._fopid import fopid_spec, with_filter

        ctrl, note = with_filter(tg.plant.controller, rate, omega_f)
        return fopid_spec(tg.plant, ctrl, method, rate, window=window), ctrl, note
    from ..fjedr import URDFArm
    from ._robot import minimum_rate, robot_spec

    if isinstance(tg.scenario.robot.links, URDFArm):
        raise ConfigError(f"export supports the planar arm of eq (52) (paper-sim1, paper-sim2 "
                          f"and scenarios like them); {tg.name!r} is a URDF arm, whose "
                          f"controller (closed-loop IK, damped least squares) is not exported")
    lo = minimum_rate(tg.scenario)
    if rate < lo:
        raise ConfigError(f"--rate {rate:g} Hz is too low for the inner loop: its "
                          f"electromechanical mode sqrt(k_m k_b/(L J_m)) needs at least 10 "
                          f"samples per period, i.e. a rate >= {math.ceil(lo)} Hz")
    return robot_spec(tg.scenario, method, rate, window=window), None, None


def _pick(tg: Target, rate: float, method: str | None, max_states: int | None,
          omega_f: Any) -> tuple[Any, Any, Any, list[dict]]:
    """The spec of ``method`` or, under ``max_states``, of the most accurate method whose
    state count fits (gl-short with the longest window that fits)."""
    if max_states is None:
        spec, ctrl, note = _spec(tg, method or "soe", rate, None, omega_f)
        return spec, ctrl, note, []
    tried = []
    best = None
    for m in ([method] if method else METHODS):
        window = _budget_window(tg, rate, omega_f, max_states) if m == "gl-short" else None
        spec, ctrl, note = _spec(tg, m, rate, window, omega_f)
        err = max((o["error"] for o in spec.operators), default=0.0)
        tried.append({"method": m, "states": spec.n_states, "operator_error": err})
        if spec.n_states <= max_states and err <= MAX_OPERATOR_ERROR and (
                best is None or err < best[3]):
            best = (spec, ctrl, note, err)
    if best is None:
        opts = "; ".join(f"{t['method']}: {t['states']} states, error {t['operator_error']:.2g}"
                         for t in tried)
        raise ConfigError(f"no method meets --max-states {max_states} with an operator error "
                          f"<= {MAX_OPERATOR_ERROR:g} ({opts}); raise --max-states")
    return best[0], best[1], best[2], tried


def _budget_window(tg: Target, rate: float, omega_f: Any, max_states: int) -> int:
    """The longest gl-short window whose controller has at most ``max_states`` states (the
    states beyond the operators' windows measured on a one-sample window)."""
    spec = _spec(tg, "gl-short", rate, 1, omega_f)[0]
    n_ops = max(len(spec.operators), 1)
    return max(1, (max_states - (spec.n_states - n_ops)) // n_ops)


def _loop(tg: Target, spec: Any, ctrl: Any, module: Any, cc: str | None) -> dict[str, Any]:
    if tg.kind == "fopid":
        from ._fopid import fopid_loop

        return fopid_loop(tg.plant, ctrl, module.Controller(), spec.rate_hz)
    from ._robot import robot_loop

    return robot_loop(tg.scenario, spec, cc)


def _csv(spec: Any, rows: np.ndarray) -> str:
    n_in, n_out = len(spec.inputs), len(spec.outputs)
    head = ",".join([f"in{k}" for k in range(n_in)] + [f"out{k}" for k in range(n_out)])
    body = "\n".join(",".join(repr(float(v)) for v in r) for r in rows)
    return head + "\n" + body + "\n"


def _agreement(a: np.ndarray, b: np.ndarray) -> float:
    """Worst ``|a - b| / max(|b|, 1e-300)``."""
    return float(np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-300))) if a.size else 0.0


def _python_rows(module: Any, rows: np.ndarray, n_in: int) -> np.ndarray:
    c = module.Controller()
    return np.array([c.step(r[:n_in]) for r in rows])


def _build(tg: Target, rate: float, method: str | None, max_states: int | None, omega_f: Any,
           cc: str | None) -> tuple[Any, dict, dict, str]:
    spec, ctrl, note, tried = _pick(tg, rate, method, max_states, omega_f)
    header, source, prog = c_sources(spec)
    py = python_source(spec)
    module = load_python(py)
    loop = _loop(tg, spec, ctrl, module, cc)
    rows = loop["rows"]
    n_in = len(spec.inputs)
    py_out = _python_rows(module, rows, n_in)
    files = {"fracctl_controller.h": header, "fracctl_controller.c": source,
             "controller.py": py, "test_vectors.csv": _csv(spec, np.column_stack(
                 [rows[:, :n_in], py_out]))}
    err = max((o["error"] for o in spec.operators), default=0.0)
    report = {
        "target": tg.name, "kind": tg.kind, "rate_hz": spec.rate_hz, "method": spec.method,
        "inputs": [s.to_dict() for s in spec.inputs],
        "outputs": [s.to_dict() for s in spec.outputs],
        "states": spec.n_states, "memory_bytes": 8 * max(spec.n_states, 1),
        "work_bytes": 8 * (max(prog.work, 1) + max(spec.n_states, 1)),
        "ops_per_step": prog.flops, "operator_error": err,
        "operators": list(spec.operators), "closed_loop": loop["closed_loop"],
        "diverged": loop["diverged"], "test_vector_rows": int(rows.shape[0]),
        "python_check": {"max_rel_error": _agreement(py_out, rows[:, n_in:]),
                         "against": "the closed-loop run's outputs"},
        "methods_tried": tried, "notes": [note] if note else [],
    }
    if "step_check" in loop:
        report["step_check"] = loop["step_check"]
    return spec, report, files, py


def _c_check(files: dict[str, str], report: dict, cc: str | None, stage: Path) -> None:
    """Compile the C files in ``stage`` and compare them with the test vectors."""
    if cc is None:
        report["c_check"] = {"skipped": "no C compiler (gcc or cc) on the PATH: the C check "
                             "was skipped"}
        return
    res = self_check(stage, len(report["outputs"]), cc=cc)
    vec = np.loadtxt(stage / "test_vectors.csv", delimiter=",", skiprows=1, ndmin=2)
    want = vec[:, len(report["inputs"]):]
    err = _agreement(res["outputs"], want)
    report["c_check"] = {"compiler": res["compiler"], "flags": res["flags"],
                         "max_rel_error": err, "passed": err <= AGREEMENT}


def _sweep(tg: Target, method: str | None, max_states: int | None, omega_f: Any, cc: Any,
           lo: float, hi: float) -> tuple[float | None, dict]:
    def check(r: float) -> dict:
        return _build(tg, r, method, max_states, omega_f, cc)[1]

    return lowest_safe_rate(sweep_rates(lo, hi), check)


def _rate_range(tg: Target) -> tuple[float, float]:
    if tg.kind == "robot":
        from ._robot import minimum_rate

        lo = minimum_rate(tg.scenario)
        return lo, max(4 * lo, 2.0 / tg.scenario.sim.h)
    G, C = tg.plant.G, tg.plant.controller.transfer_function()
    m = (C * G).margins(n=800)
    wgc = max((w for w in m.gain_crossovers if math.isfinite(w)), default=1.0)
    return max(wgc / (2 * math.pi) * 2, 1.0), wgc / (2 * math.pi) * 40


def _other_metrics(report: dict) -> list[str]:
    """A note naming the metrics beside the ITAE that differ by more than 10 %."""
    off = [f"{k} {v['rel_diff'] * 100:+.0f} %" for k, v in report["closed_loop"].items()
           if k != "itae" and abs(v["continuous"]) > 1e-12 and math.isfinite(v["rel_diff"])
           and abs(v["rel_diff"]) > 0.10 and k != "chatter"]
    if not off:
        return []
    return ["beside the ITAE, these metrics differ from the design's by more than 10 %: "
            + ", ".join(off) + " (the ITAE weighs late times and can hide a changed transient)"]


def _publish(stage: Path, out: Path) -> None:
    """Move the complete files from ``stage`` into ``out`` (a missing ``out``: the staging
    directory's files are renamed into a new directory made beside it)."""
    try:
        out.mkdir(parents=True, exist_ok=True)
        for name in FILES:
            os.replace(stage / name, out / name)
    except OSError as exc:
        raise write_error(out, exc) from None


def export(target: Any, rate: Any = "auto", *, method: str | None = None,
           max_states: int | None = None, out: Any = None, force: bool = False,
           omega_f: float | None = None, check_c: bool = True) -> ExportResult:
    """Export the controller of ``target`` as C99 and Python, verified in the closed loop.

    Parameters
    ----------
    target : Scenario, LTIPlant, str or path
        A scenario (built-in name, ``.toml``, a robot tuning's ``DIR/tuned.toml``) or an
        FO-PID result (``DIR/tuned.toml`` of ``tune --plant``).
    rate : float or "auto"
        Sample rate [Hz], at most 1 MHz; ``"auto"``: the lowest rate of a sweep at which the
        closed loop is within 5 % of the design's ITAE and stable.
    method : {"soe", "oustaloup", "gl-short"}, optional
        The fractional memory (:mod:`fracctl.export._memory`); default ``soe``.
    max_states : int, optional
        State budget: the most accurate method (operator error <= 0.05) within it.
    out : path, optional
        Directory for the files (:data:`FILES`); refused if it exists with files, unless
        ``force``.  None: nothing is written.
    omega_f : float, optional
        Derivative filter [rad/s] of an FO-PID (default: the design's, or 0.2 pi rate).
    check_c : bool
        Compile the C code and replay the test vectors (skipped without a compiler).

    Returns
    -------
    ExportResult
    """
    t0 = time.perf_counter()
    r = _check_rate(rate)
    if method is not None and method not in METHODS:
        raise ConfigError(f"--method must be one of {', '.join(METHODS)}; got {method!r}")
    if max_states is not None and (not isinstance(max_states, int) or max_states < 1):
        raise ConfigError(f"--max-states must be an integer >= 1; got {max_states!r}")
    dest = _check_out(out, force)
    tg = load_target(target)
    cc = find_compiler()
    sweep = None
    if r == "auto":
        lo, hi = _rate_range(tg)
        safe, tried = _sweep(tg, method, max_states, omega_f, cc, lo, hi)
        sweep = {"tried": {f"{k:g}": v for k, v in tried.items()}, "lowest_safe_hz": safe}
        if safe is None:
            raise ConfigError(f"no rate up to {hi:g} Hz keeps the closed loop within 5 % of the "
                              f"design's ITAE; check the design")
        r = safe
    spec, report, files, _ = _build(tg, float(r), method, max_states, omega_f, cc)
    why = degraded(report)
    report["degraded"] = why
    if why and sweep is None:
        lo, hi = _rate_range(tg)
        safe, tried = _sweep(tg, method, max_states, omega_f, cc, max(lo, float(r)), hi)
        sweep = {"tried": {f"{k:g}": v for k, v in tried.items()}, "lowest_safe_hz": safe}
        report["notes"].append(f"at {float(r):g} Hz {why}; the lowest safe rate found by a "
                               f"sweep is {safe:g} Hz (--rate auto)" if safe else
                               f"at {float(r):g} Hz {why}; no safe rate found up to {hi:g} Hz")
    report["sweep"] = sweep
    report["notes"] += _other_metrics(report)
    if dest is not None:
        try:
            dest.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise write_error(dest, exc) from None
    with tempfile.TemporaryDirectory(prefix=".fracctl-export-",
                                     dir=dest.parent if dest else None) as tmp:
        stage = Path(tmp)
        for name, text in files.items():
            (stage / name).write_text(text)
        if check_c:
            _c_check(files, report, cc, stage)
        else:
            report["c_check"] = {"skipped": "not requested"}
        report["seconds"] = time.perf_counter() - t0
        files["export.json"] = json.dumps(to_jsonable(report), indent=2, allow_nan=True) + "\n"
        (stage / "export.json").write_text(files["export.json"])
        if dest is not None:
            if dest.is_dir() and force:
                for name in FILES:
                    (dest / name).unlink(missing_ok=True)
            _publish(stage, dest)
    return ExportResult(report, files, dest)
