"""Every ``label`` of the paper, mapped to the code that implements it and the test checking it.

``LABELS`` is keyed by the paper's label.  Each entry gives

* ``what``: one line on what the label is in the paper;
* ``code``: dotted names of the functions, classes or methods implementing it (resolved by
  import when the site is built: a name that does not exist fails the build);
* ``tests``: ``tests/test_x.py::test_name`` of the tests that check it against an independent
  computation (checked to exist by parsing the test file).

Errata are not listed here: they come from ``dosctl.errata()`` (its ``label`` column) when the
page is built.  The labels of the tex are committed in ``paper_labels.txt`` (one per line:
label, then ``active`` or ``commented`` when the label only occurs in commented-out tex), so the
site builds without the tex; ``tests/test_docs_labels.py`` compares that list with the tex when
the tex is present.  A label of ``paper_labels.txt`` without an entry here fails the build.
"""

from __future__ import annotations

import ast
import importlib
import re
from pathlib import Path
from typing import Any

__all__ = [
    "LABELS",
    "check",
    "extract_labels",
    "read_label_list",
    "resolve",
    "test_exists",
]

_DESIGN = "tests/test_design.py::"
_IID = "tests/test_iid.py::"
_CI = "tests/test_cost_increase.py::"
_ERR = "tests/test_errata.py::"
_FIG = {
    "code": [
        "dosctl.paper.reproduce.run_reproduction",
        "dosctl.simulate",
        "dosctl.plot.trajectories",
        "dosctl.plot.cost_over_time",
    ],
    "tests": [
        "tests/test_reproduce.py::test_terminal_costs_table",
        "tests/test_closedloop.py::test_mc_cost_within_ci_of_exact",
        "tests/test_plot.py::test_trajectories_lines_bands_and_legend",
    ],
}

