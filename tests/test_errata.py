"""The errata table: every row computed live, printed forms fail exactly where claimed."""

from __future__ import annotations

import numpy as np
import pytest

from dosctl import InputError, load_system
from dosctl.attacks.iid import alpha_max, alpha_min, curvature, iid_attack, scalar_attack_term
from dosctl.paper.errata import FIXTURES, errata, fixture_design, paper_variant, printed

from .helpers import random_design

COLUMNS = [
    "label",
    "status",
    "as printed",
    "corrected",
    "witness",
    "printed fails on witness",
    "instance",
]
ERRATA = {
    "eq:f-UDP, eq:g-TCP, eq:31, eq24 (independent nominal channels)",
    "thm1",
    "lem5 (eq:concave_sol)",
    "lem1",
    "alpha_min (after thm2)",
    "thm2",
    "eq:g1 (alpha*=1 condition), Sec. V-B",
    "Sec. IV-B (nu_bar > I/2 => attack 0)",
    "lem4 (proof)",
    "Sec. V-A E[J^0_A] (unlabelled)",
    "eq39",
    "Sec. V-B alpha*->0",
    "Sec. V-A alpha*=1 increase (unlabelled)",
    "eq44",
    "Sec. V-A alpha_max increase (unlabelled)",
}
HOLDS = {
    "eq:f-UDP",
    "eq:firstderiv",
    "eq:secondderiv",
    "eq24",
    "lem2",
    "eq49",
    "eq:g-TCP",
    "eq32",
    "eq:second-deriv-TCP",
    "eq:g1",
    "Sec. V-A E[J^1] (unlabelled)",
    "Sec. V-B alpha*=1 increase (unlabelled)",
}


@pytest.fixture(scope="module")
def table():
    return errata()


def test_columns_and_rows(table):
    assert list(table.columns) == COLUMNS
    labels = set(table["label"])
    assert ERRATA | HOLDS <= labels
    assert table["label"].is_unique
    for _, r in table.iterrows():
        assert r["witness"] and any(ch.isdigit() for ch in r["witness"])


def test_errata_fail_and_holds_hold(table):
    by = table.set_index("label")
    for label in ERRATA:
        assert by.loc[label, "status"] == "erratum", label
        assert bool(by.loc[label, "printed fails on witness"]), label
    for label in HOLDS:
        assert by.loc[label, "status"] == "holds", label
        assert not bool(by.loc[label, "printed fails on witness"]), label


def test_fixtures_are_in_their_regime():
    d, x = fixture_design("concave-udp")
    assert curvature(d, "udp", x) == "concave"
    am = alpha_max(d, x)
    assert am is not None and 0 < am < float(d.plant.delivery[0]) - 0.5
    dt, xt = fixture_design("tcp-independent-above-half")
    assert np.all(dt.plant.delivery > 0.5)
    assert scalar_attack_term(dt, "tcp", xt).value(1.0) > 0
    with pytest.raises(InputError, match="name"):
        fixture_design("nope")
    assert set(FIXTURES) == {"concave-udp", "tcp-independent-above-half"}


def test_printed_alpha_min_uses_the_wrong_gain():
    d = load_system().designs["shared"]
    x = d.plant.x_mean
    p = printed(d, "tcp", x)
    q = d.attack_quadratic("tcp", x)
    grid = np.linspace(0, 1, 10001)
    argmin = grid[np.argmin(q.H.sum() * grid**2 + q.c.sum() * grid)]
    assert alpha_min(d, x) == pytest.approx(argmin, abs=1e-4)
    assert abs(p.alpha_min() - argmin) > 0.05


def test_printed_alpha_max_increase_sign():
    d, x = fixture_design("concave-udp")
    p = printed(d, "udp", x)
    am = alpha_max(d, x)
    direct = d.expected_cost("udp", x, am) - d.expected_cost("udp", x)
    t = scalar_attack_term(d, "udp", x)
    # the printed term is exactly the negative of f(alpha_max) (sign error)
    printed_f = p.alpha_max_increase() - p.open_loop()
    assert printed_f == pytest.approx(-float(t.value(am)), rel=1e-9)
    assert p.alpha_max_increase() != pytest.approx(direct, rel=1e-3)


def test_theorems_print_values_not_argmax():
    cfg = load_system()
    d = cfg.designs["shared"]
    x = d.plant.x_mean
    region = cfg.region("shared")
    for proto in ("udp", "tcp"):
        att = iid_attack(d, proto, x, region)
        lo, hi = (float(b[0]) for b in region.bounds)
        p = printed(d, proto, x)
        term = p.f if proto == "udp" else p.g
        printed_star = max(term(lo), term(hi))
        assert lo <= att.delivery <= hi
        assert not lo <= printed_star <= hi  # a value of f, not a point of C


def test_printed_forms_hold_on_scalar_channels_only():
    rng = np.random.default_rng(3)
    for shared in (True, False):
        d = random_design(rng, n=2, m=2, N=3, shared=shared)
        x = rng.normal(size=2)
        p = printed(d, "udp", x)
        direct = d.expected_cost("udp", x, 0.4) - d.attack_quadratic("udp", x).const
        if shared:
            assert p.f(0.4) == pytest.approx(direct, rel=1e-9)
        else:
            assert p.f(0.4) != pytest.approx(direct, rel=1e-6)


def test_errata_on_a_given_design_and_state():
    d = paper_variant(0.4)
    t = errata(d, [1.0, -0.5])
    assert list(t.columns) == COLUMNS
    row = t.set_index("label").loc["eq:f-UDP"]
    assert row["instance"] == "given design" and "x=[ 1. , -0.5]" in row["witness"]
    # an independent-channel design serves the independent rows
    rng = np.random.default_rng(11)
    di = random_design(rng, n=2, m=2, N=3)
    ti = errata(di, rng.normal(size=2)).set_index("label")
    assert ti.loc["eq39", "instance"].startswith("given design")
    assert bool(ti.loc["eq39", "printed fails on witness"])
    with pytest.raises(InputError, match="nonzero"):
        errata(d, [0.0, 0.0])
    with pytest.raises(InputError, match="design"):
        errata("paper")


def test_errata_is_live():
    # witnesses change with the instance: they are computed, not stored
    a = errata().set_index("label").loc["eq:f-UDP", "witness"]
    b = errata(paper_variant(0.3)).set_index("label").loc["eq:f-UDP", "witness"]
    assert a != b


def test_one_check_per_row_named_by_its_label(table):
    from dosctl.paper.errata import CHECKS

    assert [c.label for c in CHECKS] == list(table["label"])


def test_fixtures_are_the_search_draws_at_their_seeds():
    from dosctl.paper.fixtures import search_system

    for f in FIXTURES.values():
        A, B = search_system(f["seed"])
        assert np.array_equal(A, np.array(f["A"])) and np.array_equal(B, np.array(f["B"]))
