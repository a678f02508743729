"""The outputs of one closed-loop run: result.json, signals.npz, figures and summary.md.

:func:`write_run` writes everything into a staging directory beside the target and publishes
it only when every file is complete, so a failure (an exception while drawing, a full disk)
leaves the target directory as it was.  Every file is written atomically with
:mod:`fracctl.io`.

Details: ``docs/methods-outputs.md``.
"""

from __future__ import annotations

import math
import os
import shutil
import tempfile
import time
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._support.io import to_jsonable, write_json, write_npz, write_text
from ..errors import ConfigError
from ..problem import _metrics as mk
from ..problem._metrics import CHATTER_LIMIT, METRIC_DOCS, is_chattering, metric_kind
from . import _plotting as plotting
from ._runs import flatten_settings

if TYPE_CHECKING:  # pragma: no cover
    from ..figures._worker import FigureWorker

#: the staging directory's folder the figure worker draws into
_WORKER_DIR = ".figures"

__all__ = [
    "Claim",
    "flag_set",
    "paper_claims",
    "result_dict",
    "summary_markdown",
    "write_run",
    "OUTPUT_FILES",
    "CHATTER_LIMIT_PER_S",
    "chatter_detected",
]

#: The chatter limit of the reports (:data:`fracctl.metrics.CHATTER_LIMIT`, the one limit).
CHATTER_LIMIT_PER_S = CHATTER_LIMIT

#: Files every run writes besides its figures.
OUTPUT_FILES: tuple[str, ...] = ("result.json", "signals.npz", "summary.md")

#: Paper statements about each figure (section 7), shown beside our figure in summary.md.
_FIGURE_STATEMENTS: dict[str, str] = {
    "fig2_task_tracking": "\"they cannot provide satisfactory performance in TS under imperfect "
    "transformation of control space\"",
    "fig3_task_error_norm": "\"in the steady state, the norm of TS tracking error has a maximum "
    "value of about 7cm\"",
    "fig4_joint_error_norm": "\"the norm of JS tracking errors are less than 7 x 10^-3 rad which "
    "is negligible\"",
    "fig5_joint_tracking": "\"good tracking performance of the robust JS control strategies in "
    "JS\"",
    "fig6_voltages": "\"The control signals at both joints\"; Sec. 8: \"The voltages of motors are "
    "permitted under the maximum values\"",
    "fig7_task_tracking": "\"the end-effector position of robot manipulator in the x-y-directions "
    "under uncertainties similar to simulation 1\"",
    "fig8_task_error_norm": "\"end-effector position converges nicely to the desired value in "
    "TS\"",
    "fig9_voltages": "\"The profile of actuator voltage\"; Sec. 8: \"The control efforts are "
    "continuous and soft\"",
    "joint_error_norm": "Not shown in the paper.",
    "joint_tracking": "Not shown in the paper.",
    "voltage_demand": "Not shown in the paper: the unclipped demand v of eq. (25), which the "
    "limiter (23)-(24) hides.",
}



# ----------------------------------------------------------------------------------------------
# Small helpers
# ----------------------------------------------------------------------------------------------
def _fmt(value: Any, digits: int = 4) -> str:
    """Format a value for a Markdown table."""
    if isinstance(value, bool | np.bool_):
        return "yes" if value else "no"
    if isinstance(value, int | np.integer):
        return str(int(value))
    if isinstance(value, float | np.floating):
        x = float(value)
        if not math.isfinite(x):
            return str(x)
        return f"{x:.{digits}g}"
    if isinstance(value, str):
        return value.replace("|", "\\|")
    if isinstance(value, Sequence | np.ndarray):
        arr = list(np.asarray(value).ravel())
        if len(arr) <= 8:
            return "[" + ", ".join(_fmt(v, digits) for v in arr) + "]"
        return f"array of {len(arr)} values"
    if value is None:
        return "-"
    return str(value).replace("|", "\\|")


def _table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    for row in rows:
        lines.append("| " + " | ".join(_fmt(c) for c in row) + " |")
    return "\n".join(lines)


def _metrics(result: Any) -> Mapping[str, Any]:
    return getattr(result, "metrics", None) or {}


