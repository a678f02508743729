"""The paper's robot, the flexible-joint electrically driven robot (FJEDR), as a plant.

Modules (private; their public names are re-exported here, imported on first use)::

    _model.py          the FJEDR model of eqs (6)-(10), the two-link preset (52)-(54), kinematics
    _rigid_body.py     D(q), C q_dot, g(q) of any revolute tree by recursive Newton-Euler
    _urdf.py           from_urdf: a URDF arm (file, example-robot-data:NAME, fracctl:ur5)
    _urdf_scenarios.py [robot.urdf] scenarios, per-joint checks, the built-ins ur5-js, ur5-ts
    _redundancy.py     damped least squares + null-space posture term, closed-loop and path IK
    _controllers.py    inner SMC law (13), (20), (25), limiter (23)-(24), outer laws (21), (50)
    _trajectories.py   the paper's circle (and the reference interface)
    _integrators.py    fixed-step RK4 shared by the compiled loop and its NumPy reference
    _scenario.py       Scenario: plant + controller + trajectory + sim settings + uncertainty
    _plant.py          FJEDRPlant: the Plant protocol for a scenario (_params: its parameters)
    _gates.py          the stability tests of a candidate; _plantset.py the robust gate
    _robust_model.py   the closed loop as a Monte-Carlo model
    _runs.py, _report.py, _plotting.py, _comparison.py   a run's outputs and figures
    simulation/        simulate(scenario) -> SimResult, compiled CasADi closed loop
    design/            the design check of the two-loop controller (fracctl check)
"""

from __future__ import annotations

from .._support.lazy import attach

#: public name -> the module (in this package) that defines it
_EXPORTS: dict[str, str] = {
    "Disturbance":              "_scenario",
    "SimSettings":              "_scenario",
    "Scenario":                 "_scenario",
    "load_scenario":            "_scenario",
    "as_scenario":              "_scenario",
    "builtin_scenarios":        "_scenario",
    "paper_sim1":               "_scenario",
    "paper_sim2":               "_scenario",
    "FJEDRPlant":               "_plant",
    "FJEDREvaluator":           "_plant",
    "RECORD_METRICS":           "_plant",
    "TUNABLE":                  "_params",
    "ESTIMATES":                "_params",
    "UNCERTAIN":                "_params",
    "full_key":                 "_params",
    "tunable_values":           "_params",
    "uncertain_values":         "_params",
    "with_values":              "_params",
    "LinkParams":               "_model",
    "MotorParams":              "_model",
    "RobotParams":              "_model",
    "two_link_params":          "_model",
    "inertia_matrix":           "_model",
    "coriolis_vector":          "_model",
    "rigid_terms":              "_model",
    "forward_kinematics":       "_model",
    "jacobian":                 "_model",
    "inverse_kinematics":       "_model",
    "state_derivative":         "_model",
    "energy":                   "_model",
    "equilibrium_state":        "_model",
    "state_derivative_np":      "_model",
    "rigid_terms_np":           "_model",
    "forward_kinematics_np":    "_model",
    "jacobian_np":              "_model",
    "inverse_kinematics_np":    "_model",
    "casadi_model":             "_model",
    "URDFArm":                  "_model",
    "from_urdf":                "_model",
    "planar_links":             "_model",
    "resolve_urdf":             "_urdf",
    "BUNDLED":                  "_urdf",
    "URDF_PLANT_PARAMETERS":    "_urdf_scenarios",
    "URDF_DEFAULT_PARAMETERS":  "_urdf_scenarios",
    "arm_from_dict":            "_urdf_scenarios",
    "check_per_joint":          "_urdf_scenarios",
    "check_arm":                "_urdf_scenarios",
    "default_uncertainty":      "_urdf_scenarios",
    "resolve_urdf_path":        "_urdf_scenarios",
    "ur5_scenario":             "_urdf_scenarios",
    "UR5_JOINTS":               "_urdf_scenarios",
    "Body":                     "_rigid_body",
    "Chain":                    "_rigid_body",
    "rpy_matrix":               "_rigid_body",
    "axis_rotation":            "_rigid_body",
    "rnea":                     "_rigid_body",
    "tip_position":             "_rigid_body",
    "tip_jacobian":             "_rigid_body",
    "potential_energy":         "_rigid_body",
    "dls_rate":                 "_redundancy",
    "null_projector":           "_redundancy",
    "resolved_rate":            "_redundancy",
    "solve_ik":                 "_redundancy",
    "ControllerConfig":         "_controllers",
    "sat":                      "_controllers",
    "voltage_limiter":          "_controllers",
    "inner_voltage":            "_controllers",
    "inv2":                     "_controllers",
    "sat_np":                   "_controllers",
    "voltage_limiter_np":       "_controllers",
    "Circle":                   "_trajectories",
    "rk4":                      "_integrators",
    "StabilityTests":           "_gates",
    "stability_margins":        "_gates",
    "MARGIN_KINDS":             "_gates",
    "Coordinate":               "_plantset",
    "UncertaintyBox":           "_plantset",
    "LinearGate":               "_plantset",
    "design_margins":           "_plantset",
    "check_possible":           "_plantset",
    "CRITERIA":                 "_plantset",
    "GATE_CONSTRAINTS":         "_plantset",
    "DEFAULT_GATE_LIMITS":      "_plantset",
    "GATE_PROTECTS":            "_plantset",
    "LINEAR_PREFIXES":          "_plantset",
    "KNOWN_PARAMETERS":         "_robust_model",
    "apply_parameters":         "_robust_model",
    "Run":                      "_runs",
    "as_runs":                  "_runs",
    "scenario_setting":         "_runs",
    "error_norm":               "_runs",
    "flatten_settings":         "_runs",
    "Claim":                    "_report",
    "flag_set":                 "_report",
    "paper_claims":             "_report",
    "result_dict":              "_report",
    "summary_markdown":         "_report",
    "write_run":                "_report",
    "OUTPUT_FILES":             "_report",
    "CHATTER_LIMIT_PER_S":      "_report",
    "chatter_detected":         "_report",
    "plot_task_tracking":       "_plotting",
    "plot_error_norms":         "_plotting",
    "plot_joint_tracking":      "_plotting",
    "plot_voltages":            "_plotting",
    "plot_voltage_demand":      "_plotting",
    "plot_overview":            "_plotting",
    "paper_figures":            "_plotting",
    "paper_figure_builders":    "_plotting",
    "FigureBuilder":            "_plotting",
    "PAPER_FIGURES":            "_plotting",
    "FIGURE_NAMES":             "_plotting",
    "save_figure":              "_plotting",
    "save_figures":             "_plotting",
    "thin_minmax":              "_plotting",
    "MAX_POINTS":               "_plotting",
    "plot_voltage_comparison":  "_comparison",
    "plot_tracking_comparison": "_comparison",
    "DEFAULT_STARTUP":          "_comparison",
    "simulate":                 "simulation",
    "SimResult":                "simulation",
    "CompiledSimulator":        "simulation",
    "simulate_batch":           "simulation",
    "analyse":                  "design",
    "check_joints":             "design",
    "DesignCheck":              "design",
}
_SUBMODULES: tuple[str, ...] = ("simulation", "design")

__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = attach(__name__, _EXPORTS, _SUBMODULES)
