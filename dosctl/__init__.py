"""dosctl: denial-of-service attacks on control systems with packet loss.

Implements and checks "Denial of Service Attacks on Control Systems with Packet Loss"
(Casbolt, Esnaola, Jones). Conventions: ``delivery`` is the probability that a packet is
delivered (V = 1 means delivered).
"""

from .attacks.cost_increase import cost_increase_table
from .attacks.detection_aware import (
    DetectionAwareAttack,
    detection_aware_attack,
    detection_tradeoff,
)
from .attacks.iid import (
    IIDAttack,
    IIDPolicy,
    ScalarAttackTerm,
    alpha_max,
    alpha_min,
    curvature,
    f_udp,
    g_tcp,
    iid_attack,
    scalar_attack_term,
)
from .attacks.nonstationary import NonStationaryAttack, NonStationaryPolicy, nonstationary_attack
from .boxqp import BoxQPResult, enumerate_box_qp, maximize_box_qp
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
from .paper.errata import errata
from .plant import NetworkedPlant, reachability_rank
from .protocols import Protocol, as_protocol

__version__ = "0.1.0"

__all__ = [
    "AttackQuadratic",
    "BoxQPResult",
    "ClosedLoopMoments",
    "ConfigError",
    "ContinuousTimeError",
    "DefinitenessError",
    "DetectionAwareAttack",
    "DetectionRegion",
    "DimensionError",
    "DosctlError",
    "IIDAttack",
    "IIDPolicy",
    "InputError",
    "MPCDesign",
    "Monitor",
    "NetworkedPlant",
    "NonFiniteError",
    "NonStationaryAttack",
    "NonStationaryPolicy",
    "ProbabilityError",
    "Protocol",
    "ProtocolError",
    "ReachabilityError",
    "ScalarAttackTerm",
    "Simulation",
    "SolverError",
    "StructureError",
    "SystemConfig",
    "alarm_probability",
    "alpha_max",
    "alpha_min",
    "as_protocol",
    "cost_increase_table",
    "critical_delivery",
    "curvature",
    "detection_aware_attack",
    "detection_tradeoff",
    "enumerate_box_qp",
    "errata",
    "expected_closed_loop_cost",
    "f_udp",
    "false_alarm_probability",
    "g_tcp",
    "iid_attack",
    "load_system",
    "maximize_box_qp",
    "mean_square_stable",
    "nonstationary_attack",
    "prediction_matrices",
    "reachability_rank",
    "scalar_attack_term",
    "simulate",
    "spectral_radius",
]
