"""fracctl: design robust fractional-order (FO) controllers.

Check the stability of FO characteristic equations, build plants and controllers in CasADi
with a discretised fractional operator, simulate closed loops fast, tune gains under a
stability constraint and measure robustness under parameter uncertainty. The first plant is
the flexible-joint electrically driven robot (FJEDR) of the paper "Robust Fractional Order
Control of Under-actuated Electromechanical System" (``docs/paper-notes.md``).

Data flow (each arrow is one public function taking frozen objects or arrays)::

    "70s^1.8+1400s+2000" -> FOPolynomial -> check_stability -> StabilityReport
    Scenario (TOML | built-in) -> robots + controllers + operators -> compiled CasADi step
        -> simulate -> SimResult -> metrics -> plotting / report
    Plant (fracctl.plants: parameters, gates, evaluator, uncertainty; FJEDRPlant(scenario))
        -> tune   (search under the gates; evaluations on fracctl.execution) -> TuningResult
        -> robust (metrics over plants sampled from the uncertainty)         -> RobustResult

Public names are imported lazily (``import fracctl`` does not load CasADi); ``simulate``,
``tune`` and ``robust`` live in :mod:`fracctl.simulation`, :mod:`.tuning`, :mod:`.robustness`.
``fracctl.identify`` is the package :mod:`fracctl.identify` and is callable as its function:
``fracctl.identify(t, u, y, model="fo1")`` -> IdentificationResult.
"""

from __future__ import annotations

import importlib
from typing import Any

from . import _deprecated

__version__ = "0.1.0"

_deprecated.install()

#: public name -> module (inside fracctl) that defines it
_EXPORTS: dict[str, str] = {
    "FOPolynomial": "polynomial",
    "check_stability": "stability",
    "StabilityReport": "stability",
    "fracdiff": "operators",
    "FOTransferFunction": "fotf",
    "Scenario": "fjedr",
    "load_scenario": "fjedr",
    "simulate": "fjedr",
    "SimResult": "fjedr",
    "tune": "tuning",
    "TuningResult": "tuning",
    "robust": "robustness",
    "RobustResult": "robustness",
    "IdentificationResult": "identify",
    "export": "export",
}

_SUBMODULES = (
    "errors",
    "polynomial",
    "stability",
    "operators",
    "fotf",
    "approx",
    "problem",
    "fjedr",
    "lti",
    "figures",
    "execution",
    "tuning",
    "robustness",
    "identify",
    "export",
    "cli",
)

__all__ = sorted(_EXPORTS) + ["__version__"]


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        module = importlib.import_module(f".{_EXPORTS[name]}", __name__)
        value = getattr(module, name)
        globals()[name] = value
        return value
    if name in _SUBMODULES or f"{__name__}.{name}" in _deprecated.MOVED:
        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module 'fracctl' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS) | set(_SUBMODULES))
