"""Config files (TOML): the schema, a strict loader and a commented template.

A config file holds one plant (``[plant]``), one MPC design (``[design]``), one or more channel
entries (``[channels.NAME]``: IID deliveries with ``delivery``, or a bursty Gilbert--Elliott
channel with ``model = "gilbert-elliott"`` and the chain keys of
:meth:`dosctl.Channel.gilbert_elliott`, :data:`CHAIN_KEYS`), simulation settings
(``[simulation]``), optionally the budgeted jammer's spec (``[jamming]``,
:mod:`dosctl.infra.attack_spec`) and free text (``[reasons]``). :func:`schema_rows` lists every
table and key with its type, whether it is required, its default and a description;
:func:`template` (``dosctl template``) prints a commented file that loads as it is.
:func:`load_system` is strict: an unknown or misspelt key or table is an error that suggests
the closest valid name, and every value must have its schema type (a float is never read as an
integer, a string never as a number, a boolean never as either). Every message names the file
and ``table.key``, what was expected and what was found.

Over 500 lines for one reason: the schema, the loader that enforces it and the template printed
from it are one concept (one table of keys), kept together so that they cannot drift apart.
"""

from __future__ import annotations

import difflib
import json
import math
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import control
import numpy as np

from .._validate import FloatArray
from ..errors import ConfigError, DosctlError
from ..model.design import MPCDesign
from ..model.plant import NetworkedPlant
from .attack_spec import JammingSpec

__all__ = [
    "BERNOULLI",
    "CHAIN_KEYS",
    "GILBERT_ELLIOTT",
    "SystemConfig",
    "channel_entry",
    "default_system_path",
    "load_system",
    "schema_rows",
    "template",
]

_DEFAULT_NAME = "paper_test_system.toml"

#: The ``model`` of a bursty channel entry, and of the paper's IID one (the default).
GILBERT_ELLIOTT = "gilbert-elliott"
BERNOULLI = "bernoulli"
_MODELS = (BERNOULLI, GILBERT_ELLIOTT)

#: The chain keys of a Gilbert-Elliott entry, named as :meth:`dosctl.Channel.gilbert_elliott`'s
#: arguments.
CHAIN_KEYS = ("good_to_bad", "bad_to_good", "delivery_good", "delivery_bad")

#: The value types of the schema (the ``type`` column of :func:`schema_rows`).
TYPES = ("int", "float", "bool", "str", "matrix", "vector", "float-or-vector", "table-of-channels")


@dataclass(frozen=True)
class _Key:
    """One key of the system-file schema (see :func:`schema_rows`)."""

    table: str
    key: str
    type: str
    required: bool
    default: Any
    description: str
    example: Any = None
    minimum: float | None = None
    exclusive: bool = False


