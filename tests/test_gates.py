"""Every construction gate raises its dosctl error with a message naming the argument."""

from __future__ import annotations

import control
import numpy as np
import pytest

import dosctl
from dosctl import (
    ContinuousTimeError,
    DefinitenessError,
    DimensionError,
    DosctlError,
    InputError,
    MPCDesign,
    NetworkedPlant,
    NonFiniteError,
    ProbabilityError,
    ProtocolError,
    ReachabilityError,
    StructureError,
)

A = np.array([[1.03, 0.005], [0.35, 0.5]])
I2 = np.eye(2)


def dsys(a: np.ndarray = A, b: np.ndarray = I2, dt: float | bool = 1.0) -> control.StateSpace:
    n, m = b.shape
    return control.ss(a, b, np.eye(n), np.zeros((n, m)), dt)


def plant(**kw: object) -> NetworkedPlant:
    args: dict[str, object] = {"sys": dsys(), "delivery": [0.7, 0.01], "noise_cov": 0.01 * I2}
    args.update(kw)
    return NetworkedPlant(args.pop("sys"), args.pop("delivery"), args.pop("noise_cov"), **args)  # type: ignore[arg-type]


def test_errors_are_value_errors() -> None:
    for cls in (ContinuousTimeError, DimensionError, ProbabilityError, ReachabilityError):
        assert issubclass(cls, DosctlError) and issubclass(cls, ValueError)


def test_continuous_time_rejected() -> None:
    with pytest.raises(ContinuousTimeError, match=r"sys must be discrete time.*dt = 0"):
        plant(sys=control.ss(A, I2, I2, np.zeros((2, 2))))


def test_not_a_state_space() -> None:
    with pytest.raises(InputError, match="sys must be a control.StateSpace; found ndarray"):
        plant(sys=A)


def test_non_finite() -> None:
    with pytest.raises(NonFiniteError, match="noise_cov must have finite entries"):
        plant(noise_cov=[[np.nan, 0], [0, 1]])
    with pytest.raises(NonFiniteError, match="delivery must have finite entries"):
        plant(delivery=[np.inf, 0.1])


def test_shapes() -> None:
    with pytest.raises(DimensionError, match="delivery must have one entry per input.*2, found 3"):
        plant(delivery=[0.1, 0.2, 0.3])
    with pytest.raises(
        DimensionError, match="noise_cov has the wrong shape; expected 2x2, found 3x3"
    ):
        plant(noise_cov=np.eye(3))
    with pytest.raises(DimensionError, match="x_mean has the wrong length; expected 2, found 3"):
        plant(x_mean=[1, 2, 3])
    p = plant()
    with pytest.raises(
        DimensionError, match=r"Omega has the wrong shape; expected 2x2 \(per step\)"
    ):
        MPCDesign(p, 3, I2, np.eye(3), I2)
    with pytest.raises(DimensionError, match="Psi has the wrong shape"):
        MPCDesign(p, 3, I2, I2, np.eye(5))
    with pytest.raises(DimensionError, match="Q has the wrong shape"):
        MPCDesign(p, 3, np.eye(3), I2, I2)


def test_delivery_range() -> None:
    with pytest.raises(ProbabilityError, match=r"delivery must lie in \[0, 1\].*found 1.2"):
        plant(delivery=1.2)
    with pytest.raises(ProbabilityError, match=r"found -0.1"):
        plant(delivery=[-0.1, 0.5])


def test_noise_psd() -> None:
    with pytest.raises(
        DefinitenessError, match="noise_cov must be symmetric positive semidefinite"
    ):
        plant(noise_cov=-I2)
    with pytest.raises(DefinitenessError, match="noise_cov must be symmetric; found"):
        plant(noise_cov=[[1, 0.5], [0, 1]])


def test_weights() -> None:
    p = plant()
    with pytest.raises(
        DefinitenessError, match="Q must be symmetric positive definite; found smallest"
    ):
        MPCDesign(p, 3, np.diag([1.0, 0.0]), I2, I2)
    with pytest.raises(DefinitenessError, match="Omega must be symmetric positive definite"):
        MPCDesign(p, 3, I2, -I2, I2)
    with pytest.raises(StructureError, match=r"Psi must be diagonal; found Psi\[0, 1\]"):
        MPCDesign(p, 3, I2, I2, [[1, 0.1], [0.1, 1]])
    with pytest.raises(StructureError, match=r"Psi must have positive diagonal entries.*-1"):
        MPCDesign(p, 3, I2, I2, np.diag([1.0, -1.0]))


def test_horizon() -> None:
    with pytest.raises(InputError, match="horizon must be an integer >= 1; found 0"):
        MPCDesign(plant(), 0, I2, I2, I2)
    with pytest.raises(InputError, match="horizon must be an integer >= 1; found 2.5"):
        MPCDesign(plant(), 2.5, I2, I2, I2)  # type: ignore[arg-type]


def test_reachability() -> None:
    # uncontrollable second state: A diagonal, B only drives the first state
    p = NetworkedPlant(dsys(np.diag([0.9, 0.5]), np.array([[1.0], [0.0]])), 0.7, 0.01 * I2)
    assert p.reachability_rank == 1 and not p.is_reachable
    with pytest.raises(
        ReachabilityError, match=r"rank of \[B, AB, \.\.\., A\^1B\] is 1, expected n = 2"
    ):
        MPCDesign(p, 3, I2, I2, [[1.0]])


