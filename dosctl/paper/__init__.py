"""The paper itself: the Section VII reproduction, the errata and the shared fixtures.

The errata check the closed forms of Sections IV-V; the fixtures (the paper's system and its
variants) are shared by notebooks and tests.
"""

from .errata import errata

__all__ = ["errata"]
