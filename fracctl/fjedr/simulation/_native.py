"""The native loop: CasADi's C code of one closed-loop step inside a hand-written C driver.

The driver runs the step ``N`` times on two ping-pong state buffers (no copy of the loop state
between steps, no per-step allocation), writes the per-sample signals straight into the
caller's NumPy array (every ``every``-th sample, or none), evaluates the final sample's
accumulators, and loops over the columns of a batch of plants.  The memory of the D^gamma
operators lives in the driver (a ring of the recent inputs and the modes, two operators per
SSE2/NEON vector, GCC vector extensions), summed in the order of the CasADi operator, so the
numbers equal the virtual machine's; the step (:func:`~fracctl.simulation.step.build_step` with
``native_operator``) gets the sums as an input.  Generated step and driver are one translation
unit compiled with hidden symbols, so the step's helpers (``sq``, ``fmax``) inline;
``fmax``/``fmin`` are the C99 rules written inline (NaN ignored), never ``-ffast-math`` (a NaN
state must reach the divergence test).  The library is called through :mod:`ctypes`, which
releases the GIL: threads run batches in parallel.
"""

from __future__ import annotations

import ctypes
import os
import platform
import re
import subprocess
import tempfile
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import casadi as ca
import numpy as np

from ._lanes import lane_source

__all__ = ["NativeLoop", "write_source", "compile_library", "CFLAGS"]

#: -fno-math-errno lets gcc inline sqrt and fuse sin/cos pairs; hidden symbols let the step's
#: helpers inline (no PLT calls).  No -ffast-math and no -march: NaN must propagate, and a
#: cached binary must give the same numbers on every machine that loads it (the lane kernels
#: of wider instruction sets are chosen at run time, :mod:`fracctl.fjedr.simulation._lanes`); no
#: FMA contraction, so the scalar step and its lanes round alike.
CFLAGS = ("-O2", "-fno-math-errno", "-ffp-contract=off", "-Wno-psabi", "-fvisibility=hidden",
          "-fno-semantic-interposition", "-shared", "-fPIC")

_HEAD = r"""
#include <math.h>
#include <stdlib.h>
#include <string.h>
static inline double fracctl_fmax(double x, double y) { return (x >= y || y != y) ? x : y; }
static inline double fracctl_fmin(double x, double y) { return (x <= y || y != y) ? x : y; }
#define fmax fracctl_fmax
#define fmin fracctl_fmin
"""

