"""The package version: its one home (``pyproject.toml`` reads it from here when building)."""

__all__ = ["__version__"]

__version__ = "0.1.0"
