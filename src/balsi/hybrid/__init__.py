"""Hybrid: events, the segment-by-segment simulator and its results."""

from ..core.events import StateEvent, TimedEvent, periodic_event
from .results import EventLog, EventRecord, HybridResponse
from .routing import CompiledDiagram, initial_state
from .simulator import DEFAULT_GUARDS, DEFAULT_SOLVER, OPTION_NAMES, SimulationCase, simulate

__all__ = [
    "simulate",
    "initial_state",
    "CompiledDiagram",
    "StateEvent",
    "TimedEvent",
    "periodic_event",
    "EventLog",
    "EventRecord",
    "HybridResponse",
    "SimulationCase",
    "DEFAULT_SOLVER",
    "DEFAULT_GUARDS",
    "OPTION_NAMES",
]
