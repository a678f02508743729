"""The FO-PID controller ``C(s) = kp + ki s^-lambda + kd s^mu`` of a plant tuned as a transfer
function, and its four forms.

=============  ============================  ==========================================
form           free parameters                fixed
=============  ============================  ==========================================
``fopid``      kp, ki, lambda, kd, mu         (Podlubny's PI^lambda D^mu)
``pid``        kp, ki, kd                     lambda = mu = 1
``pi-lambda``  kp, ki, lambda                 kd = 0
``pd-mu``      kp, kd, mu                     ki = 0
=============  ============================  ==========================================

The derivative may be band-limited, ``kd s^mu / (s/omega_f + 1)^ceil(mu)`` (``omega_f`` > 0),
which makes C proper and the control effort of a step finite; without it the effort of a step
is unbounded at t = 0+ whenever kd > 0 and mu > 0 (D^mu of a jump).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

from .._support.validate import real
from ..errors import ConfigError

__all__ = ["FORMS", "FOPID", "check_form"]

#: Free parameters of each controller form (the names of tuning.json's ``params``).
FORMS: dict[str, tuple[str, ...]] = {
    "fopid": ("kp", "ki", "lambda", "kd", "mu"),
    "pid": ("kp", "ki", "kd"),
    "pi-lambda": ("kp", "ki", "lambda"),
    "pd-mu": ("kp", "kd", "mu"),
}
_FIXED: dict[str, dict[str, float]] = {
    "fopid": {},
    "pid": {"lambda": 1.0, "mu": 1.0},
    "pi-lambda": {"kd": 0.0, "mu": 1.0},
    "pd-mu": {"ki": 0.0, "lambda": 1.0},
}


def check_form(form: Any) -> str:
    """``form`` if it is one of :data:`FORMS`, else ConfigError listing them."""
    if not isinstance(form, str) or form not in FORMS:
        raise ConfigError(f"controller form must be one of {', '.join(FORMS)}; got {form!r}")
    return form


@dataclass(frozen=True)
class FOPID:
    """``C(s) = kp + ki s^-lambda + kd s^mu`` (module docstring).

    Parameters
    ----------
    form : str
        One of :data:`FORMS`; its fixed values override the given ones.
    kp, ki, kd : float
        Gains (any sign; a negative one is legal, if rarely useful).
    lam, mu : float
        Integral and derivative orders, in (0, 2] (``lambda`` in files and dicts).
    omega_f : float or None
        Derivative filter frequency [rad/s] (None: the ideal derivative).
    """

    form: str = "fopid"
    kp: float = 1.0
    ki: float = 1.0
    lam: float = 1.0
    kd: float = 0.0
    mu: float = 1.0
    omega_f: float | None = None

    def __post_init__(self) -> None:
        check_form(self.form)
        values = {**self._values(), **_FIXED[self.form]}
        for name, v in values.items():
            value = real(f"controller {name}", v)
            if name in ("lambda", "mu") and not 0 < value <= 2:
                raise ConfigError(f"controller {name} must be in (0, 2]; got {value:g}")
            object.__setattr__(self, "lam" if name == "lambda" else name, value)
        if self.omega_f is not None:
            w = real("derivative filter omega_f", self.omega_f)
            if w <= 0:
                raise ConfigError(f"derivative filter omega_f must be > 0 rad/s; got {w:g}")
            object.__setattr__(self, "omega_f", w)

    def _values(self) -> dict[str, float]:
        return {"kp": self.kp, "ki": self.ki, "lambda": self.lam, "kd": self.kd, "mu": self.mu}

    @property
    def params(self) -> dict[str, float]:
        """The free parameters of the form, by name."""
        values = self._values()
        return {n: values[n] for n in FORMS[self.form]}

    @property
    def values(self) -> dict[str, float]:
        """All five values ``kp, ki, lambda, kd, mu``."""
        return self._values()

    def with_params(self, values: dict[str, Any]) -> FOPID:
        """A copy with some of ``kp, ki, lambda, kd, mu`` changed (others: ConfigError)."""
        unknown = [k for k in values if k not in ("kp", "ki", "lambda", "kd", "mu")]
        if unknown:
            raise ConfigError(f"unknown controller parameter(s) {', '.join(unknown)}; "
                              f"expected kp, ki, lambda, kd, mu")
        changes = {("lam" if k == "lambda" else k): float(v) for k, v in values.items()}
        # changes holds only the float fields kp, ki, lam, kd, mu (checked above)
        return replace(self, **changes)  # type: ignore[arg-type]

    def transfer_function(self) -> Any:
        """C(s) as an :class:`~fracctl.fotf.FOTransferFunction`."""
        from ..fotf import s

        c = self.kp + 0 * s
        if self.ki:
            c = c + self.ki * s**-self.lam
        if self.kd:
            d = self.kd * s**self.mu
            if self.omega_f is not None:
                d = d / (s / self.omega_f + 1) ** math.ceil(self.mu - 1e-12)
            c = c + d
        return c

    def __str__(self) -> str:
        from ..fotf import s  # noqa: F401 - the text is the transfer function's

        return format(self.transfer_function().num, ".6g") if not self.ki else \
            str(self.transfer_function())

    def to_dict(self) -> dict[str, Any]:
        """``form``, the five values (``lambda`` by that name) and ``omega_f``."""
        return {"form": self.form, **self._values(), "omega_f": self.omega_f}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> FOPID:
        """Inverse of :meth:`to_dict` (missing values take the defaults)."""
        known = {"form", "kp", "ki", "lambda", "kd", "mu", "omega_f"}
        unknown = sorted(set(d) - known)
        if unknown:
            raise ConfigError(f"unknown controller key(s) {', '.join(unknown)}; expected "
                              f"{', '.join(sorted(known))}")
        args = {("lam" if k == "lambda" else k): v for k, v in d.items()}
        return cls(**args)
