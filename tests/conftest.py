"""Shared pytest configuration."""

from __future__ import annotations

import os

# One BLAS thread per process (set before numpy loads): the suite runs on 2 cores with pytest-xdist,
# and a threaded BLAS on a full machine makes small dot products hundreds of times slower.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import matplotlib  # noqa: E402

matplotlib.use("Agg")
os.environ.setdefault("MPLBACKEND", "Agg")

import pytest  # noqa: E402
from _standins import eoc as _eoc  # noqa: E402


@pytest.fixture
def eoc():
    """The experimental order of convergence of errors on refined grids (tests/_standins.py)."""
    return _eoc


@pytest.fixture(scope="session")
def notebook_runs(tmp_path_factory, worker_id):
    """The design notebooks executed once per test run (tests/_notebook_runs.py), shared by
    every xdist worker of the run: the notebook tests and the docs build."""
    from _notebook_runs import NotebookRuns

    base = tmp_path_factory.getbasetemp()
    shared = base if worker_id == "master" else base.parent
    return NotebookRuns(shared / "executed-notebooks")


#: Test files and tests that take seconds each (measured with ``--durations``): marked ``slow``
#: here, so that ``pytest -m "not slow"`` is the quick loop; a plain ``pytest`` (CI) runs all.
SLOW_FILES = frozenset({
    "test_notebooks.py",
    "test_dask_cluster.py",
    "test_tune_robust.py",
    "test_paper_claims.py",
    "test_tune_e2e.py",
    "test_plants_lti.py",
    "test_robust_sim.py",
    "test_hardening_export.py",
})
SLOW_TESTS = frozenset({
    "test_cli_check.py::test_check_json_and_outputs",
    "test_cli_main.py::test_closed_pipe_is_not_a_traceback",
    "test_cli_robust.py::test_bad_input_exit_2_and_nothing_written",
    "test_cli_robust.py::test_failed_samples_are_reported_exit_3",
    "test_cli_robust.py::test_scenario_uncertainty_table_is_the_default",
    "test_cli_robust.py::test_small_study_json_and_resume",
    "test_cli_simulate.py::test_real_run_outputs",
    "test_cli_tune.py::test_ctrl_c_exits_130_and_keeps_the_history",
    "test_cli_tune.py::test_no_stable_candidate_exits_1_with_the_reason",
    "test_cli_tune.py::test_tune_json_resume_and_simulate_reproduces",
    "test_design.py::test_mode_growth_and_frequency_agree_with_a_nonlinear_simulation",
    "test_design.py::test_simulation_chatters_exactly_where_the_analysis_says_unstable",
    "test_design.py::test_sweep_and_root_map_figures",
    "test_export.py::test_robot_export_at_1khz_is_the_simulator_at_1khz",
    "test_export.py::test_max_states_picks_within_budget",
    "test_export.py::test_fopid_loop_converges_to_continuous",
    "test_fotf_interop.py::test_frequency_response_data_margins_match_fracctl",
    "test_operators_family.py::test_one_casadi_function_serves_every_order",
    "test_operators_streaming.py::test_soe_matches_full_memory_over_1e5_steps",
    "test_operators_whole.py::test_mittag_leffler_solves_relaxation",
    "test_plotting.py::test_every_paper_figure_passes_the_house_rule",
    "test_plotting.py::test_lazy_matplotlib_and_no_pyplot",
    "test_plotting.py::test_paper_figures_names_titles_units",
    "test_polynomial.py::test_str_parse_round_trip",
    "test_report.py::test_write_run_failure_leaves_out_dir_untouched",
    "test_report.py::test_write_run_outputs",
    "test_report.py::test_write_run_replaces_an_earlier_run",
    "test_robots.py::test_energy_is_conserved_without_losses",
    "test_robust.py::test_report_figures_have_titles_and_units",
    "test_robust.py::test_resume_runs_only_missing_and_failed_samples",
    "test_robust.py::test_study_statistics_match_an_independent_count",
    "test_robust.py::test_uniform_and_truncated_normal_moments",
    "test_robust_executors.py::test_interrupted_study_resumes_to_the_uninterrupted_result",
    "test_robust_executors.py::test_unreachable_scheduler_fails_fast_and_writes_nothing",
    "test_simulate.py::test_compiled_agrees_with_interpreted_step",
    "test_simulate.py::test_compiled_agrees_with_numpy_reference",
    "test_simulate.py::test_divergence_runaway_bound",
    "test_simulate.py::test_in_loop_reversal_counter_equals_reversal_count",
    "test_simulate.py::test_virtual_machine_fallback",
    "test_stability_properties.py::test_a_finer_commensurate_order_changes_nothing",
    "test_stability_properties.py::test_exact_float_orders_are_decided_and_cross_checked",
    "test_stability_properties.py::test_paper_family_is_always_stable",
    "test_stability_properties.py::test_scaling_by_a_positive_constant_changes_nothing",
    "test_tune.py::test_ctrl_c_keeps_history_and_writes_partial_result",
    "test_tune.py::test_no_stable_candidate_is_tuning_error_with_the_reason",
    "test_urdf.py::test_planar_urdf_matches_generic_lagrangian",
    "test_urdf.py::test_ur5_energy_is_conserved_without_losses",
    "test_urdf.py::test_ur5_equilibrium_has_zero_derivative",
})


def pytest_collection_modifyitems(config, items):
    slow = pytest.mark.slow
    for item in items:
        path = item.nodeid.split("::", 1)[0].rsplit("/", 1)[-1]
        base = f"{path}::{item.originalname if hasattr(item, 'originalname') else item.name}"
        if path in SLOW_FILES or base in SLOW_TESTS:
            item.add_marker(slow)
