"""Fly a local planner through a scenario: ``simulate(...) -> Simulation`` (``simulation.json``)."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..params import jsonable_params
from ..plan import Status, Termination
from ..scenario import Scenario
from ..status import SolverStats, TimedPath, honest
from ._stepper import Event, EventKind, LocalPlanner, run, world_bodies
from .sensor import Sensor


def linear_target(scenario: Scenario) -> Callable[[float], np.ndarray]:
    """The scenario's target at time t (s): ``goal.position + goal.velocity * t`` (fixed without velocity)."""
    p0 = scenario.goal_point
    v = np.zeros_like(p0) if scenario.goal.velocity is None else np.asarray(scenario.goal.velocity, float)

    def target(t: float) -> np.ndarray:
        return p0 + v * t

    return target


@dataclass(frozen=True)
class Simulation(TimedPath):
    """A flown local-planning run. Arrays are per path point, in order; ENU metres and seconds.

    Attributes
    ----------
    status : Status
        SUCCESS (target reached), LOCAL_MINIMUM, NO_PATH, TIMEOUT or COLLISION.
    waypoints : (n, dim) positions flown (m) (``path`` is the former name, kept as an alias).
    times : (n,) time at each point (s), at the vehicle's constant speed.
    targets : (n, dim) the target's position at each point (m).
    clearance : (n,) true clearance to the nearest body (m): SDF minus vehicle radius.
    distances : (n, m) true clearance to each body (m), columns named by ``labels``.
    repulsion : (n,) magnitude of the summed repulsive force behind the step leaving each point
        (0 for Bug2 steps and the last point).
    modes : (n,) "APF" or "BUG2", the behaviour of the step leaving each point.
    fault : (n,) whether the sensor was in a fault interval.
    events : hit, leave, switch, fault start/end, goal reached, and the stop reason.
    """

    status: Status
    waypoints: np.ndarray
    times: np.ndarray
    targets: np.ndarray
    clearance: np.ndarray
    distances: np.ndarray
    labels: tuple[str, ...]
    repulsion: np.ndarray
    modes: tuple[str, ...]
    fault: np.ndarray
    events: tuple[Event, ...]
    planner: str
    params: dict
    sensor: dict | None
    scenario_name: str
    seed: int | None
    message: str
    wall_time_s: float

    @property
    def path(self) -> np.ndarray:
        """Deprecated name of :attr:`waypoints`."""
        return self.waypoints

    @property
    def stats(self) -> SolverStats:
        """Planner, wall time (s) and control steps (iterations)."""
        return SolverStats(self.planner, 0.0, float(self.wall_time_s), max(0, len(self.waypoints) - 1))

    @property
    def min_clearance(self) -> float:
        """Smallest clearance (m) at any path point."""
        return float(self.clearance.min()) if len(self.clearance) else math.inf

    def events_of(self, kind: EventKind | str) -> tuple[Event, ...]:
        kind = EventKind(kind)
        return tuple(e for e in self.events if e.kind is kind)

    def time_within(self, body: int, distance_m: float) -> float | None:
        """First time (s) the clearance to body ``body`` (column of ``distances``) is <= ``distance_m``."""
        hit = np.flatnonzero(self.distances[:, body] <= distance_m)
        return float(self.times[hit[0]]) if hit.size else None

    def to_dict(self) -> dict:
        """The ``simulation.json`` schema."""
        clean = [None if not math.isfinite(x) else x for x in self.clearance.tolist()]
        return {
            "scenario": self.scenario_name,
            "planner": self.planner,
            "params": self.params,
            "sensor": self.sensor,
            "seed": self.seed,
            "status": self.status.value,
            "message": self.message,
            "length": self.length,
            "flight_time_s": self.flight_time_s,
            "min_clearance": self.min_clearance if math.isfinite(self.min_clearance) else None,
            "wall_time_s": self.wall_time_s,
            "path": self.waypoints.tolist(),
            "times": self.times.tolist(),
            "targets": self.targets.tolist(),
            "clearance": clean,
            "distances": {label: self.distances[:, j].tolist() for j, label in enumerate(self.labels)},
            "repulsion": self.repulsion.tolist(),
            "modes": list(self.modes),
            "fault": self.fault.tolist(),
            "events": [e.to_dict() for e in self.events],
        }


