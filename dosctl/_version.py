"""The version of dosctl, written here only.

The package namespace (``dosctl.__version__``), ``dosctl --version`` and the reproduction's
manifest read it, and the build reads it too (``[tool.hatch.version]`` in ``pyproject.toml``,
where the version is ``dynamic``): bump it here and in ``CHANGELOG.md``.
"""

__version__ = "0.1.0"
