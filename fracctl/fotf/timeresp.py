"""Exact time responses of FO transfer functions by convolution quadrature of G itself.

Lubich's convolution quadrature (CQ) approximates ``y = G(d/dt) u`` on a uniform grid of step h
by ``y_n = sum_j w_{n-j} u_j``, the weights ``w_j`` being the Taylor coefficients of
``G(delta(zeta)/h)`` with ``delta(zeta) = sum_{k=1}^{p} (1 - zeta)^k / k``, the generating
polynomial of the p-step BDF. No state space is needed: any G that can be evaluated off the
negative real axis works (FO, irrational). All N weights come from one FFT of G sampled on the
circle |zeta| = rho (M >= 2N points, rho^(M+N) = eps, aliasing and rounding about eps^(2/3));
a convolution is one zero-padded FFT, so the cost is O(N log N). The step response is the
weight sequence of G(s)/s divided by h, the impulse response that of G(s) - G(inf); a forced
response subtracts the input's first-order Taylor part at t = 0 (done exactly through the step
and ramp responses) and convolves the rest. Order: for G(s) ~ s^-mu at infinity the error
at t > 0 is O(h^p t^(mu-p)) for the step (Lubich 1988); the default p = 4 (A(73 deg)-stable)
gives 1e-9 at t = 0.1 for 1/(s^0.5+1) with h = 1e-3. A delay L is applied exactly (a shift,
with 6-point Lagrange interpolation when L is not a multiple of h).
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np

from .._support.validate import finite_array
from ..errors import ConfigError
from .cq import (
    DEFAULT_ORDER,
    _check_order,
    _time_grid,
    cq_weights,
    forced_samples,
    response_samples,
)
from .loop import FeedbackLoop
from .tf import as_fotf, default_horizon

__all__ = ["DEFAULT_ORDER", "cq_weights", "step_response", "impulse_response", "forced_response"]


def _as_system(sysdata: Any) -> Any:
    G = sysdata if isinstance(sysdata, FeedbackLoop) else as_fotf(sysdata)
    if not G.is_proper:
        raise ConfigError(
            f"a time response needs a proper transfer function (deg N <= deg D); got {G}"
        )
    return G


#: Characters per line of a response's title (python-control's plot does not wrap it).
TITLE_WIDTH = 60


def _title(title: str, G: Any) -> str:
    """``"Step response for G"``, on lines of at most :data:`TITLE_WIDTH` characters."""
    import textwrap

    return "\n".join(textwrap.wrap(f"{title} for {G}", TITLE_WIDTH, break_on_hyphens=False))


def _final_time(G: Any, timepts: Any) -> float:
    """The default horizon of ``G`` when ``timepts`` is not given (else unused: 0)."""
    if timepts is not None:
        return 0.0
    try:
        return default_horizon(G)
    except (OverflowError, ValueError, ZeroDivisionError):
        raise ConfigError(
            f"the default horizon of {G} overflows (coefficients or orders near 1e308): give "
            "timepts, or scale the transfer function"
        ) from None


def _response(G: Any, t: np.ndarray, y: np.ndarray, u: np.ndarray | None, title: str,
              plot_inputs: bool = False) -> Any:
    import control

    return control.TimeResponseData(
        t, y, inputs=u, issiso=True, title=_title(title, G), sysname=str(G),
        output_labels=["y"], input_labels=["u"] if u is not None else None,
        plot_inputs=plot_inputs and u is not None,
    )


def step_response(sysdata: Any, timepts: Any = None, *, timepts_num: int | None = None,
                  order: int = DEFAULT_ORDER) -> Any:
    """Unit-step response of an FO transfer function (convolution quadrature, module docstring).

    Parameters
    ----------
    sysdata : FOTransferFunction, FeedbackLoop, control system or anything as_fotf takes
        A proper transfer function, possibly delayed.
    timepts : float or array, optional
        A final time (``timepts_num`` samples from 0) or a uniformly spaced time vector; the
        system is at rest at ``timepts[0]``. Default: until the response is within about
        1 % of its final value (:func:`~fracctl.fotf.tf.default_horizon`).
    timepts_num : int, optional
        Samples when ``timepts`` is a final time (default 2000).
    order : int
        BDF order p of the quadrature (1..5).

    Returns
    -------
    control.TimeResponseData
        ``.time``, ``.outputs``; ``.plot()``, ``control.step_info(resp.outputs, resp.time)`` and
        ``.to_pandas()``
        work as for python-control's own responses.
    """
    G = _as_system(sysdata)
    t = _time_grid(timepts, timepts_num, _final_time(G, timepts))
    y = response_samples(G, "step", t, _check_order(order))
    return _response(G, t, y, np.ones_like(t), "Step response")


def impulse_response(sysdata: Any, timepts: Any = None, *, timepts_num: int | None = None,
                     order: int = DEFAULT_ORDER) -> Any:
    """Unit-impulse response (the kernel of G) by convolution quadrature.

    Arguments as :func:`step_response`. A direct feedthrough G(inf) = D != 0 is a Dirac
    impulse D delta(t) that a sampled output cannot hold: it is left out with a warning, as
    python-control does. Near t = 0 the kernel may be singular (t^(mu-1) for mu < 1); the
    error at t > 0 is O(h^p t^(mu-1-p)).
    """
    G = _as_system(sysdata)
    t = _time_grid(timepts, timepts_num, _final_time(G, timepts))
    if G.high_frequency_gain() != 0.0:
        warnings.warn(
            "the system has a direct feedthrough G(inf) != 0: the Dirac impulse at t = L is "
            "not in the output", UserWarning, stacklevel=2,
        )
    y = response_samples(G, "impulse", t, _check_order(order))
    return _response(G, t, y, None, "Impulse response")


def forced_response(sysdata: Any, timepts: Any, inputs: Any = 0.0, *,
                    order: int = DEFAULT_ORDER) -> Any:
    """Response to the input ``inputs`` sampled at ``timepts`` from rest (python-control's order).

    ``u = u0 + u1 t + r(t)`` with u0, u1 from the first samples: the first two parts go through
    the exact step and ramp responses, r (which vanishes to second order at t = 0) through one
    CQ convolution with the weights of G, so that a smooth input keeps the step's accuracy;
    a discontinuity inside the horizon costs first order locally, as for any sampled input.
    """
    G = _as_system(sysdata)
    t = _time_grid(timepts, None, 0.0)
    u = np.asarray(finite_array("inputs", inputs), dtype=float)
    if u.ndim == 2 and u.shape[0] == 1:  # python-control's (ninputs, ntimes) of a SISO system
        u = u[0]
    if u.ndim > 1 or u.size not in (1, t.size):
        raise ConfigError(f"inputs must be one number or one value per time ({t.size}); got "
                          f"shape {u.shape}")
    u = np.broadcast_to(u.reshape(-1), t.shape).astype(float)
    p = _check_order(order)
    y = forced_samples(G, t, u, p)
    return _response(G, t, y, u.copy(), "Forced response", plot_inputs=True)
