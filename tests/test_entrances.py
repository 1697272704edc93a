"""One policy at every entrance: the same wrong value gets the same error class and wording.

The policy is :mod:`dosctl._validate`'s (its module docstring).  For each kind of wrong
value -- a string number ``'1.5'``, a boolean where a number goes, a NaN, a negative seed, a
probability of 1.5 -- and each public entrance that takes such an argument, the error is the
kind's class and its message reads ``"<name> must be <expected>; found <found>"`` with the
kind's ``<found>``.  The argument names are the entrances' own.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

import dosctl
from dosctl import (
    DetectionRegion,
    InputError,
    MPCDesign,
    NetworkedPlant,
    NonFiniteError,
    ProbabilityError,
    budgeted_attack,
    cost_before_alarm,
    critical_delivery,
    detection_aware_attack,
    expected_closed_loop_cost,
    iid_attack,
    nonstationary_attack,
    simulate,
)
from dosctl.infra.sweep import sweep
from dosctl.monitors import (
    CusumMonitor,
    EWMAMonitor,
    RunningMeanMonitor,
    WindowMonitor,
    calibrate,
)
from dosctl.studies import defender_point, memory_gain_point, regime_point
from dosctl.studies.fit import fit_point
from dosctl.studies.random_plants import random_plant_point

# ----------------------------------------------------------------------------- the wrong values
#: kind -> (value, error class, the message's ``found`` part as a regular expression)
KINDS: dict[str, tuple[Any, type[Exception], str]] = {
    "string": ("1.5", InputError, r"'1\.5' \(a string\)"),
    "boolean": (True, InputError, r"True \(a boolean\)"),
    "nan": (math.nan, NonFiniteError, r"(nan|1 NaN/inf entries)"),
    "negative-seed": (-1, InputError, r"-1"),
    "probability": (1.5, ProbabilityError, r"1\.5"),
}

#: what a message says of each kind (after ``<name> must ``)
EXPECTED = {
    "string": r"(be|lie) .+",
    "boolean": r"(be|lie) .+",
    "nan": r"(be finite|have finite entries|be an integer >= \d+)",
    "negative-seed": r"be (None, )?an integer >= 0( or a numpy\.random\.Generator)?",
    "probability": r"lie in [\[(]0, 1[\])]( \(probabilities\))?",
}

I2 = np.eye(2)


@functools.cache
def _cfg() -> Any:
    return dosctl.load_system()


def _design() -> MPCDesign:
    return _cfg().designs["independent"]


def _region() -> DetectionRegion:
    return _cfg().region("independent")


def _monitor() -> RunningMeanMonitor:
    return RunningMeanMonitor(_region(), 0.1)


def _plant_args() -> tuple[Any, Any, Any]:
    p = _design().plant
    return p.sys, [0.7, 0.5], 0.01 * I2


def _x() -> Any:
    return _design().plant.x_mean


def _monitor() -> RunningMeanMonitor:
    return RunningMeanMonitor(_region(), 0.1)


def _analysis(a: float, seed: int = 0) -> dict[str, float]:
    return {"y": a}


# ----------------------------------------------------------------------------- the entrances
#: (entrance, argument name, thunk taking the wrong value, kinds that apply)
NUMBER = ("string", "boolean", "nan")
PROB = (*NUMBER, "probability")
SEED = ("string", "boolean", "negative-seed")

ENTRANCES: list[tuple[str, str, Callable[[Any], object], tuple[str, ...]]] = [
    # the model
    ("NetworkedPlant", "delivery",
     lambda v: NetworkedPlant(_plant_args()[0], [0.7, v], 0.01 * I2), PROB),
    ("NetworkedPlant", "noise_cov",
     lambda v: NetworkedPlant(_plant_args()[0], [0.7, 0.5], [[v, 0.0], [0.0, 0.01]]), NUMBER),
    ("NetworkedPlant", "x_mean",
     lambda v: NetworkedPlant(*_plant_args(), x_mean=[v, 0.0]), NUMBER),
    ("MPCDesign", "horizon",
     lambda v: MPCDesign(_design().plant, v, I2, I2, I2), NUMBER),
    ("MPCDesign", "Q",
     lambda v: MPCDesign(_design().plant, 3, [[v, 0.0], [0.0, 1.0]], I2, I2), NUMBER),
    ("DetectionRegion", "delivery", lambda v: DetectionRegion([0.7, v], 0.1), PROB),
    ("DetectionRegion", "epsilon", lambda v: DetectionRegion([0.7, 0.5], v), NUMBER),
    ("Channel.independent", "delivery", lambda v: dosctl.Channel.independent([0.7, v]), PROB),
    ("Channel.shared", "delivery", lambda v: dosctl.Channel.shared(v), PROB),
    # the attacker
    ("iid_attack", "x", lambda v: iid_attack(_design(), "udp", [v, 0.0], _region()), NUMBER),
    ("nonstationary_attack", "x",
     lambda v: nonstationary_attack(_design(), "udp", [v, 0.0], _region()), NUMBER),
    ("nonstationary_attack", "tol",
     lambda v: nonstationary_attack(_design(), "udp", _x(), _region(), tol=v), NUMBER),
    ("detection_aware_attack", "budget",
     lambda v: detection_aware_attack(_design(), "udp", _x(), _region(), budget=v, steps=5),
     PROB),
    ("detection_aware_attack", "steps",
     lambda v: detection_aware_attack(_design(), "udp", _x(), _region(), budget=0.1, steps=v),
     NUMBER),
    ("budgeted_attack", "budget",
     lambda v: budgeted_attack(_design(), "udp", _monitor(), steps=5, budget=v), PROB),
    ("budgeted_attack", "steps",
     lambda v: budgeted_attack(_design(), "udp", _monitor(), steps=v, budget=0.1), NUMBER),
    ("budgeted_attack", "seed",
     lambda v: budgeted_attack(_design(), "udp", _monitor(), steps=5, budget=0.1, seed=v),
     SEED),
    # the loop
    ("simulate", "attack", lambda v: simulate(_design(), "udp", [0.7, v], steps=2), PROB),
    ("simulate", "x0", lambda v: simulate(_design(), "udp", x0=[v, 0.0], steps=2), NUMBER),
    ("simulate", "steps", lambda v: simulate(_design(), "udp", steps=v), NUMBER),
    ("simulate", "realizations",
     lambda v: simulate(_design(), "udp", steps=2, realizations=v), NUMBER),
    ("simulate", "seed", lambda v: simulate(_design(), "udp", steps=2, seed=v), SEED),
    ("expected_closed_loop_cost", "delivery",
     lambda v: expected_closed_loop_cost(_design(), "udp", [0.7, v], steps=2), PROB),
    ("expected_closed_loop_cost", "x0",
     lambda v: expected_closed_loop_cost(_design(), "udp", x0=[v, 0.0], steps=2), NUMBER),
    ("expected_closed_loop_cost", "steps",
     lambda v: expected_closed_loop_cost(_design(), "udp", steps=v), NUMBER),
    ("cost_before_alarm", "delivery",
     lambda v: cost_before_alarm(_design(), "udp", _monitor(), [0.7, v], steps=2), PROB),
    ("cost_before_alarm", "x0",
     lambda v: cost_before_alarm(_design(), "udp", _monitor(), x0=[v, 0.0], steps=2), NUMBER),
    ("cost_before_alarm", "steps",
     lambda v: cost_before_alarm(_design(), "udp", _monitor(), steps=v), NUMBER),
    ("cost_before_alarm", "max_entries",
     lambda v: cost_before_alarm(_design(), "udp", _monitor(), steps=2, max_entries=v), NUMBER),
    ("critical_delivery", "grid", lambda v: critical_delivery(_design(), "udp", grid=v), NUMBER),
    ("critical_delivery", "tol", lambda v: critical_delivery(_design(), "udp", tol=v), NUMBER),
    # the monitors
    ("RunningMeanMonitor", "nominal", lambda v: RunningMeanMonitor([0.7, v], 0.1), PROB),
    ("RunningMeanMonitor", "threshold", lambda v: RunningMeanMonitor(_region(), v), NUMBER),
    ("RunningMeanMonitor", "burn_in",
     lambda v: RunningMeanMonitor(_region(), 0.1, burn_in=v), NUMBER),
    ("WindowMonitor", "window", lambda v: WindowMonitor(_region(), 0.1, window=v), NUMBER),
    ("EWMAMonitor", "lam", lambda v: EWMAMonitor(_region(), 0.1, lam=v), NUMBER),
    ("CusumMonitor", "drift", lambda v: CusumMonitor(_region(), 1.0, drift=v), NUMBER),
    ("CusumMonitor", "scale",
     lambda v: CusumMonitor(_region(), 1.0, drift=0.1, scale=[1.0, v]), NUMBER),
    ("alarm_probability", "steps", lambda v: _monitor().alarm_probability(0.6, v), NUMBER),
    ("alarm_probability", "schedule", lambda v: _monitor().alarm_probability(v, 5), PROB),
    ("alarm_probability", "seed",
     lambda v: _monitor().alarm_probability(0.6, 5, method="monte_carlo", seed=v), SEED),
    ("alarm_probability", "confidence",
     lambda v: _monitor().alarm_probability(0.6, 5, method="monte_carlo", confidence=v), PROB),
    ("calibrate", "false_alarm", lambda v: calibrate(_monitor(), v, 5), PROB),
    ("calibrate", "steps", lambda v: calibrate(_monitor(), 0.1, v), NUMBER),
    ("calibrate", "seed",
     lambda v: calibrate(_monitor(), 0.1, 5, method="monte_carlo", seed=v), SEED),
    ("calibrate", "confidence",
     lambda v: calibrate(_monitor(), 0.1, 5, method="monte_carlo", confidence=v), PROB),
    ("calibrate", "tol", lambda v: calibrate(_monitor(), 0.1, 5, tol=v), NUMBER),
    # the studies and the sweep
    ("regime_point", "delivery", lambda v: regime_point(1.0, 4, v, 0.1, "udp"), PROB),
    ("regime_point", "epsilon", lambda v: regime_point(1.0, 4, 0.7, v, "udp"), NUMBER),
    ("regime_point", "ratio", lambda v: regime_point(v, 4, 0.7, 0.1, "udp"), NUMBER),
    ("memory_gain_point", "delivery",
     lambda v: memory_gain_point("udp", "shared", v, 0.1), PROB),
    ("memory_gain_point", "epsilon",
     lambda v: memory_gain_point("udp", "shared", 0.7, v), NUMBER),
    ("fit_point", "psi", lambda v: fit_point("per-step", 3, 5, v, 1.0, 0.0), NUMBER),
    ("random_plant_point", "seed",
     lambda v: random_plant_point(2, 1, v, "udp", True), SEED),
    ("defender_point", "false_alarm",
     lambda v: defender_point("independent", "udp", "running_mean", 0.0, v), PROB),
    # a NaN budget is a sweep grid's "no budget", so not a wrong value here
    ("defender_point", "budget",
     lambda v: defender_point("independent", "udp", "running_mean", 0.0, 0.1, budget=v),
     ("string", "boolean", "probability")),
    ("sweep", "seed",
     lambda v: sweep(_analysis, {"a": [1.0]}, executor="serial", progress=False, seed=v),
     SEED),
]

CASES = [
    pytest.param(kind, name, arg, thunk, id=f"{name}-{arg}-{kind}")
    for name, arg, thunk, kinds in ENTRANCES
    for kind in kinds
]


@pytest.mark.parametrize(("kind", "entrance", "arg", "thunk"), CASES)
def test_same_value_same_error(
    kind: str, entrance: str, arg: str, thunk: Callable[[Any], object]
) -> None:
    value, cls, found = KINDS[kind]
    pattern = rf"^{arg} must {EXPECTED[kind]}; found {found}$"
    with pytest.raises(cls, match=pattern) as info:
        thunk(value)
    assert type(info.value) is cls  # not a subclass: the class is the kind's own


def test_every_kind_is_covered() -> None:
    """Each wrong value is tried at several entrances."""
    for kind in KINDS:
        assert sum(kind in kinds for *_, kinds in ENTRANCES) >= 3, kind


# ----------------------------------------------------------------------------- the vocabulary
def test_protocol_string_is_its_value() -> None:
    """``str()`` of a protocol is its value; input parsing keeps the paper's spelling."""
    for p in dosctl.Protocol:
        assert str(p) == p.value == f"{p}"
    assert str(dosctl.Protocol.UDP) == "udp"
    assert dosctl.model.protocols.as_protocol("UDP-like") is dosctl.Protocol.UDP
    assert dosctl.model.protocols.as_protocol("tcp-LIKE") is dosctl.Protocol.TCP


