"""Fixed-step integrators shared by the compiled closed loop and its NumPy reference.

The functions use only arithmetic on their arguments, so the same code integrates a CasADi
``SX``/``MX`` expression (inside the compiled step) and a NumPy array (in the reference loop).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol, TypeVar

__all__ = ["rk4"]



class _Arithmetic(Protocol):
    """A value closed under ``+`` and scaling by a float (ndarray, CasADi ``SX``/``MX``)."""

    def __add__(self, other: Any, /) -> Any: ...

    def __radd__(self, other: Any, /) -> Any: ...

    def __rmul__(self, other: Any, /) -> Any: ...


X = TypeVar("X", bound=_Arithmetic)


def rk4(f: Callable[[float, X], X], t: float, x: X, h: float, substeps: int = 1) -> X:
    """Advance ``x' = f(t, x)`` from ``t`` by ``h`` with ``substeps`` classical RK4 steps.

    Parameters
    ----------
    f : callable
        Right-hand side ``f(t, x)``; the input (e.g. a zero-order-hold voltage) is closed over.
    t : float or symbolic
        Start time [s].
    x : ndarray or casadi expression
        State at ``t``.
    h : float
        Interval [s], split into ``substeps`` equal RK4 steps of fourth order.
    substeps : int
        Number of RK4 steps (>= 1).

    Returns
    -------
    ndarray or casadi expression
        The state at ``t + h``.
    """
    hs = h / substeps
    for j in range(substeps):
        t0 = t + j * hs
        k1 = f(t0, x)
        k2 = f(t0 + hs / 2, x + hs / 2 * k1)
        k3 = f(t0 + hs / 2, x + hs / 2 * k2)
        k4 = f(t0 + hs, x + hs * k3)
        x = x + hs / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x
