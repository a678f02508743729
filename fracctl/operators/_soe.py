"""Sum-of-exponentials (SOE) approximation of the tail of the Grünwald-Letnikov weights.

For ``-1 < b < 2`` and ``j > b`` the GL weights have the exact integral form (a Beta integral,
``t = exp(-s)``)::

    w_j = -(sin(pi b) / pi) * integral_0^inf exp(-s j) exp(b s) (1 - exp(-s))^b ds.

The trapezoidal rule in ``u = log s`` with step ``du`` turns it into ``sum_i c_i lambda_i^j`` with
``lambda_i = exp(-s_i)``: a sum of decaying exponentials, no fitting.  The rule converges like
``exp(-pi^2 / du)``; the ``s`` range is cut where the integrand is negligible for every
``L < j <= n_steps``.  Integral orders ``alpha <= -1/2`` are reduced to ``b = alpha + k`` followed
by ``k`` running sums (``(1 - z)^alpha = (1 - z)^b / (1 - z)^k``, exact), which keeps the mode count
small.  The modes with ``s < K / n_steps`` (nearly constant over the horizon, about half of them)
are then replaced by a Gauss rule of their measure with 7-15 nodes (Lanczos), which halves the
mode count.  Every construction is checked against the exact weights over the whole horizon; the
measured worst relative weight error is returned with the modes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..errors import ConfigError
from ._checks import is_integer
from .weights import gl_weights

__all__ = ["SOEModes", "soe_modes"]


@dataclass(frozen=True, eq=False)
class SOEModes:
    """The modes of an SOE operator (read-only arrays).

    Attributes
    ----------
    base_order : float
        ``b = alpha + n_sums``, the order whose weights the modes reproduce.
    n_sums : int
        Number of running sums applied after the base operator (0, 1 or 2).
    taps : ndarray (recent + 1,)
        Exact base weights ``w_0 .. w_L``.
    lam : ndarray (p,)
        Mode decay factors ``lambda_i`` in (0, 1).
    coef : ndarray (p,)
        Mode coefficients for the normalised modes ``m_i(k) = sum_{j > L} lambda_i^(j-L-1)
        x_{k-j}``, i.e. ``c_i lambda_i^(L+1)``.
    rel_error : float
        Measured max over ``L < j <= n_steps`` of ``|w~_j - w_j| / |w_j|`` for the weights of the
        full order ``alpha`` (after the running sums).
    tail_l1 : float
        ``sum_{L < j <= n_steps} |w_j|`` of the full order (for the output error bound).
    """

    base_order: float
    n_sums: int
    taps: np.ndarray
    lam: np.ndarray
    coef: np.ndarray
    rel_error: float
    tail_l1: float


def _nodes(b: float, recent: int, n_steps: int, tol: float, du: float):
    """Trapezoid nodes ``s_i`` and normalised coefficients for base order ``b``."""
    eps = tol * 1e-2
    s_min = eps ** (1.0 / (1.0 + b)) / n_steps
    s_max = (math.log(1.0 / eps) + 5.0) / (recent + 1 - b)
    u = np.arange(math.log(s_min), math.log(s_max) + du, du)
    s = np.exp(u)
    sign = -math.copysign(1.0, math.sin(math.pi * b))
    log_c = (
        math.log(abs(math.sin(math.pi * b)) / math.pi * du)
        + u
        + b * s
        + b * np.log(-np.expm1(-s))
        - (recent + 1) * s
    )
    return np.exp(-s), sign * np.exp(log_c)


def _soe_weights(lam: np.ndarray, coef: np.ndarray, recent: int, n_steps: int) -> np.ndarray:
    """Tail weights ``sum_i coef_i lambda_i^(j - L - 1)`` for every ``L < j <= n_steps``.

    Blocked: ``W[j0 + r] = (lambda^r) @ (coef lambda^(j0 - L - 1))`` with one small matrix of
    powers, so the cost is one matrix-vector product per block (about ``p n_steps`` flops).
    """
    count = n_steps - recent
    block = 1024
    r = np.arange(block, dtype=float)
    log_lam = np.log(lam)
    powers = np.exp(np.outer(r, log_lam))  # (block, p)
    out = np.empty(count)
    for lo in range(0, count, block):
        v = coef * np.exp(lo * log_lam)
        hi = min(lo + block, count)
        out[lo:hi] = powers[: hi - lo] @ v
    return out


def _gauss_discrete(x: np.ndarray, w: np.ndarray, m: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss rule with ``m`` nodes for the discrete measure ``sum_i w_i delta(x - x_i)``,
    ``w_i > 0`` (Lanczos with full reorthogonalisation, then the Jacobi matrix's eigenpairs)."""
    m = min(m, x.size)
    q = np.sqrt(w)
    mass = float(q @ q)
    q = q / math.sqrt(mass)
    basis = np.zeros((m, x.size))
    diag = np.zeros(m)
    off = np.zeros(m)
    q_prev = np.zeros_like(q)
    b = 0.0
    for k in range(m):
        basis[k] = q
        v = x * q
        diag[k] = q @ v
        v = v - diag[k] * q - b * q_prev
        for _ in range(2):
            v -= basis[: k + 1].T @ (basis[: k + 1] @ v)
        b = float(np.linalg.norm(v))
        off[k] = b
        if b <= 1e-14 * max(1.0, abs(diag[k])):
            m = k + 1
            break
        q_prev, q = q, v / b
    jacobi = np.diag(diag[:m]) + np.diag(off[: m - 1], 1) + np.diag(off[: m - 1], -1)
    nodes, vecs = np.linalg.eigh(jacobi)  # m <= 15: dense is as fast, and spares scipy.linalg
    return np.clip(nodes, x.min(), x.max()), mass * vecs[0] ** 2


