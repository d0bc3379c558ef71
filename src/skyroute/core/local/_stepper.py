"""The one stepping loop shared by every local planner.

A local planner flies step by step: at each step the loop reads the true distance to every body of the
world (obstacles, no-fly zones, terrain), lets the sensor decide what the planner perceives, asks the
planner for a ``Decision`` (a unit direction and a step length, or a stop status) and moves the vehicle.
The loop owns everything the planners share: the clock, the goal test, collision and bounds handling,
``Termination``, events and the per-step records. Planners only turn a ``View`` into a ``Decision``,
holding their run state in an object they create in ``_start``, so a planner instance is never mutated.

Distance metric (used everywhere in ``core.local``, Paper B ambiguity 12): the **surface-to-surface
clearance** ``rho = sdf(q) - vehicle.radius``, the exact signed distance from the vehicle's centre to
the body's surface minus the vehicle's radius. Influence radii, detection ranges and the fault rule
all compare against this one number.
"""

from __future__ import annotations

import enum
import math
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from ..params import Parametrized
from ..plan import Status, Termination
from ..scenario import Scenario

# Central-difference step (m) for body gradients; relative to the coordinates' magnitude (see _readings).
_GRAD_H = 1e-6


class Mode(enum.StrEnum):
    """Which behaviour produced a step."""

    APF = "APF"
    BUG2 = "BUG2"


class EventKind(enum.StrEnum):
    """What happened at a step (``Simulation.events``)."""

    HIT = "hit"
    LEAVE = "leave"
    SWITCH = "switch"
    FAULT_START = "fault_start"
    FAULT_END = "fault_end"
    GOAL_REACHED = "goal_reached"
    LOCAL_MINIMUM = "local_minimum"
    NO_PATH = "no_path"
    TIMEOUT = "timeout"
    COLLISION = "collision"


@dataclass(frozen=True)
class Event:
    """An event at path point ``step`` (index into ``Simulation.path``), time ``time_s`` (s), position (m)."""

    kind: EventKind
    step: int
    time_s: float
    position: tuple[float, ...]
    detail: str = ""

    def to_dict(self) -> dict:
        return {"kind": self.kind.value, "step": self.step, "time_s": self.time_s, "position": list(self.position), "detail": self.detail}


@dataclass(frozen=True)
class Body:
    """Something the vehicle must not touch. ``sensed`` bodies (obstacles) are seen only within sensor
    range; the others (no-fly zones, terrain) are map data, always known."""

    label: str
    group: str
    index: int
    sdf: Callable[[np.ndarray], np.ndarray]
    sensed: bool


def world_bodies(scenario: Scenario) -> tuple[Body, ...]:
    """Obstacles, then no-fly zones, then terrain (the order of ``Simulation.distances`` columns)."""
    bodies = [Body(s.label(i), "obstacles", i, s.sdf, True) for i, s in enumerate(scenario.obstacles)]
    bodies += [Body(s.label(i), "no_fly", i, s.sdf, False) for i, s in enumerate(scenario.no_fly)]
    if scenario.terrain is not None:
        bodies.append(Body("terrain", "terrain", 0, scenario.terrain.sdf, False))
    return tuple(bodies)


def _readings(bodies: tuple[Body, ...], q: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Clearance (m, (m,)) and unit gradient ((m, dim), away from the body) of every body at ``q``.

    One SDF call per body on 2*dim + 1 stacked points gives both the value and a central difference.
    """
    dim = q.size
    h = _GRAD_H * max(1.0, float(np.abs(q).max()))
    eye = np.eye(dim) * h
    pts = np.vstack([q[None, :], q + eye, q - eye])
    dist = np.empty(len(bodies))
    grad = np.zeros((len(bodies), dim))
    for j, body in enumerate(bodies):
        v = body.sdf(pts)
        dist[j] = v[0] - radius
        grad[j] = (v[1 : dim + 1] - v[dim + 1 :]) / (2 * h)
    norm = np.linalg.norm(grad, axis=1, keepdims=True)
    # On a medial axis (e.g. a circle's centre) the difference cancels; a zero gradient means "no push".
    grad = np.where(norm > 1e-12, grad / np.maximum(norm, 1e-300), 0.0)
    return dist, grad


@dataclass(frozen=True)
class Perception:
    """What the planner knows at one step: the bodies it perceives (all arrays share their first axis).

    Attributes
    ----------
    index : (k,) int, into ``world_bodies`` order.
    distance : (k,) m, the distance the repulsion uses: the clearance, or during a sensor fault the
        dead-reckoned distance of Paper B's Eq. (6) for remembered obstacles.
    true_distance : (k,) m, clearance from the current (dead-reckoned) position to the body: what Bug2 follows.
    gradient : (k, dim), unit vector away from each body.
    influence : (k,) m, influence radius to use; NaN means the planner's own ``rho0`` (the fault rule
        sets the expanded radius ``rho_B``).
    fault : whether the sensor is in a fault interval.
    range_m : current detection range (m); ``inf`` for a perfect sensor.
    """

    index: np.ndarray
    distance: np.ndarray
    true_distance: np.ndarray
    gradient: np.ndarray
    influence: np.ndarray
    fault: bool
    range_m: float
    bodies: tuple[Body, ...] = field(repr=False)
    radius: float = 0.0

    @property
    def clearance(self) -> float:
        """Clearance (m) to the nearest perceived body, ``inf`` when nothing is perceived."""
        return float(self.true_distance.min()) if self.true_distance.size else math.inf

    @property
    def nearest(self) -> int | None:
        """Position (in these arrays) of the nearest perceived body, or None."""
        return int(np.argmin(self.true_distance)) if self.true_distance.size else None

    def clearance_at(self, points: np.ndarray, which: int | None = None) -> np.ndarray:
        """Clearance (m) of points (n, dim) to the perceived bodies (their remembered shapes), or only to
        body ``which`` (a position in these arrays); ``inf`` if none."""
        pts = np.atleast_2d(np.asarray(points, float))
        bodies = self.bodies if which is None else (self.bodies[which],)
        if not bodies:
            return np.full(len(pts), math.inf)
        return np.min([b.sdf(pts) for b in bodies], axis=0) - self.radius


def perceive_all(bodies: tuple[Body, ...], dist: np.ndarray, grad: np.ndarray, radius: float) -> Perception:
    """A perfect sensor: every body, true distances, the planner's own influence radius."""
    k = len(bodies)
    return Perception(np.arange(k), dist, dist, grad, np.full(k, np.nan), False, math.inf, bodies, radius)


