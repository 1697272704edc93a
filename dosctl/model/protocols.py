"""The two communication protocols of the paper (Section II, after Schenato et al. 2007)."""

from __future__ import annotations

from enum import StrEnum

from ..errors import ProtocolError

__all__ = ["Protocol", "as_protocol"]


class Protocol(StrEnum):
    """Acknowledgement model of the actuation channel.

    ``TCP``: deliveries are acknowledged (information set F_k, law G_F); the paper's
    "TCP-like".  ``UDP``: deliveries are not acknowledged (information set G_k, law G_G); the
    paper's "UDP-like".  ``str()`` is the value, ``"tcp"`` or ``"udp"``: the one string of every
    table, CSV and repr (docs/glossary.md).
    """

    TCP = "tcp"
    UDP = "udp"


def as_protocol(protocol: Protocol | str) -> Protocol:
    """Return the :class:`Protocol` named by ``protocol`` ("tcp"/"udp", any case).

    Parameters
    ----------
    protocol : Protocol or str
        ``"tcp"``, ``"udp"``, the paper's ``"TCP-like"``/``"UDP-like"`` (any case) or a
        :class:`Protocol`.

    Raises
    ------
    ProtocolError
        If ``protocol`` names neither protocol.
    """
    if isinstance(protocol, Protocol):
        return protocol
    if isinstance(protocol, str):
        key = protocol.strip().lower().removesuffix("-like")
        for p in Protocol:
            if p.value == key:
                return p
    raise ProtocolError(
        f"protocol must be 'tcp' or 'udp' (any case) or a dosctl.Protocol; found {protocol!r}"
    )