def _compress_slow_modes(lam, coef, n_steps: int, k_cut: float, m: int):
    """Replace the modes with ``s = -log(lambda) < k_cut / n_steps`` (nearly constant over the
    horizon) by the ``m``-node Gauss rule of their (one-signed) measure: exact for polynomials
    of degree ``2m - 1`` in ``s``, so ``exp(-s k)``, ``k <= n_steps``, is reproduced closely."""
    s = -np.log(lam)
    s_cut = k_cut / n_steps
    low = s < s_cut
    if low.sum() <= m:
        return lam, coef
    sign = math.copysign(1.0, coef[low][0])
    nodes, weights = _gauss_discrete(s[low] / s_cut, np.abs(coef[low]), m)
    s_new = np.concatenate([nodes * s_cut, s[~low]])
    return np.exp(-s_new), np.concatenate([sign * weights, coef[~low]])


#: (k_cut, Gauss nodes) tried in turn, fewest modes first, after the plain rule is verified.
_COMPRESSIONS = ((100.0, 15), (10.0, 10), (2.0, 7))


def _max_rel_error(lam, coef, taps, exact_full, recent, n_steps, n_sums) -> float:
    base = np.concatenate([taps, _soe_weights(lam, coef, recent, n_steps)])
    for _k in range(n_sums):
        base = np.cumsum(base)
    approx, exact = base[recent + 1 :], exact_full[recent + 1 :]
    return float(np.max(np.abs(approx - exact) / np.abs(exact)))


@lru_cache(maxsize=64)
def soe_modes(alpha: float, recent: int, n_steps: int, tol: float) -> SOEModes:
    """Build and verify the SOE modes of the GL weights of order ``alpha``.

    Parameters
    ----------
    alpha : float
        Order in (-2, 2], nonzero (validated by the caller).
    recent : int
        Number ``L`` of exact recent taps (``L >= 2``).
    n_steps : int
        Horizon over which the weights are verified.
    tol : float
        Target max relative error of the weights ``w_j``, ``L < j <= n_steps``.

    Returns
    -------
    SOEModes

    Raises
    ------
    ConfigError
        If the tolerance cannot be reached (below about 1e-14).
    """
    n_sums = 0 if alpha > -0.5 else (1 if alpha > -1.5 else 2)
    b = alpha + n_sums
    taps = gl_weights(b, recent + 1)
    exact_full = gl_weights(alpha, n_steps + 1)
    tail_l1 = float(np.sum(np.abs(exact_full[recent + 1 :])))  # 0 when n_steps <= recent
    if is_integer(b) or n_steps <= recent:
        # (1 - z)^b is a polynomial of degree <= L, or the horizon fits in the exact taps
        lam = np.zeros(0)
        coef = np.zeros(0)
        return SOEModes(b, n_sums, taps, lam, coef, 0.0, tail_l1)
    du = math.pi**2 / (math.log(1.0 / tol) + 6.0)
    best = math.inf
    for _ in range(12):
        lam, coef = _nodes(b, recent, n_steps, tol, du)
        rel = _max_rel_error(lam, coef, taps, exact_full, recent, n_steps, n_sums)
        if rel <= tol:
            for k_cut, m in _COMPRESSIONS:
                lam_c, coef_c = _compress_slow_modes(lam, coef, n_steps, k_cut, m)
                if lam_c.size >= lam.size:
                    continue
                rel_c = _max_rel_error(lam_c, coef_c, taps, exact_full, recent, n_steps, n_sums)
                if rel_c <= tol:
                    lam, coef, rel = lam_c, coef_c, rel_c
                    break
            for arr in (lam, coef, taps):
                arr.flags.writeable = False
            return SOEModes(b, n_sums, taps, lam, coef, rel, tail_l1)
        if rel > 0.5 * best:  # no longer improving: rounding floor reached
            break
        best = rel
        du *= 0.85
    raise ConfigError(
        f"the sum-of-exponentials memory does not reach tol = {tol!r} over a horizon of "
        f"{n_steps} steps (best relative weight error {rel:.2e} with {lam.size} modes); shorten "
        "the horizon (duration / h) or loosen the tolerance"
    )
