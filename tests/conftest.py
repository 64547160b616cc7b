import os

# the CLI's persistent compilation cache (rotorjax._config.use_compilation_cache) is off in the
# tests: a run neither reads nor writes the user's cache (measured: a fresh cache per run does not
# make the suite faster, 345 s with it vs 325 s without on 2 cores)
os.environ.setdefault("ROTORJAX_NO_CACHE", "1")

import jax  # noqa: E402
import pytest  # noqa: E402

import rotorjax  # noqa: E402

# JAX's backend starts here, before any test: a test that calls the CLI in this process
# (rotorjax.cli.main, whose sweep calls use_cpu_cores before JAX starts) then cannot change the
# XLA flags of the worker's later tests. CLI subprocesses still start with the CLI's flags.
jax.devices()
# equinox is imported before any test, too: a test that calls the CLI in this process
# (rotorjax.cli.main sets EQX_ON_ERROR=nan where equinox is not imported yet) then cannot change
# the mode of equinox's checks for the worker's later tests.
import equinox  # noqa: E402, F401

LONG_CHECKS = (
    "tests/test_sweep.py::test_sweep_points_vs_scipy",
    "tests/test_fuzz.py::test_cheap_commands",
    "tests/test_etd.py::test_prepared_observer_gives_the_same_vector_field[thesis_code_conditioned]",
    "tests/test_aniso_frames.py::test_isotropic_limit_of_every_frame",
    "tests/test_imbalances.py::test_hub_shaft_and_rim_imbalances_steady_state",
    "tests/test_lqg.py::test_cli_simulate_lqg_stable",
    "tests/test_sampled.py::test_gradient_vs_central_difference",
    "tests/test_stability_maps.py::test_onset_map_vs_numpy_brentq",
    "tests/test_shaft_hysteretic.py::test_viscous_limit_equals_the_viscous_plant",
    "tests/test_capabilities.py::test_every_plant_and_wrapper_reports_its_capabilities",
    "tests/test_startup.py::test_one_table_gives_defaults_params_and_docs",
    "tests/test_fuzz.py::test_simulate",
    "tests/test_docs.py::test_mkdocs_build_strict",
    "tests/test_programs.py::test_diffrax_programs_hold_host_callbacks_unless_checks_give_nan",
    "tests/test_amb_limits.py::test_bad_limits_and_options",
    "tests/test_sampled.py::test_cli_sampled_mode",
    "tests/test_sampled.py::test_sampled_onset_vs_bisection_of_numpy_radius",
    "tests/test_sweep.py::test_results_too_large_for_memory_are_refused_before_running",
    "tests/test_fuzz.py::test_sweep_records_are_checked",
    "tests/test_flexhub.py::test_verdict[fig6.15-thesis]",
    "tests/test_hinf.py::test_stability_margin_on_the_flexible_shaft",
    "tests/test_touchdown.py::test_impact_against_scipy_event_reference",
    "tests/test_harmonic_force.py::test_steady_state_equals_the_frequency_response[2.0]",
    "tests/test_etd.py::test_etd_matches_scipy[fig6.3-thesis]",
    "tests/test_hinf.py::test_synchronous_steady_state_equals_the_phasor_solution",
    "tests/test_rows.py::test_sweep_as_rows_equals_vmap_sweep[fig6.3-thesis-grid0]",
    "tests/test_touchdown.py::test_cli_simulate_reports_touchdown",
    "tests/test_programs.py::test_stored_simulate_equals_jax_jit_of_simulate",
    "tests/test_sweep.py::test_batched_sweep_of_a_loop_without_controller_states[none]",
    "tests/test_etd.py::test_cli_sweep_json_and_errors",
    "tests/test_flexhub.py::test_verdict[fig6.14-thesis_code]",
    "tests/test_flexshaft.py::test_verdict[fig6.25-listing]",
    "tests/test_flexshaft.py::test_verdict[fig6.32-listing]",
    "tests/test_flexhub.py::test_verdict[fig6.15-thesis_code]",
    "tests/test_flexhub.py::test_verdict[fig6.14-thesis]",
    "tests/test_touchdown.py::test_energy_is_conserved_through_impacts_without_friction[linear]",
    "tests/test_rows.py::test_large_step_keeps_the_vmap_loop",
    "tests/test_lqg.py::test_run_above_onset_decays_at_the_linear_rate",
    "tests/test_current.py::test_current_series_equals_the_control_law_written_out",
    "tests/test_current.py::test_no_saved_states_no_current",
    "tests/test_current.py::test_sweep_sync_current_equals_simulate_and_the_closed_form",
    "tests/test_current.py::test_cli_sweep_json_and_sampled_plot",
    "tests/test_robust_tuning.py::test_sampled_losses_equal_a_loop_of_single_runs",
    "tests/test_robust_tuning.py::test_robust_gradient_vs_central_differences",
    "tests/test_robust_tuning.py::test_worst_case_tuning_over_internal_damping",
    "tests/test_robust_tuning.py::test_cli_robust_json_and_plot",
    "tests/test_baselines.py::test_steady_state_vs_closed_form[ufrc]",
    "tests/test_baselines.py::test_steady_state_vs_closed_form[notch]",
    "tests/test_baselines.py::test_steady_state_vs_closed_form[compensate]",
    "tests/test_baselines.py::test_low_speed_instability_and_its_fix[ufrc]",
    "tests/test_baselines.py::test_low_speed_instability_and_its_fix[notch]",
    "tests/test_baselines.py::test_cli_simulate_sync_current_and_refusals",
    "tests/test_baselines.py::test_cli_compare_grid_and_unknown_controller",
    "tests/test_programs.py::test_stored_sweep_equals_the_traced_sweep_without_tracing",
    "tests/test_runup.py::test_runup_vs_scipy_reference_diffrax",
    "tests/test_sampled.py::test_converges_to_the_continuous_loop_at_first_order",
    "tests/test_amb_limits.py::test_linearisation_at_the_bias_point",
    "tests/test_hysteretic.py::test_adr_runs_on_the_hysteretic_plant_and_matches_the_viscous_limit",
    "tests/test_aniso_frames.py::test_onset_sensitivity_in_the_rotating_frame_vs_finite_difference",
    "tests/test_startup.py::test_a_stored_simulate_program_runs_without_diffrax",
    "tests/test_startup.py::test_a_simulate_printed_into_a_file_by_the_script",
    "tests/test_shaft_hysteretic.py::test_time_domain_roots_follow_the_fit_residual",
    "tests/test_capabilities.py::test_every_wrapper_does_what_its_capabilities_say",
    "tests/test_response.py::test_phasor_equals_the_time_run_at_steady_state",
    "tests/test_margins.py::test_flexshaft_per_bearing_axis_vs_python_control",
    "tests/test_etd.py::test_batched_step_suggestion_equals_the_single_runs",
    "tests/test_etd.py::test_etd_sweep_point_equals_single_run",
    "tests/test_sweep.py::test_batched_sweep_of_a_loop_without_controller_states[fixed]",
    "tests/test_touchdown.py::test_adaptive_run_verdict_reads_touchdown",
    "tests/test_touchdown.py::test_cli_sweep_reads_touchdown_per_point",
    "tests/test_coil_pairs.py::test_coil_currents_stay_within_the_limits",
    "tests/test_coil_pairs.py::test_pull_in_onto_the_pole_face_reaches_the_gap_on_every_solver",
    "tests/test_flexhub.py::test_verdict[fig6.20-thesis_code]",
    "tests/test_flexhub.py::test_verdict[fig6.11-thesis_code]",
    "tests/test_rows.py::test_adaptive_sweep_with_rows_on_equals_it_off",
    "tests/test_rows.py::test_sweep_with_failing_rows_equals_the_vmap_sweep",
    "tests/test_rows.py::test_sweep_as_rows_equals_vmap_sweep[fig6.14-thesis_code-grid2]",
    "tests/test_rows.py::test_sweep_as_rows_equals_vmap_sweep[fig6.4-thesis-grid1]",
    "tests/test_etd.py::test_spectral_radius_vs_numpy_eigenvalues",
    "tests/test_flexhub.py::test_verdict[fig6.11-thesis]",
    "tests/test_flexhub.py::test_verdict[fig6.8-thesis_code]",
    "tests/test_flexshaft.py::test_verdict[fig6.21-fe]",
    "tests/test_verdict_status.py::test_normal_scenarios_are_not_step_unstable[fig6.3-thesis]",
    "tests/test_tuning.py::test_gradient_vs_central_difference",
    "tests/test_flexhub.py::test_imbalance_bias_check_vs_run",
    "tests/test_campbell.py::test_lowest_modes_free_free_beam_closed_form",
    "tests/test_campbell.py::test_closed_loop_gyroscopic_whirl_flexible_shaft",
    "tests/test_campbell.py::test_cli_campbell_system_closed_loop",
    "tests/test_fuzz.py::test_sweep",
    "tests/test_adr.py::test_matrix_weight_vs_scipy",
    "tests/test_etd.py::test_streaming_metrics_equal_sample_metrics",
    "tests/test_fuzz.py::test_sweep_short_horizon_allowed",
    "tests/test_cli.py::test_sweep_counts_stable_unstable_undetermined",
    "tests/test_flexhub.py::test_verdict[fig6.19-thesis_code]",
    "tests/test_verdict_status.py::test_gap_stop_lies_on_the_gap_in_both_integrators[fig6.6]",
    "tests/test_cli.py::test_sweep_step_guard_names_the_step_and_the_finer_step_agrees_with_diffrax",
    "tests/test_etd.py::test_step_guard_estimate_is_third_order",
    "tests/test_verdict_status.py::test_nan_parameters_are_nonfinite[m]",
    "tests/test_flexshaft.py::test_adr_run_vs_scipy",
    "tests/test_verdict_status.py::test_fixed_step_blow_up_is_step_unstable_not_a_touchdown",
    "tests/test_etd.py::test_stiff_shaft_forced_response_vs_closed_form",
    "tests/test_flexhub.py::test_verdict[fig6.20-thesis]",
    "tests/test_adr.py::test_zero_weights_follow_the_closed_form_linear_response",
    "tests/test_tuning.py::test_growth_term_value_and_gradient",
    "tests/test_flexshaft.py::test_modal_plant_eigenvalues_vs_full_fe",
    "tests/test_flexshaft.py::test_verdict[fig6.31-listing]",
    "tests/test_flexhub.py::test_verdict[fig6.10-thesis_code]",
    "tests/test_models_registry.py::test_cli_finds_entry_point_models",
    "tests/test_amb_limits.py::test_cli_sets_the_bearing_option",
    "tests/test_amb_limits.py::test_small_motions_approach_the_linear_model",
    "tests/test_amb_limits.py::test_limits_hold_on_every_sample",
    "tests/test_sweep.py::test_adaptive_sweep_with_and_without_gap_crossings_in_one_batch",
    "tests/test_campbell.py::test_lowest_modes_vs_dense[0.0]",
    "tests/test_campbell.py::test_lowest_modes_vs_dense[2000.0]",
    "tests/test_ross.py::test_rotor_example_modes_and_campbell",
    "tests/test_ross.py::test_compressor_modes_and_campbell",
    "tests/test_ross.py::test_unbalance_response_is_run_unbalance_response",
    "tests/test_ross.py::test_amb_sensitivity_vs_run_amb_sensitivity",
    "tests/test_ross.py::test_support_node_modes_and_campbell",
    "tests/test_ross.py::test_support_node_against_hand_assembly_without_ross",
    "tests/test_docs.py::test_readme_tour_runs",
    "tests/test_docs.py::test_tour_notebook_executes",
    "tests/test_sampled.py::test_shaft_sensors_quantise_the_sensor_stations",
    "tests/test_sampled.py::test_cli_listings_and_sampled_map",
    "tests/test_sampled.py::test_hub_observer_scheme_in_numpy[exact-True]",
    "tests/test_sampled.py::test_memory_independent_of_t_end",
    "tests/test_sampled.py::test_shaft_listing_scheme_in_numpy",
    "tests/test_sampled.py::test_hardware_effects",
    "tests/test_sampled.py::test_tuning_objective_in_sampled_mode_vs_central_difference",
    "tests/test_sampled.py::test_reproduce_both_modes",
    "tests/test_sensitivity.py::test_metric_derivatives_vs_central_difference",
    "tests/test_verdict_status.py::test_normal_scenarios_are_not_step_unstable[fig6.4-thesis_code]",
    "tests/test_verdict_status.py::test_gap_stop_lies_on_the_gap_in_both_integrators[fig6.1]",
    "tests/test_flexshaft.py::test_cli_simulate_fig630_plot",
    "tests/test_flexhub.py::test_verdict[fig6.19-thesis]",
    "tests/test_flexshaft.py::test_verdict[fig6.24-fe]",
    "tests/test_flexshaft.py::test_verdict[fig6.24-listing]",
    "tests/test_tuning.py::test_touchdown_term_time_and_gradient",
    "tests/test_adr.py::test_grad_final_amplitude_wrt_dG_vs_central_difference",
    "tests/test_cli.py::test_simulate_options",
    "tests/test_system.py::test_system_loop_equals_the_api_loop",
    "tests/test_system.py::test_levitation_designed_at_design_omega",
    "tests/test_system.py::test_cli_runs_a_system_and_reproduces_it_from_the_saved_file",
    "tests/test_cli.py::test_simulate_scenario_json_and_plot",
    "tests/test_plotting.py::test_time_plot_of_a_real_adr_run",
    "tests/test_cli.py::test_simulate_short_horizon_undetermined_unless_allowed",
    "tests/test_cli.py::test_sweep_save_series_checks_the_output_first",
    "tests/test_etd.py::test_activation_at_step_boundary_keeps_fourth_order",
    "tests/test_etd.py::test_chunked_sweep_resume_equals_uninterrupted",
    "tests/test_etd.py::test_etd_matches_scipy[fig6.4-thesis_code]",
    "tests/test_etd.py::test_plants_claiming_linearity_are_linear[flexhub]",
    "tests/test_etd.py::test_prepared_observer_gives_the_same_vector_field[thesis_code]",
    "tests/test_etd.py::test_sharded_sweep_over_two_cpu_devices",
    "tests/test_etd.py::test_two_process_distributed_sweep",
    "tests/test_flexhub.py::test_estimate_equals_true_rim_once_converged",
    "tests/test_flexhub.py::test_gradient_wrt_observer_pole_vs_fd",
    "tests/test_flexhub.py::test_imbalance_aware_observer_removes_the_bias",
    "tests/test_flexhub.py::test_observed_adr_run_vs_scipy",
    "tests/test_flexhub.py::test_observer_error_decays_as_exp_Ft",
    "tests/test_flexhub.py::test_projection_bounds_gp_in_a_run",
    "tests/test_flexhub.py::test_verdict[fig6.10-thesis]",
    "tests/test_flexhub.py::test_verdict[fig6.18-thesis]",
    "tests/test_flexhub.py::test_verdict[fig6.18-thesis_code]",
    "tests/test_flexhub.py::test_verdict[fig6.8-thesis]",
    "tests/test_flexshaft.py::test_example_rotor_plant",
    "tests/test_flexshaft.py::test_fig624_fe_stabilised_by_larger_dG",
    "tests/test_flexshaft.py::test_verdict[fig6.25-fe]",
    "tests/test_flexshaft.py::test_verdict[fig6.27-listing]",
    "tests/test_flexshaft.py::test_verdict[fig6.28-fe]",
    "tests/test_flexshaft.py::test_verdict[fig6.30-listing]",
    "tests/test_flexshaft.py::test_verdict[fig6.31-fe]",
    "tests/test_flexshaft.py::test_verdict[fig6.32-fe]",
    "tests/test_fuzz.py::test_stability",
    "tests/test_linear.py::test_free_response_vs_matrix_exponential",
    "tests/test_floquet.py::test_magnus_integrator_is_sixth_order",
    "tests/test_floquet.py::test_onsets_and_map_dispatch_to_floquet",
    "tests/test_hysteretic.py::test_simulate_vs_rotating_frame_reference",
    "tests/test_hub_hysteretic.py::test_simulate_and_growth_vs_rotating_frame_reference",
    "tests/test_metrics.py::test_decaying_transient_on_a_synchronous_orbit[False]",
    "tests/test_metrics.py::test_status_precedence",
    "tests/test_models_registry.py::test_import_starts_no_jax_backend",
    "tests/test_reproduce.py::test_html_renders_in_headless_chromium",
    "tests/test_reproduce.py::test_verdicts_match_diffrax",
    "tests/test_reproduce.py::test_readings_run_vs_public_api",
    "tests/test_row_references.py::test_linear_rows_vs_exact_trajectory",
    "tests/test_row_references.py::test_conditioned_hub_adr_rows_vs_solve_ivp",
    "tests/test_row_references.py::test_etdrk4_rows_equal_the_diffrax_rows",
    "tests/test_scenarios.py::test_fig64_hp_reduces_synchronous_vibration",
    "tests/test_scenarios.py::test_unforced_linear_verdict_vs_numpy_eigenvalues[fig6.1-thesis]",
    "tests/test_scenarios.py::test_unforced_linear_verdict_vs_numpy_eigenvalues[fig6.5-thesis]",
    "tests/test_scenarios.py::test_intervention_brings_the_thesis_verdict_back[fig6.12-thesis]",
    "tests/test_scenarios.py::test_intervention_brings_the_thesis_verdict_back[fig6.4-thesis]",
    "tests/test_scenarios.py::test_intervention_brings_the_thesis_verdict_back[fig6.10-thesis]",
    "tests/test_scenarios.py::test_intervention_brings_the_thesis_verdict_back[fig6.16-thesis_code_conditioned]",
    "tests/test_scenarios.py::test_intervention_brings_the_thesis_verdict_back[fig6.30-fe_listing]",
    "tests/test_scenarios.py::test_intervention_brings_the_thesis_verdict_back[fig6.26-listing]",
    "tests/test_sensitivity.py::test_cli_sensitivity",
    "tests/test_sensitivity.py::test_onset_speed_sensitivity_matches_the_closed_form",
    "tests/test_sensitivity.py::test_sync_amplitude_and_its_derivative_match_the_harmonic_response",
    "tests/test_stability_maps.py::test_onset_sensitivity_vs_finite_difference_hub",
    "tests/test_sweep.py::test_batch_size_does_not_change_results",
    "tests/test_tuning.py::test_cli_tune_json_units_and_errors",
    "tests/test_tuning.py::test_cli_tune_observer_poles_feed_back_into_simulate",
    "tests/test_tuning.py::test_discretisation_check_refines_the_step",
    "tests/test_tuning.py::test_etdrk4_gradient_agrees_with_the_gradient_through_diffrax",
    "tests/test_tuning.py::test_gradient_hub_observer_poles_vs_central_difference",
    "tests/test_tuning.py::test_grid_start_and_cli_scan",
    "tests/test_tuning.py::test_horizon_continuation_equals_successive_tunes",
    "tests/test_tuning.py::test_summarize_agrees_with_scipy",
    "tests/test_tuning.py::test_tune_lowers_the_loss_checked_by_scipy",
    "tests/test_verdict_status.py::test_nan_clearance_is_nonfinite_in_simulate",
    "tests/test_verdict_status.py::test_nan_parameters_are_nonfinite[dG]",
    "tests/test_verdict_status.py::test_normal_scenarios_are_not_step_unstable[fig6.1-thesis]",
    "tests/test_verdict_status.py::test_normal_scenarios_are_not_step_unstable[fig6.14-thesis_code]",
    "tests/test_verdict_status.py::test_normal_scenarios_are_not_step_unstable[fig6.17-thesis_code_conditioned]",
    "tests/test_verdict_status.py::test_printed_observer_first_step_is_unresolved",
    "tests/test_verdict_status.py::test_solver_that_gives_up_is_undetermined",
    "tests/test_verdict_status.py::test_sweep_keeps_status_and_suggested_step",
    "tests/test_ucs.py::test_cli_ucs_json_and_plot",
    "tests/test_ucs.py::test_cli_level1_json_and_plot",
    "tests/test_ucs.py::test_map_is_differentiable",
    "tests/test_identify.py::test_estimates_within_three_sigma_and_standard_errors_vs_scipy_gauss_newton",
    "tests/test_identify.py::test_coverage_of_the_95_percent_intervals_over_seeds",
    "tests/test_identify.py::test_cli_json_and_residual_plot",
    "tests/test_identify.py::test_a_parameter_the_records_do_not_feel_is_unidentifiable",
    "tests/test_identify.py::test_initial_displacements_estimated_with_the_parameters",
    "tests/test_identify.py::test_two_parameters_entering_as_one_sum_are_one_direction",
    "tests/test_identify.py::test_records_of_unequal_length_and_gauss_newton",
)
"""The long tier: tests that each take 5 s or more on a 2-core CPU (mostly XLA compilation of
their own programs) and that repeat a reference a quicker test of the default tier also checks,
or exercise plumbing at full size. The default run (``python -m pytest -q -n 2``) skips them;
``python -m pytest -q -n 2 -m slow`` runs them (docs/tests.md)."""


