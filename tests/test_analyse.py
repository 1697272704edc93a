"""``analyse_system``: the exact expectation beside the paper's model; unstable designs are findings."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest

from dosctl import DosctlError, MPCDesign, load_system
from dosctl.analyse import analyse_system
from dosctl.errors import DosctlWarning

SCALAR = """name = "unstable scalar plant"
[plant]
A = [[2.0]]
B = [[1.0]]
noise_cov = [[0.0]]
x_mean = [1.0]
[design]
horizon = 3
Q = [[1.0]]
Omega = [[1.0]]
Psi = [[0.1]]
[channels.lossy]
delivery = 0.3
epsilon = 0.1
"""


def _brute_force(d: MPCDesign, protocol: str, x: np.ndarray, means: np.ndarray) -> float:
    """E[horizon cost] over every delivery pattern, the law fixed at the nominal design."""
    Y = d.control_law(protocol, x)
    total = 0.0
    for pattern in itertools.product([0.0, 1.0], repeat=Y.size):
        v = np.array(pattern)
        prob = float(np.prod(np.where(v == 1.0, means, 1.0 - means)))
        u = v * Y
        chi = d.Phi @ x + d.Gamma @ u
        cost = x @ d.Q @ x + chi @ d.Omega @ chi + u @ d.Psi @ u
        total += prob * float(cost)
    return total


@pytest.mark.filterwarnings("ignore::dosctl.errors.DosctlWarning")
def test_exact_cost_beside_the_model(tmp_path: Path) -> None:
    p = tmp_path / "scalar.toml"
    p.write_text(SCALAR)
    tables = analyse_system(p)
    attacks = tables["attacks"].set_index("protocol")
    design = load_system(p).designs["lossy"]
    x = np.array([1.0])
    for protocol in ("udp", "tcp"):
        row = attacks.loc[protocol]
        nominal = np.full(3, 0.3)
        assert row["nominal exact cost"] == pytest.approx(
            _brute_force(design, protocol, x, nominal), rel=1e-12)
        alpha = np.full(3, float(np.atleast_1d(row["iid alpha"])[0]))
        assert row["iid exact cost"] == pytest.approx(
            _brute_force(design, protocol, x, alpha), rel=1e-12)
    # UDP-like on one channel: the model is the expectation; TCP-like: the model is far below
    udp, tcp = attacks.loc["udp"], attacks.loc["tcp"]
    assert udp["nominal cost"] == pytest.approx(udp["nominal exact cost"], rel=1e-12)
    assert tcp["nominal exact cost"] > 2.0 * tcp["nominal cost"]


def test_paper_system_exact_columns() -> None:
    attacks = analyse_system()["attacks"]
    indep = attacks[attacks["channel"] == "independent"].set_index("protocol")
    for col in ("nominal", "iid", "nonstationary"):
        assert indep.loc["udp", f"{col} exact cost"] == pytest.approx(
            indep.loc["udp", f"{col} cost"], rel=1e-10)
        assert indep.loc["tcp", f"{col} exact cost"] > indep.loc["tcp", f"{col} cost"]


UNSTABLE = SCALAR.replace("A = [[2.0]]", "A = [[1.5]]").replace("Psi = [[0.1]]",
                                                                "Psi = [[1000.0]]")


def test_unstable_design_is_a_finding(tmp_path: Path) -> None:
    p = tmp_path / "unstable.toml"
    p.write_text(UNSTABLE)
    with pytest.warns(DosctlWarning, match="not mean-square stable even at delivery 1"):
        tables = analyse_system(p)
    gates = tables["gates"]
    assert len(gates) == 2 and not gates["stable (delivery 1)"].any()
    assert gates["critical delivery"].isna().all()
    assert (gates["spectral radius (delivery 1)"] >= 1.0).all()
    assert len(tables["attacks"]) == 2 and tables["attacks"]["certified"].all()


def test_unstable_at_nominal_only_warns(tmp_path: Path) -> None:
    p = tmp_path / "fragile.toml"
    p.write_text(SCALAR.replace("A = [[2.0]]", "A = [[1.5]]").replace("delivery = 0.3",
                                                                      "delivery = 0.4")
                 .replace("Psi = [[0.1]]", "Psi = [[1.0]]"))
    with pytest.warns(DosctlWarning, match="at the nominal delivery"):
        gates = analyse_system(p)["gates"]
    assert gates["stable (delivery 1)"].all() and not gates["stable (nominal)"].any()
    assert (gates["critical delivery"] > 0.4).all()


def test_state_length_is_checked() -> None:
    with pytest.raises(DosctlError, match="x has the wrong length"):
        analyse_system(None, [1.0, 2.0, 3.0])


def test_zero_state_warns(tmp_path: Path) -> None:
    p = tmp_path / "zero.toml"
    p.write_text(SCALAR.replace("x_mean = [1.0]\n", "").replace("A = [[2.0]]", "A = [[0.5]]"))
    with pytest.warns(DosctlWarning, match="computed at x = 0"):
        attacks = analyse_system(p)["attacks"]
    assert np.allclose(attacks["iid cost"], attacks["nominal cost"])
    with pytest.warns(DosctlWarning, match="the given state x"):
        analyse_system(p, [0.0])
