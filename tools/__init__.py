"""Developer tools (outside the wheel): the README generator."""
