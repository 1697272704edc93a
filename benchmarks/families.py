"""Instance families of issue 22: the solver on problems it was not tuned for.

Every generator takes a :class:`numpy.random.Generator` and returns one instance as a dict:
``H, c, lo, hi`` (the box QP, maximised), optionally ``A_ub, b_ub`` (the rows of a polytope
reading, in the original variables ``0 <= a <= 1``) with ``L, U`` (the same reading as bounds
on cumulative deliveries, the form :func:`dosctl.nonstationary_attack` solves), and ``spec``
(what was drawn, for the table).  The seeds come from the caller: the benchmark draws a base
seed at run time (recorded in its table) unless one is given, so no family is tuned to
particular seeds.

Families (the rows of issue 22's table):

* ``random_attack``: attack QPs on random plants, ``n = 3..6``, ``m = 1..3``,
  ``rho(A)`` uniform in ``[0.8, 1.3]``, ``N = 10..60`` (at most 200 variables, Gurobi's pip
  licence), shared or independent channels, UDP-like or TCP-like, a random state direction.
* ``polytope``: the ``running-mean`` (burn-in 10) and ``horizon-mean`` readings on the paper
  system and on random plants (``N = 12..30``).
* ``paper_horizon_mean``: the paper system, ``horizon-mean``, independent channels, ``N = 20``.
* ``dense``: dense random box QPs (``H = (M + M')/sqrt 2``, ``c = 0``, box ``[0, 1]``),
  ``n = 30..60``.
* ``small``: the paper system's per-step attack QP, ``N = 10..20`` steps (20-40 variables),
  random state directions: the problems that close at the root, where per-call overhead shows.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import control
import numpy as np

from dosctl.attacks.nonstationary import _window_bounds, reading_rows, step_bounds
from dosctl.model.design import MPCDesign
from dosctl.model.plant import NetworkedPlant
from dosctl.model.protocols import as_protocol
from dosctl.model.random_systems import reachable_system
from dosctl.monitors.detection import DetectionRegion

__all__ = ["FAMILIES", "Instance", "random_design"]

Instance = dict[str, Any]

#: Burn-in of the running-mean reading (the monitor's of ``dosctl reproduce``).
BURN_IN = 10
#: Gurobi's pip licence refuses models over this many variables.
GUROBI_MAX_VARIABLES = 200


def random_design(
    rng: np.random.Generator, n: int, m: int, N: int, *, shared: bool
) -> tuple[MPCDesign, DetectionRegion]:
    """A random plant with ``rho(A)`` in ``[0.8, 1.3]``, random SPD weights and its region."""
    A, B, _ = reachable_system(rng, n, m, spectral_radius=(0.8, 1.3))
    sys = control.ss(A, B, np.eye(n), np.zeros((n, m)), True)
    delivery: Any = (float(rng.uniform(0.4, 0.9)) if shared
                     else rng.uniform(0.2, 0.9, size=m))
    W = rng.normal(size=(n, n)) * 0.2
    plant = NetworkedPlant(sys, delivery, W @ W.T, x_mean=np.zeros(n))
    Cq = rng.normal(size=(n, n))
    Co = rng.normal(size=(n, n))
    design = MPCDesign(plant, N, Cq @ Cq.T + 0.5 * np.eye(n), Co @ Co.T + 0.5 * np.eye(n),
                       np.diag(rng.uniform(0.2, 2.0, size=m)))
    eps = 0.1 if shared else np.minimum(0.1, 0.5 * np.minimum(delivery, 1.0 - delivery))
    return design, DetectionRegion.around(plant, eps)


def _direction(rng: np.random.Generator, n: int) -> np.ndarray:
    x = rng.normal(size=n)
    return x / np.linalg.norm(x)


def _attack_box(design: MPCDesign, region: DetectionRegion, protocol: str,
                x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The per-step attack QP in the solver's variables (one per step on a shared channel)."""
    N, m = design.horizon, design.plant.m
    q = design.attack_quadratic(as_protocol(protocol), x)
    lo_s, hi_s = step_bounds(design, region)
    if design.plant.shared_channel:
        E = np.kron(np.eye(N), np.ones((m, 1)))
        return E.T @ q.H @ E, E.T @ q.c, np.full(N, lo_s[0]), np.full(N, hi_s[0])
    return q.H, q.c, np.tile(lo_s, N), np.tile(hi_s, N)


