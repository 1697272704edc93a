"""Random plants and designs for tests (seeded), shared by the test modules.

The generator is the library's own (:mod:`dosctl.model.random_systems`); these names are the ones
the test modules import.
"""

from __future__ import annotations

from dosctl.model.random_systems import draw_design as random_design
from dosctl.model.random_systems import draw_plant as random_plant

__all__ = ["random_design", "random_plant"]