_TESTS = os.path.dirname(os.path.abspath(__file__))
_COLLECTED: set = set()
"""Node ids of every test collected in this process, before any selection (-k, -m, --lf)."""
_SKIPPED_FILES: set = set()
"""Test files skipped as a whole at collection (``pytest.importorskip``: test_ross.py without ROSS)."""


def pytest_itemcollected(item):
    _COLLECTED.update((item.nodeid, item.nodeid.split("[")[0]))


def pytest_collectreport(report):
    if report.skipped:
        _SKIPPED_FILES.add(report.nodeid.split("::")[0])


def _whole_directory(config) -> bool:
    """Whether this run collects all of tests/ (no file, test or other folder named; not
    ``--lf``, which leaves files without failures uncollected)."""
    if config.getoption("lf", False):
        return False
    args = config.args or [_TESTS]
    return all(os.path.abspath(os.path.join(str(config.invocation_params.dir), a)) == _TESTS for a in args)


def pytest_collection_modifyitems(config, items):
    """Mark the :data:`LONG_CHECKS` (node ids, or a test function's id without its parameters) slow.

    Where the whole tests/ directory is collected, a listed id that names no collected test (a
    test renamed or removed) is a usage error: otherwise a renamed slow test would silently run
    in the default tier. Ids in a file skipped as a whole (test_ross.py without ROSS) are exempt."""
    for item in items:
        if item.nodeid in LONG_CHECKS or item.nodeid.split("[")[0] in LONG_CHECKS:
            item.add_marker(pytest.mark.slow)
    if _whole_directory(config):
        dead = [n for n in LONG_CHECKS if n not in _COLLECTED and n.split("::")[0] not in _SKIPPED_FILES]
        if dead:
            raise pytest.UsageError(f"tests/conftest.py LONG_CHECKS names {len(dead)} test(s) that do not exist: "
                                    + ", ".join(dead))


@pytest.fixture(scope="session")
def sim():
    """One jitted simulate shared by the tests (compiles once per loop structure)."""
    return jax.jit(rotorjax.simulate, static_argnums=(2, 3))
