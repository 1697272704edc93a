"""Random plants and designs for tests (seeded), shared by the test modules.

The generator is the library's own (:mod:`dosctl.model.random_systems`); these names are the ones
the test modules import.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from dosctl import MPCDesign
from dosctl.model.random_systems import draw_design as random_design
from dosctl.model.random_systems import draw_plant as random_plant

__all__ = ["random_design", "random_design_on", "random_plant"]


def random_design_on(seed: int, shared: bool, mu: Any = None) -> MPCDesign:
    """A random 2-state, 2-input design (weights, initial covariance) on the delivery ``mu``.

    ``mu=None`` keeps the drawn delivery; give it in tenths where a CUSUM needs its lattice.
    """
    d = random_design(np.random.default_rng(seed), n=2, m=2, N=2, shared=shared, x_cov=True)
    if mu is None:
        return d
    return MPCDesign(d.plant.with_delivery(mu), d.horizon, d.Q, d.Omega, d.Psi)
