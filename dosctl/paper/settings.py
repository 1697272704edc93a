"""The settings of ``dosctl reproduce``: attacks, protocols, monitor burn-in, memory readings.

The choices the reproduction makes where the paper leaves them open (Section VII gives the
system and its numbers: :mod:`~dosctl.paper.section7`), shared by the runs
(:mod:`~dosctl.paper.runs`), the "memory" table (:mod:`~dosctl.paper.memory_table`), the
claims, the figures and the printed output.
"""

from __future__ import annotations

from ..model.protocols import Protocol

__all__ = [
    "ATTACKS",
    "DETECTION_BURN_IN",
    "HISTORY_READINGS",
    "MEMORY_BUDGET_FAMILIES",
    "MEMORY_LEVEL",
    "MEMORY_PRINTED",
    "PROTOCOLS",
    "READINGS",
    "READINGS_MAX_NODES",
    "READINGS_REALIZATIONS",
    "READINGS_TOL",
]

#: The attacks of every configuration, in the order of the tables.
ATTACKS = ("nominal", "iid", "nonstationary")
#: The protocols of every configuration (UDP-like, then TCP-like).
PROTOCOLS = (Protocol.UDP, Protocol.TCP)
#: Burn-in of the monitor used for the reported detection rates (the test as printed alarms at
#: k = 1 with probability one, see notebook 03).
DETECTION_BURN_IN = 10
#: The readings of the detection constraint of the "memory" table (does memory pay?): the
#: non-stationary attacker under Section VI as printed, under the monitor's running mean after
#: its burn-in and under the mean over the run, then the attack under an exact alarm budget.
READINGS = ("per-step", "running-mean", "horizon-mean", "alarm-budget")
#: The readings whose receding attacker keeps the monitor's history (a closed-loop run of its
#: own, ``readings_realizations`` realisations).
HISTORY_READINGS = ("running-mean", "horizon-mean")
#: Columns of the "memory" table printed by ``dosctl reproduce`` (the CSV has all of them).
MEMORY_PRINTED = (
    "channel", "protocol", "reading", "status", "realizations", "horizon_gain_over_iid_pct",
    "terminal_cost_mc",
    "terminal_cost_ci99_low", "terminal_cost_ci99_high", "gain_over_iid_pct",
    "catch_probability", "catch_ci99_low", "catch_ci99_high", "iid_catch_probability",
    "relaxed_decisions", "uncertified_decisions", "paper_terminal_cost",
    "paper_gain_over_iid_pct",
)
#: Families of the alarm-budgeted attack in the reproduction: the IID and front-loaded
#: families, each certified (Chebyshev bounds and subdivision), and the free schedule (SLSQP
#: from their optima with exact gradients of cost and alarm probability: a local optimum,
#: labelled ``local``).
MEMORY_BUDGET_FAMILIES = ("iid", "front-loaded", "schedule")
#: Searches over deterministic schedules inside that attack: none (``0``).  The memory
#: table compares attackers with and without memory, not against the free schedule's bound;
#: the searches' fixed cost (a bound table per automaton state) would add seconds to every
#: ``dosctl reproduce`` (:func:`dosctl.budgeted_attack`, ``vertex_nodes``).
MEMORY_VERTEX_NODES = 0
#: Confidence level of the Monte Carlo intervals of the "memory" table.
MEMORY_LEVEL = 0.99
#: Relative optimality tolerance of each closed-loop decision of the history-keeping receding
#: attacker (``readings_realizations``): a certified decision is within 0.1 % of its window's
#: optimum, far below the Monte Carlo resolution of the terminal cost (its 99 % interval is
#: tens of % wide at ten realisations).  Against 1e-4, it branches on 8 instead of 21 of 102
#: decisions of the slowest run (independent channels, UDP-like, running mean) and takes about
#: a quarter less time there.
READINGS_TOL = 1e-3
#: Node limit of each such decision (a decision cut short counts as uncertified).
READINGS_MAX_NODES = 2000
#: Realisations of those closed-loop runs in a default reproduction (``dosctl reproduce
#: --readings-realizations``; 0: not run).  Every decision is a certified polytope QP, so they
#: are by far the most expensive runs.  Chosen for the time of the default ``dosctl
#: reproduce`` on two cores: at 10 a fresh clone's run took 55.5 s of computation (61.7 s
#: wall), past the minute it must stay within.  Enough to show gains over IID of tens of per
#: cent outside their 99 % intervals, not to pin the catch probability down (its interval is
#: reported).
READINGS_REALIZATIONS = 8