def _metric(result: Any, key: str) -> Any:
    return _metrics(result).get(key)


def flag_set(metrics: Mapping[str, Any], key: str) -> bool:
    """Whether the flag metric ``key`` of ``metrics`` is set (absent or None: not set).

    ``key`` must be declared a flag in the registry (:func:`fracctl.metrics.metric_kind`), and
    its value is a bool; nothing is guessed from the value's type.

    Raises
    ------
    ConfigError
        ``key`` is not a flag metric, or its value is not a bool.
    """
    kind = metric_kind(key)
    if kind != "flag":
        raise ConfigError(f"metric {key!r} is a {kind}, not a flag")
    value = metrics.get(key)
    if value is None:
        return False
    if isinstance(value, bool | np.bool_):
        return bool(value)
    raise ConfigError(f"flag metric {key!r} must be true or false; got {value!r}")


def chatter_detected(value: Any) -> bool:
    """Whether the ``chatter`` metric signals chatter.

    A number is a reversal rate (1/s), judged by :func:`fracctl.metrics.is_chattering`; a bool
    is taken as it is.
    """
    if isinstance(value, bool | np.bool_):
        return bool(value)
    return is_chattering(value)


def _scenario_name(result: Any) -> str:
    return str(plotting.scenario_setting(result, "name") or "run")


def _paper_stability(result: Any) -> Mapping[str, Any] | None:
    """The run's StabilityReport (``result.stability``) as JSON, or why there is none."""
    rep = getattr(result, "stability", None)
    if rep is not None:
        return to_jsonable(rep.to_dict())
    note = getattr(result, "stability_note", "")
    return {"verdict": "inconclusive", "stable": False, "reason": note} if note else None


