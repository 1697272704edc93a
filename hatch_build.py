"""Build hook: the sdist holds tracked files only.

``[tool.hatch.build.targets.sdist]`` selects the source folders; an untracked file inside them
(a scratch notebook, an output) would still be packed. In a git checkout this hook lists such
files and stops the build, naming them. Outside a checkout (git missing) it does nothing.
"""

from __future__ import annotations

import subprocess
from typing import Any

from hatchling.builders.hooks.plugin.interface import BuildHookInterface


class TrackedOnlyHook(BuildHookInterface):  # type: ignore[misc]
    """Refuse to build an sdist that would contain untracked files."""

    PLUGIN_NAME = "custom"

    def initialize(self, version: str, build_data: dict[str, Any]) -> None:
        """Fail the build if an included folder holds untracked, not ignored files."""
        roots = self.config.get("roots", [])
        try:
            found = subprocess.run(
                ["git", "ls-files", "--others", "--exclude-standard", "--", *roots],
                cwd=self.root, capture_output=True, text=True, check=True,
            ).stdout.split()
        except (OSError, subprocess.CalledProcessError):
            return  # not a git checkout: nothing to compare with
        if found:
            raise RuntimeError(
                "the sdist must hold tracked files only; untracked files found: "
                + ", ".join(found) + " (commit, ignore or remove them)"
            )
