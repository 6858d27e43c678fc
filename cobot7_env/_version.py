"""The package version (pyproject.toml's [project] version; tests/test_layers.py checks they agree)."""
__version__ = "0.1.0"
