r"""Monte Carlo simulation of the closed loop under packet-drop attacks.

The operator applies the first block of :math:`\Upsilon^*` (label ``eq:Upsilon``), a constant
gain: :math:`u_k = -K X_k` (:meth:`dosctl.MPCDesign.feedback_gain`).  With the lossy channel of
label ``eq1`` the loop is the jump linear system

.. math:: X_{k+1} = A X_k - B V_k K X_k + W_k, \qquad W_k \sim N(0, \Sigma_W),

``V_k = diag(v_k)`` with ``v_k`` Bernoulli deliveries (``1`` = delivered)
whose true means are set by the attacker.  On a **shared channel** one draw per step gates
all inputs (``v_k = nu_k 1_m``); with **independent channels** one draw per input and step.

Stage cost (the horizon cost of label ``eq4`` restricted to its first step, the input cost
charged on the delivered input):

.. math:: l_k = X_k' Q X_k + (V_k u_k)' \Psi_0 (V_k u_k),

with :math:`\Psi_0` the first ``m x m`` block of the design's ``Psi`` (diagonal).  The
**cumulative cost** is ``cumulative_cost[k] = l_0 + ... + l_k`` (steps ``0..k``, so entry
``steps - 1`` sums all ``steps`` stage costs; the final state ``X_steps`` is not costed).

Exact moments and mean-square stability are in :mod:`dosctl.loop.moments`.

Contents
--------
* :func:`simulate` -- Monte Carlo, vectorised over realisations, with fixed, per-step or
  state-feedback attacks and any delivery monitor (the paper's running mean of label
  ``eq:region``, a window, an EWMA, a CUSUM: :mod:`dosctl.monitors`);
* :func:`_simulate_loop` -- the straightforward per-realisation reference implementation
  (same random numbers), used by the tests and the benchmarks.

Over 500 lines for one reason: the vectorised simulation and its per-realisation reference
implementation are one concept kept side by side, so that both draw the same random numbers
and the tests can hold them equal.
"""

from __future__ import annotations

import dataclasses
import inspect
import sys
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, TypeAlias

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray
from tqdm.auto import tqdm

from .._memory import check_memory
from .._registry import ATTACK_RESOLVERS as _RESOLVERS
from .._registry import load_attacks
from .._validate import (
    FloatArray,
    as_float_array,
    as_int,
    as_probability,
    as_rng,
    check_probabilities,
    describe,
    ensure_instance,
)
from ..errors import DimensionError, InputError, ProbabilityError
from ..model.channel import Channel
from ..model.design import MPCDesign, parse_design_protocol
from ..model.gilbert_elliott import GilbertElliott, as_chain
from ..model.protocols import Protocol
from ..monitors.alarms import MonitorAlarms, watch
from ..monitors.base import DeliveryMonitor
from ..monitors.estimate import mean_interval
from ..monitors.region import DetectionRegion, check_region
from ..monitors.running_mean import RunningMeanMonitor

__all__ = [
    "ATTACK_RESOLVERS",
    "AttackPolicy",
    "AttackResolver",
    "AttackSpec",
    "HistoryAttackPolicy",
    "Simulation",
    "simulate",
]

BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.intp]

#: Tolerance on the sum of a randomised attack's weights (its coin must be a distribution).
WEIGHTS_ATOL = 1e-9

#: A state-feedback attacker: ``policy(k, X) -> means`` with ``k = 0..steps-1`` the time index
#: of the delivery ``V_k`` that gates ``u_k = -K X_k``, ``X`` the current states
#: ``(realizations, n)``; returns delivery means ``(realizations, m)`` or ``(m,)``.  A policy
#: that also accepts a keyword ``delivered`` is a :data:`HistoryAttackPolicy`.
AttackPolicy: TypeAlias = Callable[[int, FloatArray], ArrayLike]

#: An attacker that sees the realised deliveries: ``policy(k, X, delivered=D) -> means``, with
#: ``D`` the booleans ``V_0..V_{k-1}`` of each realisation, shape ``(realizations, k, m)``
#: (``True`` = delivered; equal columns on a shared channel; a read-only view, valid during the
#: call only).  :func:`simulate` detects it by the keyword ``delivered`` in the policy's
#: signature (once per run); policies without it are called as ``policy(k, X)``, as before.
HistoryAttackPolicy: TypeAlias = Callable[..., ArrayLike]

#: What :func:`simulate` accepts as ``attack``: ``"nominal"``, a registered name, a fixed
#: delivery (float, ``(m,)`` or ``(steps, m)``) or an :data:`AttackPolicy`.
AttackSpec: TypeAlias = str | float | ArrayLike | AttackPolicy | GilbertElliott

#: ``resolver(design, protocol, region) -> policy or fixed delivery``; ``region`` is the
#: detection region the attacker must respect (``None`` when :func:`simulate` got no region),
#: already checked against the plant.  A resolver that also takes a keyword ``x`` is called
#: with ``x=`` the state the run starts from (``x0``, or the plant's ``x_mean`` when ``x0`` is
#: ``None``): a stationary attack is solved there, and :attr:`Simulation.attack_state`
#: records it.
AttackResolver: TypeAlias = Callable[..., AttackSpec]