def default_termination(scenario: Scenario, planner: LocalPlanner) -> Termination:
    """A step cap of 20 world diagonals at the planner's step length: generous for any sane run."""
    diag = float(np.linalg.norm(scenario.bounds.hi - scenario.bounds.lo))
    return Termination(max_iterations=max(100, math.ceil(20 * diag / planner.nominal_step)))


def simulate(
    scenario: Scenario,
    planner: LocalPlanner,
    *,
    sensor: Sensor | None = None,
    target: Callable[[float], np.ndarray] | None = None,
    termination: Termination | None = None,
    seed: int | None = None,
) -> Simulation:
    """Fly ``planner`` from the scenario's start to its (possibly moving) target.

    Parameters
    ----------
    scenario : Scenario
    planner : PotentialField, Bug2 or PotentialFieldBug2
    sensor : Sensor or None
        None: a perfect sensor (every obstacle known, no faults).
    target : callable t_s -> (dim,) position (m), or None for ``linear_target(scenario)``.
    termination : Termination or None
        Stops the loop (max steps, stall steps, wall-clock seconds); default ``default_termination``.
    seed : int or None
        Seeds the only random generator (e.g. the APF's lateral disturbance): same seed, same path.

    Returns
    -------
    Simulation
        Expected failures (local minimum, no path, timeout, collision) are its ``status``.

    Raises
    ------
    ScenarioError
        The planner cannot work in this world (Bug2 and APF+Bug2 need 2D).
    TypeError
        ``planner`` is not a local planner or ``sensor`` not a ``Sensor``.
    """
    if not isinstance(scenario, Scenario):
        raise TypeError(f"scenario must be a Scenario (see skyroute.io.load_scenario); got {type(scenario).__name__}")
    if not isinstance(planner, LocalPlanner):
        raise TypeError(f"planner must be PotentialField, Bug2 or PotentialFieldBug2; got {type(planner).__name__}")
    if sensor is not None and not isinstance(sensor, Sensor):
        raise TypeError(f"sensor must be a Sensor or None; got {type(sensor).__name__}")
    if target is not None and not callable(target):
        raise TypeError(f"target must be a callable t_s -> position (m) or None; got {type(target).__name__}")
    planner.check_scenario(scenario)
    bodies = world_bodies(scenario)
    session = None if sensor is None else sensor.session(bodies, scenario.vehicle.radius, scenario.vehicle.speed)
    termination = (termination if termination is not None else default_termination(scenario, planner)).restart()
    rng = np.random.default_rng(seed)
    t0 = time.perf_counter()
    trace = run(scenario, planner, session, target if target is not None else linear_target(scenario), termination, rng)
    wall = time.perf_counter() - t0
    n, dim = len(trace.positions), scenario.dim
    distances = np.vstack(trace.distances) if n and bodies else np.full((n, 0), np.inf)
    path = np.vstack(trace.positions) if n else np.zeros((0, dim))
    status, message = trace.status, trace.message
    if status is Status.SUCCESS and n > 1:
        from ..problem import judging_cost

        status, message = honest(status, judging_cost(scenario).evaluate(path).violations, message)
    return Simulation(
        status=status,
        waypoints=_frozen(path),
        times=_frozen(np.asarray(trace.times, float)),
        targets=_frozen(np.vstack(trace.targets) if n else np.zeros((0, dim))),
        clearance=_frozen(distances.min(axis=1) if distances.shape[1] else np.full(n, np.inf)),
        distances=_frozen(distances),
        labels=tuple(b.label for b in bodies),
        repulsion=_frozen(np.asarray(trace.repulsion, float)),
        modes=tuple(trace.modes),
        fault=_frozen(np.asarray(trace.fault, bool)),
        events=tuple(trace.events),
        planner=planner.name,
        params=jsonable_params(planner),
        sensor=None if sensor is None else jsonable_params(sensor),
        scenario_name=scenario.name,
        seed=seed,
        message=message,
        wall_time_s=wall,
    )


def _frozen(a: np.ndarray) -> np.ndarray:
    """``a`` made read-only: a Simulation is frozen, its arrays included."""
    a.setflags(write=False)
    return a
