"""Validate a whole run before it computes: build its objects first, name the config key.

A command that runs for minutes (``dosctl defend``, ``dosctl sweep``, ``dosctl reproduce``)
builds every region, monitor and attack problem it will need before its first heavy step, so
that a config that cannot run fails in seconds, naming the ``table.key`` of the system file
that is at fault, not after minutes of computation.  :func:`check_channels` is the one loop
that does it; what to build for a channel entry is the caller's (a callback), since the
objects belong to the layers above this one.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any

from ..errors import ConfigError, DosctlError
from .config import SystemConfig

__all__ = ["check_channels"]


def check_channels(
    cfg: SystemConfig,
    purpose: str,
    build: Callable[[str, Any, Any], None],
    channels: Iterable[str] | None = None,
) -> None:
    """Call ``build(channel, design, region)`` for every channel entry; a failure names it.

    Parameters
    ----------
    cfg : SystemConfig
        The loaded system.
    purpose : str
        What the run is (``"dosctl defend"``), for the message.
    build : callable
        ``build(channel, design, region)`` builds the objects the run will need on that
        channel entry (its design and :meth:`SystemConfig.region`) and raises a
        :class:`~dosctl.errors.DosctlError` when one cannot be built.
    channels : iterable of str, optional
        The entries the run uses (default: every one, in file order).

    Raises
    ------
    ConfigError
        ``"FILE: channels.NAME cannot run PURPOSE: <the error>"`` for the first entry that
        fails (the original error chained).
    """
    for channel in cfg.channels if channels is None else channels:
        try:
            build(channel, cfg.designs[channel], cfg.region(channel))
        except DosctlError as exc:
            raise ConfigError(
                f"{cfg.path}: channels.{channel} cannot run {purpose}: {exc}"
            ) from exc