#: Registry of named attacks for :func:`simulate` (``"iid"``, ``"nonstationary"``, ...), filled
#: by the modules that construct the attacks (``import dosctl`` has :func:`simulate` import
#: :mod:`dosctl.attacks.named` when it meets a name not registered yet).  ``"nominal"`` is
#: built in.
ATTACK_RESOLVERS: dict[str, AttackResolver] = _RESOLVERS

#: ``progress=None`` shows a bar only on a TTY and when ``realizations * steps`` reaches this.
PROGRESS_MIN_WORK = 5_000_000


# =========================================================================== helpers

def _psd_factor(mat: FloatArray) -> FloatArray:
    """A factor ``L`` with ``L L' = mat`` for a symmetric PSD matrix (eigen-decomposition)."""
    w, U = np.linalg.eigh(0.5 * (mat + mat.T))
    return np.asarray(U * np.sqrt(np.clip(w, 0.0, None)), dtype=float)




# =========================================================================== simulation
@dataclass(frozen=True)
class Simulation:
    """Monte Carlo realisations of the closed loop.

    Attributes
    ----------
    states : ndarray, shape (R, steps + 1, n)
        ``X_k``, ``k = 0..steps``.
    inputs : ndarray, shape (R, steps, m)
        Commanded inputs ``u_k = -K X_k`` (applied only where delivered).
    delivered : ndarray of bool, shape (R, steps, m)
        ``V_k`` (``True`` = delivered); equal columns on a shared channel.
    means : ndarray, shape (R, steps, m)
        True delivery means the attacker set at each step.
    running_delivery : ndarray, shape (R, steps, m)
        The monitor's running mean ``hat mu_k`` after ``k + 1`` samples (label ``eq:region``).
    stage_cost : ndarray, shape (R, steps)
        ``l_k`` per realisation.
    cumulative_cost : ndarray, shape (R, steps)
        ``sum_{j <= k} l_j``.
    alarms : MonitorAlarms or None
        The alarms of the operator's monitor (:func:`simulate`'s ``monitor``, or the paper's
        running mean on its ``region``): per-realisation flags per step, the alarm rate by the
        last step with its Clopper-Pearson interval, the exact alarm probability where the
        monitor has one and the attack's means are fixed; ``None`` without a monitor.
    protocol : Protocol
        Protocol of the operator's gain.
    attack_state : ndarray, shape (n,), or None
        The state a named stationary attack (``"iid"``) was solved at: the run's ``x0``, or the
        plant's ``x_mean`` when ``x0`` was ``None``.  ``None`` for other attacks (fixed
        deliveries, policies that re-solve at every state).
    component : ndarray of int, shape (R,), or None
        For a randomised attack (an attack result with several ``components``, e.g. the
        ``"mixed"`` family of :func:`dosctl.budgeted_attack`): the component each realisation
        drew at the start (its means are ``means[r] = components[component[r]]``).  ``None``
        for every other attack.
    """

    states: FloatArray
    inputs: FloatArray
    delivered: BoolArray
    means: FloatArray
    running_delivery: FloatArray
    stage_cost: FloatArray
    cumulative_cost: FloatArray
    alarms: MonitorAlarms | None
    protocol: Protocol
    attack_state: FloatArray | None = None
    component: IntArray | None = None

    @property
    def realizations(self) -> int:
        """Number of realisations ``R``."""
        return int(self.states.shape[0])

    @property
    def steps(self) -> int:
        """Number of steps."""
        return int(self.stage_cost.shape[1])

    @property
    def terminal_cost(self) -> float:
        """Mean over realisations of the last cumulative cost.

        The paper's "terminal cost" (Section VII, 1000 realisations) is read as the sample mean
        of ``sum_{k=0}^{steps-1} l_k``; it estimates
        :attr:`ClosedLoopMoments.terminal_cost`.
        """
        return float(np.mean(self.cumulative_cost[:, -1]))

    def terminal_cost_ci(self, level: float = 0.99) -> tuple[float, float]:
        """Normal-approximation confidence interval of :attr:`terminal_cost`.

        Parameters
        ----------
        level : float, optional
            Confidence level in ``(0, 1)`` (default 0.99).

        Returns
        -------
        (float, float)
            ``mean -/+ z s / sqrt(R)``, ``s`` the sample standard deviation (``ddof = 1``).
        """
        level = as_probability("level", level, strict=True)
        _, low, high = mean_interval(self.cumulative_cost[:, -1], level)
        return (low, high)

    def to_pandas(self) -> pd.DataFrame:
        """Tidy table, one row per realisation and step ``k = 0..steps``.

        Returns
        -------
        pandas.DataFrame
            Columns ``realization``, ``step``, ``state_i``, ``input_i``, ``delivered_i``,
            ``mean_i``, ``running_delivery_i``, ``stage_cost``, ``cumulative_cost``, with a
            monitor ``alarm`` and, for a randomised attack, ``component`` (the realisation's
            draw, :attr:`component`).  Per-step quantities are NaN on the row ``step = steps``,
            which holds the final state only.  ``attrs["attack_state"]`` is
            :attr:`attack_state` as a list (or ``None``), ``attrs["protocol"]`` the protocol.
        """
        R, T1, n = self.states.shape
        T = T1 - 1
        m = self.inputs.shape[2]

        def pad(a: NDArray[Any]) -> FloatArray:
            out = np.full((R, T1), np.nan)
            out[:, :T] = a
            return out.ravel()

        data: dict[str, Any] = {
            "realization": np.repeat(np.arange(R), T1),
            "step": np.tile(np.arange(T1), R),
        }
        for i in range(n):
            data[f"state_{i}"] = self.states[:, :, i].ravel()
        for i in range(m):
            data[f"input_{i}"] = pad(self.inputs[:, :, i])
            data[f"delivered_{i}"] = pad(self.delivered[:, :, i].astype(float))
            data[f"mean_{i}"] = pad(self.means[:, :, i])
            data[f"running_delivery_{i}"] = pad(self.running_delivery[:, :, i])
        data["stage_cost"] = pad(self.stage_cost)
        data["cumulative_cost"] = pad(self.cumulative_cost)
        if self.alarms is not None:
            data["alarm"] = pad(self.alarms.alarm.astype(float))
        if self.component is not None:
            data["component"] = np.repeat(self.component, T1)
        df = pd.DataFrame(data)
        df.attrs["protocol"] = str(self.protocol)
        df.attrs["attack_state"] = (
            None if self.attack_state is None else [float(v) for v in self.attack_state]
        )
        return df


