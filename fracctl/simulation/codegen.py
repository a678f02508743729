"""C code generation, compilation and the on-disk cache of binaries; the loops of the VM path.

The compiled path is the native loop (:mod:`fracctl.simulation.native`): the step's C code and
a C driver that runs it N times and evaluates the sample at t_N once more (so metrics cover the
N + 1 samples t_0 .. t_N), one shared object under :func:`cache_dir` named
``fracctl_<cache_key>.so`` (:func:`fracctl.simulation.structure.cache_key`), written atomically
(temp file + rename) so that parallel processes never see half a file.  Without a C compiler
the CasADi virtual machine runs :func:`build_loops`: ``run_metrics``, a mapaccum over chunks of
a mapaccum of ``chunk`` steps that returns only its last state, plus the remainder steps, plus
the final sample; ``run_signals`` also returns every sample's signals.
"""

from __future__ import annotations

import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import casadi as ca

from .layout import layouts, signal_layout
from .native import CFLAGS, NativeLoop, compile_library, write_source
from .step import build_step
from .structure import SimStructure

__all__ = [
    "build_loops",
    "compile_functions",
    "cache_dir",
    "binary_path",
    "c_compiler",
    "CFLAGS",
    "FUNCTION_NAMES",
    "loop_sizes",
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


def cache_dir() -> Path:
    """``$FRACCTL_CACHE`` or ``~/.cache/fracctl`` (created on demand)."""
    env = os.environ.get("FRACCTL_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "fracctl"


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
    so = binary_path(st)
    sizes = loop_sizes(st)
    info = {"compiled": True, "cached": so.exists(), "path": str(so), "build_s": 0.0,
            "compile_s": 0.0, "key": key}
    if so.exists():
        try:
            return {"native": NativeLoop(so, sizes)}, info
        except RuntimeError:  # a corrupt or foreign file: rebuild
            info["cached"] = False
    cc = c_compiler()
    if cc is None:
        print("fracctl: no C compiler found; simulating with the CasADi virtual machine "
              "(slower)", file=sys.stderr)
        return _vm_functions(st, info)
    t0 = time.perf_counter()
    step, _, _ = build_step(st)
    info["build_s"] = time.perf_counter() - t0
    so = _writable(so)
    info["path"] = str(so)
    t1 = time.perf_counter()
    with tempfile.TemporaryDirectory(dir=so.parent, prefix=".build_") as tmp:
        src = Path(tmp) / f"fracctl_{key}.c"
        write_source(step, src)
        out = Path(tmp) / so.name
        proc = compile_library(cc, src, out)
        if proc.returncode != 0:
            print(f"fracctl: C compilation failed ({proc.stderr.strip()[:200]}); simulating with "
                  "the CasADi virtual machine", file=sys.stderr)
            return _vm_functions(st, info)
        os.replace(out, so)  # atomic: parallel builders race harmlessly
    info["compile_s"] = time.perf_counter() - t1
    return {"native": NativeLoop(so, sizes)}, info


def _vm_functions(st: SimStructure, info: dict):
    t0 = time.perf_counter()
    funcs, _, _ = build_loops(st)
    info.update(compiled=False, cached=False, path=None,
                build_s=info["build_s"] + time.perf_counter() - t0)
    return {k: funcs[k] for k in FUNCTION_NAMES}, info


def _writable(so: Path) -> Path:
    """``so``, or the same name in a per-user temporary directory when the cache is read-only."""
    try:
        so.parent.mkdir(parents=True, exist_ok=True)
        if not os.access(so.parent, os.W_OK):
            raise PermissionError(so.parent)
        return so
    except OSError:
        uid = os.getuid() if hasattr(os, "getuid") else "user"
        fallback = Path(tempfile.gettempdir()) / f"fracctl-cache-{uid}"
        print(f"fracctl: cache directory {so.parent} is not writable; using {fallback} "
              "(set FRACCTL_CACHE)", file=sys.stderr)
        fallback.mkdir(parents=True, exist_ok=True)
        return fallback / so.name
