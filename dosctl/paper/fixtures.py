r"""Fixtures shared by the errata, the notebooks and the tests.

* :data:`FIXTURES` / :func:`fixture_design`: plants found by a seeded search
  (:func:`search_system`: ``rng = np.random.default_rng(seed)``,
  ``A = round(0.7 * rng.normal(size=(2, 2)), 1)``, ``B = round(rng.normal(size=(2, 2)), 1)``)
  for regimes the paper system does not show: a concave UDP-like attack term (concavity is
  rare: about 20 % of random 2x2 plants at a random state, and never on the paper plant at its
  weights) and an independent-channel TCP-like plant with all :math:`\mu_i > 1/2`;
* :func:`paper_variant`: the paper system (:func:`dosctl.load_system`) with another scalar
  delivery;
* :func:`printed`: the closed forms of Sections IV-V evaluated **as printed** (literally
  :math:`X^\top F^\top G^{-1}(\cdot)G^{-1}FX`, the printed gains and signs), the witnesses'
  left-hand sides.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import control
import numpy as np

from .._validate import FloatArray, as_vector
from ..errors import InputError
from ..infra.config import load_system
from ..model.channel import Channel
from ..model.design import MPCDesign
from ..model.plant import NetworkedPlant
from ..model.protocols import Protocol, as_protocol

__all__ = ["FIXTURES", "Printed", "fixture_design", "paper_variant", "printed", "search_system"]

#: Fixture plants found by search (module notes). Matrices as stored; every witness number is
#: recomputed from them.
FIXTURES: dict[str, dict[str, Any]] = {
    "concave-udp": {
        "seed": 3927,
        "A": [[-0.8, -0.7], [-0.7, 0.5]],
        "B": [[0.4, 0.9], [-1.2, -1.9]],
        "delivery": 0.9,
        "horizon": 3,
        "Psi": 0.01,
        "x": [1.0, 1.0],
        "why": "shared channel, UDP-like f concave at x with alpha_max inside [0, 1]",
    },
    "tcp-independent-above-half": {
        "seed": 2152,
        "A": [[-0.3, -0.8], [-0.3, -1.3]],
        "B": [[0.1, -0.1], [-1.5, -1.3]],
        "delivery": [0.6, 0.9],
        "horizon": 3,
        "Psi": 0.01,
        "x": [1.0, 1.0],
        "why": "independent channels with every mu_i > 1/2 and TCP-like g(1) > 0",
    },
}


def search_system(seed: int) -> tuple[FloatArray, FloatArray]:
    """The ``(A, B)`` the fixture search draws from ``seed`` (2 states, 2 inputs).

    ``A = round(0.7 * normal, 1)``, ``B = round(normal, 1)`` from
    ``numpy.random.default_rng(seed)`` (:func:`dosctl.model.random_systems.draw_system`); the pair
    is not gated (a search skips the seeds whose plant fails a gate).

    Parameters
    ----------
    seed : int
        Seed of the generator.

    Returns
    -------
    A, B : ndarray
    """
    from ..model.random_systems import draw_system

    return draw_system(np.random.default_rng(seed), 2, 2, scale=0.7, decimals=1)


def fixture_design(name: str) -> tuple[MPCDesign, FloatArray]:
    """Build a fixture of :data:`FIXTURES`: ``Q = Omega = I``, ``Psi = psi I``, noise 0.01 I.

    Returns
    -------
    (MPCDesign, ndarray)
        The design and the witness state.
    """
    if name not in FIXTURES:
        raise InputError(f"name must be one of {sorted(FIXTURES)}; found {name!r}")
    f = FIXTURES[name]
    A = np.array(f["A"], dtype=float)
    B = np.array(f["B"], dtype=float)
    n, m = B.shape
    sys = control.ss(A, B, np.eye(n), np.zeros((n, m)), True)
    x = np.array(f["x"], dtype=float)
    plant = NetworkedPlant(sys, f["delivery"], 0.01 * np.eye(n), x_mean=x)
    design = MPCDesign(plant, f["horizon"], np.eye(n), np.eye(n), f["Psi"] * np.eye(m))
    return design, x


def paper_variant(delivery: float, design: MPCDesign | None = None) -> MPCDesign:
    """The paper system's shared-channel design (or ``design``) with another scalar delivery."""
    base = load_system().designs["shared"] if design is None else design
    plant = base.plant.with_channel(Channel.shared(float(delivery)))
    return MPCDesign(plant, base.horizon, base.Q, base.Omega, base.Psi)


