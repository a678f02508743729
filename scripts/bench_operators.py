"""Benchmark of the fractional operators (issue 3): fracctl against the Python peers.

Whole signal: D^0.8 of t^2 on [0, 1] with N = 1e3, 1e4, 1e5 samples (t = linspace(0, 1, N)),
timed (median of repeats, one thread) with the max error against the closed form
Gamma(3) / Gamma(2.2) t^1.2 over all samples, for

* fracctl ``fracdiff`` (Lubich CQ-BDF2, the default ``kind="rl"``) and the GL scheme; fracdiff
  caches the weights' spectrum per (alpha, N, h), so repeated calls cost two FFTs; the row
  "(cold)" empties that cache before every call and times a first call on a new grid,
* the in-house baseline: the direct O(N^2) GL sum (``np.convolve``),
* pycaputo's ``GrunwaldLetnikov`` and differint's ``GL`` (the optional ``bench`` extra; a peer
  that is not installed is reported as missing and the rest still runs).

Streaming: ``SumOfExponentialsGL`` against full-memory GL in the simulator's setting
(D^0.6 and D^0.8, h = 2e-4, 1e5 steps) in NumPy and CasADi forms, and its per-step cost at
1e3, 1e4, 1e5 steps.

Prints a table, the ratios (pycaputo GL time / fracctl time, baseline / fracctl) and whether each
target of the issue is met; ``--json`` prints the same as JSON, ``--out FILE`` writes it.

    python scripts/bench_operators.py [--json] [--out bench.json] [--sizes 1000 10000 100000]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import contextlib  # noqa: E402
import io  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

try:
    import fracctl  # noqa: F401
except ImportError:  # run from a checkout without installing
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tqdm import tqdm  # noqa: E402

from fracctl._support.io import write_json  # noqa: E402
from fracctl.operators import SumOfExponentialsGL, fracdiff, gl_weights  # noqa: E402
from fracctl.operators.whole import _kernel  # noqa: E402

ALPHA = 0.8
TARGETS = {
    "whole_max_error": 1e-6,  # at N = 1e5, over all samples
    "whole_time_s": 10e-3,  # at N = 1e5
    "ratio_vs_pycaputo": 300.0,
    "soe_rel_deviation": 1e-9,  # relative to max |y_full|
}


def exact(t: np.ndarray) -> np.ndarray:
    return math.gamma(3.0) / math.gamma(3.0 - ALPHA) * t ** (2.0 - ALPHA)


def timed(fn, budget_s: float, max_repeats: int) -> tuple[float, object, int]:
    """Median wall time of ``fn()`` over repeats (at least one, more while within budget)."""
    times, out = [], None
    while True:
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
        if len(times) >= max_repeats or sum(times) + times[-1] > budget_s:
            break
    return float(np.median(times)), out, len(times)


# -- the methods -----------------------------------------------------------------------------
def direct_gl(x: np.ndarray, h: float) -> np.ndarray:
    """In-house baseline: the GL sum of eq (2) by direct O(N^2) convolution."""
    return h**-ALPHA * np.convolve(gl_weights(ALPHA, x.size), x)[: x.size]


def peer_methods() -> tuple[dict, dict]:
    """Callables ``f(x, h) -> y`` of the installed peers, and the status of each peer."""
    methods, status = {}, {}
    try:
        import pycaputo
        from pycaputo.differentiation import diff
        from pycaputo.differentiation.grunwald_letnikov import GrunwaldLetnikov
        from pycaputo.grid import make_uniform_points

        def pycaputo_gl(x, h):
            p = make_uniform_points(x.size, a=0.0, b=h * (x.size - 1))
            return diff(GrunwaldLetnikov(ALPHA), x, p)

        methods["pycaputo GrunwaldLetnikov"] = pycaputo_gl
        status["pycaputo"] = getattr(pycaputo, "__version__", _dist_version("pycaputo"))
    except ImportError as exc:
        status["pycaputo"] = f"not installed ({exc}); pip install 'fracctl[bench]'"
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            from differint import differint as di

        def differint_gl(x, h):
            return np.asarray(di.GL(ALPHA, x, 0.0, h * (x.size - 1), x.size))

        methods["differint GL"] = differint_gl
        status["differint"] = _dist_version("differint")
    except ImportError as exc:
        status["differint"] = f"not installed ({exc}); pip install 'fracctl[bench]'"
    return methods, status


def _dist_version(name: str) -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(name)
    except PackageNotFoundError:
        return "unknown"


# -- whole signal ----------------------------------------------------------------------------
def bench_whole(sizes, budget_s, progress) -> tuple[list[dict], dict]:
    """Per size, round-robin over the methods (each call alternates with the others, so that
    the fast methods are timed before and after the slow ones under the same machine load);
    a method stops repeating when its budget or its repeat count is used up."""
    methods = {
        "fracctl fracdiff bdf2": lambda x, h: fracdiff(x, ALPHA, h, kind="rl", scheme="bdf2"),
        # the same with the kernel cache emptied before every call: a first call on a new grid
        "fracctl fracdiff bdf2 (cold)": lambda x, h: (
            _kernel.cache_clear(),
            fracdiff(x, ALPHA, h, kind="rl", scheme="bdf2"),
        )[1],
        "fracctl fracdiff gl": lambda x, h: fracdiff(x, ALPHA, h, kind="gl", scheme="gl"),
        "baseline direct GL O(N^2)": direct_gl,
    }
    peers, status = peer_methods()
    methods |= peers
    rows = []
    bar = tqdm(total=len(sizes), desc="whole signal", disable=not progress, file=sys.stderr)
    for n in sizes:
        t = np.linspace(0.0, 1.0, n)
        h = float(t[1] - t[0])
        x = t**2
        times: dict[str, list[float]] = {name: [] for name in methods}
        outputs: dict[str, np.ndarray] = {}
        active = list(methods)
        while active:
            for name in list(active):
                fn = methods[name]
                try:
                    with contextlib.redirect_stdout(io.StringIO()), warnings.catch_warnings():
                        warnings.simplefilter("ignore")
                        t0 = time.perf_counter()
                        y = fn(x, h)
                        times[name].append(time.perf_counter() - t0)
                    outputs[name] = np.asarray(y, dtype=float).reshape(n)
                except Exception as exc:  # a peer whose API changed: report it, keep going
                    status[name] = f"failed at N = {n}: {type(exc).__name__}: {exc}"
                    active.remove(name)
                    times.pop(name)
                    continue
                cap = 31 if name.startswith("fracctl") else 5
                used = sum(times[name])
                if len(times[name]) >= cap or used + times[name][-1] > budget_s:
                    active.remove(name)
        for name, ts in times.items():
            y = outputs[name]
            err = np.abs(y - exact(t))
            rows.append(
                {
                    "method": name,
                    "N": n,
                    "time_s": float(np.median(ts)),
                    "time_min_s": float(np.min(ts)),
                    "repeats": len(ts),
                    "max_error": float(np.nanmax(err)),
                    "nan_samples": int(np.isnan(y).sum()),
                    "max_error_t_ge_0.1": float(np.nanmax(err[t >= 0.1])),
                }
            )
        bar.update()
    bar.close()
    return rows, status


# -- streaming -------------------------------------------------------------------------------
def casadi_stream(op, x: np.ndarray, chunk: int = 1000) -> tuple[np.ndarray, float]:
    """Every step through ``op.casadi_function()`` (mapaccum over chunks); output, eval time."""
    f = op.casadi_function("fo_step")
    accs: dict[int, object] = {}
    for lo in range(0, x.size, chunk):
        size = min(chunk, x.size - lo)
        if size not in accs:
            accs[size] = f.mapaccum("acc", size, [0], [0])
    state = op.initial_state()
    out = []
    t0 = time.perf_counter()
    for lo in range(0, x.size, chunk):
        piece = x[lo : lo + chunk]
        states, y = accs[piece.size](state, piece.reshape(1, -1))
        state = np.asarray(states)[:, -1]
        out.append(np.asarray(y).ravel())
    return np.concatenate(out), time.perf_counter() - t0


def numpy_step_time(op, x: np.ndarray) -> float:
    state = op.initial_state()
    step = op.step
    t0 = time.perf_counter()
    for xk in x:
        state, _ = step(state, xk)
    return (time.perf_counter() - t0) / x.size


def bench_streaming(progress) -> tuple[list[dict], list[dict]]:
    h, n = 2e-4, 100_000
    t = np.arange(n) * h
    # an error-like signal: a jump at t = 0, a slow drift and two tones
    x = 0.3 + np.sin(3 * t) + 0.5 * np.cos(17 * t) + 0.2 * t
    rows = []
    for gamma in tqdm((0.6, 0.8), desc="streaming", disable=not progress, file=sys.stderr):
        t0 = time.perf_counter()
        op = SumOfExponentialsGL(gamma, h, n_steps=n)
        build = time.perf_counter() - t0
        full = h**-gamma * np.convolve(gl_weights(gamma, n), x)[:n]  # direct: independent
        scale = float(np.max(np.abs(full)))
        run_s, y_np, _ = timed(lambda op=op: op.run(x), 2.0, 5)
        y_ca, ca_s = casadi_stream(op, x)
        rows.append(
            {
                "gamma": gamma,
                "h": h,
                "steps": n,
                "state_size": op.state_size,
                "recent": op.recent,
                "modes": op.n_modes,
                "flops_per_step": op.flops_per_step,
                "weight_error": op.weight_error,
                "error_bound_per_unit_x": op.error_bound,
                "build_s": build,
                "numpy_run_s": run_s,
                "numpy_step_us": 1e6 * numpy_step_time(op, x[:20_000]),
                "casadi_us_per_step": 1e6 * ca_s / n,
                "scale_max_abs_y": scale,
                "numpy_max_deviation": float(np.max(np.abs(y_np - full))),
                "casadi_max_deviation": float(np.max(np.abs(y_ca - full))),
                "numpy_rel_deviation": float(np.max(np.abs(y_np - full)) / scale),
                "casadi_rel_deviation": float(np.max(np.abs(y_ca - full)) / scale),
            }
        )
    per_step = []
    op = SumOfExponentialsGL(0.8, h, n_steps=n)  # one operator, streamed for more and more steps
    for steps, reps in ((1_000, 21), (10_000, 7), (100_000, 3)):
        secs = [casadi_stream(op, x[:steps])[1] for _ in range(reps)]
        per_step.append(
            {
                "steps": steps,
                "state_size": op.state_size,
                "casadi_us_per_step": 1e6 * float(np.median(secs)) / steps,
                # an operator built for this horizon: modes grow like log(horizon)
                "state_size_for_this_horizon": SumOfExponentialsGL(
                    0.8, h, n_steps=steps
                ).state_size,
            }
        )
    return rows, per_step


# -- report ----------------------------------------------------------------------------------
def summarise(whole, status, stream, per_step, sizes) -> dict:
    by = {(r["method"], r["N"]): r for r in whole}
    nmax = max(sizes)
    ours = by[("fracctl fracdiff bdf2", nmax)]
    ratios = []
    for n in sizes:
        mine = by[("fracctl fracdiff bdf2", n)]
        entry = {"N": n}
        base = by[("baseline direct GL O(N^2)", n)]
        entry["baseline_time_over_fracctl_bdf2"] = base["time_s"] / mine["time_s"]
        if ("pycaputo GrunwaldLetnikov", n) in by:
            pc = by[("pycaputo GrunwaldLetnikov", n)]
            entry["pycaputo_gl_time_over_fracctl_bdf2"] = pc["time_s"] / mine["time_s"]
            entry["pycaputo_gl_time_over_fracctl_gl"] = (
                pc["time_s"] / by[("fracctl fracdiff gl", n)]["time_s"]
            )
        if ("differint GL", n) in by:
            entry["differint_gl_time_over_fracctl_bdf2"] = (
                by[("differint GL", n)]["time_s"] / mine["time_s"]
            )
        ratios.append(entry)
    big = 100_000 in sizes  # the whole-signal targets are stated at N = 1e5
    pc = by.get(("pycaputo GrunwaldLetnikov", nmax))
    targets = {
        "whole: max error <= 1e-06 at N = 1e5": (
            ours["max_error"] <= TARGETS["whole_max_error"] if big else None
        ),
        "whole: time < 10 ms at N = 1e5": ours["time_s"] < TARGETS["whole_time_s"] if big else None,
        "whole: >= 300x faster than pycaputo GL at N = 1e5": (
            pc["time_s"] / ours["time_s"] >= TARGETS["ratio_vs_pycaputo"]
            if big and pc is not None
            else None
        ),
        "whole: more accurate than pycaputo GL at N = 1e5": (
            ours["max_error"] < pc["max_error"] if big and pc is not None else None
        ),
    }
    tol = TARGETS["soe_rel_deviation"]
    targets[f"streaming: SOE within {tol:g} (relative) of full GL, NumPy"] = all(
        r["numpy_rel_deviation"] <= tol for r in stream
    )
    targets[f"streaming: SOE within {tol:g} (relative) of full GL, CasADi"] = all(
        r["casadi_rel_deviation"] <= tol for r in stream
    )
    costs = [p["casadi_us_per_step"] for p in per_step]
    targets["streaming: per-step cost independent of the steps taken (within 2x)"] = max(
        costs
    ) <= 2.0 * min(costs)
    return {
        "alpha": ALPHA,
        "signal": "t^2 on [0, 1], t = linspace(0, 1, N)",
        "peers": status,
        "whole": whole,
        "ratios": ratios,
        "streaming": stream,
        "streaming_per_step": per_step,
        "targets": {k: v for k, v in targets.items()},
        "threads": {v: os.environ[v] for v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS")},
    }


def print_report(rep: dict) -> None:
    print(f"D^{rep['alpha']} of {rep['signal']}; one thread; median of repeats")
    load = rep["load_average_1min"]
    print(
        f"load average {load['start']:.2f} -> {load['end']:.2f} on {rep['cpus']} CPUs"
        + (
            "  (busy machine: absolute times are inflated; compare the ratios of this run)"
            if max(load.values()) > 0.5 * (rep["cpus"] or 1)
            else ""
        )
    )
    print("peers: " + ", ".join(f"{k} {v}" for k, v in rep["peers"].items()))
    print()
    print(f"{'method':<28} {'N':>7} {'time':>11} {'reps':>4} {'max error':>10} {'t>=0.1':>10}")
    for r in rep["whole"]:
        nan = f"  ({r['nan_samples']} NaN)" if r["nan_samples"] else ""
        print(
            f"{r['method']:<28} {r['N']:>7} {_fmt_time(r['time_s']):>11} {r['repeats']:>4} "
            f"{r['max_error']:>10.2e} {r['max_error_t_ge_0.1']:>10.2e}{nan}"
        )
    print()
    print("ratios (time of the other / time of fracctl)")
    for r in rep["ratios"]:
        parts = []
        for key, label in (
            ("pycaputo_gl_time_over_fracctl_bdf2", "pycaputo GL / fracctl bdf2"),
            ("pycaputo_gl_time_over_fracctl_gl", "pycaputo GL / fracctl gl"),
            ("baseline_time_over_fracctl_bdf2", "direct GL / fracctl bdf2"),
            ("differint_gl_time_over_fracctl_bdf2", "differint / fracctl bdf2"),
        ):
            if key in r:
                parts.append(f"{label} = {r[key]:.1f}x")
        print(f"  N = {r['N']:>6}: " + "; ".join(parts))
    print()
    print("streaming SumOfExponentialsGL vs full-memory GL (h = 2e-4, 1e5 steps)")
    for r in rep["streaming"]:
        print(
            f"  gamma = {r['gamma']}: state {r['state_size']} ({r['recent']} taps + "
            f"{r['modes']} modes), {r['flops_per_step']} flops/step, weight error "
            f"{r['weight_error']:.1e}; max|y| = {r['scale_max_abs_y']:.3g}; deviation NumPy "
            f"{r['numpy_max_deviation']:.2e} (rel {r['numpy_rel_deviation']:.1e}), CasADi "
            f"{r['casadi_max_deviation']:.2e} (rel {r['casadi_rel_deviation']:.1e}); bound "
            f"{r['error_bound_per_unit_x']:.1e} x max|x|"
        )
        print(
            f"    build {r['build_s'] * 1e3:.1f} ms, NumPy run {r['numpy_run_s'] * 1e3:.1f} ms, "
            f"NumPy step() {r['numpy_step_us']:.2f} us, CasADi {r['casadi_us_per_step']:.2f} us "
            "per step"
        )
    print(
        "  CasADi per-step cost: "
        + ", ".join(
            f"{p['steps']} steps: {p['casadi_us_per_step']:.2f} us"
            for p in rep["streaming_per_step"]
        )
        + f" (state {rep['streaming_per_step'][0]['state_size']} throughout)"
    )
    print(
        "  state of an operator built for the horizon: "
        + ", ".join(
            f"{p['steps']}: {p['state_size_for_this_horizon']}" for p in rep["streaming_per_step"]
        )
    )
    print()
    print("targets")
    for name, ok in rep["targets"].items():
        mark = "n/a" if ok is None else ("met" if ok else "NOT MET")
        print(f"  [{mark}] {name}")


def _fmt_time(sec: float) -> str:
    return f"{sec * 1e3:.3f} ms" if sec < 1 else f"{sec:.2f} s"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--json", action="store_true", help="print the results as JSON")
    parser.add_argument("--out", type=Path, help="also write the JSON to this file (atomic)")
    parser.add_argument("--sizes", type=int, nargs="+", default=[1_000, 10_000, 100_000])
    parser.add_argument(
        "--budget", type=float, default=6.0, help="seconds of repeats per method and size"
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")
    args = parser.parse_args(argv)
    if any(n < 4 for n in args.sizes):
        parser.error(f"--sizes must all be >= 4; got {args.sizes}")
    progress = not args.no_progress and sys.stderr.isatty()
    load_start = os.getloadavg()[0]
    whole, status = bench_whole(sorted(args.sizes), args.budget, progress)
    stream, per_step = bench_streaming(progress)
    rep = summarise(whole, status, stream, per_step, sorted(args.sizes))
    rep["load_average_1min"] = {"start": load_start, "end": os.getloadavg()[0]}
    rep["cpus"] = os.cpu_count()
    if args.out:
        write_json(args.out, rep)
    if args.json:
        print(json.dumps(rep, indent=2))
    else:
        print_report(rep)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
