"""The channel model (dosctl.model.channel), regions checked against it, and the parse-once entrances."""

from __future__ import annotations

import itertools
import pickle

import control
import numpy as np
import pytest

import dosctl
from dosctl import (
    Channel,
    DetectionRegion,
    DimensionError,
    InputError,
    MPCDesign,
    NetworkedPlant,
    ProbabilityError,
    ReachabilityError,
    RegionDimensionError,
    RegionError,
    check_region,
    iid_attack,
    nonstationary_attack,
    reachable_subsystem,
    simulate,
)
from dosctl._validate import as_float, as_float_array, as_seed

from .helpers import random_design

A2 = [[1.03, 0.005], [0.35, 0.5]]


def plant(delivery: object = 0.7, B: object = None) -> NetworkedPlant:
    Bm = np.eye(2) if B is None else np.asarray(B, dtype=float)
    sys = control.ss(A2, Bm, np.eye(2), np.zeros((2, Bm.shape[1])), True)
    return NetworkedPlant(sys, delivery, 0.01 * np.eye(2), x_mean=[1.0, 1.0])


def design(delivery: object = 0.7, N: int = 3) -> MPCDesign:
    return MPCDesign(plant(delivery), N, np.eye(2), np.eye(2), np.eye(2))


# ------------------------------------------------------------------------- Channel type
def test_constructors_repr_and_value_semantics() -> None:
    s = Channel.shared(0.7)
    assert s.is_shared and s.model == "shared" and s.inputs is None and s.dim == 1
    assert repr(s) == "Channel.shared(0.7)"
    b = s.bind(3)
    assert repr(b) == "Channel.shared(0.7, inputs=3)" and b.inputs == 3
    np.testing.assert_array_equal(b.nominal, [0.7, 0.7, 0.7])
    np.testing.assert_array_equal(b.M, 0.7 * np.eye(3))
    i = Channel.independent([0.7, 0.01])
    assert not i.is_shared and i.dim == 2 and i.inputs == 2
    assert repr(i) == "Channel.independent([0.7, 0.01])"
    assert i.spec == [0.7, 0.01] and s.spec == 0.7
    assert b == Channel.shared(0.7, inputs=3) and b != s and hash(b) == hash(s.bind(3))
    for ch in (s, b, i):
        assert pickle.loads(pickle.dumps(ch)) == ch
    with pytest.raises(AttributeError, match="immutable"):
        s._shared = False  # type: ignore[misc]
    assert Channel.coerce(0.5, 2) == Channel.shared(0.5, inputs=2)
    assert Channel.coerce([0.5, 0.6]) == Channel.independent([0.5, 0.6])
    assert Channel.coerce(i, 2) is i


def test_constructor_errors_name_the_argument() -> None:
    with pytest.raises(DimensionError, match="shared channel must be one float"):
        Channel.shared([0.5, 0.6])  # type: ignore[arg-type]
    with pytest.raises(DimensionError, match="independent channels must be a non-empty 1-D"):
        Channel.independent(0.5)  # type: ignore[arg-type]
    with pytest.raises(ProbabilityError, match=r"delivery must lie in \[0, 1\].*1.5"):
        Channel.independent([0.5, 1.5])
    with pytest.raises(InputError, match="delivery must be numeric.*string"):
        Channel.shared("0.5")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="inputs must be an integer >= 1"):
        Channel.shared(0.5, inputs=0)
    with pytest.raises(DimensionError, match="expected 3.*independent channels for 2"):
        Channel.independent([0.5, 0.6]).bind(3)