LABELS: dict[str, dict[str, Any]] = {
    "eq1": {
        "what": "plant model X_{k+1} = A X_k + B V_k U_k + W_k",
        "code": ["dosctl.NetworkedPlant", "dosctl.simulate"],
        "tests": [
            "tests/test_closedloop.py::test_mc_mean_and_covariance",
            "tests/test_closedloop.py::test_vectorised_equals_loop",
        ],
    },
    "eq2": {
        "what": "prediction model chi_k = Phi X_k + Gamma V_k Upsilon_k + Lambda Xi_k",
        "code": ["dosctl.model.design.prediction_matrices"],
        "tests": [_DESIGN + "test_prediction_matrices_match_rollout"],
    },
    "eq3": {
        "what": "information sets F_k (TCP-like) and G_k (UDP-like)",
        "code": ["dosctl.Protocol", "dosctl.MPCDesign.gain"],
        "tests": [_DESIGN + "test_laws_minimise_their_nominal_costs"],
    },
    "eq4": {
        "what": "the operator's expected horizon cost J*(I_k)",
        "code": ["dosctl.MPCDesign.expected_cost", "dosctl.MPCDesign.exact_expected_cost"],
        "tests": [
            _DESIGN + "test_exact_expected_cost_matches_enumeration",
            _DESIGN + "test_property_exact_cost_matches_enumeration",
        ],
    },
    "eq:Upsilon": {
        "what": "the optimal law Upsilon* = -G^{-1} F X_k",
        "code": [
            "dosctl.MPCDesign.control_law",
            "dosctl.MPCDesign.gain",
            "dosctl.MPCDesign.feedback_gain",
        ],
        "tests": [
            _DESIGN + "test_laws_minimise_their_nominal_costs",
            _DESIGN + "test_feedback_gain_is_first_block",
        ],
    },
    "fig1": {
        "what": "diagram of the UDP-like protocol (no acknowledgement)",
        "code": ["dosctl.Protocol"],
        "tests": [_DESIGN + "test_udp_formula_is_exact_for_independent_channels"],
    },
    "fig2": {
        "what": "diagram of the TCP-like protocol (deliveries acknowledged)",
        "code": ["dosctl.Protocol"],
        "tests": [_DESIGN + "test_tcp_model_and_shared_channel_differ_from_exact"],
    },
    "big": {
        "what": "the stacked prediction matrices Phi, Gamma, Lambda",
        "code": ["dosctl.model.design.prediction_matrices"],
        "tests": [_DESIGN + "test_prediction_matrices_match_rollout"],
    },
    "eq5": {
        "what": "the attacker's information set A_k",
        "code": ["dosctl.iid_attack", "dosctl.nonstationary_attack"],
        "tests": [_IID + "test_shared_attack_is_the_grid_argmax"],
    },
    "eq6": {
        "what": "the attacker's max-min problem over the delivery means",
        "code": ["dosctl.MPCDesign.attack_quadratic", "dosctl.AttackQuadratic"],
        "tests": [_DESIGN + "test_attack_quadratic_equals_expected_cost"],
    },
    "eq8": {
        "what": "the attacker's expected prediction Phi X_k + Gamma Vbar^alpha Upsilon_k",
        "code": ["dosctl.MPCDesign.expected_cost", "dosctl.MPCDesign.attack_means"],
        "tests": [_DESIGN + "test_exact_expected_cost_matches_enumeration"],
    },
    "eq9a": {
        "what": "prediction error under TCP-like information (Lambda Xi_k)",
        "code": ["dosctl.MPCDesign.exact_expected_cost"],
        "tests": [_DESIGN + "test_tcp_model_and_shared_channel_differ_from_exact"],
    },
    "eq9b": {
        "what": "prediction error under UDP-like information",
        "code": ["dosctl.MPCDesign.exact_expected_cost"],
        "tests": [_DESIGN + "test_udp_formula_is_exact_for_independent_channels"],
    },
    "eq11": {
        "what": "the attacked expected cost, expanded",
        "code": ["dosctl.MPCDesign.expected_cost", "dosctl.MPCDesign.attack_quadratic"],
        "tests": [
            _DESIGN + "test_udp_formula_is_exact_for_independent_channels",
            _DESIGN + "test_attack_quadratic_equals_expected_cost",
        ],
    },
    "eq10": {
        "what": "the attacked expected cost before expansion",
        "code": ["dosctl.MPCDesign.attack_quadratic"],
        "tests": [_DESIGN + "test_attack_quadratic_equals_expected_cost"],
    },
    "eq:region": {
        "what": "the detection region C(M, L) and the running-mean test",
        "code": ["dosctl.DetectionRegion", "dosctl.RunningMeanMonitor", "dosctl.alarm_probability"],
        "tests": [
            "tests/test_detection.py::test_monitor_hand_computed_sequence",
            "tests/test_detection.py::test_dp_equals_brute_force",
            "tests/test_detection.py::test_dp_vs_monte_carlo",
        ],
    },
    "eq:UDP-opt": {
        "what": "the UDP-like attack problem: maximise the cost over the region",
        "code": ["dosctl.iid_attack", "dosctl.nonstationary_attack"],
        "tests": [
            _IID + "test_independent_attack_vs_brute_force_m2",
            "tests/test_nonstationary.py::test_independent_equals_enumeration",
        ],
    },
    "eq:basic": {
        "what": "the UDP-like attacked cost in closed form",
        "code": ["dosctl.MPCDesign.expected_cost"],
        "tests": [_DESIGN + "test_udp_formula_is_exact_for_independent_channels"],
    },
    "eq:f-UDP": {
        "what": "the UDP-like attack term f(alpha) on a shared channel",
        "code": [
            "dosctl.attacks.iid.f_udp",
            "dosctl.attacks.iid.scalar_attack_term",
            "dosctl.plot.attack_terms",
        ],
        "tests": [_IID + "test_attack_term_is_cost_minus_constant"],
    },
    "lem2": {
        "what": "f convex or linear: the maximum is on the boundary of C(mu, eps)",
        "code": ["dosctl.iid_attack"],
        "tests": [_IID + "test_lem2_convex_or_linear_max_on_the_boundary"],
    },
    "lem5": {
        "what": "f concave: the maximum is among the bounds and alpha_max",
        "code": ["dosctl.iid_attack", "dosctl.attacks.iid.alpha_max"],
        "tests": [_IID + "test_lem5_concave_max_among_candidates"],
    },
    "eq:concave_sol": {
        "what": "the candidate set of the concave case",
        "code": ["dosctl.iid_attack", "dosctl.IIDAttack"],
        "tests": [
            _IID + "test_concave_interior_optimum_is_alpha_max",
            _IID + "test_concave_alpha_max_outside_region_gives_nearest_bound",
        ],
    },
    "eq:firstderiv": {
        "what": "f'(alpha)",
        "code": ["dosctl.attacks.iid.ScalarAttackTerm.derivative"],
        "tests": [_IID + "test_derivatives_vs_finite_differences"],
    },
    "eq:secondderiv": {
        "what": "f''(alpha) and the curvature test",
        "code": [
            "dosctl.attacks.iid.ScalarAttackTerm.second_derivative",
            "dosctl.attacks.iid.curvature",
        ],
        "tests": [
            _IID + "test_derivatives_vs_finite_differences",
            _IID + "test_curvature_classes",
        ],
    },
    "eq:alpha_solve": {
        "what": "the stationarity condition f'(alpha) = 0",
        "code": ["dosctl.attacks.iid.ScalarAttackTerm.stationary_point"],
        "tests": [_IID + "test_alpha_max_maximises_concave_f"],
    },
    "eq24": {
        "what": "alpha_max, the maximiser of a concave f",
        "code": ["dosctl.attacks.iid.alpha_max", "dosctl.attacks.iid.ScalarAttackTerm.alpha_max"],
        "tests": [_IID + "test_alpha_max_maximises_concave_f"],
    },
    "lem1": {
        "what": "sign of f'(mu) and where the optimum lies",
        "code": ["dosctl.iid_attack"],
        "tests": [_IID + "test_lem1_corrected", _IID + "test_lem1_alpha_one_can_be_the_minimiser"],
    },
    "eq49": {
        "what": "f'(mu) in closed form (proof of Lemma 1)",
        "code": ["dosctl.attacks.iid.ScalarAttackTerm.derivative"],
        "tests": [_IID + "test_derivatives_vs_finite_differences", _ERR + "test_errata_is_live"],
    },
    "thm1": {
        "what": "the optimal IID attack, UDP-like",
        "code": ["dosctl.iid_attack", "dosctl.IIDAttack"],
        "tests": [
            _IID + "test_shared_attack_is_the_grid_argmax",
            _ERR + "test_theorems_print_values_not_argmax",
        ],
    },
    "eq:TCP-opt": {
        "what": "the TCP-like attack problem",
        "code": ["dosctl.iid_attack", "dosctl.nonstationary_attack"],
        "tests": [
            _IID + "test_independent_attack_vs_brute_force_m2",
            "tests/test_nonstationary.py::test_shared_equals_enumeration",
        ],
    },
    "eq28": {
        "what": "the TCP-like attacked cost before the law is substituted",
        "code": ["dosctl.MPCDesign.expected_cost"],
        "tests": [_DESIGN + "test_tcp_model_and_shared_channel_differ_from_exact"],
    },
    "eq:31": {
        "what": "the TCP-like attacked cost (a model: drops a variance term)",
        "code": ["dosctl.MPCDesign.expected_cost", "dosctl.MPCDesign.exact_expected_cost"],
        "tests": [_DESIGN + "test_tcp_model_and_shared_channel_differ_from_exact"],
    },
    "eq:g-TCP-alpha": {
        "what": "g for a matrix of means (commented out in the tex)",
        "code": ["dosctl.attacks.iid.g_tcp"],
        "tests": [_IID + "test_attack_term_is_cost_minus_constant"],
    },
    "eq:g-TCP": {
        "what": "the TCP-like attack term g(alpha)",
        "code": [
            "dosctl.attacks.iid.g_tcp",
            "dosctl.attacks.iid.scalar_attack_term",
            "dosctl.plot.attack_terms",
        ],
        "tests": [_IID + "test_attack_term_is_cost_minus_constant"],
    },
    "eq32": {
        "what": "g'(alpha)",
        "code": ["dosctl.attacks.iid.ScalarAttackTerm.derivative"],
        "tests": [_IID + "test_derivatives_vs_finite_differences"],
    },
    "eq:second-deriv-TCP": {
        "what": "g''(alpha)",
        "code": ["dosctl.attacks.iid.ScalarAttackTerm.second_derivative"],
        "tests": [_IID + "test_derivatives_vs_finite_differences"],
    },
    "lem4": {
        "what": "g is convex (reachable pair, Omega > 0)",
        "code": ["dosctl.attacks.iid.curvature"],
        "tests": [_IID + "test_lem4_tcp_convex"],
    },
    "thm2": {
        "what": "the optimal IID attack, TCP-like (and alpha_min)",
        "code": ["dosctl.iid_attack", "dosctl.attacks.iid.alpha_min"],
        "tests": [
            _IID + "test_alpha_min_minimises_g",
            _ERR + "test_theorems_print_values_not_argmax",
        ],
    },
    "eq:g1": {
        "what": "g(1) and g(0): when a perfect channel is the best attack",
        "code": [
            "dosctl.attacks.iid.g_tcp",
            "dosctl.attacks.cost_increase.perfect_channel_condition",
            "dosctl.cost_increase_table",
        ],
        "tests": [_CI + "test_perfect_channel_condition_is_exact"],
    },
    "fig3": {"what": "Fig. 3: TCP-like, shared channel M = 0.7, eps = 0.1", **_FIG},
    "eq39": {
        "what": "cost increase of the open-loop attack (alpha = 0)",
        "code": ["dosctl.attacks.cost_increase.open_loop_increase", "dosctl.cost_increase_table"],
        "tests": [_CI + "test_open_loop_and_perfect_channel_increase"],
    },
    "fig3a": {"what": "Fig. 3a: UDP-like, shared channel M = 0.7, eps = 0.1", **_FIG},
    "eq44": {
        "what": "when the perfect channel beats the open loop (UDP-like)",
        "code": ["dosctl.attacks.cost_increase.perfect_channel_beats_open_loop"],
        "tests": [
            _CI + "test_eq44_corrected_witness_on_the_paper_plant",
            _CI + "test_beats_open_loop_any_diagonal_channel",
        ],
    },
    "fig4": {"what": "Fig. 4: TCP-like, independent channels M = diag(0.7, 0.01)", **_FIG},
    "fig4a": {"what": "Fig. 4a: UDP-like, independent channels M = diag(0.7, 0.01)", **_FIG},
}


