"""dosctl: denial-of-service attacks on control systems with packet loss.

Implements and checks "Denial of Service Attacks on Control Systems with Packet Loss"
(Casbolt, Esnaola, Jones). Conventions: ``delivery`` is the probability that a packet is
delivered (V = 1 means delivered).
"""

from . import plot as plot
from ._version import __version__ as __version__
from .attacks.budgeted import BudgetedAttack, budgeted_attack
from .attacks.cost_increase import cost_increase_table
from .attacks.detection_aware import (
    DetectionAwareAttack,
    detection_aware_attack,
    detection_tradeoff,
)
from .attacks.iid import IIDAttack, IIDPolicy, iid_attack
from .attacks.nonstationary import NonStationaryAttack, NonStationaryPolicy, nonstationary_attack
from .channel import Channel
from .closedloop import Simulation, simulate
from .config import SystemConfig, load_system, schema_rows, template
from .design import AttackQuadratic, MPCDesign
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
    DosctlWarning,
    InputError,
    JournalMismatchError,
    NonFiniteError,
    OutputError,
    ProbabilityError,
    ProtocolError,
    ReachabilityError,
    RegionDimensionError,
    RegionError,
    SolverError,
    StructureError,
)
from .moments import (
    ClosedLoopMoments,
    critical_delivery,
    expected_closed_loop_cost,
    mean_square_stable,
    spectral_radius,
)
from .monitors import (
    AlarmProbability,
    Calibration,
    CusumMonitor,
    DeliveryMonitor,
    EWMAMonitor,
    RunningMeanMonitor,
    WindowMonitor,
    calibrate,
)
from .paper.errata import errata
from .plant import NetworkedPlant, reachable_subsystem, unreachable_modes
from .protocols import Protocol
from .sweep import sweep

__all__ = [
    "AlarmProbability",
    "AttackQuadratic",
    "BudgetedAttack",
    "Calibration",
    "Channel",
    "ClosedLoopMoments",
    "ConfigError",
    "ContinuousTimeError",
    "CusumMonitor",
    "DefinitenessError",
    "DeliveryMonitor",
    "DetectionAwareAttack",
    "DetectionRegion",
    "DimensionError",
    "DosctlError",
    "DosctlWarning",
    "EWMAMonitor",
    "IIDAttack",
    "IIDPolicy",
    "InputError",
    "JournalMismatchError",
    "MPCDesign",
    "Monitor",
    "NetworkedPlant",
    "NonFiniteError",
    "NonStationaryAttack",
    "NonStationaryPolicy",
    "OutputError",
    "ProbabilityError",
    "Protocol",
    "ProtocolError",
    "ReachabilityError",
    "RegionDimensionError",
    "RegionError",
    "RunningMeanMonitor",
    "Simulation",
    "SolverError",
    "StructureError",
    "SystemConfig",
    "WindowMonitor",
    "alarm_probability",
    "budgeted_attack",
    "calibrate",
    "check_region",
    "cost_increase_table",
    "critical_delivery",
    "detection_aware_attack",
    "detection_tradeoff",
    "errata",
    "expected_closed_loop_cost",
    "false_alarm_probability",
    "iid_attack",
    "load_system",
    "mean_square_stable",
    "nonstationary_attack",
    "reachable_subsystem",
    "schema_rows",
    "simulate",
    "spectral_radius",
    "sweep",
    "template",
    "unreachable_modes",
]
