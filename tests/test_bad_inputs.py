"""The bad-input table: every bad input is an error of its own class, naming the argument.

Three kinds of entrance: the Python API (a :class:`dosctl.DosctlError` subclass whose message
names the argument), system files (:class:`dosctl.ConfigError` naming the file and
``table.key``) and the command line (exit status 2 and exactly one clean line on stderr that
names the flag).  API cases cover the plant, design, region, protocol and simulation entrances,
seeds, strings and booleans where numbers are meant, and regions that do not fit the plant.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import control
import numpy as np
import pytest

import dosctl
from dosctl import (
    ConfigError,
    ContinuousTimeError,
    DefinitenessError,
    DetectionRegion,
    DimensionError,
    DosctlError,
    InputError,
    MPCDesign,
    NetworkedPlant,
    NonFiniteError,
    ProbabilityError,
    ProtocolError,
    ReachabilityError,
    StructureError,
)
from dosctl.cli import main
from dosctl.infra.config import default_system_path

I2 = np.eye(2)
A = np.array([[1.03, 0.005], [0.35, 0.5]])


def _sys(a: Any = A, b: Any = I2, dt: Any = 1.0) -> control.StateSpace:
    a, b = np.atleast_2d(a), np.atleast_2d(b)
    n, m = b.shape
    return control.ss(a, b, np.eye(n), np.zeros((n, m)), dt)


def _plant(**kw: Any) -> NetworkedPlant:
    args: dict[str, Any] = {"sys": _sys(), "delivery": [0.7, 0.5], "noise_cov": 0.01 * I2}
    args.update(kw)
    sys = args.pop("sys")
    delivery = args.pop("delivery")
    noise = args.pop("noise_cov")
    return NetworkedPlant(sys, delivery, noise, **args)


def _design(**kw: Any) -> MPCDesign:
    args: dict[str, Any] = {"plant": None, "horizon": 3, "Q": I2, "Omega": I2, "Psi": I2}
    args.update(kw)
    plant = _plant() if args["plant"] is None else args["plant"]
    return MPCDesign(plant, args["horizon"], args["Q"], args["Omega"], args["Psi"])


def _unstable_design() -> MPCDesign:
    plant = NetworkedPlant(_sys([[1.5]], [[1.0]]), 0.7, [[0.0]])
    return MPCDesign(plant, 3, [[1.0]], [[1.0]], [[1000.0]])


# (id, thunk, error class, text the message must contain: the argument's name)
API: list[tuple[str, Callable[[], object], type[DosctlError], str]] = [
    ("plant-sys-not-statespace", lambda: NetworkedPlant(A, 0.7, I2), InputError, "sys"),
    ("plant-continuous-time", lambda: _plant(sys=_sys(dt=0)), ContinuousTimeError, "sys"),
    ("plant-delivery-above-1", lambda: _plant(delivery=1.2), ProbabilityError, "delivery"),
    ("plant-delivery-negative", lambda: _plant(delivery=[0.7, -0.1]), ProbabilityError,
     "delivery"),
    ("plant-delivery-wrong-length", lambda: _plant(delivery=[0.7, 0.5, 0.2]), DimensionError,
     "delivery"),
    ("plant-delivery-matrix", lambda: _plant(delivery=[[0.7, 0.5]]), DimensionError, "delivery"),
    ("plant-delivery-nan", lambda: _plant(delivery=np.nan), NonFiniteError, "delivery"),
    ("plant-noise-wrong-shape", lambda: _plant(noise_cov=np.eye(3)), DimensionError,
     "noise_cov"),
    ("plant-noise-indefinite", lambda: _plant(noise_cov=np.diag([1.0, -1.0])),
     DefinitenessError, "noise_cov"),
    ("plant-noise-asymmetric", lambda: _plant(noise_cov=[[1.0, 0.5], [0.0, 1.0]]),
     DefinitenessError, "noise_cov"),
    ("plant-noise-inf", lambda: _plant(noise_cov=[[np.inf, 0.0], [0.0, 1.0]]), NonFiniteError,
     "noise_cov"),
    ("plant-x-mean-wrong-length", lambda: _plant(x_mean=[1.0, 1.0, 1.0]), DimensionError,
     "x_mean"),
    ("plant-x-cov-indefinite", lambda: _plant(x_cov=-I2), DefinitenessError, "x_cov"),
    ("design-plant-not-a-plant", lambda: MPCDesign("plant", 3, I2, I2, I2),  # type: ignore[arg-type]
     InputError, "plant"),
    ("design-horizon-zero", lambda: _design(horizon=0), InputError, "horizon"),
    ("design-horizon-float", lambda: _design(horizon=2.5), InputError, "horizon"),
    ("design-q-wrong-shape", lambda: _design(Q=np.eye(3)), DimensionError, "Q"),
    ("design-q-indefinite", lambda: _design(Q=np.diag([1.0, 0.0])), DefinitenessError, "Q"),
    ("design-omega-wrong-shape", lambda: _design(Omega=np.eye(5)), DimensionError, "Omega"),
    ("design-omega-indefinite", lambda: _design(Omega=-I2), DefinitenessError, "Omega"),
    ("design-psi-not-diagonal", lambda: _design(Psi=[[1.0, 0.1], [0.1, 1.0]]), StructureError,
     "Psi"),
    ("design-psi-zero-entry", lambda: _design(Psi=np.diag([1.0, 0.0])), StructureError, "Psi"),
    ("design-psi-nan", lambda: _design(Psi=[[np.nan, 0.0], [0.0, 1.0]]), NonFiniteError, "Psi"),
    ("design-unreachable",
     lambda: _design(plant=NetworkedPlant(_sys(np.diag([1.0, 2.0]), [[1.0], [0.0]]), 0.7,
                                          0.01 * I2), Psi=[[1.0]]),
     ReachabilityError, "(A, B)"),
    ("design-rank-b",
     lambda: _design(plant=NetworkedPlant(_sys(A, [[1.0, 1.0], [0.0, 0.0]]), 0.7, 0.01 * I2)),
     DefinitenessError, "Delta_Gamma"),
    ("region-epsilon-negative", lambda: DetectionRegion(0.7, -0.1), InputError, "epsilon"),
    ("region-epsilon-wrong-length", lambda: DetectionRegion([0.7, 0.5], [0.1, 0.1, 0.1]),
     DimensionError, "epsilon"),
    ("region-delivery-above-1", lambda: DetectionRegion(1.5, 0.1), ProbabilityError,
     "delivery"),
    ("region-delivery-empty", lambda: DetectionRegion([], 0.1), DimensionError, "delivery"),
    ("protocol-unknown", lambda: dosctl.model.protocols.as_protocol("http"), ProtocolError, "protocol"),
    ("cost-protocol-unknown", lambda: _design().expected_cost("quic"), ProtocolError,
     "protocol"),
    ("cost-state-wrong-length", lambda: _design().expected_cost("udp", [1.0, 1.0, 1.0]),
     DimensionError, "x"),
    ("cost-attack-above-1", lambda: _design().expected_cost("udp", None, 1.5), ProbabilityError,
     "attack"),
    ("cost-attack-wrong-shape", lambda: _design().expected_cost("udp", None, [0.5, 0.5, 0.5]),
     DimensionError, "attack"),
    ("simulate-steps-zero", lambda: dosctl.simulate(_design(), "udp", steps=0), InputError,
     "steps"),
    ("simulate-steps-float", lambda: dosctl.simulate(_design(), "udp", steps=2.5),  # type: ignore[arg-type]
     InputError, "steps"),
    ("simulate-realizations-zero",
     lambda: dosctl.simulate(_design(), "udp", steps=3, realizations=0), InputError,
     "realizations"),
    ("simulate-attack-above-1", lambda: dosctl.simulate(_design(), "udp", 1.5, steps=3),
     ProbabilityError, "attack"),
    ("critical-delivery-unstable", lambda: dosctl.critical_delivery(_unstable_design(), "udp"),
     InputError, "design"),
    ("critical-delivery-grid", lambda: dosctl.critical_delivery(_design(), "udp", grid=1),
     InputError, "grid"),
    # seeds and argument types (strings and booleans never pass where numbers are meant)
    ("simulate-seed-negative", lambda: dosctl.simulate(_design(), "udp", steps=3, seed=-1),
     InputError, "seed"),
    ("simulate-seed-float", lambda: dosctl.simulate(_design(), "udp", steps=3, seed=1.5),  # type: ignore[arg-type]
     InputError, "seed"),
    ("simulate-seed-string", lambda: dosctl.simulate(_design(), "udp", steps=3, seed="abc"),  # type: ignore[arg-type]
     InputError, "seed"),
    ("simulate-seed-bool", lambda: dosctl.simulate(_design(), "udp", steps=3, seed=True),
     InputError, "seed"),
    ("simulate-steps-string", lambda: dosctl.simulate(_design(), "udp", steps="5"),  # type: ignore[arg-type]
     InputError, "steps"),
    ("simulate-attack-string", lambda: dosctl.simulate(_design(), "udp", "0.5", steps=3),
     InputError, "attack"),
    ("plant-delivery-string", lambda: _plant(delivery="0.7"), InputError, "delivery"),
    ("plant-delivery-bool", lambda: _plant(delivery=True), InputError, "delivery"),
    ("design-Q-string", lambda: _design(Q=[["1", "0"], ["0", "1"]]), InputError, "Q"),
    ("cost-state-bool", lambda: _design().expected_cost("udp", [True, False]), InputError, "x"),
    # regions must fit the plant's channel (centre and channel model)
    ("iid-region-off-centre",
     lambda: dosctl.iid_attack(_design(plant=_plant(delivery=0.7)), "udp", [1.0, 1.0],
                               DetectionRegion(0.2, 0.1)), dosctl.RegionError, "region"),
    ("iid-region-shared-on-independent",
     lambda: dosctl.iid_attack(_design(), "udp", [1.0, 1.0], DetectionRegion(0.7, 0.1)),
     dosctl.RegionError, "region"),
    ("iid-region-independent-on-shared",
     lambda: dosctl.iid_attack(_design(plant=_plant(delivery=0.7)), "udp", [1.0, 1.0],
                               DetectionRegion([0.7, 0.7], 0.1)), dosctl.RegionError, "region"),
    ("nonstationary-region-off-centre",
     lambda: dosctl.nonstationary_attack(_design(), "udp", [1.0, 1.0],
                                         DetectionRegion([0.7, 0.4], 0.1)),
     dosctl.RegionError, "region"),
    ("simulate-region-off-centre",
     lambda: dosctl.simulate(_design(), "udp", "iid", steps=3,
                             region=DetectionRegion([0.6, 0.5], 0.1)),
     dosctl.RegionError, "region"),
    ("detection-aware-region-off-centre",
     lambda: dosctl.detection_aware_attack(_design(plant=_plant(delivery=0.7)), "udp", None,
                                           DetectionRegion(0.5, 0.1), budget=0.9, steps=5),
     dosctl.RegionError, "region"),
]


@pytest.mark.parametrize(("thunk", "cls", "name"), [c[1:] for c in API], ids=[c[0] for c in API])
def test_api(thunk: Callable[[], object], cls: type[DosctlError], name: str) -> None:
    with pytest.raises(cls) as exc:
        thunk()
    assert isinstance(exc.value, ValueError)
    assert name in str(exc.value), str(exc.value)


PAPER = default_system_path().read_text(encoding="utf-8")
M_A = "A = [[1.03, 0.005], [0.35, 0.5]]"

# (id, old text of the paper file, new text, table.key the message must name)
TOML: list[tuple[str, str, str, str]] = [
    ("misspelt-x-mean", "x_mean =", "xmean =", "plant.xmean"),
    ("misspelt-horizon", "horizon =", "horizn =", "design.horizn"),
    ("misspelt-table", "\n[simulation]\n", "\n[simulaton]\n", "[simulaton]"),
    ("misspelt-top-key", 'name = "', 'title = "', "title"),
    ("burn-in-under-channel", "\n[channels.independent]", "burn_in = 10\n[channels.independent]",
     "channels.shared.burn_in"),
    ("key-in-wrong-table", "dt = 1.0", "horizon = 3", "plant.horizon"),
    ("steps-float", "steps = 50", "steps = 2.5", "simulation.steps"),
    ("steps-zero", "steps = 50", "steps = 0", "simulation.steps"),
    ("realizations-string", "realizations = 1000", 'realizations = "1000"',
     "simulation.realizations"),
    ("realizations-bool", "realizations = 1000", "realizations = true",
     "simulation.realizations"),
    ("seed-float", "seed = 0 ", "seed = 1.5 ", "simulation.seed"),
    ("seed-negative", "seed = 0 ", "seed = -1 ", "simulation.seed"),
    ("horizon-float", "horizon = 10", "horizon = 10.0", "design.horizon"),
    ("horizon-bool", "horizon = 10", "horizon = true", "design.horizon"),
    ("dt-zero", "dt = 1.0", "dt = 0.0", "plant.dt"),
    ("dt-string", "dt = 1.0", 'dt = "1"', "plant.dt"),
    ("A-scalar", M_A, "A = 3", "plant.A"),
    ("A-flat-list", M_A, "A = [1.03, 0.005]", "plant.A"),
    ("A-ragged", M_A, "A = [[1.03], [0.35, 0.5]]", "plant.A"),
    ("A-not-square", M_A, "A = [[1.03, 0.005]]", "plant.A"),
    ("A-string-entry", M_A, 'A = [[1.03, "x"], [0.35, 0.5]]', "plant.A"),
    ("A-inf-entry", M_A, "A = [[1.03, inf], [0.35, 0.5]]", "plant.A"),
    ("B-wrong-rows", "B = [[1.0, 0.0], [0.0, 1.0]]", "B = [[1.0, 0.0]]", "plant.B"),
    ("noise-wrong-shape", "noise_cov = [[0.01, 0.0], [0.0, 0.01]]", "noise_cov = [[0.01]]",
     "plant.noise_cov"),
    ("noise-indefinite", "noise_cov = [[0.01, 0.0], [0.0, 0.01]]",
     "noise_cov = [[-0.01, 0.0], [0.0, 0.01]]", "plant.noise_cov"),
    ("x-mean-wrong-length", "x_mean = [1.0, 1.0]", "x_mean = [1.0]", "plant.x_mean"),
    ("x-mean-bool-entry", "x_mean = [1.0, 1.0]", "x_mean = [1.0, false]", "plant.x_mean"),
    ("Q-indefinite", "Q = [[1.0, 0.0], [0.0, 1.0]]", "Q = [[1.0, 0.0], [0.0, 0.0]]", "design.Q"),
    ("Omega-wrong-shape", "Omega = [[1.0, 0.0], [0.0, 1.0]]", "Omega = [[1.0]]",
     "design.Omega"),
    ("Psi-not-diagonal", "Psi = [[1.0, 0.0], [0.0, 1.0]]", "Psi = [[1.0, 0.5], [0.5, 1.0]]",
     "design.Psi"),
    ("delivery-above-1", "delivery = 0.7 ", "delivery = 1.7 ", "channels.shared.delivery"),
    ("delivery-string", "delivery = 0.7 ", 'delivery = "0.7" ', "channels.shared.delivery"),
    ("delivery-wrong-length", "delivery = [0.7, 0.01]", "delivery = [0.7, 0.01, 0.5]",
     "channels.independent.delivery"),
    ("epsilon-wrong-length", "epsilon = 0.1                         # paper: L",
     "epsilon = [0.1, 0.1, 0.1] #", "channels.independent.epsilon"),
    ("epsilon-negative", "epsilon = 0.1  ", "epsilon = -0.1  ", "channels.shared.epsilon"),
    ("channel-not-a-table", "[channels.shared]\n", "[channels]\n", "channels.delivery"),
    ("reason-not-text", 'seed = "Fixed', "seed = 3 #", "reasons.seed"),
    ("simulation-array-of-tables", "\n[simulation]\n", "\n[[simulation]]\n",
     "simulation must be a table"),
]


@pytest.mark.parametrize(("old", "new", "key"), [c[1:] for c in TOML], ids=[c[0] for c in TOML])
def test_toml(tmp_path: Path, old: str, new: str, key: str) -> None:
    assert old in PAPER
    p = tmp_path / "system.toml"
    p.write_text(PAPER.replace(old, new, 1), encoding="utf-8")
    with pytest.raises(ConfigError) as exc:
        dosctl.load_system(p)
    msg = str(exc.value)
    assert msg.startswith(f"{p}: ") and key in msg, msg
    for raw in ("not iterable", "cannot reshape", "could not convert", "object has no"):
        assert raw not in msg


def _bad_system(tmp_path: Path) -> str:
    p = tmp_path / "bad.toml"
    p.write_text(PAPER.replace("x_mean =", "xmean ="), encoding="utf-8")
    return str(p)


# (id, argv (``{tmp}`` is a temporary folder, ``{bad}`` a misspelt system file), text the one
# stderr line must contain)
CLI: list[tuple[str, list[str], str]] = [
    ("simulate-steps-zero", ["simulate", "--steps", "0"], "--steps"),
    ("simulate-steps-float", ["simulate", "--steps", "2.5"], "--steps"),
    ("simulate-steps-word", ["simulate", "--steps", "many"], "--steps"),
    ("simulate-realizations-zero", ["simulate", "--realizations", "0"], "--realizations"),
    ("simulate-realizations-negative", ["simulate", "--realizations", "-5"], "--realizations"),
    ("simulate-seed-negative", ["simulate", "--seed", "-1"], "--seed"),
    ("simulate-seed-float", ["simulate", "--seed", "1.5"], "--seed"),
    ("simulate-attack-word", ["simulate", "--attack", "lots"], "--attack"),
    ("simulate-attack-above-1", ["simulate", "--attack", "1.5"], "--attack"),
    ("simulate-attack-nan", ["simulate", "--attack", "nan"], "--attack"),
    ("simulate-protocol", ["simulate", "--protocol", "http"], "--protocol"),
    ("simulate-channel", ["simulate", "--channel", "wifi"], "--channel"),
    ("simulate-out-directory", ["simulate", "--out", "{tmp}"], "--out"),
    ("simulate-out-missing-folder", ["simulate", "--out", "{tmp}/no/run.csv"], "--out"),
    ("simulate-system-missing", ["simulate", "--system", "{tmp}/none.toml"], "none.toml"),
    ("simulate-system-misspelt", ["simulate", "--system", "{bad}"], "plant.xmean"),
    ("simulate-unknown-flag", ["simulate", "--stpes", "3"], "--stpes"),
    ("simulate-out-under-a-file", ["simulate", "--out", "{bad}/run.csv"], "--out"),
    ("sweep-out-missing-folder", ["sweep", "regime", "--out", "{tmp}/no/t.csv"], "--out"),
    ("sweep-workers-zero", ["sweep", "regime", "--workers", "0"], "--workers"),
    ("sweep-workers-negative", ["sweep", "regime", "--workers", "-4"], "--workers"),
    ("sweep-workers-float", ["sweep", "regime", "--workers", "2.0"], "--workers"),
    ("sweep-study-unknown", ["sweep", "regimes"], "study"),
    ("sweep-out-directory", ["sweep", "regime", "--out", "{tmp}"], "--out"),
    ("reproduce-realizations-zero", ["reproduce", "--realizations", "0"], "--realizations"),
    ("reproduce-system-misspelt", ["reproduce", "--system", "{bad}", "--out", "{tmp}/o"],
     "plant.xmean"),
    ("analyse-state-words", ["analyse", "--state", "a,b"], "--state"),
    ("analyse-state-wrong-length", ["analyse", "--state", "1,2,3"], "--state"),
    ("analyse-state-inf", ["analyse", "--state", "1,inf"], "--state"),
    ("analyse-file-missing", ["analyse", "{tmp}/none.toml"], "none.toml"),
    ("analyse-file-misspelt", ["analyse", "{bad}"], "plant.xmean"),
    ("template-extra-argument", ["template", "extra"], "extra"),
    ("defend-false-alarm-above-1", ["defend", "--false-alarm", "1.5"], "--false-alarm"),
    ("defend-false-alarm-zero", ["defend", "--false-alarm", "0"], "--false-alarm"),
    ("defend-false-alarm-word", ["defend", "--false-alarm", "often"], "--false-alarm"),
    ("defend-false-alarm-nan", ["defend", "--false-alarm", "nan"], "--false-alarm"),
    ("defend-false-alarm-repeated", ["defend", "--false-alarm", "0.01,0.01"], "--false-alarm"),
    ("defend-steps-zero", ["defend", "--steps", "0"], "--steps"),
    ("defend-steps-float", ["defend", "--steps", "2.5"], "--steps"),
    ("defend-budget-negative", ["defend", "--budget", "-0.1"], "--budget"),
    ("defend-budget-word", ["defend", "--budget", "some"], "--budget"),
    ("defend-families-unknown", ["defend", "--families", "iid,markov"], "--families"),
    ("defend-workers-zero", ["defend", "--workers", "0"], "--workers"),
    ("defend-seed-negative", ["defend", "--seed", "-1"], "--seed"),
    ("defend-protocol", ["defend", "--protocol", "http"], "--protocol"),
    ("defend-channel", ["defend", "--channel", "wifi"], "--channel"),
    ("defend-out-a-file", ["defend", "--out", "{bad}"], "--out"),
    ("defend-file-missing", ["defend", "{tmp}/none.toml"], "none.toml"),
    ("defend-file-misspelt", ["defend", "{bad}"], "plant.xmean"),
    ("defend-unknown-flag", ["defend", "--false-alarms", "0.1"], "--false-alarms"),
]


@pytest.mark.parametrize(("argv", "name"), [c[1:] for c in CLI], ids=[c[0] for c in CLI])
def test_cli(tmp_path: Path, capsys: pytest.CaptureFixture[str], argv: list[str],
             name: str) -> None:
    bad = _bad_system(tmp_path)
    args = [a.format(tmp=tmp_path, bad=bad) for a in argv]
    assert main(args) == 2
    cap = capsys.readouterr()
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1, cap.err
    assert lines[0].startswith(f"dosctl {args[0]}: error: "), lines[0]
    assert name in lines[0] and "Traceback" not in cap.err
    assert cap.out == ""


def test_the_table_holds_at_least_60_cases() -> None:
    assert len(API) + len(TOML) + len(CLI) >= 60
