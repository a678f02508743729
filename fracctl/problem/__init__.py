"""What the engines (tuning, robustness) see of a plant: the names they use.

Modules (private; their public names are re-exported here, imported on first use)::

    _plant.py        the Plant protocol, as_plant, the options of plant.gates()
    _uncertainty.py  Uncertainty: which plant parameters vary and how
    _metrics.py      the metric registry and pure functions on arrays
"""

from __future__ import annotations

from .._support.lazy import attach

#: public name -> the module (in this package) that defines it
_EXPORTS: dict[str, str] = {
    "Plant":                    "_plant",
    "as_plant":                 "_plant",
    "GATE_OPTIONS":             "_plant",
    "check_gate_options":       "_plant",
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
