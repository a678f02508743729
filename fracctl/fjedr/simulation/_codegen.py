"""C code generation, compilation and the on-disk cache of binaries; the loops of the VM path.

The compiled path is the native loop (:mod:`fracctl.simulation.native`): the step's C code and
a C driver that runs it N times and evaluates the sample at t_N once more (so metrics cover the
N + 1 samples t_0 .. t_N), one shared object in the private cache directory
(:mod:`fracctl.simulation.cache`) named ``fracctl_<cache_key>.so``
(:func:`fracctl.simulation.structure.cache_key`), written atomically with a record of its size
and hash, and loaded only when both match.  Without a C compiler
the CasADi virtual machine runs :func:`build_loops`: ``run_metrics``, a mapaccum over chunks of
a mapaccum of ``chunk`` steps that returns only its last state, plus the remainder steps, plus
the final sample; ``run_signals`` also returns every sample's signals.
"""

from __future__ import annotations

import os
import shutil
import time
from pathlib import Path

import casadi as ca

from ._cache import (
    build_dir,
    cache_dir,
    clean_stale_builds,
    notice,
    private_cache_dir,
    record,
    remove_entry,
    verified,
)
from ._layout import layouts, signal_layout
from ._native import CFLAGS, NativeLoop, compile_library, write_source
from ._step import build_step
from ._structure import SimStructure

__all__ = [
    "build_loops",
    "compile_functions",
    "cache_dir",
    "binary_path",
    "c_compiler",
    "CFLAGS",
    "FUNCTION_NAMES",
    "loop_sizes",
    "compile_lanes",
    "lanes_path",
    "notice",
]

def _last_col(F: ca.Function, name: str, with_sig: bool) -> ca.Function:
    """Wrap a mapaccum: return only the last accumulated state (and the signals)."""
    xs = ca.MX.sym("xs", F.size1_in(0))
    p = ca.MX.sym("p", F.size1_in(1))
    res = F.call([xs, p])
    last = res[0][:, -1]
    outs = [last, res[1]] if with_sig else [last]
    return ca.Function(name, [xs, p], outs)


def build_loops(st: SimStructure):
    """``run_metrics(xs0, p) -> (xs_N, acc_N)`` and ``run_signals(xs0, p) -> (xs_N, acc_N,
    sig (nsig, N + 1))`` and ``chunk(xs, p) -> xs`` (one inner chunk, for the VM path)."""
    step, pl, sl = build_step(st)
    N, C = st.n_steps, st.chunk
    n_chunks, rem = divmod(N, C)
    xs_s, p_s = ca.MX.sym("xs", sl.size), ca.MX.sym("p", pl.size)
    res_s = step.call([xs_s, p_s])
    two = ca.Function("fracctl_step2", [xs_s, p_s], res_s[:2])
    one = ca.Function("fracctl_step1", [xs_s, p_s], [res_s[0]])
    funcs = {}
    for with_sig in (False, True):
        base = two if with_sig else one
        tag = "sig" if with_sig else "met"
        inner = _last_col(base.mapaccum(f"inner_{tag}", C), f"chunk_{tag}", with_sig)
        xs = ca.MX.sym("xs0", sl.size)
        p = ca.MX.sym("p", pl.size)
        cur = xs
        sig_parts = []
        if n_chunks:
            outer = inner.mapaccum(f"outer_{tag}", n_chunks, {"base": 2} if with_sig else {})
            res = outer.call([cur, p])
            cur = res[0][:, -1]
            if with_sig:
                sig_parts.append(res[1])
        if rem:
            tail = _last_col(base.mapaccum(f"tail_{tag}", rem), f"tail1_{tag}", with_sig)
            res = tail.call([cur, p])
            cur = res[0]
            if with_sig:
                sig_parts.append(res[1])
        _, sig_last, acc_last = step.call([cur, p])
        outs = [cur, acc_last]
        names = ["xs_N", "acc_N"]
        if with_sig:
            outs.append(ca.horzcat(*sig_parts, sig_last))
            names.append("sig")
        funcs[f"run_{'signals' if with_sig else 'metrics'}"] = ca.Function(
            f"fracctl_run_{'signals' if with_sig else 'metrics'}", [xs, p], outs, ["xs0", "p"],
            names,
        )
        xs_c = ca.MX.sym("xs", sl.size)
        p_c = ca.MX.sym("p", pl.size)
        funcs[f"chunk_{'signals' if with_sig else 'metrics'}"] = ca.Function(
            f"fracctl_chunk_{'signals' if with_sig else 'metrics'}", [xs_c, p_c],
            inner.call([xs_c, p_c]),
        )
    funcs["step"] = step
    return funcs, pl, sl


def binary_path(structure: SimStructure) -> Path:
    """Where the compiled binary of ``structure`` lives in the cache (it may not exist yet)."""
    return cache_dir() / f"fracctl_{structure.key()}.so"


def c_compiler() -> str | None:
    """The C compiler used (``$CC``, else ``cc``/``gcc``/``clang`` on PATH), or None."""
    for cand in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if cand and shutil.which(cand):
            return shutil.which(cand)
    return None