def test_table_forms_against_direct_construction() -> None:
    N, m = 4, 2
    ind = Channel.independent([0.7, 0.2])
    sh = Channel.shared(0.6, inputs=m)
    np.testing.assert_array_equal(ind.table(None, N), np.tile([0.7, 0.2], (N, 1)))
    np.testing.assert_array_equal(ind.table("nominal", N), np.tile([0.7, 0.2], (N, 1)))
    np.testing.assert_array_equal(sh.table(None, N), np.full((N, m), 0.6))
    np.testing.assert_array_equal(ind.table(0.3, N), np.full((N, m), 0.3))
    np.testing.assert_array_equal(ind.table([0.3, 0.4], N), [[0.3, 0.4]] * N)
    sched = np.arange(N * m).reshape(N, m) / 10.0
    np.testing.assert_array_equal(ind.table(sched, N), sched)
    np.testing.assert_array_equal(ind.table(sched.ravel(), N), sched)  # flat, time-major
    np.testing.assert_array_equal(ind.table(sched[:, :1], N), np.repeat(sched[:, :1], m, 1))
    per_step = np.array([0.1, 0.2, 0.3, 0.4])
    np.testing.assert_array_equal(sh.table(per_step, N), np.repeat(per_step[:, None], m, 1))
    np.testing.assert_array_equal(sh.table([0.5, 0.5], N), np.full((N, m), 0.5))
    np.testing.assert_array_equal(sh.table(np.repeat(per_step, m), N), sh.table(per_step, N))
    # a fresh array each time
    t = ind.table(None, N)
    t[0, 0] = 0.0
    assert ind.table(None, N)[0, 0] == 0.7


def test_table_errors() -> None:
    ind = Channel.independent([0.7, 0.2])
    sh = Channel.shared(0.6, inputs=2)
    with pytest.raises(InputError, match="one delivery mean per step on a shared channel"):
        sh.table([0.5, 0.6], 3)
    with pytest.raises(InputError, match="one delivery mean per step on a shared channel"):
        sh.table([[0.5, 0.6]] * 3, 3)
    with pytest.raises(DimensionError, match="delivery has the wrong length; expected 2"):
        ind.table([0.1, 0.2, 0.3], 4)
    with pytest.raises(DimensionError, match="per-step schedule of length steps=4; found length 3"):
        sh.table([0.1, 0.2, 0.3], 4)
    with pytest.raises(DimensionError, match=r"per-step schedule must have shape \(4, 2\)"):
        ind.table(np.ones((3, 2)), 4)
    with pytest.raises(ProbabilityError, match="attack must lie in"):
        ind.table(1.2, 4, name="attack")
    with pytest.raises(InputError, match="delivery must be None, 'nominal' or numeric"):
        ind.table("bogus", 4)
    with pytest.raises(InputError, match="delivery must be numeric"):
        ind.table(True, 4)
    with pytest.raises(DimensionError, match="must be stationary here"):
        ind.stationary(np.ones((3, 2)))


def _enumerated_second_moment(ch: Channel, table: np.ndarray) -> np.ndarray:
    """E[v v'] by enumerating every delivery outcome of the independent draws."""
    steps, m = table.shape
    draws = ch.draws(table)
    cols = draws.shape[1]
    k = steps * cols
    out = np.zeros((steps * m, steps * m))
    for bits in itertools.product((0, 1), repeat=k):
        b = np.array(bits, dtype=float).reshape(steps, cols)
        prob = float(np.prod(np.where(b == 1, draws, 1.0 - draws)))
        v = np.broadcast_to(b, (steps, m)).ravel() if cols == 1 else b.ravel()
        out += prob * np.outer(v, v)
    return out


@pytest.mark.parametrize("shared", [True, False])
def test_second_moment_equals_enumeration(shared: bool) -> None:
    rng = np.random.default_rng(4)
    m, steps = 3, 2
    if shared:
        ch = Channel.shared(0.5, inputs=m)
        table = np.repeat(rng.uniform(size=(steps, 1)), m, axis=1)
    else:
        ch = Channel.independent([0.5, 0.5, 0.5])
        table = rng.uniform(size=(steps, m))
    np.testing.assert_allclose(
        ch.second_moment(table.ravel()), _enumerated_second_moment(ch, table), atol=1e-14
    )


