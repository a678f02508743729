"""Closed-loop performance metrics: the registry and pure functions on arrays.

:data:`METRICS` is the one table of what a simulation reports (key, unit, meaning, direction);
:data:`CHATTER_LIMIT` with :func:`is_chattering` is the one chatter definition used by
``simulate``'s report, the tuner's default constraint and ``robust``'s statistics. The
compiled simulator accumulates the same quantities inside its loop; :func:`summarize` computes
them from signals with the same rules (``docs/methods-simulation.md``): error norms are
Euclidean norms per sample, ``*_ss`` uses the samples with ``t >= t_ss``, ITAE is the
trapezoidal integral of t ||e||, saturated means ``|v| > v_max`` for the unclipped demand of
eq (25), and chatter counts voltage reversals per second in steady state with a hysteresis
(``sim.chatter_threshold`` volts), the largest over the joints.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._support.validate import positive
from ..errors import ConfigError, DimensionError

__all__ = [
    "error_norm",
    "steady_mask",
    "max_error",
    "rms_error",
    "itae",
    "peak_abs",
    "saturated_fraction",
    "reversal_count",
    "chatter",
    "high_frequency_fraction",
    "summarize",
    "Metric",
    "METRICS",
    "METRIC_DOCS",
    "CHATTER_LIMIT",
    "is_chattering",
    "metric_label",
    "metric_kind",
]


@dataclass(frozen=True)
class Metric:
    """One reported metric.

    Attributes
    ----------
    key : str
        The key in every metric dict and JSON file.
    unit : str
    meaning : str
    direction : {"lower", "higher", "flag", "info"}
        ``"lower"``: smaller is better; ``"flag"``: a bool that should be False; ``"info"``:
        neither (a setting or a time).
    kind : {"number", "flag", "vector"}
        The value's type: a float (None or NaN when undefined), a bool, or one float per
        joint.
    """

    key: str
    unit: str
    meaning: str
    direction: str = "lower"
    kind: str = "number"


# The keys (one constant per metric; code refers to a metric through these)
TS_ERROR_MAX_SS_M = "ts_error_max_ss_m"
TS_ERROR_RMS_SS_M = "ts_error_rms_ss_m"
JS_ERROR_MAX_SS_RAD = "js_error_max_ss_rad"
JS_ERROR_RMS_SS_RAD = "js_error_rms_ss_rad"
ITAE = "itae"
U_PEAK_V = "u_peak_V"
U_PEAK_SS_V = "u_peak_ss_V"
V_DEMAND_PEAK_V = "v_demand_peak_V"
SATURATED_FRACTION = "saturated_fraction"
SATURATED_FRACTION_SS = "saturated_fraction_ss"
CHATTER = "chatter"
CHATTER_PER_JOINT = "chatter_per_joint"
TS_ERROR_MAX_M = "ts_error_max_m"
TS_ERROR_RMS_M = "ts_error_rms_m"
JS_ERROR_MAX_RAD = "js_error_max_rad"
JS_ERROR_RMS_RAD = "js_error_rms_rad"
ITAE_TS = "itae_ts"
ITAE_JS = "itae_js"
U_PEAK_PER_JOINT_V = "u_peak_per_joint_V"
V_DEMAND_PEAK_SS_V = "v_demand_peak_ss_V"
SATURATED_FRACTION_PER_JOINT = "saturated_fraction_per_joint"
DIVERGED = "diverged"
DIVERGED_AT_S = "diverged_at_s"
V_MAX_V = "v_max_V"


def _m(key: str, meaning: str, unit: str, direction: str = "lower",
       kind: str = "number") -> tuple[str, Metric]:
    return key, Metric(key, unit, meaning, direction, kind)


#: The registry: metric key -> :class:`Metric` (what reports, figures and the docs read).
METRICS: dict[str, Metric] = dict([
    _m(TS_ERROR_MAX_SS_M, "max ||X_d - X||, steady state", "m"),
    _m(TS_ERROR_RMS_SS_M, "RMS ||X_d - X||, steady state", "m"),
    _m(JS_ERROR_MAX_SS_RAD, "max ||q_d - q||, steady state", "rad"),
    _m(JS_ERROR_RMS_SS_RAD, "RMS ||q_d - q||, steady state", "rad"),
    _m(ITAE, "ITAE of the controlled space's error norm", "m s^2 or rad s^2"),
    _m(U_PEAK_V, "peak applied voltage |u|", "V"),
    _m(U_PEAK_SS_V, "peak applied voltage |u|, steady state", "V"),
    _m(V_DEMAND_PEAK_V, "peak unclipped demand |v|", "V"),
    _m(SATURATED_FRACTION, "fraction of samples at the limit", "-"),
    _m(SATURATED_FRACTION_SS, "fraction of samples at the limit, steady state", "-"),
    _m(CHATTER, "voltage reversals per second (ss), max over joints", "1/s"),
    _m(CHATTER_PER_JOINT, "voltage reversals per second (ss), per joint", "1/s", kind="vector"),
    _m(TS_ERROR_MAX_M, "max ||X_d - X||, whole run", "m"),
    _m(TS_ERROR_RMS_M, "RMS ||X_d - X||, whole run", "m"),
    _m(JS_ERROR_MAX_RAD, "max ||q_d - q||, whole run", "rad"),
    _m(JS_ERROR_RMS_RAD, "RMS ||q_d - q||, whole run", "rad"),
    _m(ITAE_TS, "ITAE of ||X_d - X||", "m s^2"),
    _m(ITAE_JS, "ITAE of ||q_d - q||", "rad s^2"),
    _m(U_PEAK_PER_JOINT_V, "peak applied voltage |u| per joint", "V", kind="vector"),
    _m(V_DEMAND_PEAK_SS_V, "peak unclipped demand |v|, steady state", "V"),
    _m(SATURATED_FRACTION_PER_JOINT, "fraction of samples at the limit, per joint", "-",
       kind="vector"),
    _m(DIVERGED, "run diverged", "-", "flag", "flag"),
    _m(DIVERGED_AT_S, "time of divergence", "s", "info"),
    _m(V_MAX_V, "limit of the voltage limiter (23)-(24)", "V", "info"),
])

#: metric key -> (meaning, unit), derived from :data:`METRICS` (the older name of the table).
METRIC_DOCS: dict[str, tuple[str, str]] = {k: (m.meaning, m.unit) for k, m in METRICS.items()}

#: The chatter limit [voltage reversals per second, steady state, largest over the joints]: a
#: voltage chatters when its ``chatter`` metric exceeds it. A smooth tracking voltage on the
#: paper's 10 s circle gives well under 1/s; the ~85 Hz chatter of the inner loop's
#: electromechanical mode (``docs/paper-notes.md §5``) about 170/s.
CHATTER_LIMIT = 5.0


def is_chattering(value: object, limit: float = CHATTER_LIMIT) -> bool:
    """Whether a ``chatter`` metric value exceeds the limit (None or NaN: False)."""
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return False
    return x == x and x > limit


def metric_kind(key: str) -> str:
    """The declared kind of a registered metric (``"number"``, ``"flag"`` or ``"vector"``).

    Raises
    ------
    ConfigError
        ``key`` is not in :data:`METRICS`.
    """
    m = METRICS.get(key)
    if m is None:
        raise ConfigError(f"unknown metric {key!r}; registered: {', '.join(METRICS)}")
    return m.kind


def metric_label(key: str) -> str:
    """Axis label of a metric: ``"chatter [1/s]"``; a key not in :data:`METRICS` (a metric of
    a user's own model) is labelled ``"<key> [model units]"``."""
    m = METRICS.get(key)
    unit = m.unit if m is not None else "model units"
    return f"{key} [{unit}]"


def _2d(name: str, a) -> np.ndarray:
    arr = np.asarray(a, dtype=float)
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.ndim != 2:
        raise DimensionError(f"{name} must be (N,) or (N, n); got shape {arr.shape}")
    return arr


def _check_t(t, arr: np.ndarray) -> np.ndarray:
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.shape[0] != arr.shape[0]:
        raise DimensionError(f"t must have shape ({arr.shape[0]},); got {t.shape}")
    return t


def error_norm(err) -> np.ndarray:
    """Euclidean norm of each row of ``err`` (N, n) -> (N,)."""
    return np.sqrt(np.sum(_2d("err", err) ** 2, axis=1))


def steady_mask(t, t_ss: float | None) -> np.ndarray:
    """Boolean mask of the samples with ``t >= t_ss`` (all samples when t_ss is None)."""
    t = np.asarray(t, dtype=float)
    return np.ones(t.shape, bool) if t_ss is None else t >= t_ss


def max_error(e_norm, t, t_ss: float | None = None) -> float:
    """Maximum of an error norm over the samples with t >= t_ss."""
    e = np.asarray(e_norm, dtype=float)
    m = steady_mask(_check_t(t, e[:, None]), t_ss)
    return float(np.max(e[m])) if m.any() else float("nan")


def rms_error(e_norm, t, t_ss: float | None = None) -> float:
    """Root mean square of an error norm over the samples with t >= t_ss."""
    e = np.asarray(e_norm, dtype=float)
    m = steady_mask(_check_t(t, e[:, None]), t_ss)
    return float(np.sqrt(np.mean(e[m] ** 2))) if m.any() else float("nan")


def itae(t, e_norm) -> float:
    """Integral of time-weighted absolute error, trapezoidal rule: int t ||e|| dt."""
    e = np.asarray(e_norm, dtype=float)
    t = _check_t(t, e[:, None])
    f = t * e
    return float(np.sum(0.5 * np.diff(t) * (f[1:] + f[:-1])))


def peak_abs(u, t, t_ss: float | None = None) -> np.ndarray:
    """Peak |u| per column over the samples with t >= t_ss -> (n,)."""
    u = _2d("u", u)
    m = steady_mask(_check_t(t, u), t_ss)
    return np.max(np.abs(u[m]), axis=0)


def saturated_fraction(v, v_max: float, t, t_ss: float | None = None, *, per_joint=False):
    """Fraction of samples (t >= t_ss) with ``|v| > v_max``: any joint, or per joint."""
    v = _2d("v", v)
    v_max = positive("v_max", v_max)
    m = steady_mask(_check_t(t, v), t_ss)
    sat = np.abs(v[m]) > v_max
    if per_joint:
        return sat.mean(axis=0)
    return float(np.mean(np.any(sat, axis=1)))


def reversal_count(u, threshold: float) -> np.ndarray:
    """Direction reversals of each column of ``u`` with hysteresis ``threshold`` -> (n,).

    A reversal is counted when, moving in one direction, the signal falls back by more than
    ``threshold`` from its running extreme.  The first direction is not a reversal.
    """
    u = _2d("u", u)
    delta = positive("threshold", threshold)
    out = np.zeros(u.shape[1])
    for j in range(u.shape[1]):
        col = u[:, j].tolist()
        if not col:
            continue
        lo = hi = col[0]
        d = 0
        rev = 0
        for x in col[1:]:
            if d == 0:
                hi = max(hi, x)
                lo = min(lo, x)
                if x < hi - delta:
                    d, lo = -1, x
                elif x > lo + delta:
                    d, hi = 1, x
            elif d > 0:
                hi = max(hi, x)
                if x < hi - delta:
                    d, lo, rev = -1, x, rev + 1
            else:
                lo = min(lo, x)
                if x > lo + delta:
                    d, hi, rev = 1, x, rev + 1
        out[j] = rev
    return out


def chatter(u, t, t_ss: float | None, threshold: float = 1.0, *, per_joint=False):
    """Voltage reversals per second (hysteresis ``threshold`` V) over t >= t_ss.

    The duration is the number of steady-state samples times the step.  Returns the largest
    over the joints, or the per-joint array.
    """
    u = _2d("u", u)
    t = _check_t(t, u)
    m = steady_mask(t, t_ss)
    if m.sum() < 2:
        return np.zeros(u.shape[1]) if per_joint else 0.0
    dt = float(t[1] - t[0])
    rate = reversal_count(u[m], threshold) / (m.sum() * dt)
    return rate if per_joint else float(np.max(rate))


def high_frequency_fraction(u, dt: float, cutoff_hz: float = 20.0) -> np.ndarray:
    """Fraction of the energy of each (mean-removed) column above ``cutoff_hz`` -> (n,).

    A spectral chatter indicator; with 85 Hz chatter most of the energy is above 20 Hz.
    """
    u = _2d("u", u)
    dt = positive("dt", dt)
    x = u - u.mean(axis=0)
    spec = np.abs(np.fft.rfft(x, axis=0)) ** 2
    f = np.fft.rfftfreq(u.shape[0], dt)
    total = spec.sum(axis=0)
    high = spec[f > cutoff_hz].sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(total > 0, high / total, 0.0)


def summarize(
    t,
    signals: dict,
    *,
    v_max: float,
    t_ss: float,
    chatter_threshold: float = 1.0,
    space: str = "task",
) -> dict:
    """Every metric of a run from its signals (same keys and rules as the compiled simulator).

    ``signals`` needs ``X``, ``X_d``, ``q``, ``q_d``, ``u``, ``v``.  ``space`` picks the ITAE
    objective: task-space error for ``"task"``, joint-space error for ``"joint"``.
    """
    t = np.asarray(t, dtype=float)
    ets = error_norm(np.asarray(signals["X_d"]) - np.asarray(signals["X"]))
    ejs = error_norm(np.asarray(signals["q_d"]) - np.asarray(signals["q"]))
    u, v = _2d("u", signals["u"]), _2d("v", signals["v"])
    itae_ts, itae_js = itae(t, ets), itae(t, ejs)
    up, ups = peak_abs(u, t), peak_abs(u, t, t_ss)
    vp, vps = peak_abs(v, t), peak_abs(v, t, t_ss)
    ch = chatter(u, t, t_ss, chatter_threshold, per_joint=True)
    finite = bool(np.all(np.isfinite(ets)) and np.all(np.isfinite(v)))
    return {
        TS_ERROR_MAX_M: max_error(ets, t),
        TS_ERROR_MAX_SS_M: max_error(ets, t, t_ss),
        TS_ERROR_RMS_M: rms_error(ets, t),
        TS_ERROR_RMS_SS_M: rms_error(ets, t, t_ss),
        JS_ERROR_MAX_RAD: max_error(ejs, t),
        JS_ERROR_MAX_SS_RAD: max_error(ejs, t, t_ss),
        JS_ERROR_RMS_RAD: rms_error(ejs, t),
        JS_ERROR_RMS_SS_RAD: rms_error(ejs, t, t_ss),
        ITAE: itae_ts if space == "task" else itae_js,
        ITAE_TS: itae_ts,
        ITAE_JS: itae_js,
        U_PEAK_V: float(np.max(up)),
        U_PEAK_SS_V: float(np.max(ups)),
        U_PEAK_PER_JOINT_V: up.tolist(),
        V_DEMAND_PEAK_V: float(np.max(vp)),
        V_DEMAND_PEAK_SS_V: float(np.max(vps)),
        SATURATED_FRACTION: saturated_fraction(v, v_max, t),
        SATURATED_FRACTION_SS: saturated_fraction(v, v_max, t, t_ss),
        SATURATED_FRACTION_PER_JOINT: saturated_fraction(v, v_max, t, per_joint=True).tolist(),
        CHATTER: float(np.max(ch)),
        CHATTER_PER_JOINT: ch.tolist(),
        DIVERGED: not finite,
    }

