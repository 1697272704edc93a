"""An attack spec of the config file and the CLI: the jammer's budget (``[jamming]``, ``--attack``).

The budgeted jammer (:func:`dosctl.jamming_schedule`, beyond the paper) is named in a system
file by an optional table

.. code-block:: toml

    [jamming]
    count = 5        # at most 5 jammed transmissions per run (or per window)
    window = 10      # optional: a duty cycle, at most count in any 10 consecutive steps
    per_input = false  # optional: count each input's transmissions (independent channels)

and on ``dosctl simulate`` / ``dosctl analyse`` by ``--attack jamming`` (the file's table) or
``--attack "jamming(count=5, window=10, per_input=true)"``.  Both are strict: an unknown key
or a value of the wrong type is a :class:`~dosctl.ConfigError` naming the key.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

from ..errors import ConfigError

__all__ = ["JAMMING_KEYS", "JammingSpec", "jamming_spec", "parse_jamming"]

#: The keys of a jamming spec, with what each must be.
JAMMING_KEYS = {
    "count": "an integer >= 0",
    "window": "an integer >= 1",
    "per_input": "true or false",
}


@dataclass(frozen=True)
class JammingSpec:
    """The budget of the jammer (:class:`dosctl.attacks.JammingBudget` without its run length).

    Attributes
    ----------
    count : int
        At most this many jammed transmissions per run, or per window.
    window : int or None
        At most ``count`` in any ``window`` consecutive steps (``None``: per run).
    per_input : bool
        Count each input's transmissions (independent channels).
    """

    count: int
    window: int | None = None
    per_input: bool = False

    @property
    def label(self) -> str:
        """The spec as ``--attack`` spells it."""
        parts = [f"count={self.count}"]
        if self.window is not None:
            parts.append(f"window={self.window}")
        if self.per_input:
            parts.append("per_input=true")
        return f"jamming({', '.join(parts)})"


def jamming_spec(values: dict[str, Any], *, where: str) -> JammingSpec:
    """A spec from parsed values (TOML or ``--attack``), every key and type checked.

    Parameters
    ----------
    values : dict
        ``count`` (required), ``window``, ``per_input``.
    where : str
        How the messages name the table (``"jamming"`` in a file, ``"--attack jamming"``).

    Raises
    ------
    ConfigError
        An unknown or missing key, or a value of the wrong type, named ``where.key``.
    """
    for key in values:
        if key not in JAMMING_KEYS:
            raise ConfigError(
                f"unknown key '{where}.{key}' (valid keys: {', '.join(JAMMING_KEYS)})"
            )
    if "count" not in values:
        raise ConfigError(f"missing key '{where}.count' ({JAMMING_KEYS['count']}, the budget)")

    def integer(key: str, minimum: int) -> int:
        v = values[key]
        if isinstance(v, bool) or not isinstance(v, int) or v < minimum:
            raise ConfigError(f"{where}.{key} must be {JAMMING_KEYS[key]}; found {v!r}")
        return int(v)

    count = integer("count", 0)
    window = integer("window", 1) if "window" in values else None
    per_input = values.get("per_input", False)
    if not isinstance(per_input, bool):
        raise ConfigError(
            f"{where}.per_input must be {JAMMING_KEYS['per_input']}; found {per_input!r}"
        )
    return JammingSpec(count=count, window=window, per_input=per_input)


_CALL = re.compile(r"^\s*jamming\s*(?:\((?P<args>.*)\))?\s*$", re.DOTALL)


def _literal(key: str, text: str) -> Any:
    t = text.strip()
    if t.lower() in ("true", "false"):
        return t.lower() == "true"
    if re.fullmatch(r"[+-]?\d+", t):
        return int(t)
    try:
        return float(t)
    except ValueError:
        return t


def parse_jamming(text: str) -> JammingSpec | None:
    """``--attack jamming`` (``None``: the file's ``[jamming]``) or ``jamming(k=v, ...)``.

    Raises
    ------
    ConfigError
        Not of the form ``jamming(key=value, ...)``, or a bad key or value.
    """
    match = _CALL.match(text)
    if match is None:
        raise ConfigError(
            f"--attack must be jamming or jamming(count=N, window=W, per_input=true); found "
            f"{text!r}"
        )
    args = match.group("args")
    if args is None:
        return None
    values: dict[str, Any] = {}
    for part in (p for p in args.split(",") if p.strip()):
        if "=" not in part:
            raise ConfigError(
                f"--attack jamming(...) takes key=value pairs (keys: "
                f"{', '.join(JAMMING_KEYS)}); found {part.strip()!r}"
            )
        key, value = (s.strip() for s in part.split("=", 1))
        if key in values:
            raise ConfigError(f"--attack jamming(...) gives '{key}' twice")
        values[key] = _literal(key, value)
    return jamming_spec(values, where="--attack jamming")