@pytest.mark.parametrize("shared", [True, False])
def test_exact_cost_uses_the_channel_second_moment(shared: bool) -> None:
    # exact expectation of the horizon cost by enumerating the deliveries (Upsilon* fixed)
    rng = np.random.default_rng(9)
    d = random_design(rng, n=2, m=2, N=2, shared=shared)
    x = rng.normal(size=2)
    a = d.attack_means(0.45 if shared else [0.3, 0.8])
    draws = d.plant.channel.draws(a)
    Y = d.control_law("udp", x)
    total = 0.0
    for bits in itertools.product((0, 1), repeat=draws.size):
        b = np.array(bits, dtype=float).reshape(draws.shape)
        prob = float(np.prod(np.where(b == 1, draws, 1.0 - draws)))
        v = np.broadcast_to(b, a.shape).ravel()
        chi = d.Phi @ x + d.Gamma @ (v * Y)
        cost = x @ d.Q @ x + chi @ d.Omega @ chi + (v * Y) @ d.Psi @ (v * Y)
        total += prob * cost
    total += float(np.trace(d.Delta_Lambda @ d.Sigma_Xi))
    assert d.exact_expected_cost("udp", x, a) == pytest.approx(total, rel=1e-10)


# ------------------------------------------------------------------------- plant
def test_plant_states_and_keeps_its_channel_model() -> None:
    s = plant(0.7)
    assert s.channel == Channel.shared(0.7, inputs=2) and s.shared_channel
    assert repr(s) == "NetworkedPlant(n=2, m=2, channel=Channel.shared(0.7, inputs=2))"
    i = plant([0.7, 0.01])
    assert repr(i) == "NetworkedPlant(n=2, m=2, channel=Channel.independent([0.7, 0.01]))"
    assert plant(Channel.shared(0.4)).channel == Channel.shared(0.4, inputs=2)
    assert plant(Channel.independent([0.4, 0.5])).channel == Channel.independent([0.4, 0.5])
    with pytest.raises(DimensionError, match="expected 2 .*shared channel for 3"):
        plant(Channel.shared(0.4, inputs=3))
    # with_delivery keeps the model
    assert s.with_delivery(0.5).channel == Channel.shared(0.5, inputs=2)
    with pytest.raises(InputError, match="one float on a shared-channel plant.*with_channel"):
        s.with_delivery([0.5, 0.6])
    i2 = i.with_delivery(0.5)  # a float on independent channels: every input, still independent
    assert i2.channel == Channel.independent([0.5, 0.5])
    assert i.with_delivery([0.2, 0.3]).channel == Channel.independent([0.2, 0.3])
    with pytest.raises(InputError, match="use with_channel"):
        s.with_delivery(Channel.independent([0.5, 0.6]))  # type: ignore[arg-type]
    # with_channel is the explicit switch
    sw = s.with_channel(Channel.independent([0.5, 0.6]))
    assert not sw.shared_channel and np.array_equal(sw.delivery, [0.5, 0.6])
    assert np.array_equal(sw.x_mean, s.x_mean) and np.array_equal(sw.noise_cov, s.noise_cov)
    with pytest.raises(InputError, match="channel must be a dosctl.Channel"):
        s.with_channel(0.5)  # type: ignore[arg-type]


@pytest.mark.parametrize("channel", [Channel.shared(0.6), Channel.independent([0.7, 0.2]),
                                     Channel.gilbert_elliott([0.1, 0.2], 0.4, 0.9, 0.1,
                                                             shared=False)])
