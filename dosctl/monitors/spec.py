"""Monitor members by name: the spelling ``dosctl defend`` prints and ``dosctl simulate`` reads.

A member of a monitor family is written ``FAMILY(KEY=VALUE)``, optionally followed by
`` scaled`` (per-channel thresholds proportional to the delivery's standard deviation):
``running_mean(burn_in=10)`` (the paper's detector, label ``eq:region``), ``window(w=10)``,
``ewma(lambda=0.2)``, ``cusum(kappa=0.2)``.  That is the label of
:func:`dosctl.studies.defender.monitor_label` and of ``dosctl defend``'s recommendation, so
a recommendation can be pasted as it is.  A reader may add the threshold,
``cusum(kappa=0.2, threshold=3.5)``; without it the threshold is to be calibrated.

:func:`monitor_label` writes a label, :func:`parse_monitor_spec` reads one strictly (every
error is one line naming the flag or argument, the expected and the found text).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

from ..errors import InputError

__all__ = ["LABEL_KEYS", "MonitorSpec", "monitor_label", "parse_monitor_spec"]

#: Monitor family -> the key of its parameter in a label (burn-in, window length, EWMA
#: weight, CUSUM allowance).
LABEL_KEYS: dict[str, str] = {
    "running_mean": "burn_in",
    "window": "w",
    "ewma": "lambda",
    "cusum": "kappa",
}

_INTEGRAL = {"running_mean": 0, "window": 1}  # integral parameters and their minimum

_SPEC = re.compile(r"^\s*([A-Za-z_]\w*)\s*\((.*)\)\s*(\w+)?\s*$")


def monitor_label(family: str, parameter: float, scaled: bool = False) -> str:
    """Short name of a monitor member, e.g. ``"window(w=10)"`` or ``"cusum(kappa=0.1)"``.

    Parameters
    ----------
    family : str
        One of :data:`LABEL_KEYS`.
    parameter : float
        Its parameter (burn-in, window, lambda or kappa).
    scaled : bool, optional
        Per-channel thresholds proportional to the delivery's standard deviation.

    Returns
    -------
    str
        The label.

    Raises
    ------
    InputError
        For an unknown family.
    """
    if family not in LABEL_KEYS:
        raise InputError(f"monitor must be one of {list(LABEL_KEYS)}; found {family!r}")
    value = f"{int(parameter)}" if family in _INTEGRAL else f"{parameter:g}"
    return f"{family}({LABEL_KEYS[family]}={value})" + (" scaled" if scaled else "")


@dataclass(frozen=True)
class MonitorSpec:
    """A monitor member read from its label.

    Attributes
    ----------
    family : str
        The family (a key of :data:`LABEL_KEYS`).
    parameter : float
        Its parameter (an integral value for ``running_mean`` and ``window``).
    scaled : bool
        Per-channel thresholds proportional to the delivery's standard deviation.
    threshold : float or None
        The threshold given in the label, ``None`` when it is to be calibrated.
    """

    family: str
    parameter: float
    scaled: bool = False
    threshold: float | None = None

    @property
    def label(self) -> str:
        """The member's label (:func:`monitor_label`), without the threshold."""
        return monitor_label(self.family, self.parameter, self.scaled)


def _number(name: str, key: str, text: str, integral_min: int | None) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if integral_min is not None:
        ok = re.fullmatch(r"[+]?\d+", text) is not None and int(text) >= integral_min
        if not ok:
            raise InputError(
                f"{name}: {key} must be an integer >= {integral_min}; found {text!r}"
            )
        return float(int(text))
    if not math.isfinite(value):
        raise InputError(f"{name}: {key} must be a finite number; found {text!r}")
    return value


def parse_monitor_spec(text: str, *, name: str = "--monitor") -> MonitorSpec:
    """Read a monitor label such as ``cusum(kappa=0.2)`` or ``window(w=10, threshold=0.3)``.

    Parameters
    ----------
    text : str
        ``FAMILY(KEY=VALUE[, threshold=H])[ scaled]`` with the keys of :data:`LABEL_KEYS`.
    name : str, optional
        Flag or argument named in errors (default ``"--monitor"``).

    Returns
    -------
    MonitorSpec
        The member; its parameter and threshold checked (integers for ``burn_in >= 0`` and
        ``w >= 1``, ``0 < lambda <= 1``, ``kappa >= 0``, ``threshold >= 0``).

    Raises
    ------
    InputError
        One line naming ``name``, what was expected and what was found.

    Examples
    --------
    >>> parse_monitor_spec("cusum(kappa=0.2)")
    MonitorSpec(family='cusum', parameter=0.2, scaled=False, threshold=None)
    """
    spelling = (
        "FAMILY(KEY=VALUE[, threshold=H])[ scaled], e.g. cusum(kappa=0.2), "
        "running_mean(burn_in=10), window(w=10, threshold=0.3), ewma(lambda=0.2)"
    )
    if not isinstance(text, str):
        raise InputError(f"{name} must be a monitor label {spelling}; found {text!r}")
    match = _SPEC.match(text)
    if match is None:
        raise InputError(f"{name} must be a monitor label {spelling}; found {text!r}")
    family, body, suffix = match.group(1), match.group(2), match.group(3)
    if family not in LABEL_KEYS:
        raise InputError(
            f"{name} names an unknown monitor family; expected one of "
            f"{', '.join(LABEL_KEYS)}; found {family!r}"
        )
    if suffix is not None and suffix != "scaled":
        raise InputError(
            f"{name} may end with 'scaled' only; found {suffix!r} after the parenthesis"
        )
    key = LABEL_KEYS[family]
    values: dict[str, str] = {}
    for item in body.split(","):
        k, sep, v = item.partition("=")
        k, v = k.strip(), v.strip()
        if not sep or not k or not v:
            raise InputError(
                f"{name} must list KEY=VALUE pairs inside the parenthesis ({key}=... and "
                f"optionally threshold=...); found {item.strip()!r} in {text!r}"
            )
        if k not in (key, "threshold"):
            raise InputError(
                f"{name}: {family} takes {key}= and optionally threshold=; found {k!r} in "
                f"{text!r}"
            )
        if k in values:
            raise InputError(f"{name} gives {k}= twice; found {text!r}")
        values[k] = v
    if key not in values:
        raise InputError(f"{name}: {family} needs {key}=...; found {text!r}")
    parameter = _number(name, key, values[key], _INTEGRAL.get(family))
    if family == "ewma" and not 0.0 < parameter <= 1.0:
        raise InputError(f"{name}: lambda must lie in (0, 1]; found {values[key]!r}")
    if family == "cusum" and parameter < 0.0:
        raise InputError(f"{name}: kappa must be >= 0; found {values[key]!r}")
    threshold = None
    if "threshold" in values:
        threshold = _number(name, "threshold", values["threshold"], None)
        if threshold < 0.0:
            raise InputError(f"{name}: threshold must be >= 0; found {values['threshold']!r}")
    return MonitorSpec(family, parameter, suffix == "scaled", threshold)
