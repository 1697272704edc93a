"""Random plants and designs for tests (seeded), shared by the test modules."""

from __future__ import annotations

import control
import numpy as np

from dosctl import MPCDesign, NetworkedPlant


def random_plant(
    rng: np.random.Generator,
    n: int = 2,
    m: int = 2,
    *,
    shared: bool = False,
    x_cov: bool = False,
) -> NetworkedPlant:
    """A random reachable plant with rank(B) = m (redrawn until both hold)."""
    while True:
        A = rng.normal(size=(n, n)) * 0.7
        B = rng.normal(size=(n, m))
        if np.linalg.matrix_rank(np.asarray(control.ctrb(A, B))) == n and (
            np.linalg.matrix_rank(B) == m
        ):
            break
    sys = control.ss(A, B, np.eye(n), np.zeros((n, m)), True)
    delivery = float(rng.uniform(0.2, 0.95)) if shared else rng.uniform(0.2, 0.95, size=m)
    W = rng.normal(size=(n, n)) * 0.2
    cov = None
    if x_cov:
        C = rng.normal(size=(n, n)) * 0.3
        cov = C @ C.T
    return NetworkedPlant(sys, delivery, W @ W.T, x_mean=rng.normal(size=n), x_cov=cov)


def random_design(
    rng: np.random.Generator,
    n: int = 2,
    m: int = 2,
    N: int = 3,
    *,
    shared: bool = False,
    x_cov: bool = False,
) -> MPCDesign:
    """A random design with random SPD Q, Omega (per step) and positive diagonal Psi."""
    plant = random_plant(rng, n, m, shared=shared, x_cov=x_cov)
    Cq = rng.normal(size=(n, n))
    Co = rng.normal(size=(n, n))
    Q = Cq @ Cq.T + 0.5 * np.eye(n)
    Omega = Co @ Co.T + 0.5 * np.eye(n)
    Psi = np.diag(rng.uniform(0.2, 2.0, size=m))
    return MPCDesign(plant, N, Q, Omega, Psi)