def test_plant_and_design_pickle(channel: Channel) -> None:
    # python-control's StateSpace holds a lambda and does not pickle; a plant travels to the
    # worker processes of `dosctl reproduce` as its matrices, labels and channel
    rng = np.random.default_rng(3)
    A, B = rng.normal(size=(3, 3)), rng.normal(size=(3, 2))
    sys = control.ss(A, B, np.eye(3), np.zeros((3, 2)), 0.05, inputs=["u1", "u2"],
                     states=["p", "v", "w"], name="rig")
    p = dosctl.NetworkedPlant(sys, channel, 0.1 * np.eye(3), x_mean=[1.0, 0.0, -1.0],
                              x_cov=0.2 * np.eye(3))
    q = pickle.loads(pickle.dumps(p))
    assert q.channel == p.channel and q.sys.dt == 0.05 and q.sys.name == "rig"
    assert q.sys.input_labels == ["u1", "u2"] and q.sys.state_labels == ["p", "v", "w"]
    for name in ("A", "B", "noise_cov", "x_mean", "x_cov"):
        assert np.array_equal(getattr(q, name), getattr(p, name))
    assert np.array_equal(q.sys.C, p.sys.C) and np.array_equal(q.sys.D, p.sys.D)
    d = dosctl.MPCDesign(p, 4, np.eye(3), np.eye(3), np.eye(2))
    e = pickle.loads(pickle.dumps(d))
    assert np.array_equal(e.law_matrix("udp"), d.law_matrix("udp"))
    assert np.array_equal(e.Delta_Gamma, d.Delta_Gamma)


# ------------------------------------------------------------------------- regions
def test_region_around_and_check() -> None:
    d = design(0.7)
    di = design([0.7, 0.01])
    r = DetectionRegion.around(d, 0.1)
    assert r == DetectionRegion(0.7, 0.1)
    assert DetectionRegion.around(di.plant, 0.1) == DetectionRegion([0.7, 0.01], 0.1)
    assert DetectionRegion.around(Channel.independent([0.3, 0.4]), [0.1, 0.2]) == (
        DetectionRegion([0.3, 0.4], [0.1, 0.2])
    )
    assert check_region(r, d) is r and check_region(r, d.plant.channel) is r
    assert r.channel == Channel.shared(0.7)
    with pytest.raises(InputError, match="channel must be a dosctl.Channel"):
        DetectionRegion.around("plant", 0.1)
    with pytest.raises(InputError, match="region must be a DetectionRegion; found tuple"):
        check_region((0.6, 0.8), d)
    with pytest.raises(RegionError, match=r"region must be centred at the plant's nominal "
                       r"delivery 0.7.*found a region centred at 0.2"):
        check_region(DetectionRegion(0.2, 0.1), d)
    with pytest.raises(RegionError, match=r"2 independent channels.*found a shared-channel"):
        check_region(DetectionRegion(0.7, 0.1), di)
    with pytest.raises(RegionError, match=r"one shared channel.*found an independent-channel"):
        check_region(DetectionRegion([0.7, 0.7], 0.1), d)
    with pytest.raises(RegionDimensionError, match="expected dim 2.*found dim 3") as e:
        check_region(DetectionRegion([0.7, 0.01, 0.5], 0.1), di)
    assert isinstance(e.value, DimensionError) and isinstance(e.value, RegionError)
    assert issubclass(RegionError, InputError) and issubclass(RegionError, ValueError)


