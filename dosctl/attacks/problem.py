r"""The attacker's problem: a design, a protocol, a state and one constraint, checked once.

The shape of qpsolvers' ``Problem``/``Solution``: an :class:`AttackProblem` holds everything
that defines an attack problem and is checked once at construction (the protocol parsed, the
state checked, the constraint checked against the design's channel); :func:`solve` hands it
to a solver (a *family*), which returns a :class:`~dosctl.attacks.result.Attack`.

Constraints share one small base, :class:`Constraint`:

* :class:`RegionConstraint` -- the detection region ``C(M, L)`` (label ``eq:region``) under a
  reading: ``"per-step"`` (Section VI as printed), ``"running-mean"`` with a burn-in, or
  ``"horizon-mean"`` (:mod:`dosctl.attacks.nonstationary`, "Readings");
* :class:`AlarmBudget` -- a monitor and a probability: ``P(alarm by step T) <= probability``
  (beyond the paper; :mod:`dosctl.attacks.detection_aware`, :mod:`dosctl.attacks.budgeted`);
* :class:`~dosctl.attacks.jamming.ExpectedJamming` -- a randomised jammer: the expected number
  of jammed transmissions over the horizon is at most a limit (beyond the paper;
  :mod:`dosctl.attacks.jamming`, the worked example of a new constraint: one module, its
  families and its tests).

Families are registered by the solver modules (:func:`register`): ``"iid"`` (Theorems 1-2,
labels ``thm1``, ``thm2``) and ``"nonstationary"`` (Section VI) for a region;
``"iid"`` (the paper's horizon cost) and ``"closed-loop"`` (the exact closed-loop cost, IID,
front-loaded and free schedules) for an alarm budget; ``"iid"`` and ``"nonstationary"`` for
the jammer; ``"markov"`` (the worst stationary Gilbert--Elliott chain, the exact closed-loop
cost, certified; :mod:`dosctl.attacks.markov`) for a region and for an alarm budget.  A new
kind of constraint is one new subclass of :class:`Constraint` (its
:meth:`~Constraint.check`) and a solver registered for it.

Bursty channels.  A problem may be posed on a Gilbert--Elliott channel
(:meth:`dosctl.Channel.gilbert_elliott`): the region and the monitor are then centred at the
chains' stationary mean.  Only families registered with ``chains=True`` (``"markov"``) solve
it; every other family sets IID delivery means (label ``eq1``) and refuses it with an
:class:`~dosctl.InputError` naming the family (:func:`register`).
"""

from __future__ import annotations

import functools
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any, ClassVar, Self, TypeVar, cast

from .._validate import (
    FloatArray,
    as_float,
    as_int,
    as_probability,
    as_vector,
    ensure_instance,
)
from ..errors import InputError, RegionDimensionError
from ..model.design import MPCDesign
from ..model.protocols import Protocol, as_protocol
from ..monitors import DeliveryMonitor
from ..monitors.detection import DetectionRegion, check_region
from .result import Attack

__all__ = [
    "READINGS",
    "AlarmBudget",
    "AttackProblem",
    "Constraint",
    "RegionConstraint",
    "check_monitor",
    "check_probability",
    "check_reading",
    "families",
    "handles_chains",
    "register",
    "solve",
    "solver_options",
]

#: The readings of the detection region accepted by :class:`RegionConstraint`.
READINGS = ("per-step", "running-mean", "horizon-mean")


# ============================================================================== checks
def check_reading(reading: Any, burn_in: Any, *, name: str = "constraint") -> tuple[str, int]:
    """Parse a reading (one of :data:`READINGS`) and its ``burn_in`` (int >= 0).

    ``burn_in`` only means something for ``"running-mean"``; a nonzero value with another
    reading raises rather than being ignored.

    Raises
    ------
    InputError
        An unknown reading, a bad ``burn_in``, or a nonzero ``burn_in`` without running-mean.
    """
    if not isinstance(reading, str) or reading not in READINGS:
        raise InputError(
            f"{name} must be one of {', '.join(repr(c) for c in READINGS)}; found {reading!r}"
        )
    b = as_int("burn_in", burn_in, minimum=0)
    if b and reading != "running-mean":
        raise InputError(
            f"burn_in applies only to {name}='running-mean' (the steps the monitor leaves "
            f"unchecked); expected 0 with {name}={reading!r}, found {b}"
        )
    return reading, b


def solver_options(tol: Any, max_nodes: Any, time_limit: Any) -> tuple[float, int, float | None]:
    """The certified families' options: ``tol > 0``, ``max_nodes >= 1``, ``time_limit > 0``."""
    tol = as_float("tol", tol, minimum=0.0, strict_minimum=True)
    max_nodes = as_int("max_nodes", max_nodes, minimum=1)
    if time_limit is not None:
        time_limit = as_float("time_limit", time_limit, minimum=0.0, strict_minimum=True)
    return tol, max_nodes, time_limit


