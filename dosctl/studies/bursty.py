r"""Study: what burstiness alone does to the loop and to the monitor, at equal mean delivery.

Beyond the paper.  The plant's nominal mean delivery ``mu`` is held fixed and the deliveries
are made bursty: a Gilbert--Elliott chain per draw that delivers in its good state and loses
in its bad one (``d_G = 1``, ``d_B = 0``), of stationary mean ``mu`` and state correlation
``lambda`` (:meth:`dosctl.GilbertElliott.with_mean`; ``lambda = 0`` is the paper's IID
channel).  For each ``lambda`` the row gives, all exact:

* the expected closed-loop cost of the run (:func:`dosctl.expected_closed_loop_cost`, the
  mode-conditioned moments) and its increase over the IID run;
* the stability margin: the spectral radius of the augmented second-moment operator
  (:func:`dosctl.spectral_radius`; mean-square stable iff below 1);
* the operator's monitor: the paper's running-mean test calibrated to a false-alarm rate
  under IID deliveries, its real false-alarm rate on the bursty channel, and the threshold a
  calibration under the chain needs instead (:func:`dosctl.calibrate`, ``chain=``).

:func:`iid_calibrated_false_alarms` asks the same monitor question of every family (the
running mean, a window, an EWMA, a CUSUM, one member each by default): each is calibrated to
the false-alarm rate under IID deliveries, as an operator who assumes IID loss would, and its
real false-alarm rate on the bursty channel of the same mean is shown, exact wherever the
monitor's IID programme is (the chain's state in the dynamic programme,
:meth:`dosctl.monitors.DeliveryMonitor.alarm_probability`), Monte Carlo of the chain otherwise.

The attacker who makes losses bursty (rather than adding losses) is the Markov attack of the
next step of this model; this study is the nominal side.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from .._validate import as_float_array, as_int, as_probability
from ..errors import InputError
from ..loop.moments import expected_closed_loop_cost, spectral_radius
from ..model.design import MPCDesign, parse_design_protocol
from ..model.gilbert_elliott import GilbertElliott
from ..model.protocols import Protocol
from ..monitors.calibrate import calibrate
from ..monitors.estimate import DEFAULT_REALIZATIONS
from ..monitors.region import DetectionRegion
from ..monitors.running_mean import RunningMeanMonitor
from .defender import make_monitor, monitor_label

__all__ = [
    "BURSTY_COLUMNS",
    "BURSTY_MONITORS",
    "IID_CALIBRATED_COLUMNS",
    "burstiness_table",
    "iid_calibrated_false_alarms",
]

#: Columns of :func:`burstiness_table`, in order.
BURSTY_COLUMNS = (
    "correlation", "mean_burst_length", "terminal_cost", "cost_increase_pct",
    "spectral_radius", "mean_square_stable", "iid_threshold", "iid_false_alarm_on_chain",
    "chain_threshold", "chain_false_alarm",
)

#: Members of :func:`iid_calibrated_false_alarms`, ``(family, parameter)``: one per family,
#: the paper's running mean with a burn-in of 10 steps first.
BURSTY_MONITORS: tuple[tuple[str, float], ...] = (
    ("running_mean", 10.0),
    ("window", 10.0),
    ("ewma", 0.2),
    ("cusum", 0.1),
)

#: Columns of :func:`iid_calibrated_false_alarms`, in order.
IID_CALIBRATED_COLUMNS = (
    "monitor", "family", "parameter", "correlation", "mean_burst_length", "iid_threshold",
    "iid_false_alarm", "iid_method", "false_alarm_on_chain", "ci_low", "ci_high", "method",
)


def burstiness_table(
    design: MPCDesign,
    protocol: Protocol | str,
    correlations: Sequence[float] = (0.0, 0.25, 0.5, 0.75, 0.9),
    *,
    steps: int = 50,
    false_alarm: float = 0.05,
    burn_in: int = 10,
) -> pd.DataFrame:
    r"""Cost, stability margin and false alarms against burstiness at the nominal mean.

    Parameters
    ----------
    design : MPCDesign
        The operator's design on an IID channel (its nominal means are held fixed).
    protocol : Protocol or str
        ``"tcp"`` or ``"udp"``.
    correlations : sequence of float, optional
        State correlations ``lambda`` in ``[0, 1)``; include 0 for the IID reference
        (``cost_increase_pct`` is relative to the row at 0, NaN without one).
    steps : int, optional
        Run length of the cost and of the monitor's test (default 50, the reproduction's).
    false_alarm : float, optional
        The monitor's target ``P(alarm by steps)`` in ``(0, 1)`` (default 0.05).
    burn_in : int, optional
        Burn-in of the running-mean test (default 10, the reproduction's).

    Returns
    -------
    pandas.DataFrame
        One row per ``lambda``, columns :data:`BURSTY_COLUMNS`: ``mean_burst_length`` of the
        first draw (``1 / r``), ``terminal_cost`` (expected cost summed over ``steps``),
        ``iid_threshold`` / ``chain_threshold`` (the calibrated half-widths under IID and
        under the chain) and the exact false-alarm rates of those monitors on the chain.

    Raises
    ------
    InputError
        A bursty design, a correlation outside ``[0, 1)``, no correlation, or a bad
        ``steps``, ``false_alarm`` or ``burn_in``.

    Examples
    --------
    >>> from dosctl import load_system
    >>> cfg = load_system()
    >>> tab = burstiness_table(cfg.designs["shared"], "udp", [0.0, 0.5], steps=10)
    >>> bool(tab["terminal_cost"].iloc[1] > tab["terminal_cost"].iloc[0])
    True
    """
    design, proto = parse_design_protocol(design, protocol)
    channel = design.plant.channel.require_iid("burstiness_table (it makes the IID channel bursty)")
    lams = as_float_array("correlations", correlations).ravel()
    if lams.size == 0 or np.any(~((lams >= 0.0) & (lams < 1.0))):
        raise InputError(
            f"correlations must be one or more numbers in [0, 1); found {lams.tolist()}"
        )
    steps = as_int("steps", steps, minimum=1)
    beta = as_probability("false_alarm", false_alarm, strict=True)
    burn_in = as_int("burn_in", burn_in, minimum=0)
    mean = channel.mean
    monitor = RunningMeanMonitor(channel.spec, 0.1, burn_in=burn_in)
    iid = calibrate(monitor, beta, steps)
    rows = []
    for lam in lams:
        chain = GilbertElliott.with_mean(mean, float(lam))
        cost = expected_closed_loop_cost(design, proto, chain, steps=steps).terminal_cost
        on_chain = calibrate(monitor, beta, steps, chain=chain)
        rows.append({
            "correlation": float(lam),
            "mean_burst_length": float(chain.mean_burst_length()[0]),
            "terminal_cost": cost,
            "spectral_radius": spectral_radius(design, proto, chain),
            "iid_threshold": iid.threshold,
            "iid_false_alarm_on_chain": float(
                iid.monitor.alarm_probability(chain, steps).values[-1]),
            "chain_threshold": on_chain.threshold,
            "chain_false_alarm": on_chain.achieved,
        })
    out = pd.DataFrame(rows)
    base = out.loc[out["correlation"] == 0.0, "terminal_cost"]
    ref = float(base.iloc[0]) if len(base) else float("nan")
    out["cost_increase_pct"] = 100.0 * (out["terminal_cost"] / ref - 1.0)
    out["mean_square_stable"] = out["spectral_radius"] < 1.0
    return out[list(BURSTY_COLUMNS)]


def iid_calibrated_false_alarms(
    design: MPCDesign,
    correlations: Sequence[float] = (0.0, 0.5, 0.75, 0.9),
    *,
    monitors: Sequence[tuple[str, float]] = BURSTY_MONITORS,
    steps: int = 50,
    false_alarm: float = 0.05,
    realizations: int = DEFAULT_REALIZATIONS,
    seed: int = 0,
) -> pd.DataFrame:
    r"""Every monitor calibrated under IID loss, and its real false-alarm rate on bursty loss.

    Each member is calibrated to ``P(alarm by steps) <= false_alarm`` at the design's nominal
    means under IID deliveries (:func:`dosctl.calibrate`), then run on the Gilbert--Elliott
    channel of the same means and state correlation ``lambda`` (``d_G = 1``, ``d_B = 0``,
    :meth:`dosctl.GilbertElliott.with_mean`): its false-alarm probability there, exact where
    the monitor's programme is (module notes), Monte Carlo of the chain with a Clopper-Pearson
    interval otherwise.  Beyond the paper.

    Parameters
    ----------
    design : MPCDesign
        The operator's design on an IID channel (gives the nominal means and channel model).
    correlations : sequence of float, optional
        State correlations ``lambda`` in ``[0, 1)`` (0: the IID channel itself).
    monitors : sequence of (str, float), optional
        Members ``(family, parameter)`` as for :func:`dosctl.studies.defender.make_monitor`
        (default :data:`BURSTY_MONITORS`).
    steps : int, optional
        Run length of the test (default 50, the reproduction's).
    false_alarm : float, optional
        Target ``P(alarm by steps)`` under IID loss, in ``(0, 1)`` (default 0.05).
    realizations : int, optional
        Monte Carlo runs where a probability is not exact (default 20000).
    seed : int, optional
        Monte Carlo seed (default 0); the same seed gives the same table.

    Returns
    -------
    pandas.DataFrame
        One row per (member, ``lambda``), columns :data:`IID_CALIBRATED_COLUMNS`: the
        member's label, family and parameter, ``mean_burst_length`` of the first draw,
        ``iid_threshold`` and ``iid_false_alarm`` (its calibrated rate under IID loss, by
        ``iid_method``), ``false_alarm_on_chain`` with its interval ``ci_low``, ``ci_high``
        (equal to it when exact) and ``method``.

    Raises
    ------
    InputError
        A bursty design, a correlation outside ``[0, 1)``, no correlation or member, an
        unknown family, or a bad ``steps``, ``false_alarm``, ``realizations`` or ``seed``.

    Examples
    --------
    >>> from dosctl import load_system
    >>> d = load_system().designs["shared"]
    >>> tab = iid_calibrated_false_alarms(d, [0.75], monitors=[("window", 5.0)], steps=20)
    >>> bool(tab["false_alarm_on_chain"].iloc[0] > 0.05), tab["method"].iloc[0]
    (True, 'exact')
    """
    design, _ = parse_design_protocol(design, "udp")
    channel = design.plant.channel.require_iid(
        "iid_calibrated_false_alarms (it makes the IID channel bursty)")
    lams = as_float_array("correlations", correlations).ravel()
    if lams.size == 0 or np.any(~((lams >= 0.0) & (lams < 1.0))):
        raise InputError(
            f"correlations must be one or more numbers in [0, 1); found {lams.tolist()}"
        )
    members = list(monitors)
    if not members:
        raise InputError("monitors must name at least one (family, parameter); found none")
    steps = as_int("steps", steps, minimum=1)
    beta = as_probability("false_alarm", false_alarm, strict=True)
    realizations = as_int("realizations", realizations, minimum=1)
    seed = as_int("seed", seed, minimum=0)
    region = DetectionRegion(channel.spec, 0.1 if channel.is_shared else [0.1] * channel.dim)
    chains = [GilbertElliott.with_mean(channel.mean, float(lam)) for lam in lams]
    rows = []
    for family, parameter in members:
        member = make_monitor(region, family, parameter, 0.1)
        iid = calibrate(member, beta, steps, realizations=realizations, seed=seed)
        for lam, chain in zip(lams, chains, strict=True):
            real = iid.monitor.alarm_probability(chain, steps, realizations=realizations,
                                                 seed=seed)
            rows.append({
                "monitor": monitor_label(family, parameter),
                "family": member.family,
                "parameter": float(parameter),
                "correlation": float(lam),
                "mean_burst_length": float(chain.mean_burst_length()[0]),
                "iid_threshold": iid.threshold,
                "iid_false_alarm": iid.achieved,
                "iid_method": iid.method,
                "false_alarm_on_chain": float(real.values[-1]),
                "ci_low": float(real.ci_low[-1]),
                "ci_high": float(real.ci_high[-1]),
                "method": real.method,
            })
    return pd.DataFrame(rows, columns=list(IID_CALIBRATED_COLUMNS))
