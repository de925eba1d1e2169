"""Plotting: the paper's figures, event markers, the analysis figures, and the HTML pages of runs."""

from .analysis import comparison_figure, pareto_figure, stability_figure, sweep_figures, tuning_map_figure
from .animation import Animation, animate
from .html_report import report_html, write_report
from .paper import mark_events, paper_figures

__all__ = [
    "paper_figures",
    "mark_events",
    "comparison_figure",
    "pareto_figure",
    "stability_figure",
    "sweep_figures",
    "tuning_map_figure",
    "animate",
    "Animation",
    "report_html",
    "write_report",
]
