"""The batched native loop: B closed loops in lockstep, one plant per SIMD lane.

:func:`vector_step_source` translates CasADi's C code of one step (straight-line code on
scalars ``a000 ..``) into the same code on GCC vector types of ``W`` doubles, one lane per
plant (structure of arrays: element ``i`` of lane ``l`` at ``i * W + l``).  Every scalar
operation becomes the same operation on each lane, so each lane computes exactly the numbers of
the scalar step: ``+ - * /`` are IEEE operations in any vector width, comparisons and CasADi's
logic give 1.0/0.0 through a bit mask, ``fmax``/``fmin``/``fabs``/``sign`` are selects with the
scalar rules (NaN ignored as in C99), and ``sin``, ``cos``, ``atan2``, ``sqrt`` ... call the
same libm function on each lane.  No FMA contraction (``-ffp-contract=off``), so the batch
agrees with the scalar loop to the last bit (tested).

:data:`LANE_DRIVER` runs a batch through a *lane pool*: ``W`` slots step together; each slot
holds one plant with its own step counter, and when a plant finishes (N steps, or diverged:
the metrics path stops there) its slot is refilled with the next plant of the batch, so a
diverged lane stops costing work.  The operators' memory (ring of recent inputs and modes) is
laid out the same way, the ring's head shared by all lanes (each lane's inputs sit at the same
offsets from it).  The kernel is compiled for several instruction sets in one library (AVX-512,
AVX2 and the baseline SSE2 of x86-64, or the baseline alone elsewhere) and picks at run time
the widest the CPU has; every variant gives the same numbers.
"""

from __future__ import annotations

import re
from typing import cast

__all__ = ["vector_step_source", "lane_source", "lane_variants", "LANE_DRIVER", "count_flops"]

_NUM = r"-?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?"
_OPND = rf"(?:a\d+|{_NUM})"
_RE_ASSIGN = re.compile(r"^\s*(a\d+)=(.+);$")
_RE_RES = re.compile(r"^\s*res\[(\d+)\]\[(\d+)\]=(.+);$")
_RE_ARG = re.compile(r"^arg\[(\d+)\]\[(\d+)\]$")
_RE_BIN = re.compile(rf"^\(({_OPND})([-+*/])({_OPND})\)$")
_RE_CMP = re.compile(rf"^\(({_OPND})(<=|>=|==|!=|<|>)({_OPND})\)$")
_RE_LOGIC = re.compile(rf"^\(({_OPND})(&&|\|\|)({_OPND})\)$")
_RE_NOT = re.compile(rf"^\(!({_OPND})\)$")
_RE_NEG = re.compile(rf"^\(-({_OPND})\)$")
_RE_IF = re.compile(rf"^\(({_OPND})\?({_OPND}):({_OPND})\)$")
_RE_CALL1 = re.compile(rf"^(\w+)\(({_OPND})\)$")
_RE_CALL2 = re.compile(rf"^(\w+)\(({_OPND}),({_OPND})\)$")
_CASADI1 = {"casadi_sq": "fv_sq", "casadi_fabs": "fv_abs", "casadi_sign": "fv_sign",
            "fabs": "fv_abs"}
_CASADI2 = {"casadi_fmax": "fv_fmax", "casadi_fmin": "fv_fmin", "fmax": "fv_fmax",
            "fmin": "fv_fmin"}
#: libm functions of one and two arguments applied lane by lane
LIBM1 = ("sin", "cos", "tan", "asin", "acos", "atan", "sinh", "cosh", "tanh", "exp", "log",
         "sqrt", "floor", "ceil", "erf", "log10", "expm1", "log1p", "cbrt")
LIBM2 = ("atan2", "pow", "fmod", "hypot", "copysign")


def _operand(tok: str) -> str:
    return tok if tok.startswith("a") else f"fv_bc({tok})"