#: The schema.  Tables in file order; ``""`` is the top level of the file.
_SCHEMA: tuple[_Key, ...] = (
    _Key("", "name", "str", False, "the file name without .toml",
         "Free-text name of the system, printed by the commands.",
         example="paper test system (Section VII)"),
    _Key("plant", "A", "matrix", True, None,
         "Dynamics matrix A (n x n), a list of rows; n is the number of states.",
         example=[[1.03, 0.005], [0.35, 0.5]]),
    _Key("plant", "B", "matrix", True, None,
         "Input matrix B (n x m), a list of rows; m is the number of inputs "
         "(one input: a column [[b1], [b2], ...]).",
         example=[[1.0, 0.0], [0.0, 1.0]]),
    _Key("plant", "dt", "float", False, 1.0,
         "Sampling period in seconds, > 0 (the analysis works in steps).",
         example=1.0, minimum=0.0, exclusive=True),
    _Key("plant", "noise_cov", "matrix", True, None,
         "Process-noise covariance Sigma_W (n x n), symmetric positive semidefinite.",
         example=[[0.01, 0.0], [0.0, 0.01]]),
    _Key("plant", "x_mean", "vector", False, "zero vector of length n",
         "Mean of the initial state (n entries); the attacks are computed at this state.",
         example=[1.0, 1.0]),
    _Key("plant", "x_cov", "matrix", False, "zero matrix (a known initial state)",
         "Covariance of the initial state (n x n), symmetric positive semidefinite.",
         example=[[0.0, 0.0], [0.0, 0.0]]),
    _Key("design", "horizon", "int", True, None,
         "Prediction horizon N of the MPC design, an integer >= 1.",
         example=10, minimum=1),
    _Key("design", "Q", "matrix", True, None,
         "Weight of the current state (n x n), symmetric positive definite.",
         example=[[1.0, 0.0], [0.0, 1.0]]),
    _Key("design", "Omega", "matrix", True, None,
         "Weight of the predicted states: n x n per step (repeated over the horizon) or "
         "Nn x Nn for the whole horizon; symmetric positive definite.",
         example=[[1.0, 0.0], [0.0, 1.0]]),
    _Key("design", "Psi", "matrix", True, None,
         "Input weight: m x m per step or Nm x Nm for the whole horizon; diagonal with "
         "positive entries.",
         example=[[1.0, 0.0], [0.0, 1.0]]),
    _Key("", "channels", "table-of-channels", True, None,
         "One [channels.NAME] table per channel entry, the channel model and its region; "
         "the CLI's --channel NAME selects one (any names; at least one).",
         example=None),
    _Key("channels.NAME", "delivery", "float-or-vector", True, None,
         "Nominal delivery probability in [0, 1]: a number is one shared channel (one draw "
         "per step gates all inputs); a list of m numbers is independent channels (IID "
         "deliveries, the paper's model; a Gilbert-Elliott entry has good_to_bad ... "
         "instead).",
         example=0.7),
    _Key("channels.NAME", "epsilon", "float-or-vector", True, None,
         "Half-width of the detection region around the nominal delivery (>= 0): a number, "
         "or one per channel of delivery (a Gilbert-Elliott channel: around its chains' "
         "stationary mean delivery).",
         example=0.1),
    _Key("channels.NAME", "model", "str", False, "bernoulli",
         'The channel model: "bernoulli" (IID deliveries, the paper\'s; keys delivery, '
         'epsilon) or "gilbert-elliott" (bursty loss, beyond the paper: a two-state Markov '
         "chain per link; keys good_to_bad, bad_to_good, delivery_good, delivery_bad, "
         "epsilon).",
         example=GILBERT_ELLIOTT),
    _Key("channels.NAME", "good_to_bad", "float-or-vector", False,
         'required with model = "gilbert-elliott"',
         "Gilbert-Elliott: probability p in [0, 1] that the chain moves good -> bad at a "
         "step. Numbers in all four chain keys: one shared chain gates all inputs; a list "
         "of m numbers in any of them: one chain per input (a number then serves every "
         "input). The chain's mean delivery is (r d_G + p d_B) / (p + r), its correlation "
         "1 - p - r.",
         example=0.15),
    _Key("channels.NAME", "bad_to_good", "float-or-vector", False,
         'required with model = "gilbert-elliott"',
         "Gilbert-Elliott: probability r in [0, 1] that the chain moves bad -> good at a "
         "step (p + r > 0 on every link; p + r = 1 is IID loss).",
         example=0.35),
    _Key("channels.NAME", "delivery_good", "float-or-vector", False, 1.0,
         "Gilbert-Elliott: delivery probability d_G in [0, 1] in the good state.",
         example=1.0),
    _Key("channels.NAME", "delivery_bad", "float-or-vector", False, 0.0,
         "Gilbert-Elliott: delivery probability d_B in [0, 1] in the bad state.",
         example=0.0),
    _Key("simulation", "steps", "int", False, 50,
         "Run length of the Monte Carlo simulations, in steps (an integer >= 1).",
         example=50, minimum=1),
    _Key("simulation", "realizations", "int", False, 1000,
         "Number of Monte Carlo realisations (an integer >= 1).",
         example=1000, minimum=1),
    _Key("simulation", "seed", "int", False, 0,
         "Seed of the random generator (an integer >= 0); the same seed gives the same "
         "numbers.",
         example=0, minimum=0),
    _Key("jamming", "count", "int", True, None,
         "The budgeted jammer's spec (optional table): at most count jammed transmissions "
         "per run (or per window), an integer >= 0; dosctl simulate --attack jamming and "
         "dosctl analyse use it.",
         example=5, minimum=0),
    _Key("jamming", "window", "int", False, "the whole run",
         "A duty cycle: at most count jammed in any window consecutive steps, an integer >= 1.",
         example=10, minimum=1),
    _Key("jamming", "per_input", "bool", False, False,
         "Count each input's jammed transmissions (independent channels) instead of their "
         "total.",
         example=False),
    _Key("reasons", "NAME", "str", False, None,
         "Free text: one line of justification per chosen parameter (any key names).",
         example="why this value was chosen"),
)

_TABLES = ("plant", "design", "channels", "simulation", "jamming", "reasons")
_TOP_KEYS = ("name",)
_REQUIRED_TABLES = ("plant", "design", "channels")
_CHANNEL_TABLE = "channels.NAME"