def check_probability(name: str, value: Any) -> float:
    """An alarm probability (a budget) in ``[0, 1]``: :func:`dosctl._validate.as_probability`.

    Raises
    ------
    InputError
        Not a real number (a bool, a string, ``None``, an object).
    NonFiniteError
        NaN or infinite.
    DimensionError
        An array that is not a scalar.
    ProbabilityError
        Outside ``[0, 1]``.
    """
    return as_probability(name, value)


def check_monitor(monitor: Any, design: MPCDesign) -> DeliveryMonitor:
    """A monitor of the design's channel model (any :class:`~dosctl.DeliveryMonitor`).

    Raises
    ------
    InputError
        Not a monitor.
    RegionDimensionError
        A monitor of another channel model or dimension than the plant (also a
        ``DimensionError``).
    RegionError
        A monitor centred elsewhere than the plant's nominal delivery (a running-mean
        monitor: its region, :func:`dosctl.check_region`).
    """
    if not isinstance(monitor, DeliveryMonitor):
        raise InputError(
            f"monitor must be a DeliveryMonitor; found {type(monitor).__name__} {monitor!r}"
        )
    plant = design.plant
    shared = bool(plant.shared_channel)
    want = 1 if shared else plant.m
    if monitor.shared != shared or monitor.dim != want:
        kind = "a shared channel (dim 1)" if shared else f"{plant.m} independent channels"
        found = "a shared channel" if monitor.shared else f"{monitor.dim} independent channel(s)"
        raise RegionDimensionError(
            f"monitor must watch the plant's channel model, {kind}; found {found} ({monitor!r}): "
            "its detection region does not fit the plant's channel"
        )
    return monitor.fits(plant.channel, name="monitor")


# ========================================================================= constraints
class Constraint(ABC):
    """The base of the attacker's constraints (one per :class:`AttackProblem`).

    A subclass holds its own data and implements :meth:`check`; solvers for it are
    registered with :func:`register`.
    """

    #: The family :func:`solve` uses when none is named.
    default_family: ClassVar[str]

    @abstractmethod
    def check(self, design: MPCDesign) -> Self:
        """The constraint with its arguments parsed and checked against the design's channel.

        Called once, by :class:`AttackProblem`.
        """


@dataclass(frozen=True)
class RegionConstraint(Constraint):
    """The detection region ``C(M, L)`` (label ``eq:region``) under a reading.

    Parameters
    ----------
    region : DetectionRegion
        The safe region, centred at the plant's nominal delivery, of its channel model.
    reading : {"per-step", "running-mean", "horizon-mean"}, optional
        How the region constrains the delivery means (:mod:`dosctl.attacks.nonstationary`,
        "Readings"); default ``"per-step"`` (Section VI as printed; for an IID attack every
        reading is the same constraint).
    burn_in : int, optional
        Steps the running-mean reading leaves unmonitored (0 for the other readings).
    """

    default_family: ClassVar[str] = "iid"

    region: DetectionRegion
    reading: str = "per-step"
    burn_in: int = 0

    def check(self, design: MPCDesign) -> Self:
        """Region fitted to the channel (:func:`dosctl.check_region`), reading parsed."""
        reg = check_region(self.region, design.plant.channel)
        reading, burn_in = check_reading(self.reading, self.burn_in)
        return replace(self, region=reg, reading=reading, burn_in=burn_in)


@dataclass(frozen=True)
class AlarmBudget(Constraint):
    """An alarm budget: ``P(monitor alarms by step steps) <= probability``.

    Parameters
    ----------
    monitor : DeliveryMonitor
        The operator's monitor, of the plant's channel model.
    probability : float or None
        The budget ``beta`` in ``[0, 1]``; ``None`` lets the solver choose its default (the
        closed-loop family: the detection probability of the paper's IID attack).
    steps : int
        The monitor's horizon ``T >= 1``.
    relative : bool, optional
        ``probability`` is an excess over the nominal false-alarm probability (the ``"iid"``
        family only).
    """

    default_family: ClassVar[str] = "closed-loop"

    monitor: DeliveryMonitor
    probability: float | None
    steps: int
    relative: bool = False

    def check(self, design: MPCDesign) -> Self:
        """Monitor of the plant's channel model, budget a probability, ``steps >= 1``."""
        steps = as_int("steps", self.steps, minimum=1)
        mon = check_monitor(self.monitor, design)
        prob = None if self.probability is None else check_probability("budget", self.probability)
        return replace(self, monitor=mon, probability=prob, steps=steps,
                       relative=bool(self.relative))