@dataclass(frozen=True)
class View:
    """The planner's input at one step: step index, time (s), position and target (m), perception, and
    ``dt_s``, the time flown since the previous decision (0 at the first)."""

    step: int
    time_s: float
    position: np.ndarray
    target: np.ndarray
    perception: Perception
    dt_s: float


@dataclass(frozen=True)
class Decision:
    """A planner's answer: fly ``length`` m along unit ``direction``, or stop with ``status``.

    ``repulsion`` is the magnitude of the summed repulsive force behind the step (0 for Bug2 steps);
    ``events`` are (kind, detail) pairs recorded at the current point.
    """

    direction: np.ndarray | None
    length: float
    mode: Mode
    repulsion: float = 0.0
    events: tuple[tuple[EventKind, str], ...] = ()
    status: Status | None = None
    message: str = ""


@dataclass(frozen=True)
class RunContext:
    """Fixed facts of one run a planner may use when it starts: scenario, random generator, speed (m/s)."""

    scenario: Scenario
    rng: np.random.Generator
    speed: float


class LocalPlanner(Parametrized, ABC):
    """Base of the local planners: hyperparameters only (``PARAMS``), run state lives in ``_start``'s object."""

    name: ClassVar[str] = "local"
    modes: ClassVar[tuple[Mode, ...]] = ()

    @property
    def nominal_step(self) -> float:
        """Step length (m); also the goal tolerance of the loop."""
        return float(self.step)  # type: ignore[attr-defined]

    def check_scenario(self, scenario: Scenario) -> None:
        """Raise ``ScenarioError`` when the planner cannot work in this world (e.g. Bug2 in 3D)."""

    @abstractmethod
    def _start(self, ctx: RunContext) -> Any:
        """Per-run state of the planner (built once per ``run``)."""

    @abstractmethod
    def _decide(self, state: Any, view: View) -> Decision:
        """The next step from what the planner perceives now."""


class SensorSession(ABC):
    """Interface of a sensor's per-run state (see ``sensor.py``): ``perceive`` once per step."""

    @abstractmethod
    def perceive(self, t: float, q: np.ndarray, dist: np.ndarray, grad: np.ndarray) -> tuple[Perception, EventKind | None]:
        """What the sensor reports at time ``t`` (s) and position ``q`` (m), and any fault event."""


class _PerfectSession(SensorSession):
    def __init__(self, bodies: tuple[Body, ...], radius: float):
        self._bodies, self._radius = bodies, radius

    def perceive(self, t, q, dist, grad):
        return perceive_all(self._bodies, dist, grad, self._radius), None


@dataclass
class Trace:
    """Raw per-point records of a run (lists grow as the vehicle flies)."""

    positions: list[np.ndarray] = field(default_factory=list)
    times: list[float] = field(default_factory=list)
    targets: list[np.ndarray] = field(default_factory=list)
    distances: list[np.ndarray] = field(default_factory=list)
    repulsion: list[float] = field(default_factory=list)
    modes: list[str] = field(default_factory=list)
    fault: list[bool] = field(default_factory=list)
    events: list[Event] = field(default_factory=list)
    status: Status = Status.TIMEOUT
    message: str = ""

    def point(self, q, t, target, dist, fault, mode) -> int:
        self.positions.append(q.copy())
        self.times.append(t)
        self.targets.append(np.asarray(target, float).copy())
        self.distances.append(dist)
        self.repulsion.append(0.0)
        self.modes.append(mode)
        self.fault.append(fault)
        return len(self.positions) - 1

    def event(self, kind: EventKind, k: int, detail: str = "") -> None:
        self.events.append(Event(kind, k, self.times[k], tuple(float(x) for x in self.positions[k]), detail))


