"""Old import paths of fracctl 0.1 that keep working for one release, with a warning.

fracctl 0.2 moved the robot into :mod:`fracctl.fjedr`, the FO transfer-function plants into
:mod:`fracctl.lti`, the names the engines use into :mod:`fracctl.problem`, the figure
conventions into :mod:`fracctl.figures` and the infrastructure into the private
``fracctl._support`` (``CHANGELOG.md``).  ``import fracctl.robots`` (or any path of
:data:`MOVED`) still works: :class:`_OldPaths`, a finder on :data:`sys.meta_path`, issues a
:class:`DeprecationWarning` that names the new path and binds the old name to the module at
the new path (the same module object, so monkeypatching either name patches both).  No file
stays at an old path, so that the moves are renames to git.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import sys
import types
import warnings

__all__: list[str] = []

#: old module path -> the module that now holds its code (removed in the release after 0.2)
MOVED: dict[str, str] = {
    "fracctl._display": "fracctl._support.display",
    "fracctl._validate": "fracctl._support.validate",
    "fracctl.comparison": "fracctl.fjedr._comparison",
    "fracctl.controllers": "fracctl.fjedr._controllers",
    "fracctl.design": "fracctl.fjedr.design",
    "fracctl.design.check": "fracctl.fjedr.design._check",
    "fracctl.design.inner_loop": "fracctl.fjedr.design._inner_loop",
    "fracctl.design.loops": "fracctl.fjedr.design._loops",
    "fracctl.design.models": "fracctl.fjedr.design._models",
    "fracctl.figure_layout": "fracctl.figures._layout",
    "fracctl.figure_rules": "fracctl.figures._rules",
    "fracctl.figure_worker": "fracctl.figures._worker",
    "fracctl.integrators": "fracctl.fjedr._integrators",
    "fracctl.interrupt": "fracctl._support.interrupt",
    "fracctl.io": "fracctl._support.io",
    "fracctl.lifetime": "fracctl._support.lifetime",
    "fracctl.limits": "fracctl._support.limits",
    "fracctl.metrics": "fracctl.problem._metrics",
    "fracctl.plants": "fracctl.problem",
    "fracctl.plants.fjedr": "fracctl.fjedr._plant",
    "fracctl.plants.fjedr_gates": "fracctl.fjedr._gates",
    "fracctl.plants.fjedr_params": "fracctl.fjedr._params",
    "fracctl.plants.fjedr_plantset": "fracctl.fjedr._plantset",
    "fracctl.plants.fopid": "fracctl.lti._fopid",
    "fracctl.plants.lti": "fracctl.lti._plant",
    "fracctl.plants.lti_figures": "fracctl.lti._figures",
    "fracctl.plants.lti_loop": "fracctl.lti._loop",
    "fracctl.plants.lti_report": "fracctl.lti._report",
    "fracctl.plants.lti_robust": "fracctl.lti._robust",
    "fracctl.plants.lti_uncertain": "fracctl.lti._uncertainty",
    "fracctl.plotting": "fracctl.fjedr._plotting",
    "fracctl.progress": "fracctl._support.progress",
    "fracctl.records": "fracctl._support.records",
    "fracctl.redundancy": "fracctl.fjedr._redundancy",
    "fracctl.report": "fracctl.fjedr._report",
    "fracctl.rigid_body": "fracctl.fjedr._rigid_body",
    "fracctl.robots": "fracctl.fjedr._model",
    "fracctl.robustness.scenario_model": "fracctl.fjedr._robust_model",
    "fracctl.runs": "fracctl.fjedr._runs",
    "fracctl.scenario": "fracctl.fjedr._scenario",
    "fracctl.simulation": "fracctl.fjedr.simulation",
    "fracctl.simulation.cache": "fracctl.fjedr.simulation._cache",
    "fracctl.simulation.codegen": "fracctl.fjedr.simulation._codegen",
    "fracctl.simulation.layout": "fracctl.fjedr.simulation._layout",
    "fracctl.simulation.native": "fracctl.fjedr.simulation._native",
    "fracctl.simulation.reference": "fracctl.fjedr.simulation._reference",
    "fracctl.simulation.result": "fracctl.fjedr.simulation._result",
    "fracctl.simulation.run": "fracctl.fjedr.simulation._run",
    "fracctl.simulation.simulator": "fracctl.fjedr.simulation._simulator",
    "fracctl.simulation.step": "fracctl.fjedr.simulation._step",
    "fracctl.simulation.structure": "fracctl.fjedr.simulation._structure",
    "fracctl.trajectories": "fracctl.fjedr._trajectories",
    "fracctl.tuning.objective": "fracctl.problem._objective",
    "fracctl.tuning.space": "fracctl.problem._space",
    "fracctl.tuning.summary": "fracctl.fjedr._tuning_summary",
    "fracctl.uncertainty": "fracctl.problem._uncertainty",
    "fracctl.urdf": "fracctl.fjedr._urdf",
    "fracctl.urdf_scenarios": "fracctl.fjedr._urdf_scenarios",
}


class _Alias(importlib.abc.Loader):
    """Loads an old path by importing the new one and binding the old name to it."""

    def __init__(self, new: str) -> None:
        self.new = new

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> None:
        return None  # a placeholder module; exec_module swaps in the real one

    def exec_module(self, module: types.ModuleType) -> None:
        old = module.__name__
        warnings.warn(f"{old} is deprecated and will be removed in the next release; "
                      f"use {_public(self.new)}", DeprecationWarning, stacklevel=2)
        sys.modules[old] = importlib.import_module(self.new)


def _public(new: str) -> str:
    """What to import instead: the public package that re-exports ``new``'s names."""
    parts = new.split(".")
    private = next((i for i, p in enumerate(parts) if p.startswith("_")), len(parts))
    if private == 1:  # fracctl._support: no public home
        return f"the private {new} (no compatibility promise) or fracctl's public names"
    return ".".join(parts[:private])


class _OldPaths(importlib.abc.MetaPathFinder):
    """Finds the old paths of :data:`MOVED` (and nothing else)."""

    def find_spec(self, fullname: str, path: object = None,
                  target: object = None) -> importlib.machinery.ModuleSpec | None:
        new = MOVED.get(fullname)
        if new is None:
            return None
        return importlib.machinery.ModuleSpec(fullname, _Alias(new))


def install() -> None:
    """Put the finder first on :data:`sys.meta_path` (once)."""
    if not any(isinstance(f, _OldPaths) for f in sys.meta_path):
        sys.meta_path.insert(0, _OldPaths())