FUNCTION_NAMES = ("run_metrics", "run_signals", "chunk_metrics", "chunk_signals", "step")


def loop_sizes(st: SimStructure) -> tuple[int, int, int, int]:
    """``(n_state, n_param, n_sig, n_acc)`` of a structure's loop (without building it)."""
    pl, sl = layouts(st, st.family())
    n_sig = sum(s.stop - s.start for s in signal_layout(st.n, st.m).values())
    return sl.size, pl.size, n_sig, sl.size - sl.acc_start


def compile_functions(st: SimStructure):
    """Return ``(functions, info)``: ``{"native": NativeLoop}`` (from the cache if present) or,
    without a working C compiler, the CasADi virtual-machine functions of :func:`build_loops`.

    ``info`` has ``compiled`` (bool), ``cached`` (bool), ``path``, ``build_s``, ``compile_s``.
    """
    key = st.key()
    directory = private_cache_dir()
    clean_stale_builds(directory)
    so = directory / f"fracctl_{key}.so"
    sizes = loop_sizes(st)
    info = {"compiled": True, "cached": False, "path": str(so), "build_s": 0.0,
            "compile_s": 0.0, "key": key}
    why = verified(so, key)
    if why is None:
        try:
            info["cached"] = True
            return {"native": NativeLoop(so, sizes)}, info
        except RuntimeError as exc:  # verified but not loadable (another CasADi build)
            why, info["cached"] = f"it does not load: {exc}", False
    if why != "missing":
        notice(f"cached simulator {so} not used ({why}); rebuilding it")
        remove_entry(so)
    cc = c_compiler()
    if cc is None:
        notice("no C compiler found; simulating with the CasADi virtual machine (slower)")
        return _vm_functions(st, info)
    built = _build(st, so, key, cc, lanes=False)
    if isinstance(built, str):
        notice(f"{built}; simulating with the CasADi virtual machine")
        return _vm_functions(st, info)
    info["build_s"], info["compile_s"] = built
    return {"native": NativeLoop(so, sizes)}, info


def lanes_path(st: SimStructure) -> Path:
    """Where the lane kernels of ``st`` live in the cache (:func:`compile_lanes`)."""
    return cache_dir() / f"fracctl_{st.key()}_lanes.so"


def compile_lanes(st: SimStructure) -> Path | None:
    """The library with the batch's SIMD lane kernels (:mod:`fracctl.fjedr.simulation._lanes`) of
    ``st``: from the cache, or built now (a few seconds: three instruction sets); None, after a
    one-line notice, when it cannot be built (the batch then runs plant after plant).

    Built separately from the scalar loop and only when a batch first needs it, so that
    ``simulate`` of a new structure compiles in well under a second."""
    key = f"{st.key()}_lanes"
    directory = private_cache_dir()
    so = directory / f"fracctl_{key}.so"
    why = verified(so, key)
    if why is None:
        return so
    if why != "missing":
        remove_entry(so)
    cc = c_compiler()
    built = _build(st, so, key, cc, lanes=True) if cc else "no C compiler"
    if isinstance(built, str):
        notice(f"batch lane kernels not built ({built}); batches run plant after plant")
        return None
    return so


def _build(st: SimStructure, so: Path, key: str, cc: str, *, lanes: bool
           ) -> tuple[float, float] | str:
    """Generate, compile and record the library ``so``: ``(build_s, compile_s)``, or why not."""
    t0 = time.perf_counter()
    step, pl, sl = build_step(st, native_operator=True)
    fam = st.family()
    operator = {"NE": st.n_err, "OP_L": fam.recent, "OP_P": fam.n_modes,
                "OP_X0": sl.slices["op0"].start, "OP_P0": pl.slices["operator.gamma"].start,
                "DIV_X": sl.slices["diverged"].start - st.n_err * fam.state_size,
                "NPLANT": 5 * st.n}
    build_s = time.perf_counter() - t0
    t1 = time.perf_counter()
    try:
        with build_dir(so.parent) as tmp:
            src = Path(tmp) / f"fracctl_{key}.c"
            if not write_source(step, src, operator, lanes=lanes):
                return "the step has a statement the lane translator does not know"
            out = Path(tmp) / so.name
            proc = compile_library(cc, src, out)
            if proc.returncode != 0 or not out.is_file() or out.stat().st_size == 0:
                return "C compilation failed (" + (
                    proc.stderr.strip()[:200] or f"exit {proc.returncode}" if proc.returncode
                    else f"{cc} exited 0 but wrote no library") + ")"
            os.replace(out, so)  # atomic: parallel builders race harmlessly
        record(so, key)
    except OSError as exc:  # a full or read-only disk under the cache
        return f"cannot build in {so.parent} ({exc.strerror or exc})"
    return build_s, time.perf_counter() - t1


def _vm_functions(st: SimStructure, info: dict):
    t0 = time.perf_counter()
    funcs, _, _ = build_loops(st)
    info.update(compiled=False, cached=False, path=None,
                build_s=info["build_s"] + time.perf_counter() - t0)
    return {k: funcs[k] for k in FUNCTION_NAMES}, info