def run(
    scenario: Scenario,
    planner: LocalPlanner,
    session: SensorSession | None,
    target_fn: Callable[[float], np.ndarray],
    termination: Termination,
    rng: np.random.Generator,
) -> Trace:
    """Fly ``planner`` from the scenario's start until the target, a stop status or ``termination``.

    Every step: target(t), true readings, perception, goal test (within one step: a last step onto the
    target), collision test (clearance < 0: COLLISION), ``termination.done(step, stall)`` (``stall`` =
    steps since the distance to the target last shrank; TIMEOUT, or LOCAL_MINIMUM when the stall limit
    fired), then the planner's decision. Positions are clipped to the scenario bounds.
    """
    bodies = world_bodies(scenario)
    radius = scenario.vehicle.radius
    speed = scenario.vehicle.speed
    lo, hi = scenario.bounds.lo, scenario.bounds.hi
    session = session if session is not None else _PerfectSession(bodies, radius)
    state = planner._start(RunContext(scenario, rng, speed))
    tol = planner.nominal_step
    trace = Trace()
    q = scenario.start_point.copy()
    t, dt, best, stall = 0.0, 0.0, math.inf, 0
    mode = planner.modes[0].value if planner.modes else ""
    # Termination always bounds the loop; ``range`` adds a hard cap even if a caller passes none.
    cap = termination.max_iterations if termination.max_iterations is not None else 10**7
    for k in range(cap + 1):
        target = _target(target_fn, t, scenario.dim)
        dist, grad = _readings(bodies, q, radius)
        perception, transition = session.perceive(t, q, dist, grad)
        i = trace.point(q, t, target, dist, perception.fault, mode)
        if transition is not None:
            trace.event(transition, i)
        clearance = float(dist.min()) if dist.size else math.inf
        if clearance < 0:
            return _stop(trace, i, Status.COLLISION, EventKind.COLLISION, f"clearance {clearance:.3f} m at step {i}")
        gap = float(np.linalg.norm(target - q))
        if gap <= tol:
            return _arrive(trace, bodies, radius, q, t, target_fn, speed, perception.fault, mode)
        stall = 0 if gap < best - 1e-9 else stall + 1
        best = min(best, gap)
        if termination.done(k, stall):
            if termination.stall_iterations is not None and stall >= termination.stall_iterations:
                return _stop(trace, i, Status.LOCAL_MINIMUM, EventKind.LOCAL_MINIMUM, f"no progress for {stall} steps")
            return _stop(trace, i, Status.TIMEOUT, EventKind.TIMEOUT, f"termination after {k} steps, {termination.elapsed():.2f} s")
        decision = planner._decide(state, View(k, t, q, target, perception, dt))
        mode = decision.mode.value
        trace.modes[i] = mode
        trace.repulsion[i] = float(decision.repulsion)
        for kind, detail in decision.events:
            trace.event(kind, i, detail)
        if decision.status is not None:
            trace.status, trace.message = decision.status, decision.message
            return trace
        q_new = np.clip(q + decision.length * np.asarray(decision.direction, float), lo, hi)
        dt = float(np.linalg.norm(q_new - q)) / speed
        t += dt
        q = q_new
    return _stop(trace, len(trace.positions) - 1, Status.TIMEOUT, EventKind.TIMEOUT, "step cap reached")  # pragma: no cover


def _target(target_fn: Callable[[float], np.ndarray], t: float, dim: int) -> np.ndarray:
    p = np.asarray(target_fn(t), float).reshape(-1)
    if p.shape != (dim,) or not np.all(np.isfinite(p)):
        raise ValueError(f"target({t:.3f}) must return {dim} finite coordinates (m); got {p!r}")
    return p


def _stop(trace: Trace, i: int, status: Status, kind: EventKind, message: str) -> Trace:
    trace.event(kind, i, message)
    trace.status, trace.message = status, message
    return trace


def _arrive(trace, bodies, radius, q, t, target_fn, speed, fault, mode) -> Trace:
    """Last step (at most about one step long) onto the target where the UAV meets it, then SUCCESS
    unless that point collides. A moving target is met at ``t_a = t + |target(t_a) - q| / speed``,
    solved by a few fixed-point iterations (a contraction while the target is slower than the UAV)."""
    dim = q.size
    t_a = t
    for _ in range(8):
        t_a = t + float(np.linalg.norm(_target(target_fn, t_a, dim) - q)) / speed
    meet = _target(target_fn, t_a, dim)  # where the target is at the recorded arrival time
    if t_a > t:
        dist, _ = _readings(bodies, meet, radius)
        i = trace.point(meet, t_a, meet, dist, fault, mode)
        if dist.size and dist.min() < 0:
            return _stop(trace, i, Status.COLLISION, EventKind.COLLISION, "the target lies inside an obstacle")
    return _stop(trace, len(trace.positions) - 1, Status.SUCCESS, EventKind.GOAL_REACHED, "")