def test_off_centre_and_wrong_model_regions_raise_everywhere() -> None:
    d = design(0.7)
    di = design([0.7, 0.01])
    x = [1.0, 1.0]
    off = DetectionRegion(0.2, 0.1)  # gave alpha = 0.1 before
    wrong = DetectionRegion(0.7, 0.1)  # shared region on an independent plant gave 0.6
    calls = [
        lambda: iid_attack(d, "udp", x, off),
        lambda: iid_attack(di, "udp", x, wrong),
        lambda: nonstationary_attack(d, "udp", x, off),
        lambda: nonstationary_attack(di, "udp", x, wrong),
        lambda: dosctl.NonStationaryPolicy(di, "udp", wrong),
        lambda: simulate(d, "udp", "iid", steps=2, realizations=2, region=off),
        lambda: simulate(di, "udp", "iid", steps=2, realizations=2, region=wrong),
        lambda: dosctl.detection_aware_attack(d, "udp", x, off, budget=0.5, steps=5),
        lambda: dosctl.detection_aware_attack(di, "udp", x, wrong, budget=0.5, steps=5),
    ]
    from dosctl.attacks.named import iid_delivery, nonstationary_closed_loop_policy

    calls += [
        lambda: iid_delivery(d, "udp", off),
        lambda: nonstationary_closed_loop_policy(di, "udp", wrong),
    ]
    for call in calls:
        with pytest.raises(RegionError, match="region"):
            call()
    # the operator's monitor is checked the same way, under its own name
    with pytest.raises(RegionError, match="monitor does not fit the plant"):
        simulate(di, "udp", steps=2, realizations=2, monitor=dosctl.RunningMeanMonitor(wrong))
    # valid uses keep working
    assert iid_attack(d, "udp", x, DetectionRegion.around(d, 0.1)).delivery is not None
    assert nonstationary_attack(di, "udp", x, DetectionRegion.around(di, 0.1)).certified


# ----------------------------------------------------- simulate solves the IID attack at X_0
def test_simulate_solves_the_iid_attack_where_the_run_starts() -> None:
    rng = np.random.default_rng(0)
    found = False
    for _ in range(40):
        d = random_design(rng, n=2, m=2, N=3)
        R_ = DetectionRegion.around(d, 0.4)
        X = rng.normal(size=2) * 3.0
        a_X = np.asarray(iid_attack(d, "udp", X, R_).delivery)
        a_mean = np.asarray(iid_attack(d, "udp", d.plant.x_mean, R_).delivery)
        if np.max(np.abs(a_X - a_mean)) > 1e-3:
            found = True
            break
    assert found, "no random plant with alpha*(X) != alpha*(x_mean)"
    sim = simulate(d, "udp", "iid", x0=X, steps=3, realizations=4, seed=1, region=R_)
    np.testing.assert_allclose(sim.means[0, 0], a_X, atol=1e-12)
    assert np.max(np.abs(sim.means[0, 0] - a_mean)) > 1e-3
    assert sim.attack_state is not None
    np.testing.assert_array_equal(sim.attack_state, X)
    assert sim.to_pandas().attrs["attack_state"] == [float(v) for v in X]
    # x0 = None: the plant's x_mean; identical rows of a (R, n) x0: that state
    sim0 = simulate(d, "udp", "iid", steps=2, realizations=3, seed=1, region=R_)
    assert sim0.attack_state is not None
    np.testing.assert_array_equal(sim0.attack_state, d.plant.x_mean)
    np.testing.assert_allclose(sim0.means[0, 0], a_mean, atol=1e-12)
    simR = simulate(d, "udp", "iid", x0=np.tile(X, (3, 1)), steps=2, realizations=3, region=R_)
    np.testing.assert_allclose(simR.means[0, 0], a_X, atol=1e-12)
    with pytest.raises(InputError, match="x0 must be one state"):
        simulate(d, "udp", "iid", x0=rng.normal(size=(3, 2)), steps=2, realizations=3, region=R_)
    # fixed deliveries and nominal runs are not solved at a state
    assert simulate(d, "udp", steps=2, realizations=2).attack_state is None
    assert simulate(d, "udp", steps=2, realizations=2).to_pandas().attrs["attack_state"] is None


# ------------------------------------------------------------------------------- bad seeds
@pytest.mark.parametrize("seed", [-1, 1.5, "abc", True, [1, 2], np.float64(2.0)])
def test_simulate_rejects_bad_seeds(seed: object) -> None:
    with pytest.raises(InputError, match="seed must be None, an integer >= 0 or a numpy"):
        simulate(design(), "udp", steps=2, realizations=2, seed=seed)  # type: ignore[arg-type]


