"""What a fit leaves uncertain: standard errors, 95 % intervals, criteria, fit percentages,
the parametric bootstrap, and the box of plants that ``tune --plant-uncertainty`` takes.

With residuals ``r`` (N samples, p parameters) and the Jacobian ``J`` at the optimum, the
noise variance is ``s^2 = r'r / (N - p)`` and the covariance of the estimate
``s^2 (J'J)^-1`` (from the SVD of J with unit-norm columns; a direction the data do not
determine has an infinite standard error). The 95 % interval is ``x +- t_{0.975, N-p} se``
(Student's t), clipped to the bounds. AIC = N ln(r'r / N) + 2p, BIC = N ln(r'r / N) + p ln N
(smaller is better). The fit percentage is MATLAB ``compare``'s NRMSE fit,
``100 (1 - ||y - y_model|| / ||y - mean(y)||)``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["covariance", "intervals", "criteria", "fit_percent", "rmse", "box",
           "plant_uncertainty", "bootstrap"]


def covariance(residual: np.ndarray, jac: np.ndarray) -> np.ndarray:
    """``s^2 (J'J)^-1`` (module docstring); inf on the diagonal where J is rank deficient.

    The columns of J are scaled to unit norm before the SVD (and the covariance scaled back),
    so the rank decision does not depend on the parameters' units."""
    n, p = jac.shape
    dof = max(n - p, 1)
    s2 = float(residual @ residual) / dof
    norms = np.linalg.norm(jac, axis=0)
    scale = np.where(norms > 0, norms, 1.0)
    _, sv, vt = np.linalg.svd(jac / scale, full_matrices=False)
    tol = sv.max(initial=0.0) * max(n, p) * np.finfo(float).eps * 1e3
    good = sv > tol
    v = vt[good].T
    cov = s2 * (v / sv[good] ** 2) @ v.T
    if not good.all():  # parameters with weight in an undetermined direction
        weak = np.abs(vt[~good]).max(axis=0) > 1e-6
        cov[weak, :] = np.nan
        cov[:, weak] = np.nan
        cov[weak, weak] = np.inf
    return cov / np.outer(scale, scale)


def intervals(x: np.ndarray, cov: np.ndarray, n: int, lower: Any, upper: Any,
              level: float = 0.95) -> tuple[np.ndarray, np.ndarray]:
    """Standard errors and ``level`` intervals (N x 2), clipped to the bounds."""
    from scipy.stats import t as student

    se = np.sqrt(np.diag(cov))
    q = float(student.ppf(0.5 + level / 2, max(n - x.size, 1)))
    lo = np.maximum(x - q * se, np.asarray(lower, float))
    hi = np.minimum(x + q * se, np.asarray(upper, float))
    return se, np.column_stack([lo, hi])


def criteria(residual: np.ndarray, p: int) -> dict[str, float]:
    """``aic`` and ``bic`` of a fit with ``p`` parameters (module docstring)."""
    n = residual.size
    sse = max(float(residual @ residual), 1e-300)
    base = n * math.log(sse / n)
    return {"aic": base + 2 * p, "bic": base + p * math.log(n)}


def rmse(residual: np.ndarray) -> float:
    """Root-mean-square residual."""
    return float(np.sqrt(np.mean(residual**2)))


def fit_percent(y: np.ndarray, y_model: np.ndarray) -> float:
    """MATLAB ``compare``'s NRMSE fit [%] (100 is a perfect fit; can be negative)."""
    ref = float(np.linalg.norm(y - np.mean(y)))
    return 100.0 * (1.0 - float(np.linalg.norm(y - y_model)) / ref) if ref > 0 else -math.inf


def box(template: Any, x: np.ndarray, ci: np.ndarray) -> dict[str, Any] | None:
    """The 95 % box in the form of :class:`~fracctl.lti.LTIUncertainty`:
    ``coefficients`` and ``orders`` (the largest relative half-width of the gain and time
    constants, and of the orders, as fractions, rounded up to three significant digits of
    a percent and kept below 99 %), ``delay`` (the delay's interval, or None). None when an
    interval is unbounded (the box would be everything).

    The spread of ``LTIUncertainty`` is one fraction for every coefficient and one for every
    order, so the box is the smallest of that form that holds every parameter's interval.
    """
    coef, orders, delay = 0.0, 0.0, None
    for i, name in enumerate(template.params):
        lo, hi = ci[i]
        if not (np.isfinite(lo) and np.isfinite(hi)):
            return None
        if name == "L":
            delay = (max(float(lo), 0.0), max(float(hi), 0.0))
            continue
        rel = max(abs(hi - x[i]), abs(x[i] - lo)) / max(abs(x[i]), 1e-300)
        if name in ("alpha", "beta"):
            orders = max(orders, rel)
        else:
            coef = max(coef, rel)
    return {"coefficients": float(_pct(coef)) / 100, "orders": float(_pct(orders)) / 100,
            "delay": delay}


def plant_uncertainty(template: Any, x: np.ndarray, ci: np.ndarray) -> str | None:
    """:func:`box` as a ``--plant-uncertainty`` text (percent; the delay range in s)."""
    b = box(template, x, ci)
    if b is None:
        return None
    parts = [f"coefficients={100 * b['coefficients']:.6g}", f"orders={100 * b['orders']:.6g}"]
    if b["delay"] is not None:
        parts.append(f"delay={b['delay'][0]:.6g}:{b['delay'][1]:.6g}")
    return ",".join(parts)


def _pct(rel: float) -> str:
    """A spread in percent, rounded up to 3 significant digits, kept below 100 %."""
    pct = min(100.0 * rel, 99.0)
    if pct <= 0:
        return "0"
    digits = 2 - int(math.floor(math.log10(pct)))
    scale = 10.0**digits
    return f"{math.ceil(pct * scale) / scale:g}"


def bootstrap(fit_fn: Any, y_model: np.ndarray, sigma: float, x: np.ndarray, samples: int,
              seed: int, level: float = 0.95) -> dict[str, Any]:
    """Parametric bootstrap: ``samples`` records ``y_model + N(0, sigma^2)`` refitted from
    ``x`` by ``fit_fn(y, x0) -> x``; percentile intervals and the spread of the estimates."""
    rng = np.random.default_rng(seed)
    draws = np.array([fit_fn(y_model + sigma * rng.standard_normal(y_model.size), x)
                      for _ in range(int(samples))])
    a = 100 * (1 - level) / 2
    return {"samples": int(samples), "seed": int(seed),
            "stderr": draws.std(axis=0, ddof=1).tolist(),
            "ci95": np.column_stack([np.percentile(draws, a, axis=0),
                                     np.percentile(draws, 100 - a, axis=0)]).tolist()}