def _keys_of(table: str) -> dict[str, _Key]:
    return {k.key: k for k in _SCHEMA if k.table == table and k.type != "table-of-channels"}


def schema_rows() -> list[dict[str, Any]]:
    """The schema of a config file, one row per key, for documentation.

    Returns
    -------
    list of dict
        One dict per key, with exactly the keys ``table`` (``""`` for the top level,
        ``"channels.NAME"`` for each channel table, ``"reasons"`` with key ``"NAME"`` for the
        free text), ``key``, ``type`` (one of ``int``, ``float``, ``bool``, ``str``,
        ``matrix``, ``vector``, ``float-or-vector``, ``table-of-channels``), ``required``
        (bool), ``default`` (``None`` for required keys, else the value used or a description
        of it) and ``description`` (one line).
    """
    return [
        {
            "table": k.table,
            "key": k.key,
            "type": k.type,
            "required": k.required,
            "default": None if k.required else k.default,
            "description": k.description,
        }
        for k in _SCHEMA
    ]


# ---------------------------------------------------------------------------------- template
def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"no TOML form for {value!r}")  # pragma: no cover - schema examples only


def _comment(k: _Key) -> str:
    need = "required" if k.required else f"optional, default: {k.default}"
    return f"# {k.key} ({k.type}, {need}): {k.description}"


#: The name of the template's commented-out bursty entry (:func:`template`).
TEMPLATE_BURSTY = "bursty"


def _bursty_example(spec: dict[str, _Key]) -> list[str]:
    """The template's Gilbert-Elliott entry, commented out (every line behind one ``# ``)."""
    body = [f"[channels.{TEMPLATE_BURSTY}]  # one shared chain: mean delivery 0.7, "
            "correlation 0.5"]
    for key in ("model", *CHAIN_KEYS, "epsilon"):
        k = spec[key]
        body += [_comment(k), f"{k.key} = {_toml_value(k.example)}"]
    return [
        "# A bursty channel (beyond the paper): losses come in bursts, gated by a two-state",
        "# Markov (Gilbert-Elliott) chain per link.  Remove one '# ' from each line below to",
        "# use it (dosctl simulate --channel bursty); dosctl analyse, simulate, reproduce and",
        "# defend say what they compute on it.",
        *(f"# {line}" for line in body),
        "",
    ]


def template() -> str:
    """A commented config file listing every table and key; it loads as it is.

    The values are those of the paper's test system (Section VII of the paper), with two
    channel entries, ``shared`` and ``independent``, and a third one commented out
    (``bursty``, :data:`TEMPLATE_BURSTY`: a Gilbert--Elliott channel, every line behind one
    ``# ``).  Save it with
    ``dosctl template > my_system.toml`` and edit it.

    Returns
    -------
    str
        TOML text; ``load_system`` of a file holding it succeeds.
    """
    lines = [
        "# dosctl config file: one plant, one MPC design, one or more channel entries.",
        "# Every key is listed with its type, whether it is required and its default.",
        "# matrix: a list of rows of numbers, e.g. [[1.0, 0.0], [0.0, 1.0]];",
        "# vector: a list of numbers; int: a whole number without a decimal point.",
        "# Unknown or misspelt keys and tables are errors.  The values below are the paper's",
        "# test system (Section VII); replace them with your own.",
        "",
    ]
    name = next(k for k in _SCHEMA if k.key == "name")
    lines += [_comment(name), f"name = {_toml_value(name.example)}", ""]
    for table in ("plant", "design"):
        lines.append(f"[{table}]")
        for k in _keys_of(table).values():
            lines += [_comment(k), f"{k.key} = {_toml_value(k.example)}"]
        lines.append("")
    chans = next(k for k in _SCHEMA if k.key == "channels")
    lines.append(f"# [channels.NAME] ({chans.type}, required): {chans.description}")
    channel_examples = {
        "shared": (0.7, 0.1, "one channel for both inputs"),
        "independent": ([0.7, 0.01], 0.1, "one channel per input"),
    }
    spec = _keys_of(_CHANNEL_TABLE)
    for chan, (delivery, eps, what) in channel_examples.items():
        lines.append(f"[channels.{chan}]  # {what}")
        for k in (spec["delivery"], spec["epsilon"]):
            value = delivery if k.key == "delivery" else eps
            lines += [_comment(k), f"{k.key} = {_toml_value(value)}"]
        lines.append("")
    lines += _bursty_example(spec)
    lines.append("[simulation]")
    for k in _keys_of("simulation").values():
        lines += [_comment(k), f"{k.key} = {_toml_value(k.example)}"]
    lines.append("")
    lines += ["# [jamming] (optional): the budgeted jammer of dosctl simulate --attack jamming "
              "and dosctl analyse;", "# uncomment to use it.", "# [jamming]"]
    for k in _keys_of("jamming").values():
        lines += [_comment(k), f"# {k.key} = {_toml_value(k.example)}"]
    lines.append("")
    reasons = next(k for k in _SCHEMA if k.table == "reasons")
    lines += ["[reasons]", f"# any key ({reasons.type}, optional): {reasons.description}",
              f"horizon = {_toml_value(reasons.example)}", ""]
    return "\n".join(lines)