def test_simulate_accepts_good_seeds() -> None:
    d = design()
    a = simulate(d, "udp", steps=3, realizations=2, seed=np.int64(3))
    b = simulate(d, "udp", steps=3, realizations=2, seed=np.random.default_rng(3))
    np.testing.assert_array_equal(a.states, b.states)
    assert simulate(d, "udp", steps=3, realizations=2, seed=None).states.shape == (2, 4, 2)


@pytest.mark.parametrize(
    ("value", "found"),
    [("1.5", "string"), (True, "boolean"), ([1.0, True], "boolean"), (["1", 2.0], "string"),
     (np.array(["1.5"]), "dtype"), (np.array([True]), "dtype"), (b"1", "string")],
)
def test_strings_and_booleans_are_not_numbers(value: object, found: str) -> None:
    with pytest.raises(InputError, match=f"x must be numeric.*{found}"):
        as_float_array("x", value)


def test_scalar_and_seed_validators() -> None:
    assert as_float("tol", 1) == 1.0 and as_float("tol", np.float32(0.5)) == 0.5
    for bad in ("1", True, None, [1.0]):
        with pytest.raises(InputError, match="tol must be a real number"):
            as_float("tol", bad)
    with pytest.raises(InputError, match="tol must be > 0"):
        as_float("tol", 0.0, minimum=0.0, strict_minimum=True)
    with pytest.raises(InputError, match="tol must be <= 1"):
        as_float("tol", 2.0, maximum=1.0)
    with pytest.raises(dosctl.NonFiniteError, match="tol must be finite"):
        as_float("tol", float("nan"))
    assert as_seed("seed", 0) == 0 and as_seed("seed", None) is None


def test_entrance_types_in_my_modules() -> None:
    d = design()
    di = design([0.7, 0.01])
    with pytest.raises(InputError, match="steps must be an integer >= 1; found True"):
        simulate(d, "udp", steps=True, realizations=2)  # type: ignore[arg-type]
    with pytest.raises(InputError, match="realizations must be an integer >= 1; found '2'"):
        simulate(d, "udp", steps=2, realizations="2")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="horizon must be an integer >= 1; found True"):
        MPCDesign(plant(), True, np.eye(2), np.eye(2), np.eye(2))  # type: ignore[arg-type]
    with pytest.raises(InputError, match="epsilon must be numeric.*string"):
        DetectionRegion(0.7, "0.1")
    with pytest.raises(InputError, match="burn_in must be an integer >= 0; found 1.0"):
        dosctl.RunningMeanMonitor(DetectionRegion(0.7, 0.1), burn_in=1.0)  # type: ignore[arg-type]
    with pytest.raises(InputError, match="progress must be True, False or None"):
        simulate(d, "udp", steps=2, realizations=2, progress=1)  # type: ignore[arg-type]
    with pytest.raises(InputError, match="tol must be a real number"):
        nonstationary_attack(di, "udp", None, DetectionRegion.around(di, 0.1), tol="1e-6")
    with pytest.raises(InputError, match="max_nodes must be an integer >= 1"):
        nonstationary_attack(di, "udp", None, DetectionRegion.around(di, 0.1), max_nodes=1.5)
    with pytest.raises(InputError, match="tol must be > 0"):
        dosctl.critical_delivery(d, "udp", tol=0.0)
    with pytest.raises(InputError, match="snap must be True or False; found 'no'"):
        dosctl.NonStationaryPolicy(di, "udp", DetectionRegion.around(di, 0.1), snap="no")
    with pytest.raises(InputError, match="alpha must be a real number"):
        from dosctl.attacks.cost_increase import direct_increase

        direct_increase(d, "udp", None, "0.5")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="noise_cov must be numeric.*string"):
        NetworkedPlant(control.ss(A2, np.eye(2), np.eye(2), np.zeros((2, 2)), True), 0.7, "0.01")
    with pytest.raises(InputError, match="delivery must be numeric.*boolean"):
        plant(True)