def _rhs(expr: str) -> str | None:
    """The vector form of one right-hand side, or None when it is not a known form."""
    m = _RE_ARG.match(expr)
    if m:
        return f"x{m.group(1)}[{m.group(2)}]"
    if re.fullmatch(_OPND, expr):
        return _operand(expr)
    m = _RE_BIN.match(expr)
    if m:
        return f"({_operand(m.group(1))}{m.group(2)}{_operand(m.group(3))})"
    m = _RE_CMP.match(expr)
    if m:
        return f"fv_b2d((fm)({_operand(m.group(1))}{m.group(2)}{_operand(m.group(3))}))"
    m = _RE_LOGIC.match(expr)
    if m:
        op = "&" if m.group(2) == "&&" else "|"
        return f"fv_b2d(fv_nz({_operand(m.group(1))}){op}fv_nz({_operand(m.group(3))}))"
    m = _RE_NOT.match(expr)
    if m:
        return f"fv_b2d(~fv_nz({_operand(m.group(1))}))"
    m = _RE_NEG.match(expr)
    if m:
        return f"(-{_operand(m.group(1))})"
    m = _RE_IF.match(expr)
    if m:
        c, a, b = (_operand(m.group(i)) for i in (1, 2, 3))
        return f"fv_sel(fv_nz({c}),{a},{b})"
    m = _RE_CALL1.match(expr)
    if m and (m.group(1) in _CASADI1 or m.group(1) in LIBM1):
        name = _CASADI1.get(m.group(1), f"fv_{m.group(1)}")
        return f"{name}({_operand(m.group(2))})"
    m = _RE_CALL2.match(expr)
    if m and (m.group(1) in _CASADI2 or m.group(1) in LIBM2):
        name = _CASADI2.get(m.group(1), f"fv_{m.group(1)}")
        return f"{name}({_operand(m.group(2))},{_operand(m.group(3))})"
    return None


def _body_lines(source: str) -> list[str] | None:
    """The statements of CasADi's ``casadi_f0`` (declarations first), or None."""
    m = re.search(r"static int casadi_f0\([^)]*\) \{\n(.*?)\n  return 0;\n\}", source, re.S)
    return m.group(1).split("\n") if m else None


def vector_step_source(source: str, name: str) -> str | None:
    """The step of ``source`` (CasADi's generated C of the native-operator step) as
    ``static void name(const fv* x0, const fv* x1, const fv* x2, fv* r0, fv* r1, fv* r2,
    fv* r3)`` on the vector type ``fv`` of the including block, or None when a statement has
    a form this translator does not know (the batch then runs the scalar step per plant)."""
    lines = _body_lines(source)
    if lines is None:
        return None
    lines = [ln.strip() for ln in lines if ln.strip()]
    pairs = _sincos_pairs(lines)
    out = [f"static void {name}(const fv* restrict x0, const fv* restrict x1, "
           "const fv* restrict x2, fv* restrict r0, fv* restrict r1, fv* restrict r2, "
           "fv* restrict r3) {"]
    if pairs:
        out.append("  fv " + ", ".join(f"sc{k}" for k in range(len(pairs))) + ";")
    for i, s in enumerate(lines):
        if s.startswith("casadi_real "):
            out.append("  fv " + s[len("casadi_real "):])
            continue
        m = _RE_ASSIGN.match(s)
        if m and i in pairs:
            k, first, fn = pairs[i]
            if first:  # sin and cos of one argument in one libm call per lane (sincos)
                call = _RE_CALL1.match(m.group(2))
                assert call is not None  # _sincos_pairs paired this line as a call
                arg = call.group(2)
                sin_to, cos_to = (m.group(1), f"sc{k}") if fn == "sin" else (f"sc{k}",
                                                                             m.group(1))
                out.append(f"  fv_sincos({arg},&{sin_to},&{cos_to});")
            else:
                out.append(f"  {m.group(1)}=sc{k};")
            continue
        if m:
            rhs = _rhs(m.group(2))
            if rhs is None:
                return None
            out.append(f"  {m.group(1)}={rhs};")
            continue
        m = _RE_RES.match(s)
        if m:
            rhs = _rhs(m.group(3))
            if rhs is None:
                return None
            out.append(f"  r{m.group(1)}[{m.group(2)}]={rhs};")
            continue
        return None
    out.append("}")
    return "\n".join(out) + "\n"