@dataclass(frozen=True)
class _Mixture:
    """A randomised attack: a coin at the start picks one schedule of means for the run."""

    weights: FloatArray  # (k,), a probability vector
    components: FloatArray  # (k, steps, m)


@dataclass(frozen=True)
class _Setup:
    A: FloatArray
    B: FloatArray
    K: FloatArray
    Q: FloatArray
    psi: FloatArray
    Lw: FloatArray
    channel: Channel
    n: int
    m: int
    table: FloatArray | None  # fixed (steps, m) means, or None for a policy or a chain
    policy: AttackPolicy | None
    chain: GilbertElliott | None  # Gilbert-Elliott chains drawing the means (bursty)
    history: bool  # the policy takes the realised deliveries (keyword ``delivered``)
    monitor: DeliveryMonitor | None
    protocol: Protocol
    attack_state: FloatArray | None
    mixture: _Mixture | None = None  # a randomised attack (table and policy are None)
    component: IntArray | None = None  # each realisation's draw of it, set by _entrance

    @property
    def shared(self) -> bool:
        return self.channel.is_shared


def _start_state(design: MPCDesign, X0: FloatArray | None) -> FloatArray:
    """The state a stationary named attack is solved at: ``x0`` or the plant's ``x_mean``."""
    if X0 is None:
        return design.plant.x_mean.copy()
    if X0.ndim == 1:
        return X0.copy()
    if np.all(X0 == X0[:1]):
        return X0[0].copy()
    raise InputError(
        "x0 must be one state (shape (n,)) for an attack solved at the start of the run; "
        f"found {X0.shape[0]} different initial states (shape {X0.shape})"
    )


def _takes_history(policy: Any) -> bool:
    """Whether a policy accepts the keyword ``delivered`` (a :data:`HistoryAttackPolicy`)."""
    try:
        params = inspect.signature(policy).parameters
    except (TypeError, ValueError):  # pragma: no cover - builtins without a signature
        return False
    p = params.get("delivered")
    return p is not None and p.kind is not inspect.Parameter.POSITIONAL_ONLY


def _takes_state(resolver: AttackResolver) -> bool:
    try:
        params = inspect.signature(resolver).parameters
    except (TypeError, ValueError):  # pragma: no cover - builtins without a signature
        return False
    return "x" in params and params["x"].kind is not inspect.Parameter.POSITIONAL_ONLY


def _resolve_attack(
    design: MPCDesign,
    proto: Protocol,
    attack: Any,
    region: DetectionRegion | None,
    steps: int,
    X0: FloatArray | None,
) -> tuple[FloatArray | None, AttackPolicy | None, FloatArray | None, _Mixture | None]:
    spec: Any = attack
    state: FloatArray | None = None
    if isinstance(spec, str) and spec.strip().lower() == "nominal":
        spec = None
    elif isinstance(spec, str):
        key = spec.strip().lower()
        if key not in ATTACK_RESOLVERS:
            load_attacks()
        if key not in ATTACK_RESOLVERS:
            known = ", ".join(sorted(["nominal", *ATTACK_RESOLVERS]))
            raise InputError(
                f"attack names an unknown attack; expected one of: {known} (or a delivery, "
                f"a policy(k, X)); found {describe(spec)}"
            )
        resolver = ATTACK_RESOLVERS[key]
        if _takes_state(resolver):
            state = _start_state(design, X0)
            spec = resolver(design, proto, region, x=state)
        else:
            spec = resolver(design, proto, region)
        if isinstance(spec, str) and spec != "nominal":
            raise InputError(
                f"attack resolver {key!r} must return a policy or a delivery; found {spec!r}"
            )
    spec = _own_attack(design, proto, spec, steps)
    if isinstance(spec, _Mixture):
        return None, None, state, spec
    if callable(spec):
        return None, spec, state, None
    return design.plant.channel.table(spec, steps, name="attack"), None, state, None


