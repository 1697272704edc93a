"""The alarm-budget attack problem: what the search needs that does not depend on the budget."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..._validate import FloatArray, as_int, ensure_instance
from ...design import MPCDesign
from ...detection import DetectionRegion, EpsilonSchedule, Monitor, alarm_probability
from ...errors import DimensionError, InputError
from ...protocols import Protocol, as_protocol
from .polynomial import ChannelAlarm, combine, log_survival

__all__ = ["MAX_CHANNELS", "MAX_GRID_POINTS", "AlarmBudgetProblem"]

#: Largest number of independent channels of the exhaustive product-grid search.
MAX_CHANNELS = 3

#: Largest number of points of the product grid (memory bound of the exhaustive search).
MAX_GRID_POINTS = 20_000_000


class AlarmBudgetProblem:
    """Everything the search needs that does not depend on the budget.

    The IID attack problem of labels ``eq:UDP-opt`` / ``eq:TCP-opt`` with the mean constraint
    of ``eq:region`` replaced by the exact alarm probability: the expected cost as a quadratic
    in the ``d`` attack means (``d = 1`` shared, ``d = m`` independent), the channels' alarm
    tables and the nominal values. Arguments as for
    :func:`dosctl.attacks.detection_aware.detection_aware_attack`, checked here once.

    Parameters
    ----------
    design : MPCDesign
        Operator's design.
    protocol : Protocol or str
        ``"udp"`` or ``"tcp"``.
    x : array_like or None
        State of the horizon cost.
    region : DetectionRegion
        The monitor's region, centred at the nominal means, of the design's channel model.
    steps, burn_in : int
        Monitor horizon and burn-in.
    epsilon_schedule : callable or array_like or None
        Time-varying half-widths.
    grid : int
        Grid points per channel.
    """

    def __init__(
        self,
        design: Any,
        protocol: Protocol | str,
        x: Any,
        region: Any,
        *,
        steps: int,
        burn_in: int,
        epsilon_schedule: EpsilonSchedule | None,
        grid: int,
    ) -> None:
        self.design = ensure_instance("design", design, MPCDesign)
        ensure_instance("region", region, DetectionRegion)
        self.protocol = as_protocol(protocol)
        self.x = x
        self.region = region
        self.steps = as_int("steps", steps, minimum=1)
        self.burn_in = as_int("burn_in", burn_in, minimum=0)
        self.epsilon_schedule = epsilon_schedule
        grid = as_int("grid", grid, minimum=2)
        plant = design.plant
        m, N = plant.m, design.horizon
        self.shared = bool(plant.shared_channel)
        if self.shared != region.shared:
            raise InputError(
                "region must match the design's channel; expected a "
                f"{'shared' if self.shared else 'independent'}-channel region, found a "
                f"{'shared' if region.shared else 'independent'}-channel region"
            )
        if not self.shared and region.dim != m:
            raise DimensionError(
                f"region has the wrong number of channels; expected {m} (inputs of the design), "
                f"found {region.dim}"
            )
        if not np.allclose(region.delivery, plant.channel_delivery, rtol=0.0, atol=1e-12):
            raise InputError(
                "region must be centred at the plant's nominal delivery means; expected "
                f"{np.atleast_1d(plant.channel_delivery).tolist()}, found "
                f"{region.delivery.tolist()}"
            )
        dim = region.dim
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
        self.dim = dim
        monitor = Monitor(region, burn_in=self.burn_in, epsilon_schedule=epsilon_schedule)
        eps_table = monitor.epsilon_table(self.steps)
        self.channels = [
            ChannelAlarm(float(region.delivery[i]), eps_table[:, i], self.steps, self.burn_in, grid)
            for i in range(dim)
        ]
        # expected cost as a quadratic in alpha: a = E alpha, E = 1_{Nm} (shared) or 1_N (x) I_m
        q = design.attack_quadratic(self.protocol, x)
        E = np.ones((N * m, 1)) if self.shared else np.kron(np.ones((N, 1)), np.eye(m))
        self.H = E.T @ q.H @ E
        self.c = E.T @ q.c
        self.const = q.const
        self.nominal_cost = float(design.expected_cost(self.protocol, x, None))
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
        out = alarm_probability(
            p,
            self.region,
            self.steps,
            burn_in=self.burn_in,
            epsilon_schedule=self.epsilon_schedule,
        )[-1]
        return float(np.clip(out, 0.0, 1.0)) + 0.0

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