def _sincos_pairs(lines: list[str]) -> dict[int, tuple[int, bool, str]]:
    """Statements ``sin(a)`` and ``cos(a)`` of one unchanged argument: ``{line: (pair, first,
    function)}`` (each lane then calls libm once for both, as gcc pairs them in scalar code)."""
    found: dict[int, tuple[int, bool, str]] = {}
    for i, s in enumerate(lines):
        m = _RE_ASSIGN.match(s)
        call = _RE_CALL1.match(m.group(2)) if m else None
        if i in found or not call or call.group(1) not in ("sin", "cos"):
            continue
        assert m is not None  # call matched inside m
        arg, want = call.group(2), "cos" if call.group(1) == "sin" else "sin"
        for j in range(i + 1, len(lines)):
            mj = _RE_ASSIGN.match(lines[j])
            if not mj:
                continue
            cj = _RE_CALL1.match(mj.group(2))
            if cj and cj.group(1) == want and cj.group(2) == arg and j not in found:
                k = len(found) // 2
                found[i], found[j] = (k, True, call.group(1)), (k, False, want)
                break
            if mj.group(1) in (arg, m.group(1)):  # the argument or the first result changes
                break
    return found


def count_flops(source: str) -> dict[str, int]:
    """Operations of one scalar step in CasADi's C code: ``arith`` (+ - * / and squares),
    ``select`` (comparisons, logic, selects, fmax/fmin/fabs/sign) and each libm function's
    count (``sin``, ``cos`` ...), read from the statements (for the benchmark's floor)."""
    counts: dict[str, int] = {"arith": 0, "select": 0}
    for line in _body_lines(source) or []:
        m = _RE_ASSIGN.match(line.strip()) or _RE_RES.match(line.strip())
        if not m:
            continue
        expr = m.groups()[-1]
        if _RE_BIN.match(expr) or _RE_NEG.match(expr) or expr.startswith("casadi_sq("):
            counts["arith"] += 1
        elif (_RE_CMP.match(expr) or _RE_LOGIC.match(expr) or _RE_NOT.match(expr)
              or _RE_IF.match(expr)):
            counts["select"] += 1
        else:
            call = _RE_CALL1.match(expr) or _RE_CALL2.match(expr)
            if call and call.group(1) in LIBM1 + LIBM2:
                counts[call.group(1)] = counts.get(call.group(1), 0) + 1
            elif call:
                counts["select"] += 1
    return counts


def lane_variants(machine: str) -> list[tuple[str, str | None, int]]:
    """``(suffix, gcc target or None, lanes)`` of the kernels compiled for ``machine``
    (``platform.machine()``): widest first, the baseline last."""
    if machine.lower() in ("x86_64", "amd64"):
        return [("avx512", "avx512f", 8), ("avx2", "avx2", 4), ("base", None, 2)]
    return [("base", None, 2)]


#: helpers on the vector type (each block defines fv, fm and W first)
_HELPERS = r"""
#define FV_INL static inline __attribute__((always_inline))
FV_INL fv fv_bc(double x) { fv r; for (int l = 0; l < W; ++l) r[l] = x; return r; }
FV_INL fv fv_b2d(fm m) { return (fv)(m & (fm)fv_bc(1.0)); }
FV_INL fm fv_nz(fv x) { return (fm)(x != fv_bc(0.0)); }
FV_INL fv fv_sel(fm m, fv a, fv b) { return (fv)(((fm)a & m) | ((fm)b & ~m)); }
FV_INL fv fv_sq(fv x) { return x * x; }
FV_INL int fv_same(fv x) {  /* every lane has the bits of lane 0 */
  fm b = (fm)x, b0;
  for (int l = 0; l < W; ++l) b0[l] = b[0];
  fm eq = (fm)(b == b0);
  long long all = -1;
  for (int l = 0; l < W; ++l) all &= eq[l];
  return all != 0;
}
FV_INL fv fv_abs(fv x) { return (fv)((fm)x & ~(fm)fv_bc(-0.0)); }
FV_INL fv fv_fmax(fv x, fv y) { return fv_sel((fm)(x >= y) | (fm)(y != y), x, y); }
FV_INL fv fv_fmin(fv x, fv y) { return fv_sel((fm)(x <= y) | (fm)(y != y), x, y); }
FV_INL fv fv_sign(fv x) {
  return fv_sel((fm)(x < fv_bc(0.0)), fv_bc(-1.0),
                fv_sel((fm)(x > fv_bc(0.0)), fv_bc(1.0), x));
}
"""