def _own_attack(design: MPCDesign, proto: Protocol, spec: Any, steps: int) -> Any:
    """The attack objects of dosctl (policies, results) as :func:`simulate` runs them.

    A closed-loop policy of :mod:`dosctl.attacks.policy` (an object with a ``closed_loop``
    method, a ``design`` and a ``protocol``) runs as its ``closed_loop``; an attack result
    (:class:`dosctl.attacks.result.Attack`: ``delivery``, ``expected_cost``, ``certified``)
    runs as its ``delivery``, or, when it has ``weights`` and ``components`` with more than
    one component (a randomised attack), as that mixture (a :class:`_Mixture`,
    :func:`_mixture`). Either must have been computed for this design and protocol.
    """
    closed = getattr(spec, "closed_loop", None)
    is_policy = callable(closed) and hasattr(spec, "protocol") and hasattr(spec, "design")
    is_result = all(hasattr(spec, a) for a in ("delivery", "expected_cost", "certified"))
    if not (is_policy or is_result):
        return spec
    kind = type(spec).__name__
    _check_protocol(spec, proto)
    if is_policy:
        if spec.design is not design:
            raise InputError(
                f"attack must be a policy of the design simulated; found a {kind} built on "
                "another MPCDesign"
            )
        return closed
    rows = np.shape(spec.delivery)
    if len(rows) == 2 and rows[0] != steps:
        raise _uncovered(kind, rows[0], steps)
    mixture = _mixture(design.plant.channel, spec, steps, kind)
    return spec.delivery if mixture is None else mixture


def _check_protocol(spec: Any, proto: Protocol) -> None:
    """An attack result or policy of dosctl must be computed for the protocol simulated."""
    if spec.protocol != proto:
        raise InputError(
            f"attack must be computed for the protocol simulated ({proto}); found a "
            f"{type(spec).__name__} for {spec.protocol}"
        )


def _uncovered(kind: str, rows: int, steps: int) -> InputError:
    """The error of an attack result whose schedule does not have the run's ``steps`` rows."""
    return InputError(
        f"attack must cover the run: the {kind}'s schedule has {rows} steps and the run "
        f"has steps = {steps}; simulate {rows} steps, or let the attacker re-solve at "
        "every state (attack='nonstationary' or a NonStationaryPolicy's closed_loop)"
    )


def _mixture(channel: Channel, spec: Any, steps: int, kind: str) -> _Mixture | None:
    """The randomised attack of a result with ``weights`` (k,) and ``components`` (k, steps, m).

    Both are checked (a probability vector; one schedule of means per weight covering the
    run, fitting the channel).  ``None`` for a result without them or with one component,
    which runs as its ``delivery`` exactly as a schedule of means
    (:class:`dosctl.attacks.budgeted.BudgetedAttack`: ``weights = [1]``,
    ``components = delivery[None]``).

    Raises
    ------
    DimensionError, ProbabilityError, InputError
        Naming ``attack``: weights not a vector in ``[0, 1]`` summing to 1 (within
        :data:`WEIGHTS_ATOL`), components not shaped ``(k, steps, m)`` or not means in
        ``[0, 1]`` (equal columns on a shared channel), a schedule not covering the run.
    """
    if not (hasattr(spec, "weights") and hasattr(spec, "components")):
        return None
    w = as_float_array(f"attack weights (the {kind}'s coin)", spec.weights)
    if w.ndim != 1 or w.size == 0:
        raise DimensionError(
            f"attack weights (the {kind}'s coin) must be a vector (k,) with one probability "
            f"per component; found shape {w.shape}"
        )
    check_probabilities(f"attack weights (the {kind}'s coin)", w)
    total = float(w.sum())
    if abs(total - 1.0) > WEIGHTS_ATOL:
        raise ProbabilityError(
            f"attack weights (the {kind}'s coin) must sum to 1 (a probability vector); "
            f"found a sum of {total!r}"
        )
    k = w.size
    name = f"attack components (the {kind}'s schedules)"
    comps = as_float_array(name, spec.components)
    width = channel.nominal.shape[0]
    if comps.ndim == 3 and comps.shape[1] != steps:
        raise _uncovered(kind, comps.shape[1], steps)
    if comps.ndim != 3 or comps.shape != (k, steps, width):
        raise DimensionError(
            f"{name} must have shape ({k}, {steps}, {width}) (one schedule of means per "
            f"weight); found {comps.shape}"
        )
    check_probabilities(name, comps)
    channel.check_rows(name, comps)
    if k == 1:
        return None
    return _Mixture(weights=w / total, components=comps)


def _draw_components(rng: np.random.Generator, weights: FloatArray, R: int) -> IntArray:
    """Each realisation's component of a randomised attack, ``(R,)``, from a child of ``rng``.

    The child is ``rng.spawn(1)[0]`` (:meth:`numpy.random.Generator.spawn`): it does not draw
    from ``rng``, so the run's own numbers stay those of every other run with that seed.  For
    an integer seed ``s`` the child is ``default_rng(SeedSequence(s, spawn_key=(0,)))``; a
    Generator passed as ``seed`` spawns a new child at each call (its stream is untouched,
    its seed sequence counts the child).  Component ``i`` is drawn when a uniform falls in
    ``[w_0 + ... + w_{i-1}, w_0 + ... + w_i)``.

    Raises
    ------
    InputError
        Naming ``seed``: a Generator whose bit generator cannot spawn (legacy seeding).
    """
    try:
        child = rng.spawn(1)[0]
    except TypeError as exc:
        raise InputError(
            "seed must be None, an integer >= 0 or a Generator that can spawn a child "
            "(seeded by a SeedSequence, e.g. numpy.random.default_rng) to draw a randomised "
            f"attack's components; found a Generator that cannot ({exc})"
        ) from exc
    cdf = np.cumsum(weights)
    cdf[-1] = 1.0
    return np.searchsorted(cdf, child.random(R), side="right").astype(np.intp)