def test_tables_write_the_protocol_value() -> None:
    """A table's protocol column holds the values (``udp``/``tcp``), never ``UDP-like``."""
    from dosctl.analyse import analyse_system

    attacks = analyse_system()["attacks"]
    assert set(attacks["protocol"]) == {"udp", "tcp"}


# ----------------------------------------------------------------------------- seeds
@pytest.mark.parametrize("seed", [None, 3, np.int64(3), np.random.default_rng(3)])
def test_random_entrances_take_every_seed_kind(seed: Any) -> None:
    """None, an int >= 0 and a Generator are seeds wherever random numbers are drawn."""
    mon = _monitor()
    assert simulate(_design(), "udp", steps=2, realizations=2, seed=seed).states.shape[0] == 2
    res = mon.alarm_probability(0.6, 5, method="monte_carlo", realizations=50, seed=seed)
    recorded = None if seed is None or isinstance(seed, np.random.Generator) else int(seed)
    assert res.seed == recorded
    cal = calibrate(mon, 0.1, 5, method="monte_carlo", realizations=200, seed=seed)
    assert 0.0 <= cal.threshold


# ----------------------------------------------------------------------------- the CLI
@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["simulate", "--attack", "1.5"], r"--attack must lie in \[0, 1\]; found 1\.5"),
        (["simulate", "--attack", "nan"], r"--attack must be finite; found nan"),
        (["defend", "--budget", "1.5"], r"--budget must lie in \[0, 1\]; found 1\.5"),
        (["defend", "--budget", "nan"], r"--budget must be finite; found nan"),
    ],
)
def test_cli_flags_use_the_same_wording(
    argv: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    import re

    from dosctl.cli import main

    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and re.search(rf"error: {message}$", err), err