# ---------------------------------------------------------------------------------- loading
def default_system_path() -> Path:
    """Path of the embedded paper test system (packaged in the wheel, or in a source checkout)."""
    packaged = resources.files("dosctl").joinpath("data", _DEFAULT_NAME)
    if packaged.is_file():
        return Path(str(packaged))
    repo = Path(__file__).resolve().parents[2] / "data" / _DEFAULT_NAME
    if repo.is_file():
        return repo
    raise ConfigError(
        "the embedded paper test system is missing from this install of dosctl; reinstall "
        "dosctl, or pass your own config file (`dosctl template` prints one)"
    )


@dataclass(frozen=True)
class SystemConfig:
    """A loaded config: one plant and one design per channel entry.

    Attributes
    ----------
    name : str
        Free-text name of the config.
    path : Path
        File it was read from.
    plants, designs : dict
        Per channel entry name (e.g. ``"shared"``, ``"independent"``).
    epsilon : dict
        Detection half-width per channel entry name (float or per-channel array), label
        ``eq:region``.
    steps, realizations, seed : int
        Simulation settings.
    reasons : dict
        One line of justification per chosen parameter.
    jamming : JammingSpec or None
        The budgeted jammer's spec of the optional ``[jamming]`` table
        (:mod:`dosctl.infra.attack_spec`).
    """

    name: str
    path: Path
    plants: dict[str, NetworkedPlant]
    designs: dict[str, MPCDesign]
    epsilon: dict[str, float | FloatArray]
    steps: int
    realizations: int
    seed: int
    reasons: dict[str, str] = field(default_factory=dict)
    jamming: JammingSpec | None = None

    @property
    def channels(self) -> list[str]:
        """Names of the channel entries, in file order."""
        return list(self.designs)

    def region(self, channel: str) -> Any:
        """The detection region C(M, L) of a channel entry (a :class:`dosctl.DetectionRegion`)."""
        from ..monitors.detection import DetectionRegion

        plant = self.plants[channel]
        return DetectionRegion(plant.channel_delivery, self.epsilon[channel])

    def chain(self, channel: str) -> Any:
        """The Gilbert-Elliott chains of a bursty channel entry, ``None`` for an IID one."""
        return self.plants[channel].channel.burst

    @property
    def bursty(self) -> list[str]:
        """Names of the Gilbert-Elliott channel entries (``model = "gilbert-elliott"``)."""
        return [c for c in self.channels if self.chain(c) is not None]

    def entry(self, channel: str) -> dict[str, Any]:
        """The ``[channels.NAME]`` keys of an entry (:func:`channel_entry`)."""
        return channel_entry(self.plants[channel].channel, self.epsilon[channel])


def _found(value: Any) -> str:
    """Describe a TOML value for an error message (type and value, never Python internals)."""
    if isinstance(value, bool):
        return f"a boolean ({'true' if value else 'false'})"
    if isinstance(value, int):
        return f"an integer ({value})"
    if isinstance(value, float):
        return f"a float ({value!r})"
    if isinstance(value, str):
        return f"a string ({json.dumps(value)})"
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list):
        if not value:
            return "an empty list"
        return f"a list of {len(value)} item{'s' if len(value) != 1 else ''}"
    return f"a {type(value).__name__} ({value})"  # dates and times


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _suggest(word: str, valid: list[str]) -> str:
    """`` (did you mean 'x'?)`` for the closest valid name, or ``""``."""
    lower = {v.lower(): v for v in valid}
    if word.lower() in lower:
        return lower[word.lower()]
    hit = difflib.get_close_matches(word.lower(), list(lower), n=1, cutoff=0.6)
    return lower[hit[0]] if hit else ""