def _as_x0(design: MPCDesign, x0: Any, R: int) -> FloatArray | None:
    """Parse ``x0``: None, one state (n,) or one per realisation (R, n)."""
    if x0 is None:
        return None
    n = design.plant.n
    X0 = as_float_array("x0", x0)
    if X0.shape == (n,) or X0.shape == (R, n):
        return X0
    raise DimensionError(f"x0 must have shape ({n},) or ({R}, {n}); found {X0.shape}")


def _operator(
    plant: Any, region: Any, monitor: Any, steps: int
) -> tuple[DetectionRegion | None, DeliveryMonitor | None]:
    """The attacker's region and the operator's monitor of :func:`simulate`, both checked."""
    if region is not None and not isinstance(region, DetectionRegion):
        hint = (
            " (a monitor goes in monitor=, e.g. simulate(..., monitor=RunningMeanMonitor(...)))"
            if isinstance(region, DeliveryMonitor)
            else ""
        )
        raise InputError(
            f"region must be a DetectionRegion or None; found {type(region).__name__}{hint}"
        )
    if monitor is not None and not isinstance(monitor, DeliveryMonitor):
        raise InputError(
            "monitor must be a dosctl.monitors.DeliveryMonitor (RunningMeanMonitor, "
            f"WindowMonitor, EWMAMonitor, CusumMonitor) or None; found {type(monitor).__name__}"
        )
    if region is not None:
        check_region(region, plant.channel)
    if monitor is not None:
        monitor.fits(plant.channel, name="monitor")
    if region is None and isinstance(monitor, RunningMeanMonitor):
        region = monitor.effective_region(steps)
    if monitor is None and region is not None:
        monitor = RunningMeanMonitor(region)
    return region, monitor


def _setup(
    design: Any,
    protocol: Protocol | str,
    attack: Any,
    steps: int,
    region: DetectionRegion | None,
    monitor: DeliveryMonitor | None,
    X0: FloatArray | None,
) -> _Setup:
    design, proto = parse_design_protocol(design, protocol)
    plant = design.plant
    reg, monitor = _operator(plant, region, monitor, steps)
    chain = _chain_attack(plant.channel, proto, attack)
    if chain is None:
        plant.channel.require_iid("simulate with delivery means or an attack policy")
        table, policy, state, mixture = _resolve_attack(design, proto, attack, reg, steps, X0)
    else:
        table, policy, state, mixture = None, None, None, None
    m = plant.m
    return _Setup(
        A=plant.A,
        B=plant.B,
        K=design._feedback_gain(proto),
        Q=design.Q,
        psi=np.diag(design.Psi)[:m].copy(),
        Lw=_psd_factor(plant.noise_cov),
        channel=plant.channel,
        n=plant.n,
        m=m,
        table=table,
        policy=policy,
        chain=chain,
        history=policy is not None and _takes_history(policy),
        monitor=monitor,
        protocol=proto,
        attack_state=state,
        mixture=mixture,
    )


def _chain_attack(channel: Channel, proto: Protocol, attack: Any) -> GilbertElliott | None:
    """The chains that draw the means: the attack's (a chain, a Markov attack's) or the channel's.

    A chain given as the attack, an attack result on the chain (:func:`dosctl.markov_attack`,
    its ``chain``), or a bursty channel's own.  A Markov attack's ``delivery`` is only its
    chains' stationary mean: run as IID means it would be another attack (a shared chain of
    correlation 0.95 on the paper's system: a terminal cost of 6.0 for 21.8).  ``None`` for
    every other attack (IID or scheduled means, policies, named attacks).
    """
    if isinstance(attack, GilbertElliott):
        return as_chain("attack", attack, channel.dim)
    chain = getattr(attack, "chain", None)
    if isinstance(chain, GilbertElliott) and hasattr(attack, "expected_cost"):
        _check_protocol(attack, proto)
        return as_chain("attack", chain, channel.dim)
    nominal = isinstance(attack, str) and attack.strip().lower() == "nominal"
    if channel.burst is not None and (attack is None or nominal):
        return channel.burst
    return None


def _chain_means(st: _Setup, bad: BoolArray) -> FloatArray:
    """Per-realisation delivery means ``(R, m)`` of the chains' states ``bad`` ``(R, dim)``."""
    assert st.chain is not None
    d = st.chain.state_delivery(bad)
    return np.repeat(d, st.m, axis=1) if st.shared else d


def _policy_means(
    st: _Setup, k: int, X: FloatArray, delivered: BoolArray | None = None
) -> FloatArray:
    """Evaluate the attack at step ``k`` on states ``X`` (R, n); returns (R, m).

    ``delivered`` (R, k, m) is passed to a history policy (``st.history``).
    """
    R = X.shape[0]
    if st.table is not None:
        return np.broadcast_to(st.table[k], (R, st.m))
    assert st.policy is not None
    name = f"attack policy output at step {k}"
    if st.history:
        D = np.zeros((R, 0, st.m), dtype=bool) if delivered is None else delivered
        history_policy: Any = st.policy
        out = history_policy(k, X, delivered=D)
    else:
        out = st.policy(k, X)
    P = as_float_array(name, out)
    if P.shape == (st.m,) or P.shape == (R, st.m):
        P = np.broadcast_to(P, (R, st.m))
    elif P.ndim == 0:
        P = np.full((R, st.m), float(P))
    else:
        raise DimensionError(f"{name} must have shape ({R}, {st.m}) or ({st.m},); found {P.shape}")
    check_probabilities(name, P)
    return st.channel.check_rows(name, P)


