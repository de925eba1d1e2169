"""Hybrid: events, the segment-by-segment simulator and its results."""

from ..core.events import StateEvent, TimedEvent, periodic_event
from .integrator import Crossing, Integrator
from .options import SimulationOptions
from .results import EventLog, EventRecord, HybridResponse
from .routing import FlatDiagram, initial_state
from .simulator import OPTION_NAMES, SimulationCase, simulate

__all__ = [
    "simulate",
    "SimulationOptions",
    "initial_state",
    "FlatDiagram",
    "Integrator",
    "Crossing",
    "StateEvent",
    "TimedEvent",
    "periodic_event",
    "EventLog",
    "EventRecord",
    "HybridResponse",
    "SimulationCase",
    "OPTION_NAMES",
]