def _libm_helpers() -> str:
    """libm on each lane; once for all lanes when every lane has the same argument bits (the
    reference path at one time, for lanes in step): the same numbers either way."""
    both = ("FV_INL void fv_sincos(fv x, fv* s, fv* c) {\n"
            "  if (fv_same(x)) { double s0 = sin(x[0]), c0 = cos(x[0]); *s = fv_bc(s0); "
            "*c = fv_bc(c0); return; }\n"
            "  fv rs, rc; for (int l = 0; l < W; ++l) { rs[l] = sin(x[l]); rc[l] = cos(x[l]); }"
            " *s = rs; *c = rc; }\n")
    one = "".join(f"FV_INL fv fv_{f}(fv x) {{ if (fv_same(x)) return fv_bc({f}(x[0])); fv r; "
                  f"for (int l = 0; l < W; ++l) r[l] = {f}(x[l]); return r; }}\n"
                  for f in LIBM1)
    two = "".join(f"FV_INL fv fv_{f}(fv x, fv y) {{ if (fv_same(x) && fv_same(y)) return "
                  f"fv_bc({f}(x[0], y[0])); fv r; for (int l = 0; l < W; ++l) r[l] = "
                  f"{f}(x[l], y[l]); return r; }}\n" for f in LIBM2)
    return both + one + two


