"""dosctl: denial-of-service attacks on control systems with packet loss.

Implements and checks "Denial of Service Attacks on Control Systems with Packet Loss"
(Casbolt, Esnaola, Jones). Conventions: ``delivery`` is the probability that a packet is
delivered (V = 1 means delivered).
"""

from .closedloop import (
    ClosedLoopMoments,
    Simulation,
    critical_delivery,
    expected_closed_loop_cost,
    mean_square_stable,
    simulate,
    spectral_radius,
)
from .config import SystemConfig, load_system
from .design import AttackQuadratic, MPCDesign, prediction_matrices
from .detection import DetectionRegion, Monitor, alarm_probability, false_alarm_probability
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
    "ClosedLoopMoments",
    "ConfigError",
    "ContinuousTimeError",
    "DefinitenessError",
    "DetectionRegion",
    "DimensionError",
    "DosctlError",
    "InputError",
    "MPCDesign",
    "Monitor",
    "NetworkedPlant",
    "NonFiniteError",
    "ProbabilityError",
    "Protocol",
    "ProtocolError",
    "ReachabilityError",
    "Simulation",
    "SolverError",
    "StructureError",
    "SystemConfig",
    "alarm_probability",
    "as_protocol",
    "critical_delivery",
    "expected_closed_loop_cost",
    "false_alarm_probability",
    "load_system",
    "mean_square_stable",
    "prediction_matrices",
    "reachability_rank",
    "simulate",
    "spectral_radius",
]
