"""The record of one flown mission rehearsal: ``Flight`` (``flight.json``), its events and replans."""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..core.plan import Plan
from ..core.polyline import path_length
from ..core.status import ResultStatus, SolverStats, TimedPath
from ..encoding import to_jsonable


class FlightStatus(ResultStatus):
    """How a flight ended. SUCCESS and APPROXIMATE are truthy (the goal was reached).

    SUCCESS: the goal was reached within every limit. APPROXIMATE: the goal was reached, but the flown
    path breaks a limit (named in the message). COLLISION: the true clearance went below 0 (the vehicle
    touched a body, known or not). LOITER: a hazard lay ahead, no verified safe piece was found before it,
    and the vehicle holds at its last safe point (the rehearsal ends there). NO_PLAN: no verified global
    trajectory could be made before take-off. TIMEOUT: the ``termination`` stopped the flight.
    """

    SUCCESS = "SUCCESS"
    APPROXIMATE = "APPROXIMATE"
    COLLISION = "COLLISION"
    LOITER = "LOITER"
    NO_PLAN = "NO_PLAN"
    TIMEOUT = "TIMEOUT"


class FlightEventKind(enum.StrEnum):
    """What happened at a point of the flight (``Flight.events``)."""

    DETECTION = "detection"  # an event (obstacle, zone, threat) became known
    HAZARD = "hazard"  # the remaining route became unsafe or too costly
    REPLAN_START = "replan_start"
    REPLAN_END = "replan_end"  # detail says whether a piece was accepted
    REJOIN = "rejoin"  # the vehicle is back on the global trajectory
    FAULT_START = "fault_start"
    FAULT_END = "fault_end"
    GOAL = "goal"
    COLLISION = "collision"
    LOITER = "loiter"
    TIMEOUT = "timeout"


@dataclass(frozen=True)
class FlightEvent:
    """An event at flown point ``index`` (into ``Flight.path``), flight time ``time_s`` (s), ``position`` (m);
    ``event`` is the index into ``scenario.events`` of what was detected (detections only)."""

    kind: FlightEventKind
    index: int
    time_s: float
    position: tuple[float, ...]
    detail: str = ""
    event: int | None = None

    def to_dict(self) -> dict:
        return {"kind": self.kind.value, "index": self.index, "time_s": self.time_s,
                "position": list(self.position), "detail": self.detail, "event": self.event}


@dataclass(frozen=True)
class Replan:
    """One replanning attempt.

    Attributes
    ----------
    number : int
        0-based count of attempts in this flight.
    strategy : str
        ``local`` or ``window``.
    trigger : str
        ``hazard`` (the route became unsafe) or ``cost`` (a threat raised its cost).
    time_s : float
        Flight time (s) of the attempt.
    position : (dim,) m
        Where the vehicle was.
    accepted : bool
        Whether a verified piece was spliced into the route.
    message : str
        Why it was accepted or not.
    wall_time_s : float
        Computing time of the attempt (s).
    waypoints : (n, dim) m
        The accepted piece, from the vehicle's position to the rejoin point; empty when none.
    rejoin : (dim,) m or None
        Point on the global trajectory where the piece ends.
    rejoin_arc_m : float or None
        Arc length (m) of the rejoin point along the global trajectory.
    attempts : int
        Candidate pieces tried (rejoin points, tracking settings).
    verification : dict or None
        ``Verification.to_dict()`` of the accepted piece.
    """

    number: int
    strategy: str
    trigger: str
    time_s: float
    position: np.ndarray
    accepted: bool
    message: str
    wall_time_s: float
    waypoints: np.ndarray
    rejoin: np.ndarray | None = None
    rejoin_arc_m: float | None = None
    attempts: int = 0
    verification: dict | None = None

    def to_dict(self) -> dict:
        return to_jsonable({
            "number": self.number, "strategy": self.strategy, "trigger": self.trigger, "time_s": self.time_s,
            "position": self.position, "accepted": self.accepted, "message": self.message,
            "wall_time_s": self.wall_time_s, "waypoints": self.waypoints,
            "rejoin": self.rejoin, "rejoin_arc_m": self.rejoin_arc_m, "attempts": self.attempts,
            "verification": self.verification,
        })