_TAIL = r"""
#define FRACCTL_EXPORT __attribute__((visibility("default")))
#define STEP fracctl_step
#define STEP_WORK fracctl_step_work
#define OPS (NE * (OP_L + OP_P))
#define NX (NXC + OPS)
static const long long fracctl_sizes[4] = {NX, NP, NSIG, NACC};

FRACCTL_EXPORT void fracctl_loop_sizes(long long* out) {
  for (int i = 0; i < 4; ++i) out[i] = fracctl_sizes[i];
}

/* The memory of the NE operators D^gamma in lanes of two (GCC/Clang vector extensions: SSE2
   or NEON; lane e of vector e / 2 is operator e, a spare lane stays 0): the last OP_L inputs in
   a ring stored twice (rows head .. head + OP_L - 1 are x_{k-1} .. x_{k-OP_L}, always
   contiguous) and the OP_P modes. */
typedef double fracctl_v2 __attribute__((vector_size(16)));
#define NV ((NE + 1) / 2)
typedef struct {
  fracctl_v2 ring[2 * OP_L * NV];
  fracctl_v2 m[(OP_P > 0 ? OP_P : 1) * NV];
  int head;
} fracctl_ops;

static void fracctl_ops_load(fracctl_ops* o, const double* xs) {
  memset(o, 0, sizeof(*o));
  for (int e = 0; e < NE; ++e) {
    const double* blk = xs + OP_X0 + e * (OP_L + OP_P);
    for (int j = 0; j < OP_L; ++j)
      o->ring[j * NV + e / 2][e % 2] = o->ring[(j + OP_L) * NV + e / 2][e % 2] = blk[j];
    for (int i = 0; i < OP_P; ++i) o->m[i * NV + e / 2][e % 2] = blk[OP_L + i];
  }
}

static void fracctl_ops_store(const fracctl_ops* o, double* xs) {
  for (int e = 0; e < NE; ++e) {
    double* blk = xs + OP_X0 + e * (OP_L + OP_P);
    for (int j = 0; j < OP_L; ++j) blk[j] = o->ring[(o->head + j) * NV + e / 2][e % 2];
    for (int i = 0; i < OP_P; ++i) blk[OP_L + i] = o->m[i * NV + e / 2][e % 2];
  }
}

/* sum_i c_i x_i of every lane, in the order of fracctl.operators.family.dot4: four partial
   sums s_r over i = r (mod 4), then (s_0 + s_1) + (s_2 + s_3). */
static inline fracctl_v2 fracctl_dot4(const double* c, const fracctl_v2* x, int n, int v) {
  fracctl_v2 s0 = {0.0, 0.0}, s1 = s0, s2 = s0, s3 = s0;
  if (n > 0) s0 = c[0] * x[v];
  if (n > 1) s1 = c[1] * x[NV + v];
  if (n > 2) s2 = c[2] * x[2 * NV + v];
  if (n > 3) s3 = c[3] * x[3 * NV + v];
  int i = 4;
  for (; i + 3 < n; i += 4) {
    s0 += c[i] * x[i * NV + v];
    s1 += c[i + 1] * x[(i + 1) * NV + v];
    s2 += c[i + 2] * x[(i + 2) * NV + v];
    s3 += c[i + 3] * x[(i + 3) * NV + v];
  }
  if (i < n) s0 += c[i] * x[i * NV + v];
  if (i + 1 < n) s1 += c[i + 1] * x[(i + 1) * NV + v];
  if (i + 2 < n) s2 += c[i + 2] * x[(i + 2) * NV + v];
  if (n >= 4) return (s0 + s1) + (s2 + s3);
  if (n == 3) return (s0 + s1) + s2;
  return n == 2 ? s0 + s1 : s0;
}

/* hist = [sum_j w_j x_{k-j} | sum_i c_i m_i] of each operator (SOEFamily.casadi_function). */
static inline void fracctl_ops_hist(const fracctl_ops* o, const double* th, double* hist) {
  const double* w = th + 1;  /* the taps w_1 .. w_L */
  const double* coef = th + OP_L + 1 + OP_P;
  for (int v = 0; v < NV; ++v) {
    fracctl_v2 d1 = fracctl_dot4(w, o->ring + o->head * NV, OP_L, v);
    fracctl_v2 d2 = fracctl_dot4(coef, o->m, OP_P, v);
    for (int e = 2 * v; e < NE && e < 2 * v + 2; ++e) {
      hist[e] = d1[e % 2];
      hist[NE + e] = d2[e % 2];
    }
  }
}

/* After sample k: m_i <- lambda_i m_i + x_{k-OP_L}, then x_k enters the ring. */
static inline void fracctl_ops_push(fracctl_ops* o, const double* th, const double* x) {
  const double* lam = th + OP_L + 1;
  const fracctl_v2* oldest = o->ring + (o->head + OP_L - 1) * NV;
  for (int i = 0; i < OP_P; ++i)
    for (int v = 0; v < NV; ++v) o->m[i * NV + v] = lam[i] * o->m[i * NV + v] + oldest[v];
  o->head = (o->head + OP_L - 1) % OP_L;
  fracctl_v2* row = o->ring + o->head * NV;
  fracctl_v2* mirror = o->ring + (o->head + OP_L) * NV;
  for (int e = 0; e < NE; ++e) row[e / 2][e % 2] = mirror[e / 2][e % 2] = x[e];
}

/* N steps from xs0; the state after them in xs_out, the last sample's accumulators in acc_out,
   and, if sig is not NULL, the signals of samples 0, every, 2 every, ... (row-major).  The step
   works on the state without the operator blocks (NXC), in two ping-pong buffers; every output
   it writes has a buffer (scratch for the unwanted ones), so it tests no pointer. */
static int fracctl_run1(const double* xs0, const double* p, long long n_steps, long long every,
                        double* xs_out, double* acc_out, double* sig, double* w, long long* iw,
                        int stop_div) {
  const double* arg[4];
  double* res[5];
  double* a = w;
  double* b = w + NXC;
  double* work = w + 2 * NXC;
  const double* th = p + OP_P0;
  double hist[2 * NE], err[NE], scratch[NSIG + NACC];
  fracctl_ops ops;
  memcpy(a, xs0, sizeof(double) * OP_X0);
  memcpy(a + OP_X0, xs0 + OP_X0 + OPS, sizeof(double) * (NXC - OP_X0));
  fracctl_ops_load(&ops, xs0);
  arg[1] = p; arg[2] = hist;
  if (stop_div && a[DIV_X] != 0.0) n_steps = 0;  /* diverged before this run */
  for (long long k = 0; k < n_steps; ++k) {
    fracctl_ops_hist(&ops, th, hist);
    arg[0] = a;
    res[0] = b; res[1] = (sig && k % every == 0) ? sig + (k / every) * NSIG : scratch;
    res[2] = scratch + NSIG; res[3] = err;
    if (STEP(arg, res, iw, work, 0)) return 1;
    fracctl_ops_push(&ops, th, err);
    /* diverged (now or before): the plant keeps its last good state */
    if (b[DIV_X] != 0.0) memcpy(b, a, sizeof(double) * NPLANT);
    double* t = a; a = b; b = t;
    if (stop_div && a[DIV_X] != 0.0) break;  /* the metrics path stops at divergence */
  }
  fracctl_ops_hist(&ops, th, hist);
  arg[0] = a; res[0] = b; res[2] = acc_out; res[3] = err;
  res[1] = (sig && n_steps % every == 0) ? sig + (n_steps / every) * NSIG : scratch;
  if (STEP(arg, res, iw, work, 0)) return 1;
  memcpy(xs_out, a, sizeof(double) * OP_X0);
  memcpy(xs_out + OP_X0 + OPS, a + OP_X0, sizeof(double) * (NXC - OP_X0));
  fracctl_ops_store(&ops, xs_out);
  return 0;
}

static double* fracctl_alloc(long long** iw) {
  long long sz_arg, sz_res, sz_iw, sz_w;
  STEP_WORK(&sz_arg, &sz_res, &sz_iw, &sz_w);
  *iw = (long long*)malloc(sizeof(long long) * (sz_iw + 1));
  return (double*)malloc(sizeof(double) * (2 * NXC + sz_w + 1));
}

FRACCTL_EXPORT int fracctl_loop_run(const double* xs0, const double* p, long long n_steps,
                                    long long every, double* xs_out, double* acc_out,
                                    double* sig) {
  long long* iw;
  double* w = fracctl_alloc(&iw);
  int rc = (w && iw) ? fracctl_run1(xs0, p, n_steps, every, xs_out, acc_out, sig, w, iw,
                                    sig == 0) : 2;
  free(w); free(iw);
  return rc;
}

/* B plants: X0 (B, NX), P (B, NP) row-major in; XS (B, NX), ACC (B, NACC) out. */
FRACCTL_EXPORT int fracctl_loop_batch(long long B, const double* X0, const double* P,
                                      long long n_steps, double* XS, double* ACC) {
  long long* iw;
  double* w = fracctl_alloc(&iw);
  int rc = (w && iw) ? 0 : 2;
  for (long long j = 0; j < B && rc == 0; ++j)
    rc = fracctl_run1(X0 + j * NX, P + j * NP, n_steps, 1, XS + j * NX, ACC + j * NACC, 0, w,
                      iw, 1);
  free(w); free(iw);
  return rc;
}
"""