# ---------------------------------------------------------------------- unreachable modes
def _unreachable_sys(a3: float) -> control.StateSpace:
    A = np.array([[0.9, 0.2, 0.0], [0.0, 0.5, 0.0], [0.0, 0.0, a3]])
    B = np.array([[1.0], [1.0], [0.0]])
    # mix the coordinates so the unreachable part is not a coordinate axis
    T = np.array([[1.0, 0.3, -0.2], [0.1, 1.0, 0.4], [0.5, -0.3, 1.0]])
    Ti = np.linalg.inv(T)
    C = np.array([[1.0, 2.0, 3.0]])
    return control.ss(T @ A @ Ti, T @ B, C @ Ti, [[0.5]], True)


def test_reachability_error_lists_the_unreachable_modes() -> None:
    sys = _unreachable_sys(0.3)
    p = NetworkedPlant(sys, 0.7, 0.01 * np.eye(3))
    np.testing.assert_allclose(p.unreachable_modes, [0.3], atol=1e-10)
    with pytest.raises(ReachabilityError) as e:
        MPCDesign(p, 3, np.eye(3), np.eye(3), np.eye(1))
    msg = str(e.value)
    assert r"rank of [B, AB, ..., A^2B] is 2, expected n = 3" in msg
    assert "unreachable modes" in msg and "0.3 (|lambda| = 0.3, stable)" in msg
    assert "reachable_subsystem" in msg and "stabilisable" in msg
    p2 = NetworkedPlant(_unreachable_sys(1.2), 0.7, 0.01 * np.eye(3))
    with pytest.raises(ReachabilityError, match=r"1.2 \(\|lambda\| = 1.2, NOT stable\).*not "
                       "stabilisable"):
        MPCDesign(p2, 3, np.eye(3), np.eye(3), np.eye(1))
    assert dosctl.unreachable_modes(np.eye(2), np.eye(2)).size == 0


def _freq_response(sys: control.StateSpace, z: complex) -> np.ndarray:
    A, B, C, D = (np.asarray(M, dtype=float) for M in (sys.A, sys.B, sys.C, sys.D))
    return np.asarray(C @ np.linalg.solve(z * np.eye(A.shape[0]) - A, B) + D)


@pytest.mark.parametrize("a3", [0.3, 1.2])
def test_reachable_subsystem(a3: float) -> None:
    sys = _unreachable_sys(a3)
    red = reachable_subsystem(sys)
    assert red.nstates == 2 and red.dt == sys.dt
    assert dosctl.model.plant.reachability_rank(np.asarray(red.A), np.asarray(red.B)) == 2
    np.testing.assert_allclose(
        np.sort_complex(np.linalg.eigvals(np.asarray(red.A))), [0.5, 0.9], atol=1e-10
    )
    for z in (1.7, -2.0 + 0.5j, 0.3j + 1.1, 3.0):
        np.testing.assert_allclose(_freq_response(red, z), _freq_response(sys, z), atol=1e-10)
    # the reduced plant passes the gate
    MPCDesign(NetworkedPlant(red, 0.7, 0.01 * np.eye(2)), 3, np.eye(2), np.eye(2), np.eye(1))
    full = control.ss(A2, np.eye(2), np.eye(2), np.zeros((2, 2)), True)
    assert reachable_subsystem(full) is full
    with pytest.raises(InputError, match="sys must be a control.StateSpace"):
        reachable_subsystem(np.eye(2))  # type: ignore[arg-type]


def test_scipy_stats_is_not_imported_by_closedloop_at_module_level() -> None:
    import dosctl.loop.closedloop as cl

    assert not hasattr(cl, "stats")
    sim = simulate(design(), "udp", steps=2, realizations=3)
    lo, hi = sim.terminal_cost_ci(0.9)
    assert lo <= sim.terminal_cost <= hi