# ----------------------------------------------------------------------------------------------
# The paper's claims
# ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Claim:
    """One statement of the paper against our measurement.

    Attributes
    ----------
    claim : str
        What the paper states.
    where : str
        Where (figure, equation, section).
    paper : str
        The paper's value, and the acceptance rule we apply.
    ours : str
        Our measurement.
    passed : bool or None
        Whether ours satisfies the rule; ``None`` when the metric is missing.
    """

    claim: str
    where: str
    paper: str
    ours: str
    passed: bool | None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict of the claim (as stored in result.json)."""
        return asdict(self)


def _claim_value(
    result: Any, key: str, rule, fmt, *, claim: str, where: str, paper: str
) -> Claim:
    value = _metric(result, key)
    if value is None:
        return Claim(claim, where, paper, f"metric {key!r} not reported", None)
    return Claim(claim, where, paper, fmt(value), bool(rule(value)))


def _stability_claim(result: Any, poly: str, where: str, paper: str) -> Claim:
    entry = _paper_stability(result)
    claim = f"characteristic equation {poly} = 0 is stable"
    if entry is None:
        return Claim(claim, where, paper, "not computed", None)
    verdict = entry.get("verdict")
    margin = entry.get("margin")
    ours = f"{verdict}"
    if isinstance(margin, int | float) and math.isfinite(float(margin)):
        ours += f", margin {float(margin):.4f} rad"
    return Claim(claim, where, paper, ours, verdict == "stable")


def _saturation_claim(result: Any, where: str) -> Claim:
    frac = _metric(result, mk.SATURATED_FRACTION_SS)
    peak = _metric(result, mk.U_PEAK_SS_V)
    v_max = plotting.scenario_setting(result, "controller.v_max")
    claim = "no voltage saturation in steady state"
    paper = "voltages \"permitted under the maximum values\"; rule: saturated fraction (ss) = 0"
    if frac is None:
        return Claim(claim, where, paper, "metric 'saturated_fraction_ss' not reported", None)
    ours = f"saturated fraction (ss) {float(frac):.3g}"
    if peak is not None:
        ours += f", peak |u| (ss) {float(peak):.3g} V"
        if v_max is not None:
            ours += f" of {float(v_max):g} V"
    return Claim(claim, where, paper, ours, float(frac) == 0.0)


def _chatter_claim(result: Any, where: str) -> Claim:
    value = _metric(result, mk.CHATTER)
    claim = "control efforts continuous and soft (no chatter)"
    paper = f"\"continuous and soft\"; rule: < {CHATTER_LIMIT_PER_S:g} voltage reversals/s (ss)"
    if value is None:
        return Claim(claim, where, paper, "metric 'chatter' not reported", None)
    ours = (f"{float(value):.3g} reversals/s" if not isinstance(value, bool | np.bool_)
            else f"chatter = {_fmt(value)}")
    return Claim(claim, where, paper, ours, not chatter_detected(value))


def paper_claims(result: Any) -> list[Claim]:
    """The paper's claims for its two simulations, checked against ``result``'s metrics.

    Simulation 1 (``paper-sim1``, section 7, Figs 3, 4, 6): steady-state task-space error norm
    max about 7 cm (accepted in [6, 8] cm), joint-space error norm max below 7e-3 rad, no
    saturation in steady state, eq. (55) stable, no chatter.  Simulation 2 (``paper-sim2``,
    Figs 8, 9): the end effector converges (a steady-state task-space error of millimetres,
    accepted below 1 cm, and no divergence), no saturation in steady state, the polynomial of
    its gains stable, no chatter.  Any other scenario: an empty list.
    """
    name = _scenario_name(result)
    if name == "paper-sim1":
        return [
            _claim_value(
                result, mk.TS_ERROR_MAX_SS_M, lambda x: 0.06 <= float(x) <= 0.08,
                lambda x: f"{100 * float(x):.2f} cm",
                claim="steady-state task-space error norm: maximum about 7 cm",
                where="Sec. 7, Fig. 3",
                paper="about 7 cm; rule: 6 to 8 cm",
            ),
            _claim_value(
                result, mk.JS_ERROR_MAX_SS_RAD, lambda x: float(x) < 7e-3,
                lambda x: f"{float(x):.3e} rad",
                claim="steady-state joint-space error norm below 7e-3 rad",
                where="Sec. 7, Fig. 4",
                paper="< 7e-3 rad",
            ),
            _saturation_claim(result, "Sec. 7, Fig. 6; Sec. 8"),
            _stability_claim(
                result, "70s^1.8 + 1400s + 2000", "eqs (55)-(57)",
                "stable: |arg w5,6| = 0.6193 > pi/10 = 0.3142 (margin 0.3051 rad)",
            ),
            _chatter_claim(result, "Sec. 8"),
        ]
    if name == "paper-sim2":
        diverged = flag_set(_metrics(result), mk.DIVERGED)
        converge = _claim_value(
            result, mk.TS_ERROR_MAX_SS_M, lambda x: float(x) < 0.01 and not diverged,
            lambda x: f"{1000 * float(x):.2f} mm" + (" (diverged)" if diverged else ""),
            claim="end effector converges to the circle: steady-state task-space error of mm",
            where="Sec. 7, Fig. 8",
            paper="\"converges nicely\"; rule: max error (ss) < 10 mm",
        )
        return [
            converge,
            _saturation_claim(result, "Sec. 7, Fig. 9; Sec. 8"),
            _stability_claim(
                result, "90s^1.6 + 1000s + 2000", "Sec. 7 (gains of Simulation 2)",
                "not printed; implied stable",
            ),
            _chatter_claim(result, "Sec. 8"),
        ]
    return []


# ----------------------------------------------------------------------------------------------
# result.json
# ----------------------------------------------------------------------------------------------
def result_dict(result: Any, *, extra_timings: Mapping[str, float] | None = None) -> dict:
    """The content of result.json: ``result.to_dict()``, extra timings, and ``claims``."""
    data = dict(to_jsonable(result.to_dict()))
    timings = dict(data.get("timings") or {})
    timings.update({k: float(v) for k, v in (extra_timings or {}).items()})
    data["timings"] = timings
    data["claims"] = [c.to_dict() for c in paper_claims(result)]
    return data


# ----------------------------------------------------------------------------------------------
# summary.md
# ----------------------------------------------------------------------------------------------
#: Settings shown in the summary's "Key settings" table (prefixes of dotted keys); the rest
#: of the scenario goes to a collapsed table at the end.
KEY_SETTINGS: tuple[str, ...] = (
    "controller.space", "controller.c1", "controller.kd", "controller.kp", "controller.ki",
    "controller.gamma", "controller.epsilon", "controller.rho", "controller.v_max",
    "controller.R_hat", "controller.kb_hat", "controller.link_lengths",
    "controller.measurement", "trajectory.", "sim.h", "sim.duration", "sim.t_ss",
)


def _settings_rows(result: Any) -> tuple[list[tuple[str, Any]], list[tuple[str, Any]]]:
    """(key settings, every other setting) as flattened (dotted key, value) pairs."""
    scenario = getattr(result, "scenario", None)
    to_dict = getattr(scenario, "to_dict", None)
    if not callable(to_dict):
        return [], []
    flat = flatten_settings(to_dict())
    key_rows: list[tuple[str, Any]] = []
    other_rows: list[tuple[str, Any]] = []
    for key, value in flat.items():
        if key in ("name", "description"):
            continue
        is_key = any(key == k or (k.endswith(".") and key.startswith(k)) for k in KEY_SETTINGS)
        (key_rows if is_key else other_rows).append((key, value))
    return key_rows, other_rows


def _saturation_window(result: Any) -> tuple[float, float] | None:
    """First and last time at which the demand exceeded v_max (from the signals)."""
    v_max = plotting.scenario_setting(result, "controller.v_max")
    signals = getattr(result, "signals", None) or {}
    if v_max is None or "v" not in signals:
        return None
    v = np.asarray(signals["v"], dtype=float)
    v = v.reshape(v.shape[0], -1)
    over = np.any(np.abs(v) > float(v_max), axis=1)
    if not over.any():
        return None
    idx = np.flatnonzero(over)
    t = np.asarray(result.t, dtype=float)
    return float(t[idx[0]]), float(t[idx[-1]])


def _notes(result: Any) -> list[str]:
    notes = []
    v_max = plotting.scenario_setting(result, "controller.v_max")
    demand = _metric(result, mk.V_DEMAND_PEAK_V)
    frac = _metric(result, mk.SATURATED_FRACTION)
    if demand is not None and v_max is not None and float(demand) > float(v_max):
        text = (
            f"The voltage limiter (23)-(24) hides the demand: the unclipped demand peaks at "
            f"{float(demand):.4g} V against v_max = {float(v_max):g} V"
        )
        window = _saturation_window(result)
        if window is not None:
            text += (
                f"; the demand exceeds v_max between t = {window[0]:.4g} s and "
                f"{window[1]:.4g} s"
            )
        if frac is not None:
            text += f" ({100 * float(frac):.3g} % of the samples at the limit)"
        text += (
            ". Starting from rest, D^(1+gamma) of an error with a velocity jump behaves like "
            "t^-gamma (docs/paper-notes.md §6); see voltage_demand.png."
        )
        notes.append(text)
    elif demand is not None and v_max is not None:
        notes.append(
            f"The limiter (23)-(24) never engages: the unclipped demand peaks at "
            f"{float(demand):.4g} V < v_max = {float(v_max):g} V (a start on the path with "
            "matched velocities and preset integrators, docs/paper-notes.md §3, has no "
            "start-up spike; from rest, D^(1+gamma) drives the demand to kilovolts, §6)."
        )
    rate = _metric(result, mk.CHATTER)
    if chatter_detected(rate):
        what = "" if isinstance(rate, bool | np.bool_) else f" ({float(rate):.3g} reversals/s)"
        notes.append(
            f"WARNING: the applied voltage chatters{what}. With R_hat >= R in the inner law "
            "(20) (exact or over-estimated armature resistance) or a large SMC gain rho the "
            "electromechanical mode at sqrt(k_m k_b / (L J_m)) (about 92 Hz) is undamped and the "
            "voltage switches between +-v_max; the error plots hide it "
            "(docs/paper-notes.md §5)."
        )
    if flag_set(_metrics(result), mk.DIVERGED):
        notes.append("WARNING: the run diverged; its metrics are not meaningful.")
    ss_frac = _metric(result, mk.SATURATED_FRACTION_SS)
    if ss_frac is not None and float(ss_frac) > 0.0:
        notes.append(
            f"WARNING: the voltage is at the limit for {100 * float(ss_frac):.3g} % of the "
            "steady state; the linear stability analysis (55)-(57) does not cover it."
        )
    entry = _paper_stability(result)
    if entry is not None and entry.get("verdict") == "stable":
        notes.append(
            "The paper's test of K_d s^(1+gamma) + K_p s + K_I (eq (33)) cannot fail for "
            "positive gains and 0 < gamma < 1 (docs/paper-notes.md §1); it does not cover the "
            "joint flexibility, the gear ratio or the inner loop (§4; `fracctl check` tests "
            "them, docs/guide/check.md)."
        )
    return notes


def _stability_section(result: Any) -> str:
    entry = _paper_stability(result)
    if entry is None:
        return "No stability analysis was reported for this run."
    rows = [(key, entry[key]) for key in
            ("polynomial", "verdict", "stable", "sheets", "margin", "method", "reason")
            if key in entry]
    return "**the paper's polynomial (eqs (55)-(57))**\n\n" + _table(("field", "value"), rows)


def _figure_lines(figures: Mapping[str, str], result: Any) -> list[str]:
    lines = []
    for name, rel in figures.items():
        num = name[3] if name.startswith("fig") and name[3].isdigit() else None
        heading = (
            f"Fig. {num}: {plotting.PAPER_FIGURES[int(num)]}" if num is not None
            else name.replace("_", " ")
        )
        lines.append(f"### {heading}")
        lines.append("")
        lines.append(f"Paper: {_FIGURE_STATEMENTS.get(name, '-')}")
        ours = _figure_ours(name, result)
        if ours:
            lines.append("")
            lines.append(f"Ours: {ours}")
        lines.append("")
        lines.append(f"![{heading}]({rel})")
        lines.append("")
    return lines


def _figure_ours(name: str, result: Any) -> str:
    def m(key: str, scale: float = 1.0, unit: str = "", digits: int = 4) -> str | None:
        value = _metric(result, key)
        return None if value is None else f"{scale * float(value):.{digits}g} {unit}".strip()

    parts: list[tuple[str, str | None]] = []
    if name.endswith("task_error_norm"):
        parts = [("steady-state max", m(mk.TS_ERROR_MAX_SS_M, 1000, "mm")),
                 ("RMS", m(mk.TS_ERROR_RMS_SS_M, 1000, "mm"))]
    elif name.endswith("joint_error_norm"):
        parts = [("steady-state max", m(mk.JS_ERROR_MAX_SS_RAD, 1, "rad")),
                 ("RMS", m(mk.JS_ERROR_RMS_SS_RAD, 1, "rad"))]
    elif name.endswith("voltages"):
        parts = [("peak |u|", m(mk.U_PEAK_V, 1, "V")),
                 ("in steady state", m(mk.U_PEAK_SS_V, 1, "V")),
                 ("saturated fraction (ss)", m(mk.SATURATED_FRACTION_SS, 1, "", 3))]
    elif name == "voltage_demand":
        parts = [("peak unclipped demand", m(mk.V_DEMAND_PEAK_V, 1, "V"))]
    return ", ".join(f"{label} {value}" for label, value in parts if value is not None)


def summary_markdown(
    result: Any,
    *,
    figures: Mapping[str, str] | None = None,
    overrides: Mapping[str, str] | None = None,
    extra_timings: Mapping[str, float] | None = None,
) -> str:
    """The one-page summary of a run, in Markdown.

    Parameters
    ----------
    result : SimResult
    figures : mapping name -> relative path, optional
        Figures to link (as written by :func:`write_run`).
    overrides : mapping, optional
        The ``--set`` overrides applied to the scenario, listed under the settings.
    extra_timings : mapping, optional
        Timings added to ``result.timings`` (s).
    """
    name = _scenario_name(result)
    space = plotting.scenario_setting(result, "controller.space")
    out = [f"# fracctl simulate: {name}", ""]
    desc = plotting.scenario_setting(result, "description")
    if desc:
        out += [str(desc), ""]
    if space is not None:
        law = {"joint": "the joint-space outer law (21)", "task": "the task-space outer law (50)"}
        out += [f"Controller space: **{space}**: the inner sliding-mode law (13), (20) with the "
                f"limiter (23)-(24) under {law.get(space, 'its outer law')} of the paper. How to "
                "read this page: docs/guide/simulate.md; the parameters the paper leaves out and "
                "the defaults chosen: docs/paper-notes.md §3.", ""]

    key_rows, other_rows = _settings_rows(result)
    if key_rows or overrides:
        out += ["## Key settings", ""]
        if overrides:
            out += ["Overridden with `--set`: "
                    + ", ".join(f"`{k}={v}`" for k, v in overrides.items()), ""]
        if key_rows:
            out += [_table(("setting", "value"), [(f"`{k}`", v) for k, v in key_rows]), ""]

    claims = paper_claims(result)
    if claims:
        passed = sum(c.passed is True for c in claims)
        out += ["## The paper's claims", "",
                f"{passed} of {len(claims)} claims reproduced.", ""]
        out.append(_table(
            ("claim", "where", "paper", "ours", "verdict"),
            [(c.claim, c.where, c.paper, c.ours,
              {True: "**pass**", False: "**FAIL**", None: "n/a"}[c.passed]) for c in claims],
        ))
        out.append("")

    out += ["## Metrics", ""]
    metrics = getattr(result, "metrics", None) or {}
    rows = []
    for key, value in metrics.items():
        desc_, unit = METRIC_DOCS.get(key, ("", ""))
        rows.append((f"`{key}`", desc_, _fmt(value), unit))
    out += [_table(("metric", "meaning", "value", "unit"), rows), ""]

    out += ["## Stability", "", _stability_section(result), ""]

    timings = dict(getattr(result, "timings", None) or {})
    timings.update(extra_timings or {})
    if timings:
        out += ["## Timings", "",
                _table(("step", "seconds"), [(f"`{k}`", v) for k, v in timings.items()]), ""]

    notes = _notes(result)
    if notes:
        out += ["## Notes", ""] + [f"- {n}" for n in notes] + [""]

    if figures:
        out += ["## Figures", ""] + _figure_lines(figures, result)
    if other_rows:
        out += ["## All other settings", "", "<details><summary>plant, disturbance, "
                "uncertainty and simulation settings</summary>", "",
                _table(("setting", "value"), [(f"`{k}`", v) for k, v in other_rows]),
                "", "</details>", ""]
    return "\n".join(out).rstrip() + "\n"


# ----------------------------------------------------------------------------------------------
# Writing a run
# ----------------------------------------------------------------------------------------------
def _all_figure_files(fmt: str) -> set[str]:
    return {f"{n}.{fmt}" for names in plotting.FIGURE_NAMES.values() for n in names}


def _publish(staging: Path, out: Path, files: Sequence[str], fmt: str) -> None:
    """Move the complete staged outputs to ``out``; result.json goes last."""
    if not out.exists():
        os.rename(staging, out)  # atomic: the directory appears complete
        return
    if not out.is_dir():
        raise ConfigError(f"--out must be a directory; {os.fspath(out)!r} is a file")
    for stale in _all_figure_files(fmt) - set(files):  # our figures of an earlier run
        try:
            (out / stale).unlink()
        except FileNotFoundError:
            pass
    order = [f for f in files if f != "result.json"] + ["result.json"]
    for name in order:
        os.replace(staging / name, out / name)


def clean_stale_staging(out: Path) -> list[Path]:
    """Remove the staging directories ``.NAME.PID.XXXX.partial`` beside ``out`` that a killed
    run (SIGKILL, a power cut: 27-37 MB each) left behind; return them.

    Only a directory of this user (not a link) whose name has that exact form and whose
    process PID is gone is removed: a run still writing is never touched (a reused PID keeps
    its directory until that process ends too).
    """
    removed: list[Path] = []
    try:
        entries = list(os.scandir(out.parent))
    except OSError:
        return removed
    prefix = f".{out.name}."
    for entry in entries:
        name = entry.name
        if not (name.startswith(prefix) and name.endswith(".partial")):
            continue
        pid_text = name[len(prefix):-len(".partial")].partition(".")[0]
        try:
            pid = int(pid_text)
            if not entry.is_dir(follow_symlinks=False) or \
                    entry.stat(follow_symlinks=False).st_uid != os.getuid():
                continue
        except (ValueError, OSError):
            continue
        if pid <= 0 or pid == os.getpid() or _alive(pid):
            continue
        shutil.rmtree(entry.path, ignore_errors=True)
        removed.append(Path(entry.path))
    return removed


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # another user's process: alive
        return True
    return True


def write_run(
    result: Any,
    out_dir: str | os.PathLike,
    *,
    figures: bool = True,
    overrides: Mapping[str, str] | None = None,
    fmt: str = "png",
    dpi: int = 110,
    figure_worker: FigureWorker | None = None,
) -> dict[str, Path]:
    """Write a run's outputs to ``out_dir``; return ``{file name: path}``.

    Everything is written to a staging directory beside ``out_dir`` first; ``out_dir`` is
    created by one rename, or, when it exists, each file replaces its old version atomically
    (result.json last, figures of an earlier run that this run does not draw removed).  On an
    exception ``out_dir`` is left untouched.

    Parameters
    ----------
    result : SimResult
    out_dir : path
    figures : bool
        Draw the figures (:func:`fracctl.plotting.paper_figures`).
    overrides : mapping, optional
        ``--set`` overrides, listed in summary.md.
    fmt : str
        Figure format (``"png"``, ``"svg"``, ``"pdf"`` ...).
    dpi : int
        Resolution of raster figures.
    figure_worker : FigureWorker, optional
        A started :class:`fracctl.figure_worker.FigureWorker`: it draws the figures while the
        other files are written (they are drawn here if it fails).  It is closed on return.
    """
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out must be a directory; {os.fspath(out)!r} is a file")
    out.parent.mkdir(parents=True, exist_ok=True)
    clean_stale_staging(out)
    staging = Path(tempfile.mkdtemp(prefix=f".{out.name}.{os.getpid()}.", suffix=".partial",
                                    dir=out.parent))
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(staging, 0o777 & ~umask)
        t0 = time.perf_counter()
        builders = plotting.paper_figure_builders(result) if figures else {}
        if builders and figure_worker is not None:  # its own folder: nothing half-written
            (staging / _WORKER_DIR).mkdir()       # of a killed worker is published
            figure_worker.submit(result, staging / _WORKER_DIR, fmt=fmt, dpi=dpi)
        arrays = {k: np.asarray(v) for k, v in result.signals.items()}
        # uncompressed: zlib saves about 20 % of these float signals at 30x the time
        write_npz(staging / "signals.npz", compress=False, t=np.asarray(result.t), **arrays)
        fig_paths = _finish_figures(builders, staging, fmt, dpi, figure_worker)
        extra = {"report_s": time.perf_counter() - t0}
        write_text(
            staging / "summary.md",
            summary_markdown(result, figures=fig_paths, overrides=overrides, extra_timings=extra),
        )
        write_json(staging / "result.json", result_dict(result, extra_timings=extra))
        files = list(fig_paths.values()) + list(OUTPUT_FILES)
        for name in files:  # fracctl.io writes 0600 temporaries; give the usual permissions
            os.chmod(staging / name, 0o666 & ~umask)
        _publish(staging, out, files, fmt)
    finally:
        try:
            if figure_worker is not None:  # never leave it writing into the staging directory
                figure_worker.close()
        finally:
            shutil.rmtree(staging, ignore_errors=True)
    return {name: out / name for name in files}


def _finish_figures(builders: Mapping[str, Any], staging: Path, fmt: str, dpi: int,
                    worker: FigureWorker | None) -> dict[str, str]:
    """``{figure name: file name}`` of the figures in ``staging``: those ``worker`` drew into
    its folder (moved here), or, without a worker or when it failed, drawn here."""
    names = {name: f"{name}.{fmt}" for name in builders}
    if not builders:
        return {}
    folder = staging / _WORKER_DIR
    drawn = worker is not None and worker.wait()
    if drawn and all((folder / file).exists() for file in names.values()):
        for file in names.values():
            os.replace(folder / file, staging / file)
    else:
        plotting.save_figures(builders, staging, fmt=fmt, dpi=dpi)
    shutil.rmtree(folder, ignore_errors=True)
    return names