def write_source(step: ca.Function, path: Path, operator: dict[str, int], *,
                 lanes: bool = False) -> bool:
    """Write the C source of ``step`` (the native-operator step of
    :func:`fracctl.simulation.step.build_step`, named ``fracctl_step``) and the driver to
    ``path``.  ``operator`` gives the operators' layout: ``NE`` operators of ``OP_L`` recent
    inputs and ``OP_P`` modes whose blocks start at ``OP_X0`` of the loop state, their
    parameters at ``OP_P0`` of p; ``DIV_X`` is the divergence flag in the step's state and
    ``NPLANT`` the plant block at its start, held when the flag is set.  ``lanes``: also the
    SIMD lane kernels of the batch (:func:`fracctl.fjedr.simulation._lanes.lane_source`); False when
    the step does not translate (nothing written)."""
    with tempfile.TemporaryDirectory() as tmp:
        gen = ca.CodeGenerator("fracctl_stepgen.c", {"with_header": False})
        gen.add(step)
        gen.generate(tmp + os.sep)
        body = (Path(tmp) / "fracctl_stepgen.c").read_text()
    # every argument and result pointer is set by the driver: drop CasADi's null tests, which
    # split the step into hundreds of branches (and keep gcc from pairing sin and cos)
    body = re.sub(r"arg\[(\d+)\]\? arg\[\1\]\[(\d+)\] : 0", r"arg[\1][\2]", body)
    body = re.sub(r"if \(res\[(\d+)\]!=0\) (res\[\1\]\[\d+\]=)", r"\2", body)
    sizes = {"NXC": step.size1_in(0), "NP": step.size1_in(1), "NSIG": step.size1_out(1),
             "NACC": step.size1_out(2)}
    sizes.update({k: operator[k] for k in ("NE", "OP_L", "OP_P", "OP_X0", "OP_P0", "DIV_X",
                                           "NPLANT")})
    defines = "".join(f"#define {k} {int(v)}\n" for k, v in sizes.items())
    extra = lane_source(body, platform.machine()) if lanes else ""
    if extra is None:
        return False
    path.write_text(_HEAD + body + defines + _TAIL + extra)
    return True