# ============================================================================= problem
class AttackProblem:
    """The attacker's problem, checked once: ``(design, protocol, x0, constraint)``.

    Parameters
    ----------
    design : MPCDesign
        The operator's design; its plant fixes the channel model.
    protocol : Protocol or str
        ``"udp"`` or ``"tcp"`` (parsed once, :func:`dosctl.model.protocols.as_protocol`).
    x0 : array_like (n,) or None
        The state the cost starts from; ``None`` takes the plant's initial-state
        distribution.
    constraint : Constraint
        The attacker's constraint, checked against the design's channel once.
    x_cov : array_like (n, n), optional
        Initial-state covariance of the closed-loop cost (alarm-budget ``"closed-loop"``
        family only; as for :func:`dosctl.expected_closed_loop_cost`).
    state_name : str, optional
        Name of the state in error messages (the public functions call it ``"x"``).

    Attributes
    ----------
    design : MPCDesign
    protocol : Protocol
    x0 : numpy.ndarray (n,) or None
    constraint : Constraint
    x_cov : object
    """

    def __init__(
        self,
        design: MPCDesign,
        protocol: Protocol | str,
        x0: Any,
        constraint: Constraint,
        *,
        x_cov: Any = None,
        state_name: str = "x0",
    ) -> None:
        self.design: MPCDesign = ensure_instance("design", design, MPCDesign)
        # a bursty channel is a problem too: the families that set IID means refuse it
        # (register(..., chains=False)), the Markov family (dosctl.attacks.markov) solves it
        self.protocol: Protocol = as_protocol(protocol)
        self.constraint: Constraint = ensure_instance(
            "constraint", constraint, Constraint  # type: ignore[type-abstract]
        ).check(self.design)
        self.x0: FloatArray | None = (
            None if x0 is None else as_vector(state_name, x0, self.design.plant.n)
        )
        self.x_cov = x_cov

    def __repr__(self) -> str:
        return (
            f"AttackProblem(protocol={self.protocol.value!r}, "
            f"x0={None if self.x0 is None else self.x0.tolist()}, constraint={self.constraint!r})"
        )


# ============================================================================== solvers
Solver = Callable[..., Attack]
_S = TypeVar("_S", bound=Solver)
_SOLVERS: dict[tuple[type[Constraint], str], Solver] = {}
_CHAINS: set[tuple[type[Constraint], str]] = set()


def register(kind: type[Constraint], family: str, *, chains: bool = False) -> Callable[[_S], _S]:
    """Decorator: ``solver(problem, **options)`` solves ``kind`` problems as ``family``.

    Parameters
    ----------
    kind : type of Constraint
        The constraint the family solves.
    family : str
        The family's name (:func:`solve`'s ``family``).
    chains : bool, optional
        Whether the family handles a bursty (Gilbert--Elliott) channel
        (:meth:`dosctl.Channel.gilbert_elliott`).  ``False`` (default): the family sets IID
        delivery means (label ``eq1``) and the solver returned refuses a problem on a bursty
        channel with an :class:`~dosctl.InputError` (:meth:`dosctl.Channel.require_iid`),
        whether it is called through :func:`solve` or directly.
    """

    def deco(fn: _S) -> _S:
        if chains:
            _CHAINS.add((kind, family))
            _SOLVERS[(kind, family)] = fn
            return fn

        @functools.wraps(fn)
        def iid_only(problem: AttackProblem, *args: Any, **options: Any) -> Attack:
            chained = sorted(f for (k, f) in _CHAINS if k is kind)
            hint = f" (on a bursty channel use the family {', '.join(map(repr, chained))})"
            problem.design.plant.channel.require_iid(
                f"the attack problem's {family!r} family of a {kind.__name__}"
                + (hint if chained else "")
            )
            return fn(problem, *args, **options)

        _SOLVERS[(kind, family)] = iid_only
        return cast(_S, iid_only)

    return deco


def handles_chains(kind: type[Constraint], family: str) -> bool:
    """Whether a registered family solves problems on a bursty channel (:func:`register`)."""
    return (kind, family) in _CHAINS


def families(kind: type[Constraint]) -> tuple[str, ...]:
    """The families registered for a kind of constraint."""
    return tuple(f for (k, f) in _SOLVERS if k is kind)


def solve(problem: AttackProblem, family: str | None = None, **options: Any) -> Attack:
    """Solve an attack problem with one family of attacks.

    Parameters
    ----------
    problem : AttackProblem
        The checked problem.
    family : str, optional
        The family (:func:`families` of the constraint's kind); default the constraint's
        ``default_family``.
    **options
        The family's solver options (those of the matching public function:
        :func:`~dosctl.iid_attack`, :func:`~dosctl.nonstationary_attack`,
        :func:`~dosctl.detection_aware_attack`, :func:`~dosctl.budgeted_attack`).

    Returns
    -------
    Attack
        The family's result.

    Raises
    ------
    InputError
        Not an :class:`AttackProblem`, or a family not registered for its constraint.
    """
    prob = ensure_instance("problem", problem, AttackProblem)
    kind = type(prob.constraint)
    fam = kind.default_family if family is None else family
    fn = _SOLVERS.get((kind, fam))
    if fn is None:
        raise InputError(
            f"family must be one of {families(kind)} for a {kind.__name__}; found {family!r}"
        )
    return fn(prob, **options)
