r"""Monte Carlo estimation of alarm probabilities and its Clopper-Pearson intervals.

Where a monitor has no exact alarm probability (an EWMA, a CUSUM off its lattice, a long
window), or to check one, the probability that it has alarmed by step ``k`` is estimated by
the frequency of alarms over independent runs, with the two-sided Clopper-Pearson interval of
a binomial proportion (conservative: it covers with probability at least its level).  This
module holds that machinery, shared by :meth:`dosctl.monitors.DeliveryMonitor.alarm_probability`,
:func:`dosctl.monitors.calibrate` and the alarms :func:`dosctl.simulate` reports:

* :class:`AlarmProbability` -- alarm probabilities per step and how they were obtained
  (exact, or Monte Carlo with its interval);
* :func:`clopper_pearson` -- the interval;
* :func:`monte_carlo_result` -- frequencies of (cumulative) alarms as an
  :class:`AlarmProbability`;
* :func:`bernoulli_deliveries` -- independent Bernoulli deliveries drawn in fixed batches.

Beyond the paper, which reports alarm rates of simulated runs without intervals (Section
"Monitoring of Packet Losses and Attack Detection", label ``eq:region``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import FloatArray

if TYPE_CHECKING:
    import pandas as pd

__all__ = [
    "DEFAULT_CONFIDENCE",
    "DEFAULT_REALIZATIONS",
    "AlarmProbability",
    "Method",
    "bernoulli_deliveries",
    "clopper_pearson",
    "mean_interval",
    "monte_carlo_result",
]

BoolArray = NDArray[np.bool_]

#: ``"exact"`` or ``"monte_carlo"``.
Method = Literal["exact", "monte_carlo"]

#: Default number of Monte Carlo realisations.
DEFAULT_REALIZATIONS = 20_000
#: Default confidence level of Monte Carlo intervals.
DEFAULT_CONFIDENCE = 0.99
#: Realisations simulated per batch (memory bound; the numbers do not depend on it).
_BATCH = 4096


def mean_interval(samples: FloatArray, level: float) -> tuple[float, float, float]:
    """``(mean, low, high)``: a sample mean and its normal-approximation interval.

    ``mean -/+ z s / sqrt(R)``, ``s`` the sample standard deviation (``ddof = 1``), ``z`` the
    two-sided normal quantile of ``level``; ``(-inf, inf)`` with fewer than two samples.

    Parameters
    ----------
    samples : ndarray, shape (R,)
        Independent samples (e.g. terminal costs, or paired differences of them).
    level : float
        Confidence level in ``(0, 1)`` (checked by the caller).
    """
    mean = float(np.mean(samples))
    R = samples.shape[0]
    if R < 2:
        return mean, -math.inf, math.inf
    from scipy import stats  # lazy: scipy.stats is slow to import

    z = float(stats.norm.ppf(0.5 + 0.5 * level))
    half = z * float(np.std(samples, ddof=1)) / math.sqrt(R)
    return mean, mean - half, mean + half


def clopper_pearson(
    successes: ArrayLike, trials: int, confidence: float
) -> tuple[FloatArray, FloatArray]:
    """Two-sided Clopper-Pearson interval of a binomial proportion.

    Parameters
    ----------
    successes : array_like of int
        Counts ``x`` (``0 <= x <= trials``).
    trials : int
        Number of trials ``n >= 1``.
    confidence : float
        Confidence level in ``(0, 1)``.

    Returns
    -------
    low, high : ndarray
        ``Beta(a/2; x, n - x + 1)`` and ``Beta(1 - a/2; x + 1, n - x)`` quantiles,
        ``a = 1 - confidence`` (0 and 1 at the ends).  Conservative: covers with probability
        at least ``confidence``.
    """
    x = np.asarray(successes, dtype=float)
    n = float(trials)
    a = 1.0 - confidence
    from scipy import stats  # here: importing scipy.stats costs more than the rest of monitors

    with np.errstate(invalid="ignore"):
        low = np.where(x > 0, stats.beta.ppf(a / 2, x, n - x + 1), 0.0)
        high = np.where(x < n, stats.beta.ppf(1 - a / 2, x + 1, n - x), 1.0)
    return np.asarray(low, dtype=float), np.asarray(high, dtype=float)


@dataclass(frozen=True)
class AlarmProbability:
    """Alarm probabilities of a monitor and how they were obtained.

    Attributes
    ----------
    values : ndarray, shape (steps,)
        ``P(alarm by step k)`` (``cumulative=True``) or ``P(alarm at step k)``, ``k = 1..steps``.
    method : {"exact", "monte_carlo"}
        ``"exact"``: a finite-state propagation, no sampling error.  ``"monte_carlo"``:
        sample frequencies over ``realizations`` runs of :meth:`DeliveryMonitor.run`.
    ci_low, ci_high : ndarray, shape (steps,)
        Pointwise Clopper-Pearson interval at level ``confidence`` (equal to ``values`` when
        exact).
    realizations : int
        Number of Monte Carlo runs (0 when exact).
    confidence : float
        Level of the interval (``nan`` when exact).
    cumulative : bool
        Whether ``values`` are ``P(alarm by k)`` or ``P(alarm at k)``.
    seed : int or None
        Seed of the Monte Carlo (``None`` when exact or when a Generator was passed).
    """

    values: FloatArray
    method: Method
    ci_low: FloatArray
    ci_high: FloatArray
    realizations: int = 0
    confidence: float = float("nan")
    cumulative: bool = True
    seed: int | None = None

    @property
    def exact(self) -> bool:
        """``True`` when the values are exact."""
        return self.method == "exact"

    def contains(self, values: ArrayLike, atol: float = 0.0) -> bool:
        """Whether ``values`` lie inside the interval at every step (with slack ``atol``).

        Parameters
        ----------
        values : array_like, shape (steps,)
            Probabilities to compare.
        atol : float, optional
            Absolute slack.

        Returns
        -------
        bool
            ``ci_low - atol <= values <= ci_high + atol`` everywhere.
        """
        v = np.asarray(values, dtype=float)
        return bool(np.all((v >= self.ci_low - atol) & (v <= self.ci_high + atol)))

    def to_pandas(self) -> pd.DataFrame:
        """One row per step: ``step``, ``probability``, ``ci_low``, ``ci_high``, ``method``.

        Returns
        -------
        pandas.DataFrame
            The table.
        """
        import pandas as pd

        steps = np.arange(1, self.values.size + 1)
        return pd.DataFrame(
            {
                "step": steps,
                "probability": self.values,
                "ci_low": self.ci_low,
                "ci_high": self.ci_high,
                "method": self.method,
            }
        )


def monte_carlo_result(
    alarms: BoolArray, cumulative: bool, confidence: float, seed: int | None
) -> AlarmProbability:
    """Frequencies of (cumulative) alarms with their Clopper-Pearson interval.

    Parameters
    ----------
    alarms : ndarray of bool, shape (R, steps)
        Per-step alarms from :meth:`DeliveryMonitor.run`.
    cumulative : bool
        Count alarms by step ``k`` (``True``) or at step ``k``.
    confidence : float
        Level of the interval.
    seed : int or None
        Seed recorded in the result.

    Returns
    -------
    AlarmProbability
        Method ``"monte_carlo"``.
    """
    R = alarms.shape[0]
    events = np.logical_or.accumulate(alarms, axis=1) if cumulative else alarms
    counts = events.sum(axis=0)
    low, high = clopper_pearson(counts, R, confidence)
    return AlarmProbability(
        values=counts / R,
        method="monte_carlo",
        ci_low=low,
        ci_high=high,
        realizations=R,
        confidence=confidence,
        cumulative=cumulative,
        seed=seed,
    )


def bernoulli_deliveries(
    table: FloatArray, realizations: int, rng: np.random.Generator
) -> BoolArray:
    """Draw independent Bernoulli deliveries with means ``table``.

    Parameters
    ----------
    table : ndarray, shape (steps, dim)
        Delivery means (``1`` = delivered), e.g. from
        :func:`dosctl.monitors.base.schedule_table`.
    realizations : int
        Number of runs ``R``.
    rng : numpy.random.Generator
        Source of randomness; draws are taken in batches of a fixed size so the numbers
        depend on the seed only.

    Returns
    -------
    ndarray of bool, shape (R, steps, dim)
        ``True`` = delivered.
    """
    steps, dim = table.shape
    out = np.empty((realizations, steps, dim), dtype=bool)
    for start in range(0, realizations, _BATCH):
        stop = min(start + _BATCH, realizations)
        out[start:stop] = rng.random((stop - start, steps, dim)) < table
    return out
