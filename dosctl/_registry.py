"""The registry of the named attacks of :func:`dosctl.simulate` (standard library only).

It lives apart from :mod:`dosctl.loop.closedloop` so that ``import dosctl`` can arrange the named
attacks without importing the closed loop or the attacks: :data:`ATTACK_LOADERS` holds callables
that import the modules filling :data:`ATTACK_RESOLVERS`, run once each by :func:`load_attacks`
the first time :func:`dosctl.simulate` meets a name it does not know.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

__all__ = ["ATTACK_LOADERS", "ATTACK_RESOLVERS", "load_attacks"]

#: name -> resolver (see :data:`dosctl.loop.closedloop.AttackResolver`); the same dict as
#: :data:`dosctl.loop.closedloop.ATTACK_RESOLVERS`.
ATTACK_RESOLVERS: dict[str, Callable[..., Any]] = {}

#: Callables that fill :data:`ATTACK_RESOLVERS` (``import dosctl`` adds the import of
#: :mod:`dosctl.attacks.named`, which registers ``"iid"`` and ``"nonstationary"``).
ATTACK_LOADERS: list[Callable[[], object]] = []


def load_attacks() -> dict[str, Callable[..., Any]]:
    """Run the pending loaders (each once) and return :data:`ATTACK_RESOLVERS`."""
    while ATTACK_LOADERS:
        ATTACK_LOADERS.pop(0)()
    return ATTACK_RESOLVERS
