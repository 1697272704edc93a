"""dosctl: denial-of-service attacks on control systems with packet loss.

Implements and checks "Denial of Service Attacks on Control Systems with Packet Loss"
(Casbolt, Esnaola, Jones). Conventions: ``delivery`` is the probability that a packet is
delivered (V = 1 means delivered).
"""

import importlib as _importlib
import typing as _typing

from ._registry import ATTACK_LOADERS as _ATTACK_LOADERS
from ._version import __version__ as __version__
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
from .infra.sweep import sweep

if _typing.TYPE_CHECKING:
    from . import plot as plot
    from .attacks.budget.game import DefenceGame, randomised_defence
    from .attacks.budgeted import BudgetedAttack, budgeted_attack
    from .attacks.cost_increase import cost_increase_table
    from .attacks.detection_aware import (
        DetectionAwareAttack,
        detection_aware_attack,
        detection_tradeoff,
    )
    from .attacks.iid import IIDAttack, iid_attack
    from .attacks.jamming import (
        ExpectedJamming,
        JammingAttack,
        JammingBudget,
        jamming_attack,
        jamming_schedule,
    )
    from .attacks.markov import MarkovAttack, markov_attack
    from .attacks.nonstationary import NonStationaryAttack, nonstationary_attack
    from .attacks.policy import IIDPolicy, NonStationaryPolicy
    from .attacks.problem import AlarmBudget, AttackProblem, RegionConstraint
    from .infra.config import SystemConfig, load_system, schema_rows, template
    from .loop.before_alarm import BeforeAlarm, cost_before_alarm
    from .loop.closedloop import Simulation, simulate
    from .loop.moments import (
        ClosedLoopMoments,
        critical_curve,
        critical_delivery,
        expected_closed_loop_cost,
        mean_square_stable,
        spectral_radius,
    )
    from .model.channel import Channel
    from .model.design import AttackQuadratic, MPCDesign
    from .model.gilbert_elliott import GilbertElliott
    from .model.plant import NetworkedPlant, reachable_subsystem, unreachable_modes
    from .model.protocols import Protocol
    from .monitors import (
        AlarmProbability,
        Calibration,
        CusumMonitor,
        DeliveryMonitor,
        EWMAMonitor,
        MonitorAlarms,
        RunningMeanMonitor,
        WindowMonitor,
        calibrate,
    )
    from .monitors.detection import alarm_probability, false_alarm_probability
    from .monitors.region import DetectionRegion, check_region
    from .paper.errata import errata

# ``import dosctl`` imports only the light modules above (standard library only): the error
# classes and ``sweep`` (:mod:`dosctl.infra.sweep`, whose numpy, pandas and tqdm are imported
# inside its functions).  Every other public name is imported on first access (PEP 562).