#: the lane pool of one variant: ``SFX`` is replaced by the variant's suffix
_POOL = r"""
typedef struct {
  fv ring[2 * OP_L * NE];
  fv m[(OP_P > 0 ? OP_P : 1) * NE];
} fvops_SFX;

/* sum_i c_i x_i per lane in the order of fracctl_dot4 (four partial sums) */
FV_INL fv fvdot4_SFX(const fv* c, const fv* x, int n) {
  fv z = fv_bc(0.0), s0 = z, s1 = z, s2 = z, s3 = z;
  if (n > 0) s0 = c[0] * x[0];
  if (n > 1) s1 = c[1] * x[NE];
  if (n > 2) s2 = c[2] * x[2 * NE];
  if (n > 3) s3 = c[3] * x[3 * NE];
  int i = 4;
  for (; i + 3 < n; i += 4) {
    s0 += c[i] * x[i * NE];
    s1 += c[i + 1] * x[(i + 1) * NE];
    s2 += c[i + 2] * x[(i + 2) * NE];
    s3 += c[i + 3] * x[(i + 3) * NE];
  }
  if (i < n) s0 += c[i] * x[i * NE];
  if (i + 1 < n) s1 += c[i + 1] * x[(i + 1) * NE];
  if (i + 2 < n) s2 += c[i + 2] * x[(i + 2) * NE];
  if (n >= 4) return (s0 + s1) + (s2 + s3);
  if (n == 3) return (s0 + s1) + s2;
  return n == 2 ? s0 + s1 : s0;
}

static void fvhist_SFX(const fvops_SFX* o, int head, const fv* th, fv* hist) {
  for (int e = 0; e < NE; ++e) {
    hist[e] = fvdot4_SFX(th + 1, o->ring + head * NE + e, OP_L);
    hist[NE + e] = fvdot4_SFX(th + OP_L + 1 + OP_P, o->m + e, OP_P);
  }
}

static int fvpush_SFX(fvops_SFX* o, int head, const fv* th, const fv* x) {
  const fv* lam = th + OP_L + 1;
  const fv* oldest = o->ring + ((head + OP_L - 1) * NE);
  for (int i = 0; i < OP_P; ++i)
    for (int e = 0; e < NE; ++e) o->m[i * NE + e] = lam[i] * o->m[i * NE + e] + oldest[e];
  head = (head + OP_L - 1) % OP_L;
  for (int e = 0; e < NE; ++e) o->ring[head * NE + e] = o->ring[(head + OP_L) * NE + e] = x[e];
  return head;
}

/* plant j of (X0, P) into lane l of (a, pv, ops) */
static void fvload_SFX(double* a, double* pv, fvops_SFX* o, int head, int l, const double* x0,
                       const double* p) {
  for (int i = 0; i < OP_X0; ++i) a[i * W + l] = x0[i];
  for (int i = OP_X0; i < NXC; ++i) a[i * W + l] = x0[i + OPS];
  for (int i = 0; i < NP; ++i) pv[i * W + l] = p[i];
  for (int e = 0; e < NE; ++e) {
    const double* blk = x0 + OP_X0 + e * (OP_L + OP_P);
    for (int j = 0; j < OP_L; ++j) {
      int r = (head + j) % OP_L;
      o->ring[r * NE + e][l] = o->ring[(r + OP_L) * NE + e][l] = blk[j];
    }
    for (int i = 0; i < OP_P; ++i) o->m[i * NE + e][l] = blk[OP_L + i];
  }
}

static void fvstore_SFX(const double* a, const fvops_SFX* o, int head, int l, double* xs) {
  for (int i = 0; i < OP_X0; ++i) xs[i] = a[i * W + l];
  for (int i = OP_X0; i < NXC; ++i) xs[i + OPS] = a[i * W + l];
  for (int e = 0; e < NE; ++e) {
    double* blk = xs + OP_X0 + e * (OP_L + OP_P);
    for (int j = 0; j < OP_L; ++j) blk[j] = o->ring[(head + j) * NE + e][l];
    for (int i = 0; i < OP_P; ++i) blk[OP_L + i] = o->m[i * NE + e][l];
  }
}

static void* fvalloc_SFX(size_t n) {
  size_t bytes = ((n * sizeof(double) + 63) / 64) * 64;
  void* ptr = aligned_alloc(64, bytes ? bytes : 64);
  if (ptr) memset(ptr, 0, bytes ? bytes : 64);
  return ptr;
}

/* lane l after its step: refilled with plant next (or idle, who = -1); its counters */
static long long fvrefill_SFX(double* a, double* pv, fvops_SFX* ops, int head, int l,
                              long long next, long long B, const double* X0, const double* P,
                              long long* who, long long* kk) {
  if (next < B) {
    fvload_SFX(a, pv, ops, head, l, X0 + next * NX, P + next * NP);
    who[l] = next++;
    kk[l] = 0;
  } else {
    who[l] = -1;
  }
  return next;
}

/* the lane pool (module docstring): B plants through W lanes, metrics only */
static int fvlanes_SFX(long long B, const double* X0, const double* P, long long n_steps,
                       int stop_div, double* XS, double* ACC) {
  double* a = fvalloc_SFX((size_t)NXC * W);
  double* b = fvalloc_SFX((size_t)NXC * W);
  double* pv = fvalloc_SFX((size_t)NP * W);
  fvops_SFX* ops = (fvops_SFX*)fvalloc_SFX(sizeof(fvops_SFX) / sizeof(double));
  fv* out = (fv*)fvalloc_SFX((size_t)(2 * NE + NE + NSIG + NACC) * W);
  if (!a || !b || !pv || !ops || !out) {
    free(a); free(b); free(pv); free(ops); free(out);
    return 2;
  }
  fv *hist = out, *err = out + 2 * NE, *sig = err + NE, *acc = sig + NSIG;
  long long who[W], kk[W], next = 0;
  int done[W], head = 0, live = 0;
  for (int l = 0; l < W; ++l) {
    next = fvrefill_SFX(a, pv, ops, head, l, next, B, X0, P, who, kk);
    if (who[l] < 0 && B > 0) fvload_SFX(a, pv, ops, head, l, X0, P); /* idle: valid numbers */
    done[l] = n_steps == 0 || (stop_div && a[DIV_X * W + l] != 0.0);
    live += who[l] >= 0;
  }
  const fv* th = (const fv*)pv + OP_P0;
  while (live > 0) {
    fvhist_SFX(ops, head, th, hist);
    fvstep_SFX((const fv*)a, (const fv*)pv, hist, (fv*)b, sig, acc, err);
    int leave[W];
    for (int l = 0; l < W; ++l) {
      leave[l] = who[l] >= 0 && done[l];
      if (!leave[l]) continue;
      fvstore_SFX(a, ops, head, l, XS + who[l] * NX);
      for (int i = 0; i < NACC; ++i) ACC[who[l] * NACC + i] = acc[i][l];
    }
    head = fvpush_SFX(ops, head, th, err);
    fv* av = (fv*)a;
    fv* bv = (fv*)b;
    fm frozen = fv_nz(bv[DIV_X]);
    for (int i = 0; i < NPLANT; ++i) bv[i] = fv_sel(frozen, av[i], bv[i]);
    double* t = a; a = b; b = t;
    live = 0;
    for (int l = 0; l < W; ++l) {
      if (leave[l]) {
        next = fvrefill_SFX(a, pv, ops, head, l, next, B, X0, P, who, kk);
      } else if (who[l] >= 0) {
        kk[l] += 1;
      }
      if (who[l] >= 0)
        done[l] = kk[l] >= n_steps || (stop_div && a[DIV_X * W + l] != 0.0);
      live += who[l] >= 0;
    }
  }
  free(a); free(b); free(pv); free(ops); free(out);
  return 0;
}
"""


