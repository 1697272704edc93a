"""Test configuration: property tests draw the same examples on every run (CI is deterministic)."""

from hypothesis import settings

settings.register_profile("dosctl", derandomize=True, print_blob=True)
settings.load_profile("dosctl")
