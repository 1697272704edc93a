"""dosctl: denial-of-service attacks on control systems with packet loss.

Implements and checks "Denial of Service Attacks on Control Systems with Packet Loss"
(Casbolt, Esnaola, Jones). Conventions: ``delivery`` is the probability that a packet is
delivered (V = 1 means delivered).
"""

from .config import SystemConfig, load_system
from .design import AttackQuadratic, MPCDesign, prediction_matrices
from .errors import (
    ConfigError,
    ContinuousTimeError,
    DefinitenessError,
    DimensionError,
    DosctlError,
    InputError,
    NonFiniteError,
    ProbabilityError,
    ProtocolError,
    ReachabilityError,
    SolverError,
    StructureError,
)
from .plant import NetworkedPlant, reachability_rank
from .protocols import Protocol, as_protocol

__version__ = "0.1.0"

__all__ = [
    "AttackQuadratic",
    "ConfigError",
    "ContinuousTimeError",
    "DefinitenessError",
    "DimensionError",
    "DosctlError",
    "InputError",
    "MPCDesign",
    "NetworkedPlant",
    "NonFiniteError",
    "ProbabilityError",
    "Protocol",
    "ProtocolError",
    "ReachabilityError",
    "SolverError",
    "StructureError",
    "SystemConfig",
    "as_protocol",
    "load_system",
    "prediction_matrices",
    "reachability_rank",
]
