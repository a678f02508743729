"""FO transfer-function plants under an FO-PID controller: ``fracctl tune --plant TF``.

Modules (private; their public names are re-exported here, imported on first use)::

    _plant.py        LTIPlant: the Plant protocol for G(s) under an FO-PID; load_lti
    _fopid.py        the FO-PID forms (fopid, pid, pi-lambda, pd-mu)
    _loop.py         the closed loop's stability gate and metrics
    _uncertainty.py  coefficient, order and delay uncertainty
    _robust.py       the robust gate over the uncertainty box
    _figures.py      step, effort, Bode and Nyquist figures
    _report.py       tables and summary.md of a tuning; binding constraints; refusals
    _gradient.py     exact gradients of the step-response integrals (convolution quadrature)
    _certify.py      certification of a design against the user's constraints
"""

from __future__ import annotations

from .._support.lazy import attach

#: public name -> the module (in this package) that defines it
_EXPORTS: dict[str, str] = {
    "LTIPlant":             "_plant",
    "LTIEvaluator":         "_plant",
    "LTIRun":               "_plant",
    "load_lti":             "_plant",
    "DEFAULT_HORIZON":      "_plant",
    "DEFAULT_MARGIN":       "_plant",
    "as_transfer_function": "_plant",
    "FORMS":                "_fopid",
    "FOPID":                "_fopid",
    "check_form":           "_fopid",
    "loop_gate":            "_loop",
    "loop_metrics":         "_loop",
    "loop_responses":       "_loop",
    "UNITS":                "_loop",
    "LTIUncertainty":       "_uncertainty",
    "nominal_values":       "_uncertainty",
    "apply_values":         "_uncertainty",
    "uncertainty_table":    "_robust",
    "box_ranges":           "_robust",
    "LTIRobustGate":        "_robust",
    "plot_step":            "_figures",
    "plot_effort":          "_figures",
    "plot_bode":            "_figures",
    "plot_nyquist":         "_figures",
    "write_figures":        "_figures",
    "table":                "_report",
    "tuning_entries":       "_report",
    "summary_markdown":     "_report",
    "integral_gradients":   "_gradient",
    "certify_design":       "_certify",
}
_SUBMODULES: tuple[str, ...] = ()

__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = attach(__name__, _EXPORTS, _SUBMODULES)