# ------------------------------------------------------------------ printed forms (literal)
@dataclass(frozen=True)
class Printed:
    """The paper's forms evaluated literally, with the paper's ``G^{-1}`` on both sides."""

    design: MPCDesign
    protocol: Protocol
    x: FloatArray

    @property
    def G(self) -> FloatArray:
        """The operator gain of the protocol (``G_G`` or ``G_F``)."""
        return self.design.gain(self.protocol)

    def form(self, M: FloatArray, G: FloatArray | None = None) -> float:
        """``X'F'G^{-1} M G^{-1} F X`` exactly as printed."""
        Gi = np.linalg.inv(self.G if G is None else G)
        F = self.design.F
        return float(self.x @ F.T @ Gi @ M @ Gi @ F @ self.x)

    def left(self, M: FloatArray) -> float:
        """``X'F'G^{-1} M F X`` as printed (eq39-like forms)."""
        Gi = np.linalg.inv(self.G)
        F = self.design.F
        return float(self.x @ F.T @ Gi @ M @ F @ self.x)

    @property
    def eye(self) -> FloatArray:
        """The identity of the gain's size (``N m``)."""
        return np.eye(self.G.shape[0])

    def f(self, a: float) -> float:
        """eq:f-UDP."""
        d = self.design
        D = d.Delta_Gamma_diag
        M = a * (a * d.Delta_Gamma + (1 - a) * D + d.Psi - 2 * self.G)
        return self.form(M)

    def f1(self, a: float) -> float:
        """eq:firstderiv."""
        d = self.design
        D = d.Delta_Gamma_diag
        return self.form(2 * a * d.Delta_Gamma + (1 - 2 * a) * D + d.Psi - 2 * self.G)

    def f2(self) -> float:
        """eq:secondderiv."""
        d = self.design
        return 2 * self.form(d.Delta_Gamma - d.Delta_Gamma_diag)

    def h_udp(self) -> float:
        """``h_UDP``, half of eq:secondderiv."""
        d = self.design
        return self.form(d.Delta_Gamma - d.Delta_Gamma_diag)

    def alpha_max(self) -> float:
        """eq24."""
        d = self.design
        return 0.5 / self.h_udp() * self.form(2 * self.G - d.Psi - d.Delta_Gamma_diag)

    def g(self, a: float) -> float:
        """eq:g-TCP."""
        d = self.design
        return -self.form(a * (d.Delta_Gamma @ (2 * d.Vbar - a * self.eye) + d.Psi))

    def g1(self, a: float) -> float:
        """eq32."""
        d = self.design
        return -self.form(d.Delta_Gamma @ (2 * d.Vbar - 2 * a * self.eye) + d.Psi)

    def g2(self) -> float:
        """eq:second-deriv-TCP."""
        return 2 * self.form(self.design.Delta_Gamma)

    def alpha_min(self) -> float:
        """alpha_min after thm2, with the printed G_G inside and h_TCP with G_F."""
        d = self.design
        GG = d.gain(Protocol.UDP)
        GF = d.gain(Protocol.TCP)
        h_tcp = self.form(d.Delta_Gamma, GF)
        return 0.5 / h_tcp * self.form(2 * d.Delta_Gamma @ d.Vbar + d.Psi, GG)

    def g_at_1(self) -> float:
        """eq:g1."""
        d = self.design
        return self.form(d.Delta_Gamma @ (self.eye - 2 * d.Vbar) - d.Psi)

    def f_at_1(self) -> float:
        """Sec. V-A, E[J^1] minus its constant."""
        d = self.design
        D = d.Delta_Gamma_diag
        return self.form((self.eye - 2 * d.Vbar) @ (d.Delta_Gamma - D)) - self.form(D + d.Psi)

    def eq44(self) -> tuple[float, float]:
        """The two sides of eq44 (left, right)."""
        d = self.design
        D = d.Delta_Gamma_diag
        return self.form((self.eye - 2 * d.Vbar) @ (d.Delta_Gamma - D)), self.form(D + d.Psi)

    def open_loop(self) -> float:
        """eq39 / Sec. V-B alpha*->0: X'F'G^{-1} Vbar F X."""
        return self.left(self.design.Vbar)

    def udp_perfect_increase(self, scalar: float | None) -> float:
        """Sec. V-A alpha*=1 increase; ``(Vbar - 2I)`` read as ``scalar`` or moved inside."""
        d = self.design
        first = self.form(d.Delta_Gamma + d.Psi)
        if scalar is not None:
            return first + scalar * self.left(self.eye)
        return first + self.left(d.Vbar - 2 * self.eye)

    def alpha_max_increase(self) -> float:
        """Sec. V-A alpha_max increase as printed (``+ h^{-1}/4 (...)^2``)."""
        d = self.design
        inner = self.form(2 * self.G - d.Psi - d.Delta_Gamma_diag)
        return self.open_loop() + 0.25 / self.h_udp() * inner**2

    def tcp_perfect_increase(self) -> float:
        """Sec. V-B alpha*=1 increase: g(1) + X'F'G^{-1} Vbar F X."""
        return self.g_at_1() + self.open_loop()

    def lem1_f1_at_1(self) -> float:
        """Proof of lem1: f'(1) = <2(I - Vbar)Delta - Psi - (3I - 2Vbar) D>."""
        d = self.design
        D = d.Delta_Gamma_diag
        return self.form(
            2 * (self.eye - d.Vbar) @ d.Delta_Gamma - d.Psi - (3 * self.eye - 2 * d.Vbar) @ D
        )

    def eq49(self) -> float:
        """eq49: ``f'(mu)``."""
        d = self.design
        return -self.form(d.Psi + d.Delta_Gamma_diag)


def printed(design: MPCDesign, protocol: Protocol | str, x: Any) -> Printed:
    """The paper's closed forms evaluated literally at state ``x`` (for witnesses).

    Parameters
    ----------
    design : MPCDesign
        The design.
    protocol : Protocol or str
        ``"udp"`` or ``"tcp"`` (selects the gain ``G_G`` or ``G_F``).
    x : array_like
        The state ``X_k`` (``(n,)``).

    Returns
    -------
    Printed
        The forms of Sections IV-V as methods (``f``, ``f1``, ``g``, ``alpha_max``, ...), each
        named after the label it evaluates.
    """
    return Printed(design, as_protocol(protocol), as_vector("x", x, design.plant.n))
