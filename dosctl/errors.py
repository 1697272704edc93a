"""Exception classes of dosctl.

Every error raised on purpose by dosctl derives from :class:`DosctlError`.  Errors caused by
the caller's input also derive from :class:`ValueError`, so ``except ValueError`` keeps working.
Messages name the offending argument, what was expected and what was found.
"""

from __future__ import annotations

__all__ = [
    "ConfigError",
    "ContinuousTimeError",
    "DefinitenessError",
    "DimensionError",
    "DosctlError",
    "DosctlWarning",
    "InputError",
    "JournalMismatchError",
    "NonFiniteError",
    "OutputError",
    "ProbabilityError",
    "ProtocolError",
    "ReachabilityError",
    "RegionDimensionError",
    "RegionError",
    "SolverError",
    "StructureError",
]


class DosctlError(Exception):
    """Base class of every error raised by dosctl."""


class InputError(DosctlError, ValueError):
    """An argument has a value dosctl cannot work with."""


class ContinuousTimeError(InputError):
    """A continuous-time system was given where a discrete-time one is required."""


class NonFiniteError(InputError):
    """An array argument contains NaN or infinite entries."""


class DimensionError(InputError):
    """An array argument has the wrong shape."""


class ProbabilityError(InputError):
    """A probability (delivery mean, detection threshold, ...) lies outside its range."""


class DefinitenessError(InputError):
    """A matrix that must be symmetric positive (semi)definite is not."""


class StructureError(InputError):
    """A matrix lacks a required structure (diagonal, positive entries, ...)."""


class ReachabilityError(InputError):
    """The pair (A, B) is not reachable."""


class RegionError(InputError):
    """A detection region does not fit the plant's channel.

    Raised when a region is centred elsewhere than the plant's nominal delivery or is shaped
    for the other channel model (a shared-channel region on independent channels or vice
    versa).
    """


class RegionDimensionError(RegionError, DimensionError):
    """A detection region has the wrong number of channels for the plant."""


class ProtocolError(InputError):
    """An unknown protocol name was given."""


class ConfigError(InputError):
    """A config file is missing, malformed or inconsistent."""


class SolverError(DosctlError, RuntimeError):
    """A numerical solver failed or returned an answer that does not pass its own check."""


class DosctlWarning(UserWarning):
    """A finding dosctl reports without stopping (e.g. a design unstable at full delivery)."""


class OutputError(InputError):
    """An output location (``out``) cannot be written: an existing file, an unwritable folder."""


class JournalMismatchError(InputError):
    """A sweep journal was written by another code version, analysis or base seed."""
