r"""Thresholds calibrated to a false-alarm target.

:func:`calibrate` finds, for a monitor family (a monitor whose threshold is to be replaced, or
a callable ``threshold -> monitor``), the threshold whose false-alarm probability at the
nominal means meets a target ``beta``:

* ``per_step=False``: ``P(alarm by step T) <= beta`` (the run false-alarm probability);
* ``per_step=True``: ``max_{k <= T} P(alarm at step k) <= beta`` (every step's false-alarm
  probability, alarms not absorbing).

Every false-alarm probability is non-increasing in the threshold (the alarm events shrink).
For count- and lattice-based monitors (running mean, window, CUSUM on a lattice) it is a
right-continuous step function, constant between consecutive *candidate* thresholds
(:meth:`DeliveryMonitor.threshold_candidates`); the bisection then runs over the sorted
candidates and returns the **smallest** threshold that meets the target, with the rate it
achieves (usually below ``beta``: the attainable rates are discrete).  Otherwise (EWMA,
CUSUM off-lattice) it bisects the threshold interval down to a tolerance and returns the
upper end of the final bracket, which meets the target.

With exact probabilities the target is checked exactly.  With Monte Carlo, all thresholds
are evaluated on the same simulated deliveries (common random numbers, so the estimate is
monotone in the threshold) and the target must hold at the **upper end** of the
Clopper-Pearson interval (for ``per_step``: at every step, pointwise).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np

from .._validate import as_bool, as_float, as_int, as_probability, as_rng
from ..errors import InputError, RegionError
from ..model.gilbert_elliott import GilbertElliott, as_chain
from .base import DeliveryMonitor, schedule_table
from .estimate import DEFAULT_CONFIDENCE, DEFAULT_REALIZATIONS, Method, monte_carlo_result
from .region import REGION_CENTRE_ATOL

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["Calibration", "calibrate"]

#: Relative slack of the exact check against floating-point rounding of the probabilities: a
#: rate counts as ``<= beta`` when it is at most ``beta * (1 + EXACT_RTOL)`` (relative, so a
#: small target is not met by a rate of the slack's size).
EXACT_RTOL = 1e-12


@dataclass(frozen=True)
class Calibration:
    """A calibrated monitor and the false-alarm rate it achieves.

    Attributes
    ----------
    monitor : DeliveryMonitor
        The family member with the calibrated threshold.
    threshold : float
        The threshold.
    achieved : float
        Its false-alarm rate (run probability by ``steps``, or largest per-step probability):
        exact, or the Monte Carlo estimate.
    ci_low, ci_high : float
        Monte Carlo interval of ``achieved`` (equal to it when exact).
    method : {"exact", "monte_carlo"}
        How the rates were computed.
    target : float
        The target ``beta``.
    steps : int
        Run length ``T``.
    per_step : bool
        Whether the target is per step.
    realizations : int
        Monte Carlo runs (0 when exact).
    confidence : float
        Level of the Monte Carlo interval (``nan`` when exact).
    evaluations : int
        Number of thresholds evaluated.
    search : {"candidates", "bisection"}
        Bisection over the discrete candidate thresholds, or over an interval.
    """

    monitor: DeliveryMonitor
    threshold: float
    achieved: float
    ci_low: float
    ci_high: float
    method: Method
    target: float
    steps: int
    per_step: bool
    realizations: int
    confidence: float
    evaluations: int
    search: Literal["candidates", "bisection"]

    def to_pandas(self) -> pd.DataFrame:
        """One-row table of the calibration.

        Returns
        -------
        pandas.DataFrame
            Columns ``family``, ``monitor``, ``threshold``, ``achieved``, ``ci_low``,
            ``ci_high``, ``target``, ``steps``, ``per_step``, ``method``.
        """
        import pandas as pd

        return pd.DataFrame(
            [
                {
                    "family": self.monitor.family,
                    "monitor": repr(self.monitor),
                    "threshold": self.threshold,
                    "achieved": self.achieved,
                    "ci_low": self.ci_low,
                    "ci_high": self.ci_high,
                    "target": self.target,
                    "steps": self.steps,
                    "per_step": self.per_step,
                    "method": self.method,
                }
            ]
        )


class _NotExact(Exception):
    pass


def calibrate(
    monitor_family: DeliveryMonitor | Callable[[float], DeliveryMonitor],
    false_alarm: float,
    steps: int,
    per_step: bool = False,
    *,
    method: Literal["auto", "exact", "monte_carlo"] = "auto",
    realizations: int = DEFAULT_REALIZATIONS,
    seed: int | np.random.Generator | None = 0,
    confidence: float = DEFAULT_CONFIDENCE,
    tol: float = 1e-6,
    chain: GilbertElliott | None = None,
) -> Calibration:
    """Smallest threshold whose false-alarm rate at the nominal means is at most ``false_alarm``.

    Parameters
    ----------
    monitor_family : DeliveryMonitor or callable
        A monitor (its threshold is replaced through ``with_threshold``) or a callable
        ``threshold -> DeliveryMonitor`` (all members with the same nominal means).
    false_alarm : float
        Target ``beta`` in ``(0, 1)`` (as ``dosctl defend --false-alarm``: a rate of 0 asks
        for a monitor that never alarms, 1 for one that may always alarm).
    steps : int
        Run length ``T >= 1``.
    per_step : bool, optional
        ``False`` (default): ``P(alarm by T) <= beta``; ``True``:
        ``P(alarm at step k) <= beta`` for every ``k <= T``.
    method : {"auto", "exact", "monte_carlo"}, optional
        ``"auto"``: exact where every evaluated threshold has an exact probability, Monte
        Carlo otherwise.
    realizations : int, optional
        Monte Carlo runs (default 20000).
    seed : int, numpy.random.Generator or None, optional
        Monte Carlo seed (default 0).
    confidence : float, optional
        Level of the Monte Carlo interval (default 0.99).
    tol : float, optional
        Bracket width (relative to ``max(1, threshold)``) of the interval bisection.
    chain : GilbertElliott, optional
        The nominal chain of a bursty channel (:class:`dosctl.GilbertElliott`, one link per
        channel of the monitor or one for all, its stationary means the monitor's nominal
        ones): false alarms under bursty deliveries instead of IID ones (exact wherever the
        monitor's IID programme is, with the chain's state in it; Monte Carlo of the chain
        otherwise).

    Returns
    -------
    Calibration
        The calibrated monitor, its threshold and achieved rate, and how they were found.

    Raises
    ------
    InputError
        For a bad family, ``steps``, ``method``, ``tol``, or ``method="exact"`` without an
        exact probability; or when even the largest threshold misses the Monte Carlo target
        (too few ``realizations``).
    ProbabilityError
        If ``false_alarm`` lies outside ``(0, 1)``.

    Notes
    -----
    Module notes: step functions, common random numbers, the interval's upper end.
    """
    if isinstance(monitor_family, DeliveryMonitor):
        make: Callable[[float], DeliveryMonitor] = monitor_family.with_threshold
    elif callable(monitor_family):
        make = monitor_family
    else:
        raise InputError(
            "monitor_family must be a DeliveryMonitor or a callable threshold -> "
            f"DeliveryMonitor; found {type(monitor_family).__name__}"
        )
    beta = as_probability("false_alarm", false_alarm, strict=True)
    steps = as_int("steps", steps, minimum=1)
    per_step = as_bool("per_step", per_step)
    if method not in ("auto", "exact", "monte_carlo"):
        raise InputError(f"method must be 'auto', 'exact' or 'monte_carlo'; found {method!r}")
    tol = as_float("tol", tol, minimum=0.0, strict_minimum=True)
    template = _member(make, 0.0)
    if chain is not None:
        chain = as_chain("chain", chain, template.dim)
        if np.any(np.abs(chain.mean - template.nominal) > REGION_CENTRE_ATOL):
            raise RegionError(
                "chain must have the monitor's nominal means as its stationary means "
                f"{template.nominal.tolist()}; found a chain with means {chain.mean.tolist()}"
            )

    if method != "monte_carlo":
        try:
            return _search(
                make,
                template,
                beta,
                steps,
                per_step,
                _exact_rate(steps, per_step, chain),
                tol,
                "exact",
                0,
                float("nan"),
            )
        except _NotExact:
            if method == "exact":
                raise InputError(
                    f"method='exact' is not available for {template!r} over steps={steps}; "
                    "use method='auto' or 'monte_carlo'"
                ) from None
    realizations = as_int("realizations", realizations, minimum=1)
    confidence = as_probability("confidence", confidence, strict=True)
    rng = as_rng("seed", seed)
    if chain is None:
        table = schedule_table(template.nominal, template.dim, template.shared, steps)
        delivered = template.simulate_deliveries(table, realizations, rng)
    else:
        delivered = chain.sample(rng, steps, realizations)[1]

    def mc_rate(mon: DeliveryMonitor) -> tuple[float, float, float]:
        res = monte_carlo_result(mon.run(delivered), not per_step, confidence, None)
        k = int(np.argmax(res.ci_high)) if per_step else steps - 1
        return float(res.values[k]), float(res.ci_low[k]), float(res.ci_high[k])

    return _search(
        make, template, beta, steps, per_step, mc_rate, tol, "monte_carlo", realizations, confidence
    )


def _member(make: Callable[[float], DeliveryMonitor], threshold: float) -> DeliveryMonitor:
    mon = make(threshold)
    if not isinstance(mon, DeliveryMonitor):
        raise InputError(
            f"monitor_family({threshold!r}) must return a DeliveryMonitor; found "
            f"{type(mon).__name__}"
        )
    return mon


def _exact_rate(
    steps: int, per_step: bool, chain: GilbertElliott | None = None
) -> Callable[[DeliveryMonitor], tuple[float, float, float]]:
    def rate(mon: DeliveryMonitor) -> tuple[float, float, float]:
        if chain is None:  # the exact engines only, no fallback
            table = schedule_table(mon.nominal, mon.dim, mon.shared, steps)
            values = mon._exact(table, not per_step)
        else:
            values = mon._exact_markov(chain, steps, not per_step)
        if values is None:
            raise _NotExact
        v = float(values.max() if per_step else values[-1])
        return v, v, v

    return rate


def _search(
    make: Callable[[float], DeliveryMonitor],
    template: DeliveryMonitor,
    beta: float,
    steps: int,
    per_step: bool,
    rate: Callable[[DeliveryMonitor], tuple[float, float, float]],
    tol: float,
    method: Method,
    realizations: int,
    confidence: float,
) -> Calibration:
    exact = method == "exact"
    cache: dict[float, tuple[float, float, float]] = {}

    def evaluate(h: float) -> tuple[float, float, float]:
        if h not in cache:
            cache[h] = rate(_member(make, h))
        return cache[h]

    def ok(h: float) -> bool:
        v, _, hi = evaluate(h)
        return v <= beta * (1.0 + EXACT_RTOL) if exact else hi <= beta

    candidates = template.threshold_candidates(steps)
    search: Literal["candidates", "bisection"]
    if candidates is not None:
        search = "candidates"
        lo_i, hi_i = 0, candidates.size - 1
        if not ok(float(candidates[hi_i])):
            _unreachable(template, float(candidates[hi_i]), beta, evaluate, method)
        if ok(float(candidates[0])):
            hi_i = 0
        while hi_i - lo_i > 1:  # invariant: candidates[hi_i] meets the target, lo_i does not
            mid = (lo_i + hi_i) // 2
            if ok(float(candidates[mid])):
                hi_i = mid
            else:
                lo_i = mid
        h = float(candidates[hi_i])
    else:
        search = "bisection"
        a, b = 0.0, template.threshold_ceiling(steps)
        if not ok(b):
            _unreachable(template, b, beta, evaluate, method)
        if ok(a):
            b = a
        while b - a > tol * max(1.0, b):
            half = 0.5 * (a + b)
            if ok(half):
                b = half
            else:
                a = half
        h = b
    v, clo, chi = evaluate(h)
    return Calibration(
        monitor=_member(make, h),
        threshold=h,
        achieved=v,
        ci_low=clo,
        ci_high=chi,
        method=method,
        target=beta,
        steps=steps,
        per_step=per_step,
        realizations=realizations,
        confidence=confidence,
        evaluations=len(cache),
        search=search,
    )


def _unreachable(
    template: DeliveryMonitor,
    h: float,
    beta: float,
    evaluate: Callable[[float], tuple[float, float, float]],
    method: Method,
) -> None:
    v, _, hi = evaluate(h)
    raise InputError(
        f"false_alarm={beta!r} cannot be met by {type(template).__name__}: at the largest "
        f"threshold {h:.6g} the rate is {v:.6g} ({method}, interval upper end {hi:.6g}); "
        "with Monte Carlo, increase realizations"
    )
