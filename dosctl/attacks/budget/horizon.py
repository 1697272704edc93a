"""The horizon-cost IID alarm-budget problem: what the search needs besides the budget."""

from __future__ import annotations

import numpy as np

from ..._validate import FloatArray, as_int
from ...errors import DimensionError, InputError
from ...model.design import AttackQuadratic, MPCDesign
from ...model.protocols import Protocol
from ...monitors.running_mean import RunningMeanMonitor
from .polynomial import ChannelAlarm, combine, log_survival

__all__ = [
    "MAX_CHANNELS",
    "MAX_GRID_POINTS",
    "AlarmBudgetProblem",
    "check_grid",
    "iid_quadratic",
]

#: Largest number of independent channels of the exhaustive product-grid search.
MAX_CHANNELS = 3

#: Largest number of points of the product grid (memory bound of the exhaustive search).
MAX_GRID_POINTS = 20_000_000


def check_grid(dim: int, grid: int) -> None:
    """The product grid of ``dim`` channels with ``grid`` points each is searchable.

    Raises
    ------
    DimensionError
        More than :data:`MAX_CHANNELS` channels.
    InputError
        More than :data:`MAX_GRID_POINTS` grid points.
    """
    if dim > MAX_CHANNELS:
        raise DimensionError(
            "detection_aware_attack searches the product grid of the channel means; "
            f"expected at most {MAX_CHANNELS} channels, found {dim}"
        )
    n_points = (grid + 1) ** dim
    if n_points > MAX_GRID_POINTS:
        raise InputError(
            f"grid is too fine for {dim} channels; expected (grid + 1)^{dim} <= "
            f"{MAX_GRID_POINTS}, found grid = {grid} ({n_points} points)"
        )


def iid_quadratic(
    design: MPCDesign, protocol: Protocol, x: FloatArray | None, q: AttackQuadratic | None = None
) -> tuple[FloatArray, FloatArray, float]:
    """The expected cost as a quadratic ``alpha' H alpha + c' alpha + const`` in the IID means.

    :meth:`dosctl.MPCDesign.attack_quadratic` (labels ``eq11``/``eq:basic``, ``eq:31``) with
    ``a = E alpha``, ``E = 1_{Nm}`` (shared channel: one mean) or ``1_N (x) I_m`` (one mean
    per channel, constant over the horizon).  ``q``: the design's quadratic, if known.
    """
    m, N = design.plant.m, design.horizon
    q = design._attack_quadratic(protocol, x) if q is None else q
    E = np.ones((N * m, 1)) if design.plant.shared_channel else np.kron(np.ones((N, 1)), np.eye(m))
    return E.T @ q.H @ E, E.T @ q.c, q.const


class AlarmBudgetProblem:
    """Everything the search needs that does not depend on the budget.

    The IID attack problem of labels ``eq:UDP-opt`` / ``eq:TCP-opt`` with the mean constraint
    of ``eq:region`` replaced by the exact alarm probability: the expected cost as a quadratic
    in the ``d`` attack means (``d = 1`` shared, ``d = m`` independent), the channels' alarm
    tables and the nominal values.  Built from checked arguments
    (:class:`dosctl.attacks.problem.AttackProblem` with an
    :class:`~dosctl.attacks.problem.AlarmBudget`); only ``grid`` is checked here.

    Parameters
    ----------
    design : MPCDesign
        Operator's design.
    protocol : Protocol
        The operator's protocol.
    x : numpy.ndarray (n,) or None
        State of the horizon cost.
    monitor : RunningMeanMonitor
        The paper's running-mean test (region of the design's channel model, burn-in,
        half-widths).
    steps : int
        Monitor horizon.
    grid : int
        Grid points per channel.
    """

    def __init__(
        self,
        design: MPCDesign,
        protocol: Protocol,
        x: FloatArray | None,
        monitor: RunningMeanMonitor,
        *,
        steps: int,
        grid: int,
    ) -> None:
        self.design, self.protocol, self.x = design, protocol, x
        self.monitor = monitor
        self.region = region = monitor.region
        self.steps = steps
        self.burn_in = monitor.burn_in
        grid = as_int("grid", grid, minimum=2)
        self.shared = bool(design.plant.shared_channel)
        dim = region.dim
        check_grid(dim, grid)
        self.dim = dim
        eps_table = monitor.epsilon_table(self.steps)
        self.channels = [
            ChannelAlarm(float(region.delivery[i]), eps_table[:, i], self.steps, self.burn_in, grid)
            for i in range(dim)
        ]
        self.quadratic = design._attack_quadratic(protocol, x)
        self.H, self.c, self.const = iid_quadratic(self.design, self.protocol, x, self.quadratic)
        self.nominal_cost = self.horizon_cost(None)
        self.false_alarm = self.full_alarm(region.delivery)
        # the same, combined from the per-channel tables as the search does (module notes)
        self.false_alarm_search = float(
            combine(sum(float(log_survival(ch.alarm_at(ch.mu))) for ch in self.channels))
        )

    def attack_arg(self, alpha: FloatArray) -> float | FloatArray:
        """The means ``alpha`` as a delivery argument: a float (shared) or an array."""
        return float(alpha[0]) if self.shared else np.array(alpha, dtype=float)

    def full_alarm(self, alpha: FloatArray) -> float:
        """Alarm probability by ``steps`` on the full region (the authoritative check)."""
        p = float(alpha[0]) if self.shared else np.asarray(alpha, dtype=float)
        ch = self.region.channel
        # per-step, per-draw means, parsed as the region's channel reads them
        table = np.ascontiguousarray(ch.draws(ch.table(p, self.steps, name="p")))
        out = self.monitor.alarm_probability(table, self.steps, method="exact").values[-1]
        return float(np.clip(out, 0.0, 1.0)) + 0.0

    def horizon_cost(self, delivery: float | FloatArray | None) -> float:
        """The paper's expected horizon cost at a delivery (:meth:`MPCDesign.expected_cost`)."""
        return self.quadratic.value(self.design.attack_means(delivery).ravel())

    def cost(self, alpha: FloatArray) -> float:
        """Expected horizon cost at the means ``alpha`` (the quadratic)."""
        return float(alpha @ self.H @ alpha + self.c @ alpha + self.const)

    def limit(self, budget: float, relative: bool) -> float:
        """The alarm limit of a budget (an excess over the false alarm with ``relative``)."""
        return min(1.0, self.false_alarm_search + budget) if relative else budget

    def least_detectable(self) -> FloatArray:
        """Per channel the grid minimiser of its alarm probability (separability)."""
        return np.array([ch.grid[int(np.argmin(ch.alarm))] for ch in self.channels])

    def feasible(self, ls: FloatArray | float, limit: float) -> FloatArray:
        """The strict search test ``alarm <= limit`` from summed log-survivals."""
        return np.asarray(combine(ls) <= limit)

    def other_log_survival(self, alpha: FloatArray, i: int) -> float:
        """Summed log-survival of every channel but ``i`` at the means ``alpha``."""
        return float(
            sum(
                float(log_survival(cj.alarm_at(float(alpha[j]))))
                for j, cj in enumerate(self.channels)
                if j != i
            )
        )

    def log_survival_at(self, alpha: FloatArray) -> FloatArray:
        """Per-channel ``log1p(-P_i(alpha_i))``, shape (d,)."""
        return np.array(
            [
                float(log_survival(ch.alarm_at(float(a))))
                for ch, a in zip(self.channels, alpha, strict=True)
            ]
        )