def _initial_states(
    design: MPCDesign, X0: FloatArray | None, R: int, rng: np.random.Generator
) -> FloatArray:
    plant = design.plant
    n = plant.n
    if X0 is None:
        Z0 = rng.standard_normal((R, n))
        return np.asarray(plant.x_mean + Z0 @ _psd_factor(plant.x_cov).T, dtype=float)
    if X0.shape == (n,):
        return np.array(np.broadcast_to(X0, (R, n)))
    return X0.copy()


def _entrance(
    design: Any,
    protocol: Protocol | str,
    attack: Any,
    x0: Any,
    steps: Any,
    realizations: Any,
    seed: Any,
    region: Any,
    monitor: Any,
) -> tuple[_Setup, int, int, FloatArray | None, np.random.Generator]:
    """Parse every argument of :func:`simulate` once."""
    steps = as_int("steps", steps, minimum=1)
    R = as_int("realizations", realizations, minimum=1)
    rng = as_rng("seed", seed)
    design = ensure_instance("design", design, MPCDesign)
    n, m = design.plant.n, design.plant.m
    # the run keeps states (n), inputs, means and running means (m each), deliveries and
    # alarms, stage and cumulative costs per realisation and step
    per_step = 8.0 * (n + 3 * m + 2) + 2.0 * m
    check_memory("steps", steps, R * (steps + 1) * per_step,
                 f"{R} realisations of the run (n = {n}, m = {m})",
                 "choose fewer steps or realizations")
    X0 = _as_x0(design, x0, R)
    st = _setup(design, protocol, attack, steps, region, monitor, X0)
    if st.mixture is not None:
        st = dataclasses.replace(st, component=_draw_components(rng, st.mixture.weights, R))
    return st, steps, R, X0, rng


def _show_progress(progress: bool | None, work: int) -> bool:
    if progress is None:
        try:
            tty = sys.stderr.isatty()
        except (AttributeError, ValueError):
            tty = False
        return bool(tty and work >= PROGRESS_MIN_WORK)
    return bool(progress)


def _finish(
    st: _Setup,
    states: FloatArray,
    inputs: FloatArray,
    delivered: BoolArray,
    means: FloatArray,
    stage: FloatArray,
) -> Simulation:
    steps = stage.shape[1]
    k = np.arange(1, steps + 1, dtype=float)[None, :, None]
    running = np.cumsum(delivered, axis=1, dtype=np.int64) / k
    alarms = None
    if st.monitor is not None:
        fixed = st.chain if st.table is None else st.channel.draws(st.table)
        alarms = watch(st.monitor, delivered, fixed)
    return Simulation(
        states=states,
        inputs=inputs,
        delivered=delivered,
        means=means,
        running_delivery=running,
        stage_cost=stage,
        cumulative_cost=np.cumsum(stage, axis=1),
        alarms=alarms,
        protocol=st.protocol,
        attack_state=st.attack_state,
        component=st.component,
    )


