"""What the engines (tuning, robustness) see of a plant: the names they use.

Modules (private; their public names are re-exported here, imported on first use)::

    _plant.py        the Plant and RobustPlant protocols, as_plant, the options of gates()
    _registry.py     the plant kinds (can_load, load): which kind a file, name or table is
    _space.py        SearchSpace, Parameter: what a search varies and within which bounds
    _objective.py    Objective, Constraint: what a search minimises under which constraints
    _study.py        the Model protocol of a Monte-Carlo study
    _uncertainty.py  Uncertainty: which plant parameters vary and how
    _metrics.py      the metric registry and pure functions on arrays
"""

from __future__ import annotations

from .._support.lazy import attach

#: public name -> the module (in this package) that defines it
_EXPORTS: dict[str, str] = {
    "Plant":                    "_plant",
    "as_plant":                 "_registry",
    "GATE_OPTIONS":             "_plant",
    "check_gate_options":       "_plant",
    "RobustPlant":              "_plant",
    "RobustGate":               "_plant",
    "PlantRun":                 "_plant",
    "PlantKind":                "_registry",
    "KINDS":                    "_registry",
    "plant_kinds":              "_registry",
    "find_kind":                "_registry",
    "load_plant":               "_registry",
    "Model":                    "_study",
    "Parameter":                "_space",
    "SearchSpace":              "_space",
    "as_space":                 "_space",
    "candidate_key":            "_space",
    "Objective":                "_objective",
    "Constraint":               "_objective",
    "as_objective":             "_objective",
    "parse_constraint":         "_objective",
    "DISTRIBUTIONS":            "_uncertainty",
    "PLANT_PARAMETERS":         "_uncertainty",
    "DEFAULT_PLANT_PARAMETERS": "_uncertainty",
    "ParameterUncertainty":     "_uncertainty",
    "Uncertainty":              "_uncertainty",
    "as_uncertainty":           "_uncertainty",
    "plant_uncertainty":        "_uncertainty",
    "error_norm":               "_metrics",
    "steady_mask":              "_metrics",
    "max_error":                "_metrics",
    "rms_error":                "_metrics",
    "itae":                     "_metrics",
    "peak_abs":                 "_metrics",
    "saturated_fraction":       "_metrics",
    "reversal_count":           "_metrics",
    "chatter":                  "_metrics",
    "high_frequency_fraction":  "_metrics",
    "summarize":                "_metrics",
    "Metric":                   "_metrics",
    "METRICS":                  "_metrics",
    "METRIC_DOCS":              "_metrics",
    "CHATTER_LIMIT":            "_metrics",
    "is_chattering":            "_metrics",
    "metric_label":             "_metrics",
    "metric_kind":              "_metrics",
}
_SUBMODULES: tuple[str, ...] = ()

__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = attach(__name__, _EXPORTS, _SUBMODULES)
