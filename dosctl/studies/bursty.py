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
from ..monitors.running_mean import RunningMeanMonitor

__all__ = ["BURSTY_COLUMNS", "burstiness_table"]

#: Columns of :func:`burstiness_table`, in order.
BURSTY_COLUMNS = (
    "correlation", "mean_burst_length", "terminal_cost", "cost_increase_pct",
    "spectral_radius", "mean_square_stable", "iid_threshold", "iid_false_alarm_on_chain",
    "chain_threshold", "chain_false_alarm",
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