def random_attack(rng: np.random.Generator) -> Instance:
    """An attack QP on a random plant (family ``random_attack``)."""
    shared = bool(rng.integers(2))
    protocol = ("udp", "tcp")[int(rng.integers(2))]
    n = int(rng.integers(3, 7))
    m = int(rng.integers(1, 4))
    per_step = 1 if shared else m
    N = int(rng.integers(10, min(60, GUROBI_MAX_VARIABLES // per_step) + 1))
    design, region = random_design(rng, n, m, N, shared=shared)
    H, c, lo, hi = _attack_box(design, region, protocol, _direction(rng, n))
    return {"H": H, "c": c, "lo": lo, "hi": hi,
            "spec": {"channel": "shared" if shared else "independent", "protocol": protocol,
                     "n": n, "m": m, "N": N}}


def _paper(channel: str, N: int) -> tuple[MPCDesign, DetectionRegion]:
    from .bench_attack import paper_design

    return paper_design(channel, N)


def _polytope(design: MPCDesign, region: DetectionRegion, protocol: str, reading: str,
              x: np.ndarray) -> Instance:
    N, m = design.horizon, design.plant.m
    q = design.attack_quadratic(as_protocol(protocol), x)
    H, c = q.H, q.c
    if design.plant.shared_channel:
        E = np.kron(np.eye(N), np.ones((m, 1)))
        H, c = E.T @ H @ E, E.T @ c
    burn = BURN_IN if reading == "running-mean" else 0
    A_ub, b_ub = reading_rows(reading, region, N, burn_in=burn)
    lo_s, hi_s = region.bounds
    lo_s = np.atleast_1d(np.asarray(lo_s, dtype=float))
    hi_s = np.atleast_1d(np.asarray(hi_s, dtype=float))
    L, U, _ = _window_bounds(reading, lo_s, hi_s, N, burn_in=burn)
    k = H.shape[0]
    return {"H": H, "c": c, "lo": np.zeros(k), "hi": np.ones(k), "A_ub": A_ub, "b_ub": b_ub,
            "L": L, "U": U}


def polytope(rng: np.random.Generator) -> Instance:
    """A polytope reading on the paper system or a random plant (family ``polytope``)."""
    reading = ("running-mean", "horizon-mean")[int(rng.integers(2))]
    shared = bool(rng.integers(2))
    protocol = ("udp", "tcp")[int(rng.integers(2))]
    paper = bool(rng.integers(2))
    N = int(rng.integers(BURN_IN + 2, 31))
    if paper:
        design, region = _paper("shared" if shared else "independent", N)
        n, m = 2, 2
    else:
        n, m = int(rng.integers(3, 7)), int(rng.integers(1, 4))
        design, region = random_design(rng, n, m, N, shared=shared)
    inst = _polytope(design, region, protocol, reading, _direction(rng, n))
    inst["spec"] = {"channel": "shared" if shared else "independent", "protocol": protocol,
                    "reading": reading, "system": "paper" if paper else "random", "n": n,
                    "m": m, "N": N}
    return inst


def paper_horizon_mean(rng: np.random.Generator) -> Instance:
    """The paper system, ``horizon-mean``, independent channels, ``N = 20`` (family 3)."""
    protocol = ("udp", "tcp")[int(rng.integers(2))]
    design, region = _paper("independent", 20)
    inst = _polytope(design, region, protocol, "horizon-mean", _direction(rng, 2))
    inst["spec"] = {"channel": "independent", "protocol": protocol, "reading": "horizon-mean",
                    "system": "paper", "n": 2, "m": 2, "N": 20}
    return inst


def dense(rng: np.random.Generator) -> Instance:
    """A dense random box QP, ``n = 30..60`` (family ``dense``)."""
    n = int(rng.integers(30, 61))
    M = rng.normal(size=(n, n))
    return {"H": (M + M.T) / math.sqrt(2.0), "c": np.zeros(n), "lo": np.zeros(n),
            "hi": np.ones(n), "spec": {"n": n}}


def small(rng: np.random.Generator) -> Instance:
    """The paper system's per-step attack QP with 20-40 variables (family ``small``)."""
    channel = ("shared", "independent")[int(rng.integers(2))]
    protocol = ("udp", "tcp")[int(rng.integers(2))]
    N = int(rng.integers(20, 41))
    if channel == "independent":
        N = N // 2
    design, region = _paper(channel, N)
    H, c, lo, hi = _attack_box(design, region, protocol, _direction(rng, 2))
    return {"H": H, "c": c, "lo": lo, "hi": hi,
            "spec": {"channel": channel, "protocol": protocol, "N": N}}


#: The families, by name: generator and default number of instances.
FAMILIES: dict[str, tuple[Callable[[np.random.Generator], Instance], int]] = {
    "random_attack": (random_attack, 24),
    "polytope": (polytope, 16),
    "paper_horizon_mean": (paper_horizon_mean, 2),
    "dense": (dense, 8),
    "small": (small, 6),
}
