"""What Section VII of the paper gives: its test system and its reported terminal costs.

:func:`paper_channels` recognises the test system in any system file by its content (A, B,
the nominal delivery and the detection half-width of each channel), whatever the file and its
channels are called; the reproduction shows the paper's numbers (:data:`PAPER_TERMINAL_COSTS`)
only for those channels.
"""

from __future__ import annotations

import numpy as np

from ..infra.config import SystemConfig

__all__ = ["PAPER_A", "PAPER_B", "PAPER_CHANNELS", "PAPER_TERMINAL_COSTS", "paper_channels"]

#: The paper's reported terminal costs (Section VII, 1000 realisations), keyed by the paper's
#: channel (``"shared"``: M = 0.7; ``"independent"``: M = diag(0.7, 0.01)), protocol, attack.
PAPER_TERMINAL_COSTS: dict[tuple[str, str, str], float] = {
    ("independent", "udp", "nominal"): 7.671,
    ("independent", "udp", "iid"): 13.26,
    ("independent", "udp", "nonstationary"): 18.217,
    ("independent", "tcp", "nominal"): 7.3483,
    ("independent", "tcp", "iid"): 8.6890,
    ("independent", "tcp", "nonstationary"): 8.5251,
    ("shared", "udp", "nominal"): 7.736,
    ("shared", "udp", "iid"): 8.695,
    ("shared", "udp", "nonstationary"): 8.862,
    ("shared", "tcp", "nominal"): 7.3473,
    ("shared", "tcp", "iid"): 7.3687,
    ("shared", "tcp", "nonstationary"): 7.3697,
}

#: What the paper gives of its test system (Section VII): A, B, and per channel the nominal
#: delivery and the detection half-width.
PAPER_A = np.array([[1.03, 0.005], [0.35, 0.5]])
PAPER_B = np.eye(2)
PAPER_CHANNELS: dict[str, tuple[float | tuple[float, ...], float]] = {
    "shared": (0.7, 0.1),
    "independent": ((0.7, 0.01), 0.1),
}


def paper_channels(cfg: SystemConfig) -> dict[str, str]:
    """The channels of ``cfg`` that are the paper's test system, mapped to the paper's names.

    A channel is the paper's when the plant's A and B are the paper's and its nominal delivery
    and detection half-width are those of the paper's shared channel (0.7, eps 0.1) or
    independent channels (diag(0.7, 0.01), L = 0.1 I). The choices the paper leaves open
    (horizon, weights, noise, initial state) do not enter: the paper's numbers belong to its
    system, and ours are shown beside them.

    Parameters
    ----------
    cfg : SystemConfig
        A loaded system.

    Returns
    -------
    dict
        Channel name in ``cfg`` -> ``"shared"`` or ``"independent"``; empty for other systems.
    """
    found: dict[str, str] = {}
    for name in cfg.channels:
        plant = cfg.plants[name]
        if plant.channel.burst is not None:  # the paper's channels are IID
            continue
        if plant.A.shape != PAPER_A.shape or plant.B.shape != PAPER_B.shape:
            continue
        if not (np.allclose(plant.A, PAPER_A, rtol=0, atol=1e-12)
                and np.allclose(plant.B, PAPER_B, rtol=0, atol=1e-12)):
            continue
        eps = np.atleast_1d(np.asarray(cfg.epsilon[name], dtype=float))
        for key, (delivery, e) in PAPER_CHANNELS.items():
            d = np.atleast_1d(np.asarray(delivery, dtype=float))
            same_kind = plant.shared_channel == (d.size == 1)
            if (same_kind and np.allclose(np.atleast_1d(plant.channel_delivery), d, atol=1e-12)
                    and np.allclose(eps, e, atol=1e-12) and key not in found.values()):
                found[name] = key
                break
    return found