def simulate(
    design: MPCDesign,
    protocol: Protocol | str,
    attack: AttackSpec = "nominal",
    *,
    x0: ArrayLike | None = None,
    steps: int,
    realizations: int = 1000,
    seed: int | np.random.Generator | None = 0,
    region: DetectionRegion | None = None,
    monitor: DeliveryMonitor | None = None,
    progress: bool | None = None,
) -> Simulation:
    """Monte Carlo simulation of the attacked closed loop, vectorised over realisations.

    Parameters
    ----------
    design : MPCDesign
        The operator's design (gain ``design.feedback_gain(protocol)``, nominal means).
    protocol : Protocol or str
        ``"tcp"`` or ``"udp"``.
    attack : str, float, array_like, callable, attack result or policy
        ``"nominal"`` (the plant's nominal means); an attack result of :mod:`dosctl.attacks`
        (:class:`~dosctl.attacks.result.Attack`: :func:`dosctl.iid_attack`,
        :func:`dosctl.budgeted_attack`, ..., run as its ``delivery``, whose schedule must
        cover ``steps``; a randomised attack, a result with several ``components`` (``k``
        schedules, ``(k, steps, m)``) and ``weights`` (``k``), such as the ``"mixed"``
        family of :func:`dosctl.budgeted_attack`, runs as that mixture: each realisation
        draws its component once, at the start, with probabilities ``weights``
        (:attr:`Simulation.component`), then plays its schedule; a Markov attack,
        :func:`dosctl.markov_attack`, runs as its ``chain``, not as its stationary mean) or
        a policy of
        :mod:`dosctl.attacks.policy` (:class:`dosctl.IIDPolicy`,
        :class:`dosctl.NonStationaryPolicy`, run as its ``closed_loop``), each computed for
        this design and protocol; a name registered in
        :data:`ATTACK_RESOLVERS` (e.g. ``"iid"``, ``"nonstationary"``, resolved with
        ``(design, protocol, region)``); a fixed delivery (any form of
        :meth:`dosctl.Channel.table`: float, ``(m,)``, ``(steps, m)``, ...); or a
        state-feedback policy ``policy(k, X) -> means`` (:data:`AttackPolicy`), which
        receives the realised deliveries as well if it takes a keyword ``delivered``
        (:data:`HistoryAttackPolicy`, e.g. :meth:`dosctl.NonStationaryPolicy.closed_loop`
        under the running-mean reading).  The IID
        attack (``"iid"``, Theorems 1-2) is solved where the run starts: at ``x0`` when it is
        one state, at ``plant.x_mean`` when ``x0`` is ``None``; :attr:`Simulation.attack_state`
        records that state.  ``"nonstationary"`` re-solves at every state.  A
        :class:`dosctl.GilbertElliott` draws bursty deliveries from its chains (one link per
        draw of the channel, or one for all); on a bursty channel ``"nominal"`` draws from the
        channel's own chains and every other attack is refused (they set IID means).
    x0 : array_like (n,) or (realizations, n), optional
        Initial state(s); ``None`` draws ``X_0 ~ N(plant.x_mean, plant.x_cov)`` from the
        generator.  With ``"iid"``, an ``(R, n)`` ``x0`` must repeat one state.
    steps : int
        Number of steps.
    realizations : int, optional
        Number of independent realisations ``R`` (default 1000, as in the paper).
    seed : int, numpy.random.Generator or None, optional
        Seed of ``numpy.random.default_rng`` (default 0): an integer ``>= 0`` (not a boolean),
        a Generator, or ``None`` for fresh entropy; the same seed gives the same numbers.
        A randomised attack's components are drawn from a child of the run's generator
        (``Generator.spawn``), never from its stream (see Notes).
    region : DetectionRegion, optional
        The detection region ``C(M, L)`` of label ``eq:region`` the attacker respects: named
        attacks (``"iid"``, ``"nonstationary"``) are resolved against it.  It must fit the
        plant's channel (:func:`dosctl.check_region`: centred at the nominal delivery,
        shaped for the channel model), else :class:`~dosctl.RegionError`.  Without
        ``monitor``, the operator runs the paper's test on it,
        ``RunningMeanMonitor(region)`` (tested from ``k = 1``).
    monitor : DeliveryMonitor, optional
        The operator's monitor, any of :mod:`dosctl.monitors` (running mean with burn-in and
        ``L_k``, window, EWMA, CUSUM; e.g. the member ``dosctl defend`` recommends, calibrated
        with :func:`dosctl.monitors.calibrate`).  It runs on every realisation's deliveries;
        ``Simulation.alarms`` reports its alarms.  It must watch the plant's channel
        (:meth:`DeliveryMonitor.fits`: shared or independent, the nominal means), else
        :class:`~dosctl.RegionError` naming ``monitor``.  Without ``region``, a
        :class:`~dosctl.monitors.RunningMeanMonitor` lends named attacks its
        :meth:`~dosctl.monitors.RunningMeanMonitor.effective_region` (the intersection of the
        regions it tests, the paper's reading of a time-varying ``L_k``); another monitor
        lends none (a named attack then needs ``region``).
    progress : bool or None, optional
        ``True``/``False`` force a tqdm bar on or off; ``None`` shows it only on a TTY and when
        ``realizations * steps >= PROGRESS_MIN_WORK``.

    Returns
    -------
    Simulation

    Raises
    ------
    InputError
        A bad argument (each message names it): ``steps``/``realizations`` not integers >= 1,
        ``seed`` not None / an integer >= 0 / a Generator, an unknown attack name, ...
    RegionError
        ``region`` or ``monitor`` does not fit the plant's channel.

    Notes
    -----
    Random numbers, in order: ``X_0`` normals ``(R, n)`` when ``x0`` is ``None``; on a
    bursty channel (or with a chain as the attack) the chains' states
    (:meth:`dosctl.GilbertElliott.sample_states`); then, for each step, channel uniforms
    ``(R, c)`` (``c = 1`` on a shared channel: one draw gates all inputs; ``c = m``
    otherwise) with ``v = (uniform < mean)``, then noise normals ``(R, n)`` with
    ``W = Z L'``, ``L L' = Sigma_W``.  :func:`_simulate_loop` consumes the same numbers.
    A randomised attack takes ``R`` uniforms for its components from a separate generator,
    ``rng.spawn(1)[0]`` of the run's generator ``rng`` (``SeedSequence(seed,
    spawn_key=(0,))`` for an integer seed), so the numbers above are those of the same run
    with any fixed delivery: realisation ``r`` of the mixture is realisation ``r`` of the run
    of schedule ``components[component[r]]``.  A Generator given as ``seed`` spawns a new
    child at every call (its stream does not move; one that cannot spawn is refused).
    The loop runs over time only; everything within a step is vectorised over realisations.
    """
    if progress is not None and not isinstance(progress, (bool, np.bool_)):
        raise InputError(f"progress must be True, False or None; found {progress!r}")
    st, steps, R, X0, rng = _entrance(design, protocol, attack, x0, steps, realizations, seed,
                                      region, monitor)
    n, m = st.n, st.m
    c = 1 if st.shared else m
    # time-major buffers: every per-step write is contiguous; transposed once at the end
    states_t = np.empty((steps + 1, R, n))
    inputs_t = np.empty((steps, R, m))
    delivered_t = np.empty((steps, R, m), dtype=bool)
    means_t = np.empty((steps, R, m)) if st.table is None else None
    stage_t = np.empty((steps, R))
    X = _initial_states(design, X0, R, rng)
    bad = None if st.chain is None else st.chain.sample_states(rng, steps, R)
    mix = None if st.mixture is None else st.mixture.components.transpose(1, 0, 2)  # (T, k, m)
    states_t[0] = X
    At, Bt, mKt, Lwt, Q, psi = st.A.T, st.B.T, -st.K.T, st.Lw.T, st.Q, st.psi
    ones_n = np.ones(n)
    for k in tqdm(
        range(steps),
        disable=not _show_progress(progress, R * steps),
        desc="simulate",
        leave=False,
    ):
        # fixed means: one row (m,) broadcast by the comparison; a policy: (R, m)
        if st.table is not None:
            P = st.table[k]
        elif mix is not None:  # each realisation's component (R, m)
            assert st.component is not None
            P = mix[k][st.component]
        elif bad is not None:
            P = _chain_means(st, bad[:, k])
        elif st.history:
            hist = delivered_t[:k].transpose(1, 0, 2)
            hist.flags.writeable = False
            P = _policy_means(st, k, X, hist)
        else:
            P = _policy_means(st, k, X)
        Uc = rng.random((R, c))
        W = rng.standard_normal((R, n))
        v = delivered_t[k]
        if st.shared:
            v[:] = Uc < P[..., :1]
        else:
            np.less(Uc, P, out=v)
        u = np.matmul(X, mKt, out=inputs_t[k])
        vu = u * v
        # x'Qx and sum_i psi_i (v_i u_i)^2 as matrix-vector products (fast on short rows)
        stage_t[k] = ((X @ Q) * X) @ ones_n + (vu * vu) @ psi
        X = np.matmul(X, At, out=states_t[k + 1])
        X += vu @ Bt
        X += W @ Lwt
        if means_t is not None:
            means_t[k] = P
    if means_t is None:
        assert st.table is not None
        means = np.array(np.broadcast_to(st.table[None], (R, steps, m)))
    else:
        means = np.ascontiguousarray(means_t.transpose(1, 0, 2))
    states = np.ascontiguousarray(states_t.transpose(1, 0, 2))
    inputs = np.ascontiguousarray(inputs_t.transpose(1, 0, 2))
    delivered = np.ascontiguousarray(delivered_t.transpose(1, 0, 2))
    stage = np.ascontiguousarray(stage_t.T)
    return _finish(st, states, inputs, delivered, means, stage)