def _block(suffix: str, target: str | None, width: int, step_source: str) -> str:
    head = ""
    tail = ""
    if target:
        head = f'#pragma GCC push_options\n#pragma GCC target("{target}")\n'
        tail = "#pragma GCC pop_options\n"
    types = (f"typedef double fv __attribute__((vector_size({8 * width})));\n"
             f"typedef long long fm __attribute__((vector_size({8 * width})));\n"
             f"#define W {width}\n")
    undef = "#undef W\n#undef FV_INL\n"
    body = (types + _HELPERS + _libm_helpers()
            # lane_source checked that the step translates, so this is never None
            + cast(str, vector_step_source(step_source, f"fvstep_{suffix}"))
            + _POOL.replace("SFX", suffix))
    # each block has its own fv/fm and helpers: prefix the names per block
    body = re.sub(r"\bfv", f"fv{suffix}_", body)
    body = re.sub(r"\bfm\b", f"fm{suffix}_", body)
    return head + body + undef + tail


def lane_source(step_source: str, machine: str) -> str | None:
    """C source of the lane kernels and their exported entry point, or None when the step does
    not translate (see :func:`vector_step_source`)."""
    if vector_step_source(step_source, "probe") is None:
        return None
    variants = lane_variants(machine)
    blocks = "".join(_block(sfx, tgt, w, step_source) for sfx, tgt, w in variants)
    cases = []
    for k, (sfx, tgt, w) in enumerate(variants):
        test = f'__builtin_cpu_supports("{tgt}")' if tgt else "1"
        # an explicit isa runs only where the CPU has it (else code 3, never SIGILL)
        cases.append(f"  if ((isa == 0 || isa == {k + 1}) && {test}) {{ if (width) *width = {w};"
                     f" return B < 0 ? 0 : fv{sfx}_lanes_{sfx}(B, X0, P, n_steps, stop_div, XS,"
                     f" ACC); }}")
    init = "  __builtin_cpu_init();\n" if any(t for _, t, _ in variants) else ""  # x86 only
    entry = (
        "FRACCTL_EXPORT int fracctl_loop_lanes(long long B, const double* X0, const double* P,"
        " long long n_steps, int stop_div, double* XS, double* ACC, int isa, long long* width)"
        " {\n" + init + "\n".join(cases) + "\n  return 3;\n}\n"
        f"FRACCTL_EXPORT int fracctl_loop_lane_variants(void) {{ return {len(variants)}; }}\n"
    )
    return blocks + entry


#: documented name of the driver text (the pool of one variant, before substitution)
LANE_DRIVER = _POOL
