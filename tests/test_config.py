"""System files: the schema, the template, strict keys and types, messages naming table.key."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

from dosctl import ConfigError, load_system
from dosctl.infra.config import TYPES, default_system_path, schema_rows, template

PAPER = default_system_path().read_text(encoding="utf-8")


def _write(tmp_path: Path, text: str, name: str = "system.toml") -> Path:
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def _load_error(tmp_path: Path, text: str) -> str:
    p = _write(tmp_path, text)
    with pytest.raises(ConfigError) as exc:
        load_system(p)
    msg = str(exc.value)
    assert msg.startswith(f"{p}: "), msg
    return msg


def test_schema_rows_shape() -> None:
    rows = schema_rows()
    assert rows and all(
        set(r) == {"table", "key", "type", "required", "default", "description"} for r in rows
    )
    assert all(r["type"] in TYPES for r in rows)
    assert all(isinstance(r["description"], str) and r["description"] for r in rows)
    assert all(r["default"] is None for r in rows if r["required"])
    keys = {(r["table"], r["key"]) for r in rows}
    assert {("plant", "A"), ("plant", "x_mean"), ("design", "horizon"),
            ("channels.NAME", "delivery"), ("simulation", "seed")} <= keys


def test_schema_covers_the_paper_file() -> None:
    doc = tomllib.loads(PAPER)
    keys = {(r["table"], r["key"]) for r in schema_rows()}
    for table in ("plant", "design", "simulation"):
        for key in doc[table]:
            assert (table, key) in keys
    for chan in doc["channels"].values():
        assert all(("channels.NAME", key) in keys for key in chan)


def test_template_loads_and_matches_the_paper(tmp_path: Path) -> None:
    text = template()
    assert text.lstrip().startswith("#")
    cfg = load_system(_write(tmp_path, text))
    paper = load_system()
    assert cfg.channels == paper.channels
    for chan in cfg.channels:
        np.testing.assert_array_equal(cfg.plants[chan].A, paper.plants[chan].A)
        np.testing.assert_array_equal(cfg.plants[chan].delivery, paper.plants[chan].delivery)
    assert (cfg.steps, cfg.realizations, cfg.seed) == (paper.steps, paper.realizations,
                                                      paper.seed)
    # every schema key appears, commented
    for row in schema_rows():
        if row["key"] != "NAME":
            assert f"# {row['key']} (" in text or f"[{row['key']}" in text


def test_paper_file_values_unchanged() -> None:
    cfg = load_system()
    np.testing.assert_array_equal(cfg.plants["shared"].A, [[1.03, 0.005], [0.35, 0.5]])
    assert cfg.designs["shared"].horizon == 10
    assert (cfg.steps, cfg.realizations, cfg.seed) == (50, 1000, 0)
    assert cfg.epsilon == {"shared": 0.1, "independent": 0.1}


@pytest.mark.parametrize(
    ("old", "new", "where", "suggestion"),
    [
        ("x_mean =", "xmean =", "'plant.xmean'", "did you mean 'plant.x_mean'"),
        ("horizon =", "horizn =", "'design.horizn'", "did you mean 'design.horizon'"),
        ("\n[simulation]\n", "\n[simulaton]\n", "[simulaton]", "did you mean [simulation]"),
        ("Omega =", "omega =", "'design.omega'", "did you mean 'design.Omega'"),
        ('name = "paper', 'nmae = "paper', "'nmae'", "did you mean 'name'"),
    ],
)
def test_misspelt_keys_suggest(tmp_path: Path, old: str, new: str, where: str,
                               suggestion: str) -> None:
    assert old in PAPER
    msg = _load_error(tmp_path, PAPER.replace(old, new, 1))
    assert where in msg and suggestion in msg


def test_stray_burn_in_under_a_channel(tmp_path: Path) -> None:
    text = PAPER.replace("[channels.independent]", "burn_in = 10\n\n[channels.independent]")
    msg = _load_error(tmp_path, text)
    assert "unknown key 'channels.shared.burn_in'" in msg and "delivery, epsilon" in msg


def test_key_in_the_wrong_table(tmp_path: Path) -> None:
    msg = _load_error(tmp_path, PAPER.replace("dt = 1.0", "horizon = 3"))
    assert "'plant.horizon'" in msg and "belongs in [design]" in msg


@pytest.mark.parametrize(
    ("old", "new", "key", "found"),
    [
        ("steps = 50", "steps = 2.5", "simulation.steps", "a float (2.5)"),
        ("realizations = 1000", 'realizations = "1000"', "simulation.realizations",
         'a string ("1000")'),
        ("seed = 0 ", "seed = 1.5 ", "simulation.seed", "a float (1.5)"),
        ("seed = 0 ", "seed = -1 ", "simulation.seed", "-1"),
        ("steps = 50", "steps = 0", "simulation.steps", "found 0"),
        ("horizon = 10", "horizon = true", "design.horizon", "a boolean (true)"),
        ("horizon = 10", "horizon = 10.0", "design.horizon", "a float (10.0)"),
        ("dt = 1.0", "dt = true", "plant.dt", "a boolean (true)"),
        ("dt = 1.0", "dt = 0.0", "plant.dt", "0.0"),
        ("dt = 1.0", 'dt = "1"', "plant.dt", 'a string ("1")'),
        ("delivery = 0.7 ", 'delivery = "0.7" ', "channels.shared.delivery", "a string"),
        ("delivery = 0.7 ", "delivery = true ", "channels.shared.delivery", "a boolean"),
        ("x_mean = [1.0, 1.0]", "x_mean = [1.0, true]", "plant.x_mean", "entry 2 is a boolean"),
        ("x_mean = [1.0, 1.0]", "x_mean = 1.0", "plant.x_mean", "a float (1.0)"),
        ("A = [[1.03, 0.005], [0.35, 0.5]]", "A = 3", "plant.A", "an integer (3)"),
        ("A = [[1.03, 0.005], [0.35, 0.5]]", "A = [1.03, 0.005]", "plant.A", "row 1 is a float"),
        ("A = [[1.03, 0.005], [0.35, 0.5]]", 'A = [[1.03, "x"], [0.35, 0.5]]', "plant.A",
         "entry (1, 2) is a string"),
        ("A = [[1.03, 0.005], [0.35, 0.5]]", "A = [[1.03, nan], [0.35, 0.5]]", "plant.A",
         "finite"),
        ('name = "paper test system (Section VII)"', "name = 3", "name", "an integer (3)"),
        ('seed = "Fixed', "seed = 3 #", "reasons.seed", "an integer (3)"),
    ],
)
def test_strict_types(tmp_path: Path, old: str, new: str, key: str, found: str) -> None:
    assert old in PAPER
    msg = _load_error(tmp_path, PAPER.replace(old, new, 1))
    assert key in msg and found in msg, msg
    assert f"{key} must" in msg


@pytest.mark.parametrize(
    ("old", "new", "key", "fact"),
    [
        ("A = [[1.03, 0.005], [0.35, 0.5]]", "A = [[1.03, 0.005]]", "plant.A", "square"),
        ("A = [[1.03, 0.005], [0.35, 0.5]]", "A = [[1.03], [0.35, 0.5]]", "plant.A",
         "rows of equal length"),
        ("B = [[1.0, 0.0], [0.0, 1.0]]", "B = [[1.0, 0.0]]", "plant.B", "n = 2 rows"),
        ("noise_cov = [[0.01, 0.0], [0.0, 0.01]]", "noise_cov = [[0.01]]", "plant.noise_cov",
         "2x2"),
        ("noise_cov = [[0.01, 0.0], [0.0, 0.01]]", "noise_cov = [[-0.01, 0.0], [0.0, 0.01]]",
         "plant.noise_cov", "positive semidefinite"),
        ("x_mean = [1.0, 1.0]", "x_mean = [1.0, 1.0, 1.0]", "plant.x_mean", "n = 2 entries"),
        ("x_cov = [[0.0, 0.0], [0.0, 0.0]]", "x_cov = [[0.0, 1.0], [0.0, 0.0]]", "plant.x_cov",
         "symmetric"),
        ("Q = [[1.0, 0.0], [0.0, 1.0]]", "Q = [[1.0]]", "design.Q", "2x2"),
        ("Q = [[1.0, 0.0], [0.0, 1.0]]", "Q = [[1.0, 0.0], [0.0, -1.0]]", "design.Q",
         "positive definite"),
        ("Omega = [[1.0, 0.0], [0.0, 1.0]]", "Omega = [[1.0]]", "design.Omega", "wrong shape"),
        ("Psi = [[1.0, 0.0], [0.0, 1.0]]", "Psi = [[1.0, 0.5], [0.5, 1.0]]", "design.Psi",
         "diagonal"),
        ("horizon = 10", "horizon = 0", "design.horizon", "integer >= 1"),
        ("delivery = 0.7 ", "delivery = 1.7 ", "channels.shared.delivery", "[0, 1]"),
        ("delivery = [0.7, 0.01]", "delivery = [0.7, 0.01, 0.5]",
         "channels.independent.delivery", "m = 2"),
        ("epsilon = 0.1                         # paper: L", "epsilon = [0.1, 0.1, 0.1] #",
         "channels.independent.epsilon", "wrong length"),
        ("epsilon = 0.1                         # paper: L", "epsilon = -0.1 #",
         "channels.independent.epsilon", ">= 0"),
        ("B = [[1.0, 0.0], [0.0, 1.0]]", "B = [[1.0, 1.0], [0.0, 0.0]]", "plant.B",
         "Delta_Gamma"),
    ],
)
def test_gate_messages_name_the_key(tmp_path: Path, old: str, new: str, key: str,
                                    fact: str) -> None:
    assert old in PAPER
    msg = _load_error(tmp_path, PAPER.replace(old, new, 1))
    assert key in msg and fact in msg, msg
    for raw in ("not iterable", "cannot reshape", "Traceback", "object has no attribute"):
        assert raw not in msg


def test_unreachable_plant_names_a_and_b(tmp_path: Path) -> None:
    text = PAPER.replace("A = [[1.03, 0.005], [0.35, 0.5]]", "A = [[1.0, 0.0], [0.0, 2.0]]")
    text = text.replace("B = [[1.0, 0.0], [0.0, 1.0]]", "B = [[1.0], [0.0]]")
    text = text.replace("Psi = [[1.0, 0.0], [0.0, 1.0]]", "Psi = [[1.0]]")
    text = text.replace("delivery = [0.7, 0.01]", "delivery = [0.7]")
    msg = _load_error(tmp_path, text)
    assert "plant.A, plant.B" in msg and "reachable" in msg


def test_missing_tables_and_keys(tmp_path: Path) -> None:
    start = PAPER.index("\n[design]\n")
    end = PAPER.index("\n[channels.shared]\n")
    msg = _load_error(tmp_path, PAPER[:start] + PAPER[end:])
    assert "missing key 'design'" in msg and "[design]" in msg
    msg = _load_error(tmp_path, PAPER.replace("noise_cov = [[0.01, 0.0], [0.0, 0.01]]", ""))
    assert "missing key 'noise_cov' in [plant]" in msg and "plant.noise_cov" in msg
    msg = _load_error(tmp_path, PAPER.replace("epsilon = 0.1                         # paper\n",
                                              "", 1))
    assert "missing key 'epsilon' in [channels.shared]" in msg
    msg = _load_error(tmp_path, PAPER.replace("[channels.shared]\n", "[channels]\n", 1))
    assert "channels.delivery must be a table" in msg


def test_optional_keys_take_their_defaults(tmp_path: Path) -> None:
    text = """
