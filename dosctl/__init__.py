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
from .channel import Channel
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
from .detection import (
    DetectionRegion,
    Monitor,
    alarm_probability,
    check_region,
    false_alarm_probability,
)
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
    RegionDimensionError,
    RegionError,
    SolverError,
    StructureError,
)
from .paper.errata import errata
from .plant import NetworkedPlant, reachability_rank, reachable_subsystem, unreachable_modes
from .protocols import Protocol, as_protocol

__version__ = "0.1.0"

__all__ = [
    "AttackQuadratic",
    "BoxQPResult",
    "Channel",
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
    "RegionDimensionError",
    "RegionError",
    "ScalarAttackTerm",
    "Simulation",
    "SolverError",
    "StructureError",
    "SystemConfig",
    "alarm_probability",
    "alpha_max",
    "alpha_min",
    "as_protocol",
    "check_region",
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
    "reachable_subsystem",
    "scalar_attack_term",
    "simulate",
    "spectral_radius",
    "unreachable_modes",
]
