"""The native loop: CasADi's C code of one closed-loop step inside a hand-written C driver.

The driver runs the step ``N`` times on two ping-pong state buffers (no copy of the loop state
between steps, no per-step allocation), writes the per-sample signals straight into the
caller's NumPy array (every ``every``-th sample, or none), evaluates the final sample's
accumulators, and loops over the columns of a batch of plants.  Generated step and driver are
one translation unit compiled with hidden symbols, so the step's helpers (``sq``, ``fmax``)
inline; ``fmax``/``fmin`` are the C99 rules written inline (NaN ignored), never ``-ffast-math``
(a NaN state must reach the divergence test).  The library is called through :mod:`ctypes`,
which releases the GIL: threads run batches in parallel.
"""

from __future__ import annotations

import ctypes
import os
import subprocess
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import casadi as ca
import numpy as np

__all__ = ["NativeLoop", "write_source", "compile_library", "CFLAGS"]

#: -fno-math-errno lets gcc inline sqrt and fuse sin/cos pairs; hidden symbols let the step's
#: helpers inline (no PLT calls).  No -ffast-math and no -march: NaN must propagate, and a
#: cached binary must give the same numbers on every machine that loads it.
CFLAGS = ("-O2", "-fno-math-errno", "-fvisibility=hidden", "-fno-semantic-interposition",
          "-shared", "-fPIC")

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
static const long long fracctl_sizes[4] = {NX, NP, NSIG, NACC};

FRACCTL_EXPORT void fracctl_loop_sizes(long long* out) {
  for (int i = 0; i < 4; ++i) out[i] = fracctl_sizes[i];
}

/* N steps from xs0; the state after them in xs_out, the last sample's accumulators in acc_out,
   and, if sig is not NULL, the signals of samples 0, every, 2 every, ... (row-major). */
static int fracctl_run1(const double* xs0, const double* p, long long n_steps, long long every,
                        double* xs_out, double* acc_out, double* sig, double* w, long long* iw) {
  const double* arg[4];
  double* res[4];
  double* a = w;
  double* b = w + NX;
  double* work = w + 2 * NX;
  memcpy(a, xs0, sizeof(double) * NX);
  for (long long k = 0; k < n_steps; ++k) {
    arg[0] = a; arg[1] = p;
    res[0] = b; res[1] = (sig && k % every == 0) ? sig + (k / every) * NSIG : 0; res[2] = 0;
    if (STEP(arg, res, iw, work, 0)) return 1;
    double* t = a; a = b; b = t;
  }
  arg[0] = a; arg[1] = p; res[0] = 0; res[2] = acc_out;
  res[1] = (sig && n_steps % every == 0) ? sig + (n_steps / every) * NSIG : 0;
  if (STEP(arg, res, iw, work, 0)) return 1;
  memcpy(xs_out, a, sizeof(double) * NX);
  return 0;
}

static double* fracctl_alloc(long long** iw) {
  long long sz_arg, sz_res, sz_iw, sz_w;
  STEP_WORK(&sz_arg, &sz_res, &sz_iw, &sz_w);
  *iw = (long long*)malloc(sizeof(long long) * (sz_iw + 1));
  return (double*)malloc(sizeof(double) * (2 * NX + sz_w + 1));
}

FRACCTL_EXPORT int fracctl_loop_run(const double* xs0, const double* p, long long n_steps,
                                    long long every, double* xs_out, double* acc_out,
                                    double* sig) {
  long long* iw;
  double* w = fracctl_alloc(&iw);
  int rc = (w && iw) ? fracctl_run1(xs0, p, n_steps, every, xs_out, acc_out, sig, w, iw) : 2;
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
                      iw);
  free(w); free(iw);
  return rc;
}
"""


def write_source(step: ca.Function, path: Path) -> None:
    """Write the C source of ``step`` (``(xs, p) -> (xs_next, sig, acc_k)``, named
    ``fracctl_step``) and the driver to ``path``."""
    with tempfile.TemporaryDirectory() as tmp:
        gen = ca.CodeGenerator("fracctl_stepgen.c", {"with_header": False})
        gen.add(step)
        gen.generate(tmp + os.sep)
        body = (Path(tmp) / "fracctl_stepgen.c").read_text()
    sizes = (f"#define NX {step.size1_in(0)}\n#define NP {step.size1_in(1)}\n"
             f"#define NSIG {step.size1_out(1)}\n#define NACC {step.size1_out(2)}\n")
    path.write_text(_HEAD + body + sizes + _TAIL)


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

    def run_batch(self, X0: np.ndarray, P: np.ndarray, n_steps: int, *, threads: int = 1):
        """B runs, ``X0`` (B, n_state), ``P`` (B, n_param): ``(XS (B, n_state), ACC (B,
        n_acc))``; ``threads`` threads share the columns (the GIL is released)."""
        X0 = np.ascontiguousarray(X0, dtype=float)
        P = np.ascontiguousarray(P, dtype=float)
        B = X0.shape[0]
        XS = np.empty((B, self.n_state))
        ACC = np.empty((B, self.n_acc))
        bounds = np.linspace(0, B, max(1, min(threads, B)) + 1).astype(int)

        def part(lo: int, hi: int) -> int:
            if hi <= lo:
                return 0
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