#: Public name -> the submodule (relative to dosctl) that defines it, imported on first access;
#: ``plot`` is the submodule :mod:`dosctl.plot` itself.
_LAZY: dict[str, str] = {
    "plot": "plot",
    "BudgetedAttack": "attacks.budgeted",
    "budgeted_attack": "attacks.budgeted",
    "DefenceGame": "attacks.budget.game",
    "randomised_defence": "attacks.budget.game",
    "cost_increase_table": "attacks.cost_increase",
    "DetectionAwareAttack": "attacks.detection_aware",
    "detection_aware_attack": "attacks.detection_aware",
    "detection_tradeoff": "attacks.detection_aware",
    "IIDAttack": "attacks.iid",
    "IIDPolicy": "attacks.policy",
    "iid_attack": "attacks.iid",
    "ExpectedJamming": "attacks.jamming",
    "JammingAttack": "attacks.jamming",
    "jamming_attack": "attacks.jamming",
    "JammingBudget": "attacks.jamming",
    "jamming_schedule": "attacks.jamming",
    "MarkovAttack": "attacks.markov",
    "markov_attack": "attacks.markov",
    "NonStationaryAttack": "attacks.nonstationary",
    "NonStationaryPolicy": "attacks.policy",
    "nonstationary_attack": "attacks.nonstationary",
    "AlarmBudget": "attacks.problem",
    "AttackProblem": "attacks.problem",
    "RegionConstraint": "attacks.problem",
    "Channel": "model.channel",
    "GilbertElliott": "model.gilbert_elliott",
    "BeforeAlarm": "loop.before_alarm",
    "cost_before_alarm": "loop.before_alarm",
    "Simulation": "loop.closedloop",
    "simulate": "loop.closedloop",
    "SystemConfig": "infra.config",
    "load_system": "infra.config",
    "schema_rows": "infra.config",
    "template": "infra.config",
    "AttackQuadratic": "model.design",
    "MPCDesign": "model.design",
    "DetectionRegion": "monitors.region",
    "alarm_probability": "monitors.detection",
    "check_region": "monitors.region",
    "false_alarm_probability": "monitors.detection",
    "ClosedLoopMoments": "loop.moments",
    "critical_curve": "loop.moments",
    "critical_delivery": "loop.moments",
    "expected_closed_loop_cost": "loop.moments",
    "mean_square_stable": "loop.moments",
    "spectral_radius": "loop.moments",
    "AlarmProbability": "monitors",
    "Calibration": "monitors",
    "CusumMonitor": "monitors",
    "DeliveryMonitor": "monitors",
    "EWMAMonitor": "monitors",
    "MonitorAlarms": "monitors",
    "RunningMeanMonitor": "monitors",
    "WindowMonitor": "monitors",
    "calibrate": "monitors",
    "errata": "paper.errata",
    "NetworkedPlant": "model.plant",
    "reachable_subsystem": "model.plant",
    "unreachable_modes": "model.plant",
    "Protocol": "model.protocols",
}

# the named attacks "iid" and "nonstationary" of simulate: registered by dosctl.attacks.named,
# imported by simulate the first time it meets a name it does not know (dosctl._registry)
_ATTACK_LOADERS.append(lambda: _importlib.import_module(".attacks.named", __name__))

__all__ = [
    "AlarmBudget",
    "AlarmProbability",
    "AttackProblem",
    "AttackQuadratic",
    "BeforeAlarm",
    "BudgetedAttack",
    "Calibration",
    "Channel",
    "ClosedLoopMoments",
    "ConfigError",
    "ContinuousTimeError",
    "CusumMonitor",
    "DefenceGame",
    "DefinitenessError",
    "DeliveryMonitor",
    "DetectionAwareAttack",
    "DetectionRegion",
    "DimensionError",
    "DosctlError",
    "DosctlWarning",
    "EWMAMonitor",
    "ExpectedJamming",
    "GilbertElliott",
    "IIDAttack",
    "IIDPolicy",
    "InputError",
    "JammingAttack",
    "JammingBudget",
    "JournalMismatchError",
    "MPCDesign",
    "MarkovAttack",
    "MonitorAlarms",
    "NetworkedPlant",
    "NonFiniteError",
    "NonStationaryAttack",
    "NonStationaryPolicy",
    "OutputError",
    "ProbabilityError",
    "Protocol",
    "ProtocolError",
    "ReachabilityError",
    "RegionConstraint",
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
    "cost_before_alarm",
    "cost_increase_table",
    "critical_curve",
    "critical_delivery",
    "detection_aware_attack",
    "detection_tradeoff",
    "errata",
    "expected_closed_loop_cost",
    "false_alarm_probability",
    "iid_attack",
    "jamming_attack",
    "jamming_schedule",
    "load_system",
    "markov_attack",
    "mean_square_stable",
    "nonstationary_attack",
    "randomised_defence",
    "reachable_subsystem",
    "schema_rows",
    "simulate",
    "spectral_radius",
    "sweep",
    "template",
    "unreachable_modes",
]


if not _typing.TYPE_CHECKING:  # type checkers see the imports above, and no catch-all

    def __getattr__(name: str) -> object:
        """Import the submodule that defines ``name`` (PEP 562), cache the name, return it."""
        module = _LAZY.get(name)
        if module is None:
            raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
        mod = _importlib.import_module(f".{module}", __name__)
        value = mod if name == module else getattr(mod, name)
        globals()[name] = value
        return value


def __dir__() -> list[str]:
    """The module's names, the lazy ones included (every name of ``__all__``)."""
    return sorted({*globals(), *_LAZY})