def _simulate_loop(
    design: MPCDesign,
    protocol: Protocol | str,
    attack: AttackSpec = "nominal",
    *,
    x0: ArrayLike | None = None,
    steps: int,
    realizations: int = 1000,
    seed: int | np.random.Generator | None = 0,
    region: DetectionRegion | None = None,
    monitor: DeliveryMonitor | None = None,
) -> Simulation:
    """Reference implementation of :func:`simulate`: a plain loop over realisations and time.

    Draws the same random numbers in the same order as :func:`simulate` (stored first), then
    simulates each realisation on its own with vector-matrix products; a policy is called
    with one state at a time (``X`` of shape ``(1, n)``).  Used by the tests (the vectorised
    result must equal this one) and by ``benchmarks/bench_closedloop.py``.

    Parameters
    ----------
    design, protocol, attack, x0, steps, realizations, seed, region, monitor
        As for :func:`simulate`.

    Returns
    -------
    Simulation
    """
    st, steps, R, X0_, rng = _entrance(design, protocol, attack, x0, steps, realizations, seed,
                                       region, monitor)
    n, m = st.n, st.m
    c = 1 if st.shared else m
    X0 = _initial_states(design, X0_, R, rng)
    bad = None if st.chain is None else st.chain.sample_states(rng, steps, R)
    Us = np.empty((steps, R, c))
    Ws = np.empty((steps, R, n))
    for k in range(steps):
        Us[k] = rng.random((R, c))
        Ws[k] = rng.standard_normal((R, n))
    states = np.empty((R, steps + 1, n))
    inputs = np.empty((R, steps, m))
    delivered = np.empty((R, steps, m), dtype=bool)
    means = np.empty((R, steps, m))
    stage = np.empty((R, steps))
    for r in range(R):
        x = X0[r].copy()
        states[r, 0] = x
        for k in range(steps):
            hist = delivered[r:r + 1, :k] if st.history else None
            if bad is not None:
                p = _chain_means(st, bad[r:r + 1, k])[0]
            elif st.mixture is not None:
                assert st.component is not None
                p = st.mixture.components[st.component[r], k]
            else:
                p = _policy_means(st, k, x[None, :], hist)[0]
            if st.shared:
                v = np.full(m, bool(Us[k, r, 0] < p[0]))
            else:
                v = Us[k, r] < p
            u = -(st.K @ x)
            vu = np.where(v, u, 0.0)
            stage[r, k] = float(x @ st.Q @ x) + float(np.sum(st.psi * vu * vu))
            x = st.A @ x + st.B @ vu + st.Lw @ Ws[k, r]
            inputs[r, k] = u
            delivered[r, k] = v
            means[r, k] = p
            states[r, k + 1] = x
    return _finish(st, states, inputs, delivered, means, stage)