[plant]
A = [[1.2]]
B = [[1]]
noise_cov = [[0]]
[design]
horizon = 2
Q = [[1]]
Omega = [[1]]
Psi = [[1]]
[channels.wifi]
delivery = 0.9
epsilon = 0.05
"""
    cfg = load_system(_write(tmp_path, text, "mine.toml"))
    assert cfg.name == "mine" and cfg.channels == ["wifi"]
    rows = {(r["table"], r["key"]): r["default"] for r in schema_rows()}
    assert (cfg.steps, cfg.realizations, cfg.seed) == (
        rows[("simulation", "steps")], rows[("simulation", "realizations")],
        rows[("simulation", "seed")],
    )
    plant = cfg.plants["wifi"]
    assert plant.dt == 1.0 and np.all(plant.x_mean == 0.0) and np.all(plant.x_cov == 0.0)


def test_zero_values_are_kept(tmp_path: Path) -> None:
    # a 0 the user wrote is a value, never "use the default"
    cfg = load_system(_write(tmp_path, PAPER.replace("seed = 0 ", "seed = 0 ")
                             .replace("x_mean = [1.0, 1.0]", "x_mean = [0.0, 0.0]")))
    assert cfg.seed == 0 and np.all(cfg.plants["shared"].x_mean == 0.0)
    cfg = load_system(_write(tmp_path, PAPER.replace("epsilon = 0.1  ", "epsilon = 0.0  ", 1)))
    assert cfg.epsilon["shared"] == 0.0


def test_file_errors(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="config file not found.*does not exist"):
        load_system(tmp_path / "nope.toml")
    with pytest.raises(ConfigError, match="config file not found.*is a directory"):
        load_system(tmp_path)
    with pytest.raises(ConfigError, match="not a valid TOML file"):
        load_system(_write(tmp_path, "a = [1"))


def test_utf8_bom_is_accepted(tmp_path: Path) -> None:
    # issue 21: a file saved with a byte-order mark (Windows editors) got "Invalid statement"
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + template().encode("utf-8"))
    cfg = load_system(path)
    assert cfg.channels == load_system().channels
