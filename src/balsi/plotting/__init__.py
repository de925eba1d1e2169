"""Plotting: the paper's figures, event markers, and the analysis figures."""

from .analysis import comparison_figure, pareto_figure, stability_figure, sweep_figures, tuning_map_figure
from .paper import mark_events, paper_figures

__all__ = [
    "paper_figures",
    "mark_events",
    "comparison_figure",
    "pareto_figure",
    "stability_figure",
    "sweep_figures",
    "tuning_map_figure",
]