def compile_library(cc: str, source: Path, out: Path) -> subprocess.CompletedProcess:
    """``cc CFLAGS -o out source -lm``."""
    return subprocess.run([cc, *CFLAGS, "-o", str(out), str(source), "-lm"],
                          capture_output=True, text=True)


_I64 = ctypes.c_longlong
_PTR = ctypes.c_void_p


class NativeLoop:
    """A loaded native loop library (see the module docstring).

    Parameters
    ----------
    path : path-like
        The shared library.
    sizes : tuple of int
        Expected ``(n_state, n_param, n_sig, n_acc)``; a library built for other sizes raises
        RuntimeError (the caller rebuilds it).
    """

    def __init__(self, path: str | os.PathLike, sizes: tuple[int, int, int, int]):
        try:
            lib = ctypes.CDLL(os.fspath(path))
            info = (_I64 * 4)()
            lib.fracctl_loop_sizes(info)
        except (OSError, AttributeError) as exc:
            raise RuntimeError(f"not a fracctl native loop: {path} ({exc})") from None
        if tuple(info) != tuple(sizes):
            raise RuntimeError(f"native loop {path} has sizes {tuple(info)}, expected {sizes}")
        self.path = os.fspath(path)
        self.n_state, self.n_param, self.n_sig, self.n_acc = sizes
        self._run = lib.fracctl_loop_run
        self._run.argtypes = [_PTR, _PTR, _I64, _I64, _PTR, _PTR, _PTR]
        self._batch = lib.fracctl_loop_batch
        self._batch.argtypes = [_I64, _PTR, _PTR, _I64, _PTR, _PTR]
        self._lanes: Callable[..., int] | None = None
        self.lane_variants = 0
        self.lanes_path: str | None = None

    def attach_lanes(self, path: str | os.PathLike) -> None:
        """Load the lane kernels (:func:`fracctl.fjedr.simulation._codegen.compile_lanes`) for
        :meth:`run_batch`; RuntimeError when ``path`` is not such a library of these sizes."""
        other = NativeLoop(path, (self.n_state, self.n_param, self.n_sig, self.n_acc))
        try:
            lib = ctypes.CDLL(os.fspath(path))
            lanes = lib.fracctl_loop_lanes
            variants = int(lib.fracctl_loop_lane_variants())
        except (OSError, AttributeError) as exc:
            raise RuntimeError(f"no lane kernels in {path} ({exc})") from None
        lanes.argtypes = [_I64, _PTR, _PTR, _I64, ctypes.c_int, _PTR, _PTR, ctypes.c_int, _PTR]
        self._lanes, self.lane_variants, self.lanes_path = lanes, variants, other.path

    def _kernel_for(self, plants: int) -> int:
        """The kernel (1-based variant, widest first) for ``plants`` plants: the widest this
        CPU runs that they fill, else the narrowest (an idle lane costs as much as a busy one)."""
        widths = [self.lane_width(isa) for isa in range(1, self.lane_variants + 1)]
        first = widths.index(self.lane_width(0))  # the variants before it need a newer CPU
        fits = [k for k in range(first, len(widths)) if widths[k] <= plants]
        return (fits[0] if fits else len(widths) - 1) + 1

    @property
    def vectorised(self) -> bool:
        """True when the library has the lane kernels (:mod:`fracctl.fjedr.simulation._lanes`)."""
        return self._lanes is not None

    def lane_width(self, isa: int = 0) -> int:
        """Plants per SIMD step of the kernel ``isa`` (0: the widest this CPU runs)."""
        if self._lanes is None:
            return 1
        width = _I64(0)
        empty = np.empty(1)
        self._lanes(-1, empty.ctypes.data, empty.ctypes.data, 0, 1, empty.ctypes.data,
                    empty.ctypes.data, isa, ctypes.byref(width))
        return int(width.value)

    def run(self, x0: np.ndarray, p: np.ndarray, n_steps: int, *, every: int = 0):
        """One run: ``(xs_N, acc_N, sig)``; ``sig`` is ``(N // every + 1, n_sig)`` (samples 0,
        every, 2 every, ...) or None for ``every = 0``."""
        x0 = np.ascontiguousarray(x0, dtype=float).ravel()
        p = np.ascontiguousarray(p, dtype=float).ravel()
        xs = np.empty(self.n_state)
        acc = np.empty(self.n_acc)
        sig = np.empty((n_steps // every + 1, self.n_sig)) if every else None
        rc = self._run(x0.ctypes.data, p.ctypes.data, n_steps, max(every, 1), xs.ctypes.data,
                       acc.ctypes.data, sig.ctypes.data if sig is not None else None)
        if rc:
            raise RuntimeError(f"native loop failed (code {rc})")
        return xs, acc, sig

    def run_batch(self, X0: np.ndarray, P: np.ndarray, n_steps: int, *, threads: int = 1,
                  lanes: bool = True, isa: int = 0):
        """B runs, ``X0`` (B, n_state), ``P`` (B, n_param): ``(XS (B, n_state), ACC (B,
        n_acc))``; ``threads`` threads share the rows (the GIL is released).  ``lanes``: the
        SIMD lane pool (:mod:`fracctl.fjedr.simulation._lanes`, same numbers) when the library
        has it, kernel ``isa`` (0: the widest the CPU runs; 1, 2 ...: the variants widest first);
        otherwise one plant after the other.  Both stop a plant's run at its divergence."""
        X0 = np.ascontiguousarray(X0, dtype=float)
        P = np.ascontiguousarray(P, dtype=float)
        B = X0.shape[0]
        XS = np.empty((B, self.n_state))
        ACC = np.empty((B, self.n_acc))
        bounds = np.linspace(0, B, max(1, min(threads, B)) + 1).astype(int)

        use_lanes = lanes and self._lanes is not None and B > 1
        if use_lanes and isa == 0:  # the widest kernel the CPU runs whose lanes B fills
            isa = self._kernel_for(-(-B // max(1, min(threads, B))))

        def part(lo: int, hi: int) -> int:
            if hi <= lo:
                return 0
            if use_lanes:
                assert self._lanes is not None  # use_lanes implies loaded
                return self._lanes(hi - lo, X0[lo].ctypes.data, P[lo].ctypes.data, n_steps, 1,
                                   XS[lo].ctypes.data, ACC[lo].ctypes.data, isa, None)
            return self._batch(hi - lo, X0[lo].ctypes.data, P[lo].ctypes.data, n_steps,
                               XS[lo].ctypes.data, ACC[lo].ctypes.data)

        pairs = list(zip(bounds[:-1], bounds[1:], strict=True))
        if len(pairs) == 1:
            codes = [part(*pairs[0])]
        else:
            with ThreadPoolExecutor(len(pairs)) as pool:
                codes = list(pool.map(lambda lh: part(*lh), pairs))
        if any(codes):
            raise RuntimeError(f"native loop failed (codes {codes})")
        return XS, ACC