@dataclass(frozen=True)
class Flight(TimedPath):
    """A flown rehearsal. Arrays are per flown point (control steps and the route's corners), in order.

    Attributes
    ----------
    status : FlightStatus
    message : str
        Why the flight ended so.
    strategy : str
        ``local``, ``window`` or ``none``.
    waypoints : (n, dim) m
        Positions flown (ENU) (``path`` is the former name, kept as an alias).
    times : (n,) s
        Flight time of each point, at the vehicle's constant speed.
    clearance : (n,) m
        True surface clearance at each point (signed distance minus vehicle radius) to every body that
        exists at that time: obstacles, no-fly zones, terrain and appeared events at their position then,
        whether the vehicle knew of them or not.
    exposure : float
        Threat exposure of the flown path: the cost model's raw threat integral (m) over the threats that
        existed when each segment was flown, known or not.
    exposure_normalized : float
        ``exposure`` over the global cost model's threat scale (unclipped).
    events : tuple of FlightEvent
    replans : tuple of Replan
        Every attempt, accepted or not (accepted ones are the replanned pieces).
    global_plan : Plan
        The discrete global plan (``problem`` attached).
    global_path : (m, dim) m
        The refined, verified global trajectory the flight set out on (empty when NO_PLAN).
    global_trajectory : Trajectory or None
    planner : str
        Registry name of the global planner used (``aca`` falls back to ``lattice`` when unregistered).
    seed : int
    step_m : float
        Distance flown per control step (m); the control period is ``step_m / speed``.
    margin_m : float
        Clearance (m) kept from perceived events beyond the vehicle radius.
    sensor : dict
        The sensor's parameters.
    scenario_name : str
    wall_time_s : float
        Whole ``fly`` call (s), global planning included.
    notes : tuple of str
        Fallbacks taken before take-off (e.g. the lattice search when the colony found no path).
    scenario : Scenario
        The scenario flown (not in ``to_dict``).
    """

    status: FlightStatus
    message: str
    strategy: str
    waypoints: np.ndarray
    times: np.ndarray
    clearance: np.ndarray
    exposure: float
    exposure_normalized: float
    events: tuple[FlightEvent, ...]
    replans: tuple[Replan, ...]
    global_plan: Plan | None
    global_path: np.ndarray
    global_trajectory: Any
    planner: str
    seed: int
    step_m: float
    margin_m: float
    sensor: dict
    scenario_name: str
    wall_time_s: float
    notes: tuple[str, ...] = ()
    scenario: Any = field(default=None, repr=False, compare=False)

    @property
    def path(self) -> np.ndarray:
        """Deprecated name of :attr:`waypoints`."""
        return self.waypoints

    @property
    def stats(self) -> SolverStats:
        """Strategy, wall time (s), replans (iterations) and notes."""
        return SolverStats(self.strategy, 0.0, float(self.wall_time_s), len(self.replans), {"notes": list(self.notes)})

    @property
    def global_length(self) -> float:
        """Length (m) of the global trajectory."""
        g = self.global_path
        return path_length(g)

    @property
    def min_clearance(self) -> float:
        """Smallest true clearance (m) at any flown point."""
        return float(self.clearance.min()) if len(self.clearance) else math.inf

    @property
    def pieces(self) -> tuple[Replan, ...]:
        """The accepted replanned pieces, in order."""
        return tuple(r for r in self.replans if r.accepted)

    def events_of(self, kind: FlightEventKind | str) -> tuple[FlightEvent, ...]:
        kind = FlightEventKind(kind)
        return tuple(e for e in self.events if e.kind is kind)

    def replan_times(self) -> np.ndarray:
        """Computing time (s) of every replanning attempt."""
        return np.array([r.wall_time_s for r in self.replans], float)

    def to_dict(self) -> dict:
        """The ``flight.json`` schema: summary, flown arrays, events, replans, global plan and trajectory."""
        traj = self.global_trajectory
        return to_jsonable({
            "scenario": self.scenario_name,
            "strategy": self.strategy,
            "planner": self.planner,
            "seed": self.seed,
            "status": self.status.value,
            "message": self.message,
            "length": self.length,
            "global_length": self.global_length,
            "flight_time_s": self.flight_time_s,
            "min_clearance": self.min_clearance,
            "exposure": self.exposure,
            "exposure_normalized": self.exposure_normalized,
            "step_m": self.step_m,
            "margin_m": self.margin_m,
            "sensor": self.sensor,
            "wall_time_s": self.wall_time_s,
            "notes": list(self.notes),
            "path": self.waypoints,
            "times": self.times,
            "clearance": self.clearance,
            "events": [e.to_dict() for e in self.events],
            "replans": [r.to_dict() for r in self.replans],
            "global_path": self.global_path,
            "plan": self.global_plan.to_dict() if self.global_plan is not None else None,
            "trajectory": traj.to_dict() if traj is not None else None,
        })