def test_delta_gamma_definiteness() -> None:
    # reachable but rank(B) = 1 < m = 2: Gamma loses column rank, Delta_Gamma is singular
    b = np.array([[1.0, 2.0], [0.0, 0.0]])
    p = NetworkedPlant(dsys(A, b), 0.7, 0.01 * I2)
    assert p.is_reachable
    with pytest.raises(
        DefinitenessError, match="Delta_Gamma.*rank B = m = 2, found rank 1.*smallest eigenvalue"
    ):
        MPCDesign(p, 3, I2, I2, I2)


def test_unknown_protocol() -> None:
    d = MPCDesign(plant(), 3, I2, I2, I2)
    with pytest.raises(ProtocolError, match="protocol must be 'tcp' or 'udp'.*found 'quic'"):
        d.gain("quic")
    assert dosctl.model.protocols.as_protocol("TCP-like") is dosctl.Protocol.TCP
    assert dosctl.model.protocols.as_protocol(" Udp ") is dosctl.Protocol.UDP


def test_attack_argument() -> None:
    d = MPCDesign(plant(), 3, I2, I2, I2)
    with pytest.raises(DimensionError, match=r"attack must be None, a float, an \(2,\) array"):
        d.expected_cost("udp", [1, 1], np.ones((2, 2)))
    with pytest.raises(ProbabilityError, match="attack must lie in"):
        d.expected_cost("udp", [1, 1], 1.5)
    with pytest.raises(DimensionError, match="x has the wrong length; expected 2, found 3"):
        d.expected_cost("udp", [1, 1, 1])
    s = MPCDesign(plant(delivery=0.7), 3, I2, I2, I2)
    with pytest.raises(InputError, match="one delivery mean per step on a shared channel"):
        s.exact_expected_cost("udp", [1, 1], [0.2, 0.4])


def test_load_system_errors(tmp_path: object) -> None:
    from pathlib import Path

    p = Path(str(tmp_path)) / "bad.toml"
    p.write_text("[plant]\nA = [[1.0]]\n")
    with pytest.raises(dosctl.ConfigError, match="missing key 'B'|missing key 'design'"):
        dosctl.load_system(p)
    with pytest.raises(dosctl.ConfigError, match="config file not found"):
        dosctl.load_system(Path(str(tmp_path)) / "nope.toml")
    p.write_text("not = [toml")
    with pytest.raises(dosctl.ConfigError, match="not a valid TOML file"):
        dosctl.load_system(p)


def test_default_system_loads() -> None:
    cfg = dosctl.load_system()
    assert cfg.channels == ["shared", "independent"]
    assert cfg.plants["shared"].shared_channel and not cfg.plants["independent"].shared_channel
    np.testing.assert_allclose(cfg.plants["independent"].M, np.diag([0.7, 0.01]))
    assert all(k in cfg.reasons for k in ("horizon", "Q", "Omega", "Psi", "noise_cov", "x_mean"))


def _in_units(a: np.ndarray, b: np.ndarray, tx: np.ndarray, su: np.ndarray) -> NetworkedPlant:
    """The plant x+ = a x + b u in state units x' = tx x and input units u' = su u."""
    Ti, Si = np.linalg.inv(tx), np.linalg.inv(su)
    return NetworkedPlant(dsys(tx @ a @ Ti, tx @ b @ Si), 0.7, 0.01 * np.eye(a.shape[0]))


@pytest.mark.parametrize("seed", range(6))
def test_gates_do_not_depend_on_units(seed: int) -> None:
    # the same physical plant in micro-units, kilo-units and mixed units gets the same verdicts
    rng = np.random.default_rng(seed)
    n, m = 3, 2
    a = rng.normal(size=(n, n)) * rng.uniform(0.5, 40.0)
    b = rng.normal(size=(n, m))
    unreachable_a = np.diag([0.9, 0.5, 1.2])
    unreachable_b = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]])  # third state never driven
    for tx, su in [
        (np.eye(n), np.eye(m)),
        (1e-6 * np.eye(n), 1e6 * np.eye(m)),
        (np.diag([1e-6, 1.0, 1e4]), np.diag([1e5, 1e-3])),
    ]:
        p = _in_units(a, b, tx, su)
        assert p.reachability_rank == n
        d = MPCDesign(p, 8, np.eye(n), np.eye(n), np.eye(m))  # no gate fails
        assert d.horizon == 8
        q = _in_units(unreachable_a, unreachable_b, tx, su)
        assert q.reachability_rank == 2
        np.testing.assert_allclose(np.sort(np.abs(dosctl.unreachable_modes(q.A, q.B))), [1.2])
        # rank B = 1 < m: refused whatever the units, and the message never contradicts itself
        b1 = np.outer(b[:, 0], [1.0, 2.0])
        r = _in_units(a, b1, tx, su)
        with pytest.raises(DefinitenessError, match="needs rank B = m = 2, found rank 1") as e:
            MPCDesign(r, 8, np.eye(n), np.eye(n), np.eye(m))
        eig = float(str(e.value).rsplit(" ", 1)[-1])
        assert 0.0 <= eig < 1e-8


def test_micro_units_b_passes_the_definiteness_gate() -> None:
    # issue 21: B in micro-units failed with "needs rank B = m = 2, found rank 2"
    p = NetworkedPlant(dsys(A, 1e-6 * I2), 0.7, 0.01 * I2)
    d = MPCDesign(p, 10, I2, I2, 1e-12 * I2)
    assert np.all(np.linalg.eigvalsh(d.Delta_Gamma) > 0)


def test_horizon_beyond_memory_is_refused_before_allocating() -> None:
    # issue 21: horizon = 100000 gave a raw numpy._ArrayMemoryError
    with pytest.raises(InputError, match=r"horizon = 100000 needs about .* GiB .* available"):
        MPCDesign(plant(), 100000, I2, I2, I2)
