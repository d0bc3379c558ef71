"""Online execution (mission rehearsal): fly the refined global trajectory, sense pop-up obstacles, zones
and threats, replan locally (Paper B's APF+Bug2) or on a window (Paper A's planner plus refinement),
rejoin. ``fly(scenario) -> Flight`` (``flight.json``); figures in ``skyroute.viz.online``.
"""

from __future__ import annotations

from .executor import STRATEGIES as STRATEGIES
from .executor import default_step as default_step
from .executor import fly as fly
from .flight import Flight as Flight
from .flight import FlightEvent as FlightEvent
from .flight import FlightEventKind as FlightEventKind
from .flight import FlightStatus as FlightStatus
from .flight import Replan as Replan
from .replan import default_local_planner as default_local_planner

__all__ = [
    "STRATEGIES",
    "Flight",
    "FlightEvent",
    "FlightEventKind",
    "FlightStatus",
    "Replan",
    "default_local_planner",
    "default_step",
    "fly",
]
