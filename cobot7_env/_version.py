"""The package version, in one place: pyproject.toml reads it (``[tool.setuptools.dynamic]``)."""

__version__ = "0.2.0"
