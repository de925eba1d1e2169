"""Plotting: the paper's figures and event markers."""

from .paper import mark_events, paper_figures

__all__ = ["paper_figures", "mark_events"]
