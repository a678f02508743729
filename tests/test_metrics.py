"""Metrics on arrays, against closed forms."""

from __future__ import annotations

import numpy as np
import pytest

from fracctl.errors import ConfigError, DimensionError
from fracctl.problem import _metrics as M

H = 2e-4
T = np.arange(50_001) * H  # 0 .. 10 s


def test_error_norms():
    err = np.tile([3.0, 4.0], (T.size, 1))
    e = M.error_norm(err)
    assert np.all(e == 5.0)
    assert M.max_error(e, T) == 5.0 and M.rms_error(e, T, 5.0) == 5.0
    ramp = T.copy()
    assert M.max_error(ramp, T, 4.0) == pytest.approx(10.0)
    # RMS of a sine over whole periods: amplitude / sqrt(2)
    s = np.sin(2 * np.pi * T)
    assert M.rms_error(s, T, 1.0) == pytest.approx(1 / np.sqrt(2), rel=1e-4)
    # steady state starts at t_ss: the error before it does not count
    step = np.where(T < 2.0, 1.0, 0.1)
    assert M.max_error(step, T, 2.0) == 0.1 and M.max_error(step, T) == 1.0


def test_itae_closed_forms():
    assert M.itae(T, np.ones_like(T)) == pytest.approx(50.0, rel=1e-12)  # int_0^10 t dt
    # int_0^10 t * t dt = 1000/3, trapezoid error h^2 (b - a) f''/12 = 4e-8 * 10 * 2 / 12
    assert M.itae(T, T) == pytest.approx(1000 / 3, abs=1e-6)


def test_peak_and_saturation():
    v = np.stack([50 * np.sin(2 * np.pi * 0.1 * T), 10 * np.ones_like(T)], axis=1)
    u = np.clip(v, -40, 40)
    np.testing.assert_allclose(M.peak_abs(u, T), [40.0, 10.0])
    np.testing.assert_allclose(M.peak_abs(v, T, 0.0), [50.0, 10.0], rtol=1e-9)
    # |50 sin(w t)| > 40 on a fraction 1 - (2/pi) asin(0.8) of a period
    frac = 1 - 2 / np.pi * np.arcsin(0.8)
    assert M.saturated_fraction(v, 40.0, T) == pytest.approx(frac, abs=1e-3)
    np.testing.assert_allclose(
        M.saturated_fraction(v, 40.0, T, per_joint=True), [frac, 0.0], atol=1e-3
    )


def test_reversal_counter_on_known_signals():
    # 85 Hz chatter between +-40 V: 170 reversals a second
    chat = 40 * np.sign(np.sin(2 * np.pi * 85 * T + 0.1))
    assert M.chatter(chat, T, 0.0, 1.0) == pytest.approx(170, rel=2e-3)
    # a slow 0.1 Hz tracking voltage over one period: the first direction (falling) is not a
    # reversal, the minimum at t = 5 s is the only one
    slow = 15 * np.cos(2 * np.pi * 0.1 * T)
    assert M.reversal_count(slow, 1.0)[0] == 1
    # noise smaller than the hysteresis (peak to peak 0.8 V < 1 V) is not chatter
    rng = np.random.default_rng(0)
    noisy = slow + rng.uniform(-0.4, 0.4, T.size)
    assert M.reversal_count(noisy, 1.0)[0] == 1
    assert M.reversal_count(noisy, 0.05)[0] > 1000
    np.testing.assert_allclose(
        M.chatter(np.stack([chat, slow], 1), T, 5.0, 1.0, per_joint=True), [170, 0], atol=0.5
    )


def test_high_frequency_fraction():
    assert M.high_frequency_fraction(np.sin(2 * np.pi * 85 * T), H)[0] > 0.99
    assert M.high_frequency_fraction(np.sin(2 * np.pi * 1 * T), H)[0] < 1e-3


def test_summarize_keys_and_objective():
    n = T.size
    sig = {
        "X": np.zeros((n, 2)), "X_d": np.tile([0.03, 0.04], (n, 1)),
        "q": np.zeros((n, 2)), "q_d": np.tile([1e-3, 0.0], (n, 1)),
        "u": np.ones((n, 2)), "v": np.ones((n, 2)),
    }
    m = M.summarize(T, sig, v_max=40.0, t_ss=5.0, space="task")
    assert m["ts_error_max_ss_m"] == pytest.approx(0.05)
    assert m["js_error_rms_ss_rad"] == pytest.approx(1e-3)
    assert m["itae"] == pytest.approx(0.05 * 50) and m["itae_js"] == pytest.approx(1e-3 * 50)
    assert M.summarize(T, sig, v_max=40.0, t_ss=5.0, space="joint")["itae"] == m["itae_js"]
    assert m["saturated_fraction"] == 0.0 and m["chatter"] == 0.0 and m["diverged"] is False


def test_shape_errors():
    with pytest.raises(DimensionError, match=r"t must have shape \(3,\)"):
        M.max_error(np.ones(3), np.ones(4))
    with pytest.raises(DimensionError, match="u must be"):
        M.peak_abs(np.ones((2, 2, 2)), np.ones(2))


def test_registry_constants_are_the_json_keys_and_kinds_are_declared():
    from fracctl.problem import _metrics as m

    for key, metric in m.METRICS.items():
        assert getattr(m, key.upper()) == key == metric.key  # the constant spells the key
        assert metric.kind in ("number", "flag", "vector")
        assert (metric.kind == "vector") == key.endswith(("per_joint", "per_joint_V"))
        assert (metric.kind == "flag") == (metric.direction == "flag")
    assert m.SATURATED_FRACTION_SS == "saturated_fraction_ss"  # the file key, pinned
    assert m.metric_kind("diverged") == "flag" and m.metric_kind("chatter") == "number"
    with pytest.raises(ConfigError, match="unknown metric 'bogus'"):
        m.metric_kind("bogus")


def test_flag_set_reads_the_declared_kind_and_guesses_nothing():
    from fracctl.fjedr._report import flag_set

    assert flag_set({"diverged": True}, "diverged") is True
    assert flag_set({"diverged": False}, "diverged") is False
    assert flag_set({}, "diverged") is False and flag_set({"diverged": None}, "diverged") is False
    with pytest.raises(ConfigError, match="metric 'chatter' is a number, not a flag"):
        flag_set({"chatter": 3.0}, "chatter")
    with pytest.raises(ConfigError, match="flag metric 'diverged' must be true or false; got 1.0"):
        flag_set({"diverged": 1.0}, "diverged")


def test_metric_keys_are_spelt_once_in_the_package():
    # keys that are never also a status, a label or an accumulator's name appear as string
    # literals only in fracctl/problem/_metrics.py; everything else uses its constant (the
    # re-export table of fracctl/problem/__init__.py names functions, not keys)
    import ast
    from pathlib import Path

    from fracctl.problem import _metrics as m

    shared = {"diverged", "chatter", "itae", "itae_ts", "itae_js"}
    keys = set(m.METRICS) - shared
    root = Path(m.__file__).parent.parent
    found = []
    for path in sorted(root.rglob("*.py")):
        if path.relative_to(root).as_posix() in ("problem/_metrics.py", "problem/__init__.py"):
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Constant) and node.value in keys:
                found.append(f"{path.relative_to(root)}:{node.lineno} {node.value}")
    assert found == []