class _Reader:
    """Type checks of one file; every message starts with the file name."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def error(self, message: str) -> ConfigError:
        return ConfigError(f"{self.path}: {message}")

    def unknown(self, table: str, key: str, value: Any, valid: list[str]) -> ConfigError:
        where = f"{table}.{key}" if table else key
        if isinstance(value, dict) and not table:
            best = _suggest(key, list(_TABLES))
            hint = f"; did you mean [{best}]?" if best else ""
            return self.error(
                f"unknown table [{key}]{hint} (valid tables: "
                f"{', '.join(f'[{t}]' for t in _TABLES)})"
            )
        best = _suggest(key, valid)
        hint = f"; did you mean '{(table + '.') if table else ''}{best}'?" if best else ""
        home = [k.table for k in _SCHEMA if k.key == key and k.table not in (table, "reasons")]
        if home:
            hint += f" ('{key}' belongs in [{home[0]}])" if home[0] else " (a top-level key)"
        what = f"[{table}]" if table else "the top level"
        return self.error(
            f"unknown key '{where}'{hint} (valid keys in {what}: {', '.join(valid)})"
        )

    def check_keys(self, table: str, doc: dict[str, Any], spec: dict[str, _Key]) -> None:
        for key, value in doc.items():
            if key not in spec:
                raise self.unknown(table, key, value, list(spec))
        for key, k in spec.items():
            if k.required and key not in doc:
                raise self.error(
                    f"missing key '{key}' in [{table}] ({table}.{key}: {k.type}, "
                    f"{k.description})"
                )

    def number(self, where: str, value: Any, expected: str) -> float:
        if not _is_number(value):
            raise self.error(f"{where} must be {expected}; found {_found(value)}")
        if not math.isfinite(value):
            raise self.error(f"{where} must be {expected} (finite); found {value!r}")
        return float(value)

    def value(self, where: str, k: _Key, value: Any) -> Any:
        t = k.type
        if t == "int":
            expected = "an integer" + (f" >= {int(k.minimum)}" if k.minimum is not None else "")
            if isinstance(value, bool) or not isinstance(value, int):
                raise self.error(f"{where} must be {expected}; found {_found(value)}")
            if k.minimum is not None and value < k.minimum:
                raise self.error(f"{where} must be {expected}; found {value}")
            return int(value)
        if t == "float":
            op = ">" if k.exclusive else ">="
            expected = "a number" + (f" {op} {k.minimum:g}" if k.minimum is not None else "")
            x = self.number(where, value, expected)
            if k.minimum is not None and (x <= k.minimum if k.exclusive else x < k.minimum):
                raise self.error(f"{where} must be {expected}; found {value!r}")
            return x
        if t == "bool":
            if not isinstance(value, bool):
                raise self.error(f"{where} must be true or false; found {_found(value)}")
            return value
        if t == "str":
            if not isinstance(value, str):
                raise self.error(f"{where} must be a string; found {_found(value)}")
            return value
        if t == "vector":
            return self.vector(where, value, "a list of numbers, e.g. [1.0, 0.0]")
        if t == "float-or-vector":
            if _is_number(value):
                return self.number(where, value, "a number or a list of numbers")
            return self.vector(where, value, "a number or a list of numbers, e.g. [0.7, 0.5]")
        if t == "matrix":
            return self.matrix(where, value)
        raise AssertionError(f"schema type {t}")  # pragma: no cover

    def vector(self, where: str, value: Any, expected: str) -> FloatArray:
        if not isinstance(value, list) or not value:
            raise self.error(f"{where} must be {expected}; found {_found(value)}")
        for i, v in enumerate(value):
            if not _is_number(v):
                raise self.error(
                    f"{where} must be {expected}; found entry {i + 1} is {_found(v)}"
                )
            if not math.isfinite(v):
                raise self.error(f"{where} must have finite entries; found entry {i + 1} = {v}")
        return np.array(value, dtype=float)

    def matrix(self, where: str, value: Any) -> FloatArray:
        expected = "a matrix as a list of rows of numbers, e.g. [[1.0, 0.0], [0.0, 1.0]]"
        if not isinstance(value, list) or not value:
            raise self.error(f"{where} must be {expected}; found {_found(value)}")
        width = None
        for i, row in enumerate(value):
            if not isinstance(row, list) or not row:
                raise self.error(
                    f"{where} must be {expected}; found row {i + 1} is {_found(row)}"
                )
            if width is None:
                width = len(row)
            elif len(row) != width:
                raise self.error(
                    f"{where} must have rows of equal length; found row 1 with {width} "
                    f"entries and row {i + 1} with {len(row)}"
                )
            for j, v in enumerate(row):
                if not _is_number(v):
                    raise self.error(
                        f"{where} must be {expected}; found entry ({i + 1}, {j + 1}) is "
                        f"{_found(v)}"
                    )
                if not math.isfinite(v):
                    raise self.error(
                        f"{where} must have finite entries; found entry ({i + 1}, {j + 1}) = {v}"
                    )
        return np.array(value, dtype=float)

    def table(self, doc: dict[str, Any], name: str, *, required: bool) -> dict[str, Any]:
        if name not in doc:
            if required:
                raise self.error(
                    f"missing key '{name}': the table [{name}] is required (see `dosctl "
                    "template`)"
                )
            return {}
        t = doc[name]
        if not isinstance(t, dict):
            raise self.error(f"{name} must be a table [{name}]; found {_found(t)}")
        return t

    def read(self, table: str, doc: dict[str, Any]) -> dict[str, Any]:
        """Check the keys of one table and return its values (defaults not filled in)."""
        spec = _keys_of(_CHANNEL_TABLE if table.startswith("channels.") else table)
        self.check_keys(table, doc, spec)
        return {key: self.value(f"{table}.{key}", spec[key], v) for key, v in doc.items()}


def _read_channel(r: _Reader, chan: str, body: dict[str, Any]) -> dict[str, Any]:
    """Check one ``[channels.NAME]`` table by its ``model`` and return its values.

    Strict as every table (unknown keys suggest the closest name); the keys of the other model
    are errors that say which model they belong to.  Returns ``model``, ``epsilon`` and either
    ``delivery`` or the chain keys (defaults of ``delivery_good``/``delivery_bad`` filled in).
    """
    table = f"channels.{chan}"
    spec = _keys_of(_CHANNEL_TABLE)
    for key, value in body.items():
        if key not in spec:
            raise r.unknown(table, key, value, list(spec))
    model = r.value(f"{table}.model", spec["model"], body.get("model", BERNOULLI))
    if model not in _MODELS:
        best = _suggest(model, list(_MODELS))
        hint = f'; did you mean "{best}"?' if best else ""
        raise r.error(
            f'{table}.model must be "{BERNOULLI}" (IID deliveries) or "{GILBERT_ELLIOTT}" '
            f"(bursty loss); found {_found(model)}{hint}"
        )
    own = ("delivery",) if model == BERNOULLI else CHAIN_KEYS
    for key in body:
        if key in ("model", "epsilon") or key in own:
            continue
        if model == BERNOULLI:
            raise r.error(
                f'{table}.{key} is a key of a Gilbert-Elliott channel; add model = '
                f'"{GILBERT_ELLIOTT}" to [{table}] (with good_to_bad and bad_to_good instead '
                "of delivery), or remove it"
            )
        raise r.error(
            f"{table}.delivery is not a key of a Gilbert-Elliott channel (model = "
            f'"{GILBERT_ELLIOTT}"): its mean delivery is the chain\'s stationary mean '
            "(r d_G + p d_B) / (p + r), set by good_to_bad (p), bad_to_good (r), "
            "delivery_good (d_G) and delivery_bad (d_B); remove delivery"
        )
    required = ("epsilon", "delivery") if model == BERNOULLI else (
        "epsilon", "good_to_bad", "bad_to_good")
    for key in required:
        if key not in body:
            k = spec[key]
            kind = "" if model == BERNOULLI else f' of a model = "{GILBERT_ELLIOTT}" entry'
            raise r.error(
                f"missing key '{key}' in [{table}]{kind} ({table}.{key}: {k.type}, "
                f"{k.description})"
            )
    out: dict[str, Any] = {"model": model}
    for key in ("epsilon", *own):
        k = spec[key]
        where = f"{table}.{key}"
        value = r.value(where, k, body[key]) if key in body else float(k.default)
        if key in CHAIN_KEYS:
            _probabilities(r, where, value)
        out[key] = value
    return out


def _probabilities(r: _Reader, where: str, value: float | FloatArray) -> None:
    """Every entry of a chain key in [0, 1], the message naming the key (and the entry)."""
    a = np.atleast_1d(np.asarray(value, dtype=float))
    bad = np.flatnonzero((a < 0.0) | (a > 1.0))
    if bad.size:
        i = int(bad[0])
        x = float(a[i])
        entry = f"{x!r}" if np.ndim(value) == 0 else f"entry {i + 1} = {x!r}"
        raise r.error(f"{where} must be a probability in [0, 1]; found {entry}")


def _channel(c: dict[str, Any], m: int) -> Any:
    """The :class:`~dosctl.Channel` of a read entry: IID means, or the Gilbert-Elliott chains.

    A Gilbert-Elliott entry is one shared chain when its chain keys are all numbers, one chain
    per input when any of them is a list (a number then serves every input).
    """
    if c["model"] == BERNOULLI:
        return c["delivery"]
    from ..model.channel import Channel

    values = [c[key] for key in CHAIN_KEYS]
    shared = not any(isinstance(v, np.ndarray) for v in values)
    return Channel.gilbert_elliott(*values, shared=shared, inputs=m)


def channel_entry(channel: Any, epsilon: float | FloatArray) -> dict[str, Any]:
    """The ``[channels.NAME]`` keys that :func:`load_system` reads back as this channel.

    What a config or a manifest records of a channel entry (the round trip of the schema):
    ``delivery`` (IID) or ``model = "gilbert-elliott"`` with the four chain keys (numbers for
    one shared chain, lists of ``m`` for one chain per input), and ``epsilon``.

    Parameters
    ----------
    channel : Channel
        A plant's channel (bound to its inputs).
    epsilon : float or ndarray
        The entry's detection half-width.

    Returns
    -------
    dict
        TOML-ready values (floats and lists of floats).
    """
    eps: Any = (float(epsilon) if np.ndim(epsilon) == 0
                else [float(e) for e in np.asarray(epsilon).ravel()])
    chain = channel.burst
    if chain is None:
        return {"delivery": channel.spec, "epsilon": eps}
    out: dict[str, Any] = {"model": GILBERT_ELLIOTT}
    for key in CHAIN_KEYS:
        a = np.asarray(getattr(chain, key), dtype=float)
        out[key] = float(a[0]) if channel.is_shared else [float(x) for x in a]
    out["epsilon"] = eps
    return out


def _shape(a: FloatArray) -> str:
    return "x".join(str(s) for s in a.shape)


def _origin(message: str, channel: str) -> str | None:
    """Rewrite a constructor's message to name the ``table.key`` its argument came from."""
    names = {
        "sys.A": "plant.A", "sys.B": "plant.B", "noise_cov": "plant.noise_cov",
        "x_mean": "plant.x_mean", "x_cov": "plant.x_cov", "horizon": "design.horizon",
        "Q": "design.Q", "Omega": "design.Omega", "Psi": "design.Psi",
        "delivery": f"channels.{channel}.delivery", "epsilon": f"channels.{channel}.epsilon",
        **{key: f"channels.{channel}.{key}" for key in CHAIN_KEYS},
    }
    derived = {"(A, B)": "plant.A, plant.B", "Delta_Gamma": "plant.B, design.Omega"}
    for name, where in derived.items():
        if message.startswith(name + " "):
            return f"{where}: {message}"
    for name in sorted(names, key=len, reverse=True):
        if message.startswith(name + " "):
            return names[name] + message[len(name):]
    return None


