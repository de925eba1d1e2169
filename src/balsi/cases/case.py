"""The case object (defined in :mod:`balsi.scenario.case`, re-exported here)."""

from ..scenario.case import Case

__all__ = ["Case"]
