"""Non-stationary attacks under the three readings of the detection constraint (Section VI)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from dosctl import DetectionRegion
from dosctl.attacks.nonstationary import nonstationary_attack, reading_rows
from dosctl.boxqp import enumerate_polytope_qp
from dosctl.errors import InputError

from .helpers import random_design


def _reference(design: Any, protocol: str, x: Any, region: Any, constraint: str,
               burn_in: int) -> float:
    """Exact maximum by face enumeration in the schedule variables (independent of the solver,
    which works in cumulative variables): rows written out from the definitions."""
    N, m = design.horizon, design.plant.m
    q = design.attack_quadratic(protocol, x)
    H, c = q.H, q.c
    lo, hi = (np.asarray(v, dtype=float) for v in region.bounds)
    ch = lo.shape[0]
    if design.plant.shared_channel:
        E = np.kron(np.eye(N), np.ones((m, 1)))
        H, c = E.T @ H @ E, E.T @ c
    rows, rhs = [], []
    js = range(burn_in + 1, N + 1) if constraint == "running-mean" else [N]
    for j in js:
        for i in range(ch):
            row = np.zeros(N * ch)
            for k in range(j):
                row[k * ch + i] = 1.0 / j  # the running mean of channel i after j steps
            rows += [row, -row]
            rhs += [hi[i], -lo[i]]
    n = N * ch
    ref = enumerate_polytope_qp(H, c, np.zeros(n), np.ones(n), np.array(rows), np.array(rhs))
    return ref.value + float(q.const)


def _check_feasible(att: Any, region: Any, constraint: str, burn_in: int) -> None:
    lo, hi = region.bounds
    a = att.delivery if not att.shared else att.delivery[:, :1]
    assert np.all(a >= -1e-12) and np.all(a <= 1 + 1e-12)
    N = a.shape[0]
    mean = np.cumsum(a, axis=0) / np.arange(1, N + 1)[:, None]
    js = range(burn_in + 1, N + 1) if constraint == "running-mean" else [N]
    for j in js:
        assert np.all(mean[j - 1] >= lo - 1e-8) and np.all(mean[j - 1] <= hi + 1e-8)


@pytest.mark.parametrize("shared", [True, False])
@pytest.mark.parametrize("protocol", ["udp", "tcp"])
@pytest.mark.parametrize(("constraint", "burn_in"),
                         [("running-mean", 0), ("running-mean", 1), ("horizon-mean", 0)])
def test_optimum_equals_enumeration(shared: bool, protocol: str, constraint: str,
                                    burn_in: int) -> None:
    rng = np.random.default_rng([int(shared), len(protocol), len(constraint), burn_in])
    # independent channels: N = 2 (4 variables), and one N = 3 instance with burn-in 1, to
    # keep the active sets enumerated below about 60k
    wide = not shared and constraint == "running-mean" and burn_in == 1
    for _ in range(1 if wide else 2):
        N = int(rng.integers(3, 6)) if shared else (3 if wide else 2)
        d = random_design(rng, n=2, m=2, N=N, shared=shared)
        reg = DetectionRegion(d.plant.channel_delivery, float(rng.uniform(0.05, 0.3)))
        x = rng.normal(size=2)
        att = nonstationary_attack(d, protocol, x, reg, constraint=constraint, burn_in=burn_in)
        ref = _reference(d, protocol, x, reg, constraint, burn_in)
        assert att.certified
        assert att.expected_cost == pytest.approx(ref, rel=1e-6, abs=1e-8)
        assert att.upper_bound >= ref - 1e-8
        assert att.expected_cost == pytest.approx(
            d.expected_cost(protocol, x, attack=att.delivery), rel=1e-10, abs=1e-10)
        _check_feasible(att, reg, constraint, burn_in)
        assert att.constraint == constraint and att.burn_in == burn_in


@pytest.mark.parametrize("shared", [True, False])
def test_tolerance_is_relative_to_the_cost(shared: bool) -> None:
    # the solver's tolerance is relative to the cost the user reads (attack term plus const),
    # here looser than the attack term's: at tol 1e-2 the reported cost is within 1e-2 of the
    # enumerated optimum relative to the cost, and the bound stays above it
    rng = np.random.default_rng([7, int(shared)])
    for _ in range(3):
        d = random_design(rng, n=2, m=2, N=4 if shared else 2, shared=shared)
        reg = DetectionRegion(d.plant.channel_delivery, float(rng.uniform(0.05, 0.3)))
        x = rng.normal(size=2)
        att = nonstationary_attack(d, "udp", x, reg, constraint="running-mean", tol=1e-2)
        ref = _reference(d, "udp", x, reg, "running-mean", 0)
        allowed = 1e-2 * max(1.0, abs(att.expected_cost))
        assert att.certified and att.gap <= allowed
        assert att.upper_bound >= ref - 1e-8
        assert att.expected_cost >= ref - allowed - 1e-9
        _check_feasible(att, reg, "running-mean", 0)


@pytest.mark.parametrize("shared", [True, False])
def test_limiting_identities(shared: bool) -> None:
    rng = np.random.default_rng(21 + int(shared))
    for protocol in ("udp", "tcp"):
        N = 4
        d = random_design(rng, n=2, m=2, N=N, shared=shared)
        mu = d.plant.channel_delivery
        reg = DetectionRegion(mu, 0.15)
        x = rng.normal(size=2)

        def value(con: str, b: int = 0, design: Any = d, p: str = protocol, xs: Any = x,
                  region: Any = reg) -> float:
            a = nonstationary_attack(design, p, xs, region, constraint=con, burn_in=b)
            assert a.certified
            return a.expected_cost

        per, rm0, hm = value("per-step"), value("running-mean"), value("horizon-mean")
        rms = [value("running-mean", b) for b in range(N + 2)]
        # nested feasible sets: per-step inside running-mean inside horizon-mean
        assert per <= rm0 + 1e-8 and rm0 <= hm + 1e-8
        # more burn-in, fewer rows: never lower
        assert all(rms[i] <= rms[i + 1] + 1e-8 for i in range(len(rms) - 1))
        # burn_in = N - 1 leaves the last step only: the horizon mean
        assert rms[N - 1] == pytest.approx(hm, rel=1e-7)
        # burn_in >= N: no rows, the whole box [0, 1] = per-step with a region covering it
        wide = nonstationary_attack(d, protocol, x, DetectionRegion(mu, 1.0))
        assert wide.certified
        assert rms[N] == pytest.approx(wide.expected_cost, rel=1e-7)
        assert rms[N + 1] == pytest.approx(wide.expected_cost, rel=1e-7)
        # N = 1: every reading is per-step
        d1 = random_design(rng, n=2, m=2, N=1, shared=shared)
        reg1 = DetectionRegion(d1.plant.channel_delivery, 0.15)
        vals = [nonstationary_attack(d1, protocol, x, reg1, constraint=con).expected_cost
                for con in ("per-step", "running-mean", "horizon-mean")]
        assert vals[1] == pytest.approx(vals[0], rel=1e-7)
        assert vals[2] == pytest.approx(vals[0], rel=1e-7)


def test_per_step_default_unchanged() -> None:
    rng = np.random.default_rng(3)
    d = random_design(rng, n=2, m=2, N=3)
    reg = DetectionRegion(d.plant.channel_delivery, 0.2)
    x = rng.normal(size=2)
    a = nonstationary_attack(d, "udp", x, reg)
    b = nonstationary_attack(d, "udp", x, reg, constraint="per-step", burn_in=0)
    assert np.array_equal(a.delivery, b.delivery) and a.value == b.value
    assert a.constraint == "per-step" and a.burn_in == 0
    row = b.to_pandas().iloc[0]
    assert row["constraint"] == "per-step" and row["burn_in"] == 0


def test_reading_rows_by_hand() -> None:
    """Rows of the open-loop readings, N = 3, shared channel, lo = 0.6, hi = 0.8."""
    reg = DetectionRegion(0.7, 0.1)
    A, b = reading_rows("running-mean", reg, 3, burn_in=1)
    # j = 2: a1 + a2 <= 1.6, -(a1 + a2) <= -1.2; j = 3: a1 + a2 + a3 <= 2.4, ... >= 1.8
    assert np.allclose(A, [[1, 1, 0], [-1, -1, 0], [1, 1, 1], [-1, -1, -1]])
    assert np.allclose(b, [1.6, -1.2, 2.4, -1.8])
    A, b = reading_rows("horizon-mean", reg, 3)
    assert np.allclose(A, [[1, 1, 1], [-1, -1, -1]]) and np.allclose(b, [2.4, -1.8])
    A, b = reading_rows("per-step", reg, 3)
    assert A.shape == (0, 3)
    # independent channels: one row pair per channel, time-major variables
    A, b = reading_rows("horizon-mean", DetectionRegion([0.7, 0.3], 0.1), 2)
    assert np.allclose(A, [[1, 0, 1, 0], [-1, 0, -1, 0], [0, 1, 0, 1], [0, -1, 0, -1]])
    assert np.allclose(b, [1.6, -1.2, 0.8, -0.4])


def test_scip_on_a_reading() -> None:
    scip = pytest.importorskip("pyscipopt")
    rng = np.random.default_rng(31)
    d = random_design(rng, n=2, m=2, N=4, shared=True)
    reg = DetectionRegion(d.plant.channel_delivery, 0.15)
    x = rng.normal(size=2)
    att = nonstationary_attack(d, "udp", x, reg, constraint="running-mean", burn_in=1)
    q = d.attack_quadratic("udp", x)
    E = np.kron(np.eye(4), np.ones((2, 1)))
    H, c = E.T @ q.H @ E, E.T @ q.c
    A, b = reading_rows("running-mean", reg, 4, burn_in=1)
    model = scip.Model()
    model.hideOutput()
    a = [model.addVar(lb=0.0, ub=1.0, name=f"a{i}") for i in range(4)]
    t = model.addVar(lb=None, ub=None, name="t")
    for r in range(A.shape[0]):
        model.addCons(scip.quicksum(float(A[r, i]) * a[i] for i in range(4)) <= float(b[r]))
    model.addCons(t <= scip.quicksum(float(H[i, j]) * a[i] * a[j] for i in range(4)
                                     for j in range(4)) + scip.quicksum(
        float(c[i]) * a[i] for i in range(4)))
    model.setObjective(t, "maximize")
    model.optimize()
    assert att.certified
    assert att.value == pytest.approx(model.getObjVal(), rel=1e-5, abs=1e-6)


def test_bad_readings() -> None:
    rng = np.random.default_rng(4)
    d = random_design(rng, n=2, m=2, N=3)
    reg = DetectionRegion(d.plant.channel_delivery, 0.2)
    with pytest.raises(InputError, match="constraint must be one of"):
        nonstationary_attack(d, "udp", None, reg, constraint="mean")
    with pytest.raises(InputError, match="burn_in applies only to constraint='running-mean'"):
        nonstationary_attack(d, "udp", None, reg, burn_in=2)
    with pytest.raises(InputError, match="burn_in applies only"):
        nonstationary_attack(d, "udp", None, reg, constraint="horizon-mean", burn_in=1)
    with pytest.raises(InputError, match="burn_in must be an integer >= 0"):
        nonstationary_attack(d, "udp", None, reg, constraint="running-mean", burn_in=-1)
    with pytest.raises(InputError, match="burn_in must be an integer"):
        nonstationary_attack(d, "udp", None, reg, constraint="running-mean", burn_in=1.5)