def load_system(path: str | Path | None = None) -> SystemConfig:
    """Read a config file; without ``path``, the embedded paper system.

    The format is listed by :func:`schema_rows` and printed, commented, by :func:`template`
    (``dosctl template``).

    Parameters
    ----------
    path : str or Path, optional
        The TOML file; ``None`` loads the embedded paper test system.

    Returns
    -------
    SystemConfig
        One plant and one design per ``[channels.NAME]``, with the simulation settings.

    Raises
    ------
    ConfigError
        If the file is missing or not TOML; a table or key is unknown (the message suggests
        the closest valid name), missing, or of the wrong type; or a value fails a gate of
        :class:`~dosctl.NetworkedPlant`, :class:`~dosctl.MPCDesign` or
        :class:`~dosctl.DetectionRegion` (the gate's message, naming ``table.key``; the
        gate's own error is the ``__cause__``).
    """
    p = default_system_path() if path is None else Path(path)
    if not p.is_file():
        what = "is a directory" if p.is_dir() else "does not exist"
        raise ConfigError(f"config file not found: {p} {what} (write one with `dosctl template`)")
    try:
        doc = tomllib.loads(p.read_text(encoding="utf-8-sig"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{p}: not a valid TOML file ({exc})") from None
    except OSError as exc:
        raise ConfigError(f"{p}: cannot read the config file ({exc.strerror})") from None
    r = _Reader(p)
    top = {k: v for k, v in doc.items() if k not in _TABLES}
    r.check_keys("", top, _keys_of(""))
    for key in _TABLES:
        if key in doc and not isinstance(doc[key], dict):
            raise r.error(f"{key} must be a table [{key}]; found {_found(doc[key])}")
    tables = {t: r.table(doc, t, required=t in _REQUIRED_TABLES) for t in _TABLES}
    name = r.read("", top).get("name", p.stem)
    plant_t = r.read("plant", tables["plant"])
    design_t = r.read("design", tables["design"])
    sim = r.read("simulation", tables["simulation"])
    jam_t = r.read("jamming", tables["jamming"]) if "jamming" in doc else None
    reasons: dict[str, str] = {}
    for key, text in tables["reasons"].items():
        if not isinstance(text, str):
            raise r.error(f"reasons.{key} must be a string (free text); found {_found(text)}")
        reasons[key] = text
    if not tables["channels"]:
        raise r.error(
            "channels must hold at least one [channels.NAME] table (with delivery and "
            "epsilon); found none"
        )
    channels: dict[str, dict[str, Any]] = {}
    for chan, body in tables["channels"].items():
        if not isinstance(body, dict):
            raise r.error(
                f"channels.{chan} must be a table [channels.{chan}] holding delivery and "
                f"epsilon; found {_found(body)} (write [channels.NAME] then delivery = ...)"
            )
        channels[chan] = _read_channel(r, chan, body)

    # dimensions the constructors cannot name in the file's terms
    A, B = plant_t["A"], plant_t["B"]
    if A.shape[0] != A.shape[1]:
        raise r.error(f"plant.A must be a square matrix (n x n); found {_shape(A)}")
    n, m = A.shape[0], B.shape[1]
    if B.shape[0] != n:
        raise r.error(
            f"plant.B must have n = {n} rows (one per state, as plant.A); found {_shape(B)}"
        )
    for key in ("noise_cov", "x_cov"):
        if key in plant_t and plant_t[key].shape != (n, n):
            raise r.error(f"plant.{key} must be {n}x{n} (n x n); found {_shape(plant_t[key])}")
    if "x_mean" in plant_t and plant_t["x_mean"].shape != (n,):
        raise r.error(
            f"plant.x_mean must have n = {n} entries; found {plant_t['x_mean'].shape[0]}"
        )
    if design_t["Q"].shape != (n, n):
        raise r.error(f"design.Q must be {n}x{n} (n x n); found {_shape(design_t['Q'])}")
    for chan, c in channels.items():
        for key in ("delivery", *CHAIN_KEYS):
            d = c.get(key)
            if isinstance(d, np.ndarray) and d.shape[0] != m:
                what = "shared channel" if key == "delivery" else "one shared chain"
                raise r.error(
                    f"channels.{chan}.{key} must be a number ({what}) or a list of "
                    f"m = {m} numbers (one per input); found {d.shape[0]} numbers"
                )

    from ..monitors.detection import DetectionRegion

    plants: dict[str, NetworkedPlant] = {}
    designs: dict[str, MPCDesign] = {}
    eps: dict[str, float | FloatArray] = {}
    chan = ""
    try:
        sys = control.ss(A, B, np.eye(n), np.zeros((n, m)), plant_t.get("dt", 1.0))
        for chan, c in channels.items():
            plant = NetworkedPlant(
                sys, _channel(c, m), plant_t["noise_cov"],
                x_mean=plant_t.get("x_mean"), x_cov=plant_t.get("x_cov"),
            )
            designs[chan] = MPCDesign(
                plant, design_t["horizon"], design_t["Q"], design_t["Omega"], design_t["Psi"]
            )
            plants[chan] = plant
            DetectionRegion(plant.channel_delivery, c["epsilon"])
            eps[chan] = c["epsilon"]
    except DosctlError as exc:
        text = _origin(str(exc), chan)
        raise r.error(text if text is not None else f"channels.{chan}: {exc}") from exc
    except (ValueError, TypeError, np.linalg.LinAlgError) as exc:
        raise r.error(
            f"channels.{chan}: the plant or design could not be built from [plant] and "
            f"[design] ({type(exc).__name__}: {exc})"
        ) from exc
    return SystemConfig(
        name=name,
        path=p,
        plants=plants,
        designs=designs,
        epsilon=eps,
        steps=sim.get("steps", _keys_of("simulation")["steps"].default),
        realizations=sim.get("realizations", _keys_of("simulation")["realizations"].default),
        seed=sim.get("seed", _keys_of("simulation")["seed"].default),
        reasons=reasons,
        jamming=None if jam_t is None else JammingSpec(
            count=jam_t["count"], window=jam_t.get("window"),
            per_input=jam_t.get("per_input", False)),
    )