# ------------------------------------------------------------------------------ checking
_LABEL_RE = re.compile(r"\\label\{([^}]*)\}")


def extract_labels(tex: str) -> list[tuple[str, str]]:
    """Labels of a tex source in order of first occurrence, each ``active`` or ``commented``.

    A label is ``commented`` when every occurrence sits after a ``%`` on its line.
    """
    seen: dict[str, str] = {}
    for line in tex.splitlines():
        m = re.search(r"(?<!\\)%", line)
        code, comment = (line, "") if m is None else (line[: m.start()], line[m.start() :])
        for name in _LABEL_RE.findall(code):
            seen[name] = "active"
        for name in _LABEL_RE.findall(comment):
            seen.setdefault(name, "commented")
    return list(seen.items())


def read_label_list(path: Path | None = None) -> list[tuple[str, str]]:
    """The committed label list ``paper_labels.txt`` (label, status)."""
    path = path or Path(__file__).with_name("paper_labels.txt")
    out = []
    for line in path.read_text(encoding="utf-8").splitlines():
        if line.strip() and not line.startswith("#"):
            name, status = line.split()
            out.append((name, status))
    return out


def resolve(dotted: str) -> Any:
    """Import the longest importable module prefix of ``dotted``, then get the attributes."""
    parts = dotted.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj: Any = importlib.import_module(".".join(parts[:i]))
        except ModuleNotFoundError:
            continue
        for attr in parts[i:]:
            obj = getattr(obj, attr)  # AttributeError: the name does not exist
        return obj
    raise ModuleNotFoundError(f"no module in {dotted!r}")


