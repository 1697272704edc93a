"""Memory a computation will need, checked before it starts.

An argument that would make dosctl allocate more than the machine has (a horizon of 10^5, a
run of 10^8 steps) is refused at the entrance with an :class:`~dosctl.errors.InputError`
naming the argument, instead of a ``numpy._ArrayMemoryError`` deep inside.
"""

from __future__ import annotations

import os

from .errors import InputError

__all__ = ["available_bytes", "check_memory"]

_GIB = float(1 << 30)


def available_bytes() -> int:
    """Memory this process can still allocate, in bytes.

    ``MemAvailable`` of ``/proc/meminfo`` where it exists (Linux), else the physical memory
    (``os.sysconf``); if neither is known, a very large number (the check then never refuses).
    """
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_PHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (OSError, ValueError, AttributeError):
        return 1 << 62


def check_memory(
    name: str, value: object, needed: float, what: str, hint: str | None = None
) -> None:
    """Raise if ``needed`` bytes exceed the memory available.

    Parameters
    ----------
    name : str
        The argument that sets the size (named in the message).
    value : object
        Its value, as the user gave it.
    needed : float
        Bytes the computation will hold at once (an estimate of its peak).
    what : str
        What the memory is for, e.g. ``"the design's (Nn x Nn) matrices (n = 2)"``.
    hint : str, optional
        What to do instead (default: ``"choose a smaller <name>"``).

    Raises
    ------
    InputError
        If ``needed`` exceeds :func:`available_bytes`.
    """
    have = available_bytes()
    if needed > have:
        raise InputError(
            f"{name} = {value!r} needs about {needed / _GIB:.3g} GiB for {what}; this machine "
            f"has {have / _GIB:.3g} GiB available: {hint or f'choose a smaller {name}'}"
        )
