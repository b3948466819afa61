"""The package version: the single source (pyproject.toml reads it as setuptools' dynamic version)."""

__version__ = "0.1.0"