def test_exists(ref: str, root: Path) -> bool:
    """Whether ``tests/test_x.py::test_name`` names a test function (parsed, not imported)."""
    path, _, name = ref.partition("::")
    file = root / path
    if not name or not file.is_file():
        return False
    tree = ast.parse(file.read_text(encoding="utf-8"))
    names = {
        n.name
        for n in ast.walk(tree)
        if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))
    }
    return name in names


def check(root: Path) -> list[str]:
    """Every problem of the mapping: missing labels, unknown labels, bad names, bad tests."""
    problems = []
    labels = [name for name, _ in read_label_list()]
    for name in labels:
        if name not in LABELS:
            problems.append(f"label {name!r} of the paper has no entry in docs/paper_labels.py")
    for name, entry in LABELS.items():
        if name not in labels:
            problems.append(f"entry {name!r} is not a label of the paper")
        if not entry.get("code") or not entry.get("tests"):
            problems.append(f"entry {name!r} needs at least one code name and one test")
        for dotted in entry.get("code", []):
            try:
                resolve(dotted)
            except (ImportError, AttributeError) as exc:
                problems.append(f"{name}: code name {dotted!r} does not exist ({exc})")
        for ref in entry.get("tests", []):
            if not test_exists(ref, root):
                problems.append(f"{name}: test {ref!r} does not exist")
    return problems
