"""Test configuration: deterministic property tests, and the ``slow`` marker set in one place.

Property tests draw the same examples on every run (CI is deterministic).

``uv run pytest -m "not slow"`` is a developer's quick run; ``uv run pytest`` (CI) runs
everything, notebooks included, in two worker processes (``-n 2 --dist loadfile`` in
``pyproject.toml``: one file or notebook per worker, so module fixtures run once and cells
stay in order).  The slow tests are marked here, not in their files, chosen
from measured durations (``uv run pytest tests --durations=0``): every notebook, the files
whose module fixtures run a whole reproduction (:data:`SLOW_FILES`), and each test that took a
second or more (:data:`SLOW_TESTS`, node ids without parameters, so every parametrisation of
a listed test is slow).  ``tests/test_slow_marks.py`` checks that every listed file and test
still exists.
"""

from __future__ import annotations

import pytest
from hypothesis import settings

settings.register_profile("dosctl", derandomize=True, print_blob=True)
settings.load_profile("dosctl")

#: Test files marked slow as a whole (their module fixtures run a reproduction).
SLOW_FILES: frozenset[str] = frozenset({
    "tests/test_reproduce.py",
    "tests/test_reproduce_any_system.py",
    "tests/test_reproduce_readings.py",
})

#: Tests marked slow, ``file::function`` (every parametrisation).
SLOW_TESTS: frozenset[str] = frozenset({
    "tests/test_attacks.py::test_nonstationary_name_is_the_receding_policy",
    "tests/test_boxqp.py::test_branch_and_bound_vertex_problems",
    "tests/test_boxqp.py::test_deterministic",
    "tests/test_boxqp.py::test_equals_enumeration_random",
    "tests/test_boxqp.py::test_mixed_spatial_vertex_branch_and_bound",
    "tests/test_boxqp.py::test_property_matches_enumeration",
    "tests/test_boxqp_lagrangian.py::test_peer_reference_agrees",
    "tests/test_boxqp_shor.py::test_node_and_complementary_bounds_are_above_the_enumerated_node_maximum",
    "tests/test_boxqp_shor.py::test_rlt_bound_is_above_the_enumerated_maximum",
    "tests/test_boxqp_shor.py::test_searches_past_the_rlt_trigger_match_enumeration_and_cut_short_runs_stay_valid",
    "tests/test_budgeted_attack.py::test_budget_one_is_the_unconstrained_optimum",
    "tests/test_budgeted_attack.py::test_gradient_moves_equal_the_direct_moves",
    "tests/test_budgeted_attack.py::test_iid_against_brute_force",
    "tests/test_budgeted_attack.py::test_monte_carlo_monitor_finds_the_feasible_band",
    "tests/test_budgeted_attack.py::test_never_exceeds_budget_exact",
    "tests/test_budgeted_attack.py::test_schedule_family_never_exceeds_budget",
    "tests/test_cli.py::test_benchmarks_help",
    "tests/test_cli_defend.py::test_end_to_end",
    "tests/test_closedloop.py::test_critical_delivery_meets_schenato_bound",
    "tests/test_closedloop.py::test_mc_mean_and_covariance",
    "tests/test_defender.py::test_calibrated_thresholds_meet_their_target",
    "tests/test_defender.py::test_frontier_is_reproducible_from_a_seed",
    "tests/test_defender.py::test_schedule_search_is_reported_as_not_optimised_on_a_monte_carlo_monitor",
    "tests/test_docs_labels.py::test_check_catches_missing_and_bad_entries",
    "tests/test_docs_labels.py::test_every_label_has_a_resolvable_entry",
    "tests/test_fit_study.py::test_receding_check_agrees_with_the_mean_path",
    "tests/test_interruptions.py::test_killed_sweep_leaves_no_worker",
    "tests/test_lazy_import.py::test_every_public_name_resolves_lazily_to_the_object_of_its_defining_module",
    "tests/test_lazy_import.py::test_first_use_imports_the_name_and_what_it_needs",
    "tests/test_lazy_import.py::test_import_of_the_boxqp_solver_loads_neither_control_nor_pandas",
    "tests/test_lazy_import.py::test_import_of_the_errors_and_the_monitors_loads_no_heavy_module",
    "tests/test_lazy_import.py::test_named_attacks_known_to_simulate_without_importing_the_attacks",
    "tests/test_lazy_import.py::test_plot_is_the_submodule_and_sweep_stays_the_function",
    "tests/test_lazy_import.py::test_star_import_and_named_import",
    "tests/test_monitor_gradients.py::test_gradient_equals_end_differences_and_finite_differences",
    "tests/test_monitors.py::test_calibrated_threshold_meets_target_exactly",
    "tests/test_monitors.py::test_exact_equals_brute_force",
    "tests/test_monitors.py::test_update_equals_run",
    "tests/test_nonstationary.py::test_bracketed_grid_policy_equals_direct_solves",
    "tests/test_nonstationary.py::test_shared_equals_enumeration",
    "tests/test_nonstationary_readings.py::test_limiting_identities",
    "tests/test_nonstationary_readings.py::test_optimum_equals_enumeration",
    "tests/test_paper_notebook.py::test_show_prints_the_table",
    "tests/test_plot.py::test_reproduce_figures_any_channel_name",
    "tests/test_plot.py::test_schedule_heatmap",
    "tests/test_plot.py::test_trajectories_lines_bands_and_legend",
    "tests/test_plot.py::test_trajectories_one_state_title_fits",
    "tests/test_polytope_qp.py::test_cut_short_bound_is_valid",
    "tests/test_polytope_qp.py::test_equality_rows",
    "tests/test_polytope_qp.py::test_matches_enumeration",
    "tests/test_polytope_qp.py::test_scip_agrees_on_a_polytope",
    "tests/test_polytope_qp.py::test_without_rows_is_the_box_solver",
    "tests/test_sweep.py::test_dask_local_cluster",
})


def _is_slow(item: pytest.Item) -> bool:
    path = item.nodeid.split("::", 1)[0]
    return (
        path.endswith(".ipynb")
        or path in SLOW_FILES
        or item.nodeid.split("[", 1)[0] in SLOW_TESTS
    )


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Mark the notebooks, :data:`SLOW_FILES` and :data:`SLOW_TESTS` as ``slow``."""
    for item in items:
        if _is_slow(item):
            item.add_marker(pytest.mark.slow)
