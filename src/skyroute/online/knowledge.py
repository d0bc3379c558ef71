"""What is true during a flight, what the vehicle knows of it, and how that knowledge judges a route.

Truth: the scenario's obstacles, no-fly zones, terrain and threats, plus every event from its
``appear_s`` on, at its position at that time (``Event.shape_at``, ``Event.threat_at``).

Knowledge: the scenario itself (the map loaded before take-off) plus the events the sensor has seen.
Each step, an event that exists is seen when it is not ``hidden`` (a pop-up reported by the mission
network: known wherever it is), or when its clearance is within the sensor's current range (the
normal ``detection_range``, or ``fault_range`` inside a fault interval). For a shape that clearance is
the surface clearance ``sdf - vehicle.radius`` (the metric of ``core.local``); for a threat, the
distance from the vehicle's surface to the edge of the threat's range of effect. Once seen, an event
stays known. A moving event is tracked: its velocity is estimated from its first and latest sightings
(exact for the linear motion events have), and while it is out of view it is dead-reckoned from the
last sighting. Until the second sighting it is taken to stand still.

Judging a route: ``HazardChecker`` sweeps the route's segments, as capsules of radius ``vehicle.radius +
margin``, through FCL against each known event. A moving event is checked in its own frame: over a
segment flown at constant speed from time ``ta`` to ``tb`` a body translating at ``v`` sees the vehicle
move along the straight segment ``a - v ta -> b - v tb``, so one capsule test against the body's shape at
time 0 is exact (continuous in space and time, no sampling).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core.collision import CollisionWorld
from ..core.geometry import Circle, Sphere
from ..core.local import Sensor
from ..core.scenario import Event, Scenario, Threat


def derive(scenario: Scenario, **update) -> Scenario:
    """A copy of ``scenario`` with fields replaced, unvalidated.

    ``model_copy`` skips validation (wanted: a sub-problem's start may sit closer to an inflated body than
    a file would be allowed to); :meth:`Scenario.model_copy` drops the values cached from the fields.
    """
    return scenario.model_copy(update=update)


def anchor_name(shape) -> str | None:
    """The field that positions a shape (``center`` or ``base``), None for shapes that cannot move."""
    for attr in ("center", "base"):
        if hasattr(shape, attr):
            return attr
    return None


def moved(shape, position: np.ndarray):
    """``shape`` with its anchor (``center`` or ``base``) at ``position`` (m)."""
    attr = anchor_name(shape)
    n = len(getattr(shape, attr))
    return shape.model_copy(update={attr: tuple(float(x) for x in np.asarray(position, float)[:n])})


def threat_disc(threat: Threat, dim: int, name: str):
    """The threat's range of effect as a shape (a circle in 2D, a sphere in 3D): the local strategy's no-go zone."""
    p = np.zeros(dim)
    p[: len(threat.position)] = threat.position
    if dim == 2:
        return Circle(center=(float(p[0]), float(p[1])), radius=threat.radius, name=name)
    return Sphere(center=tuple(float(x) for x in p), radius=threat.radius, name=name)


# ---- truth ----------------------------------------------------------------------------------------


def active(event: Event, t: float) -> bool:
    """Whether ``event`` exists at time ``t`` (s)."""
    return t >= event.appear_s


def true_clearance(scenario: Scenario, q: np.ndarray, t: float) -> float:
    """True surface clearance (m) at ``q`` and time ``t`` to every body: map bodies and appeared events."""
    p = np.asarray(q, float)[None, :]
    c = float(scenario.clearance(p)[0])  # obstacles (terrain included) and no-fly zones; inf in an empty world
    for ev in scenario.events:
        if ev.shape is not None and active(ev, t):
            c = min(c, float(ev.shape_at(t).sdf(p)[0]) - scenario.vehicle.radius)
    return c


TimedThreat = tuple[Threat, "np.ndarray | tuple | None", float]
"""(threat at t = 0, velocity m/s or None, appearance time s)."""


def threat_field(threats: list[TimedThreat], pts: np.ndarray, times: np.ndarray, eps: float) -> np.ndarray:
    """The cost model's threat field ``sum_k I_k max(0, R_k / d - 1)`` at points ``pts`` (n, dim) at ``times``.

    ``threats`` holds (threat at t = 0, velocity m/s or None, appearance time s); a threat adds nothing
    before it appears. Distances are floored at ``eps`` (m), as in ``CostModel``.
    """
    total = np.zeros(len(pts))
    for th, v, t0 in threats:
        c = np.zeros(pts.shape[1])
        c[: len(th.position)] = th.position
        centre = np.broadcast_to(c, pts.shape).copy()
        if v is not None:
            centre[:, : len(v)] += times[:, None] * np.asarray(v, float)[: pts.shape[1]]
        d = np.maximum(np.linalg.norm(pts - centre, axis=1), eps)
        on = times >= t0
        total += np.where(on, th.intensity * np.maximum(0.0, th.radius / d - 1.0), 0.0)
    return total


def exposure(scenario: Scenario, path: np.ndarray, times: np.ndarray, spacing: float, eps: float = 1e-3) -> float:
    """True threat exposure (m) of a timed path: the map's threats, and each threat event from its appearance on."""
    threats: list[TimedThreat] = [(th, None, 0.0) for th in scenario.threats]
    threats += [(ev.threat, ev.velocity, ev.appear_s) for ev in scenario.events if ev.threat is not None]
    return threat_integral(threats, path, times, spacing, eps)


def threat_integral(threats: list[TimedThreat], path: np.ndarray, times: np.ndarray, spacing: float,
                    eps: float = 1e-3) -> float:
    """The cost model's raw threat term (m) of a timed path: ``sum_i l_i * mean`` of the field over samples at
    the midpoints of equal pieces (about ``spacing`` m) of each segment, each sample at its flight time."""
    p, t = np.asarray(path, float), np.asarray(times, float)
    if len(p) < 2 or not threats:
        return 0.0
    seg = np.diff(p, axis=0)
    L = np.linalg.norm(seg, axis=1)
    m = np.maximum(2, np.ceil(L / spacing).astype(int))
    sid = np.repeat(np.arange(len(seg)), m)
    starts = np.r_[0, np.cumsum(m)[:-1]]
    f = (np.arange(sid.size) - np.repeat(starts, m) + 0.5) / np.repeat(m, m)
    pts = p[sid] + f[:, None] * seg[sid]
    ts = t[sid] + f * (t[sid + 1] - t[sid])
    field = threat_field(threats, pts, ts, eps)
    return float(np.sum(L * np.add.reduceat(field, starts) / m))


# ---- knowledge ------------------------------------------------------------------------------------


@dataclass
class Track:
    """One event as the vehicle knows it: first and latest sighting of its anchor (m) and its velocity estimate (m/s)."""

    index: int
    event: Event
    dim: int
    t_first: float
    first: np.ndarray
    t_last: float
    last: np.ndarray
    velocity: np.ndarray
    avoid: bool = False  # a threat the local strategy treats as a no-go zone

    @property
    def kind(self) -> str:
        return self.event.kind

    @property
    def label(self) -> str:
        return self.event.label(self.index)

    @property
    def moving(self) -> bool:
        return bool(np.any(np.abs(self.velocity) > 1e-12))

    def position_at(self, t: float) -> np.ndarray:
        """Anchor (m) predicted at time ``t`` (s): the last sighting plus the estimated velocity."""
        return self.last + self.velocity * (t - self.t_last)

    def shape_at(self, t: float):
        """The believed shape at time ``t`` (s); a threat track gives its range-of-effect disc."""
        if self.event.threat is not None:
            return threat_disc(self.threat_at(t), self.dim, self.event.name or f"threat-{self.index}")
        return moved(self.event.shape, self.position_at(t)) if anchor_name(self.event.shape) else self.event.shape

    def threat_at(self, t: float) -> Threat:
        p = self.position_at(t)
        return self.event.threat.model_copy(update={"position": tuple(float(x) for x in p)})


def _anchor(event: Event, t: float) -> np.ndarray:
    if event.threat is not None:
        return np.asarray(event.threat_at(t).position, float)
    shape = event.shape_at(t)
    attr = anchor_name(shape)
    return np.asarray(getattr(shape, attr), float) if attr else np.zeros(0)


class Knowledge:
    """The map plus the events seen so far; ``observe`` once per control step.

    ``version`` increases whenever what is known changes in a way that can change a judgement (a new
    event, or a new velocity estimate), so callers re-check the route only then.
    """

    def __init__(self, scenario: Scenario, sensor: Sensor):
        self.scenario = scenario
        self.sensor = sensor
        self.radius = scenario.vehicle.radius
        self.tracks: dict[int, Track] = {}
        self.version = 0
        self._fault = False

    def observe(self, t: float, q: np.ndarray) -> list[tuple[str, str, int | None]]:
        """Sense at time ``t`` (s), position ``q`` (m); returns (kind, detail, event index or None) of
        detections and fault changes."""
        out: list[tuple[str, str, int | None]] = []
        fault = self.sensor.in_fault(t)
        if fault != self._fault:
            reach = self.sensor.fault_range if fault else self.sensor.detection_range
            out.append(("fault_start" if fault else "fault_end", f"range {reach:g} m", None))
            self._fault = fault
        reach = self.sensor.fault_range if fault else self.sensor.detection_range
        p = np.asarray(q, float)[None, :]
        for i, ev in enumerate(self.scenario.events):
            if not active(ev, t):
                continue
            if ev.threat is not None:
                th = ev.threat_at(t)
                c = np.zeros(p.shape[1])
                c[: len(th.position)] = th.position
                gap = float(np.linalg.norm(p[0] - c)) - th.radius - self.radius
            else:
                gap = float(ev.shape_at(t).sdf(p)[0]) - self.radius
            if ev.hidden and gap > reach:
                continue
            pos = _anchor(ev, t)
            tr = self.tracks.get(i)
            if tr is None:
                self.tracks[i] = Track(i, ev, self.scenario.dim, t, pos, t, pos, np.zeros_like(pos))
                self.version += 1
                how = f"seen at {max(gap, 0.0):.2f} m" if ev.hidden else "reported"
                out.append(("detection", f"{ev.label(i)} ({how}, t = {t:.2f} s)", i))
                continue
            tr.t_last, tr.last = t, pos
            if t > tr.t_first and pos.size:
                v = (pos - tr.first) / (t - tr.t_first)
                scale = max(1.0, float(np.abs(v).max()))
                if np.abs(v - tr.velocity).max() > 1e-6 * scale:
                    tr.velocity = v
                    self.version += 1
        return out

    def known(self, kind: str | None = None) -> list[Track]:
        return [tr for tr in self.tracks.values() if kind is None or tr.kind == kind]

    def known_threats(self, t: float) -> tuple[Threat, ...]:
        """The map's threats and the known threat events at their believed position at ``t`` (s)."""
        return tuple(self.scenario.threats) + tuple(tr.threat_at(t) for tr in self.known("threat"))

    def timed_threats(self, *, exclude: set[int] | None = None) -> list[TimedThreat]:
        """The map's threats and the known threat events (believed motion), for ``threat_integral``."""
        out: list[TimedThreat] = [(th, None, -math.inf) for th in self.scenario.threats]
        for tr in self.known("threat"):
            if exclude is None or tr.index not in exclude:
                out.append((tr.threat_at(0.0), tr.velocity if tr.moving else None, -math.inf))
        return out

    def bodies(self, t: float, *, include_avoid: bool = True) -> list[Track]:
        """Known events the vehicle must not touch: obstacle and no-fly events, and avoided threats."""
        return [tr for tr in self.tracks.values()
                if tr.kind in ("obstacle", "no_fly") or (include_avoid and tr.avoid)]

    def planning_world(self, t: float, horizon_s: float, radius: float, *, include_avoid: bool = True,
                       moving: bool = True, extra: dict | None = None) -> Scenario:
        """A static scenario for planners: the map plus known bodies, vehicle radius ``radius`` (m).

        A static body enters as it is; a moving one as copies along its predicted track over
        ``[t, t + horizon_s]`` (spaced a quarter of its smallest extent apart, at most 40), a
        conservative stand-in that static planners can avoid; the exact check in time comes after.
        With ``moving=False`` moving bodies are left out. Avoided threats enter as no-fly discs.
        ``extra`` updates further fields (start, goal, bounds).
        """
        s = self.scenario
        obstacles, no_fly = list(s.obstacles), list(s.no_fly)
        for tr in self.bodies(t, include_avoid=include_avoid):
            if tr.moving and not moving:
                continue
            shapes = [tr.shape_at(t)]
            if tr.moving and horizon_s > 0:
                lo, hi = shapes[0].aabb(s.dim, s.zlim)
                size = float(np.min((hi - lo)[: s.dim if s.dim == 2 else 2]))
                travel = float(np.linalg.norm(tr.velocity)) * horizon_s
                n = int(min(40, max(1, math.ceil(travel / max(0.25 * size, 1e-9)))))
                shapes = [tr.shape_at(t + horizon_s * k / n) for k in range(n + 1)]
            (obstacles if tr.kind == "obstacle" else no_fly).extend(shapes)
        vehicle = s.vehicle.model_copy(update={"radius": radius, "max_range": None})
        update = {"obstacles": tuple(obstacles), "no_fly": tuple(no_fly), "threats": self.known_threats(t),
                  "events": (), "vehicle": vehicle}
        update.update(extra or {})
        return derive(s, **update)

    def clearance(self, q: np.ndarray, t: float) -> float:
        """Known surface clearance (m) at ``q``: the map's bodies and the known bodies as believed at ``t``."""
        p = np.asarray(q, float)[None, :]
        c = float(self.scenario.clearance(p)[0])
        for tr in self.bodies(t):
            c = min(c, float(tr.shape_at(t).sdf(p)[0]) - self.radius)
        return c


# ---- judging a route ------------------------------------------------------------------------------


def segments_clear(world: CollisionWorld, a: np.ndarray, b: np.ndarray, radius: float) -> np.ndarray:
    """(n,) bool: whether the capsules of ``radius`` (m) along segments a[k]-b[k] enter no shape of ``world``.

    The same answer as ``world.segments_clear``, faster in bulk: the exact signed distances at samples
    along every segment settle most segments at once (a sample inside means blocked; a smallest sample
    clearance above half the sample spacing, plus FCL's tessellation error, means clear, the distance
    being 1-Lipschitz), and only the undecided ones go to FCL. Worlds with meshes or terrain have no cheap
    exact distance: FCL decides everything there.
    """
    a, b = np.atleast_2d(np.asarray(a, float)), np.atleast_2d(np.asarray(b, float))
    s = world.scenario
    shapes = (*s.obstacles, *s.no_fly)
    if len(a) == 0 or not shapes:
        return np.ones(len(a), bool)
    if s.terrain is not None or any(sh.type == "mesh" for sh in shapes):
        return world.segments_clear(a, b, radius)
    L = np.linalg.norm(b - a, axis=1)
    h = max(s.feature_size / 8.0, 1e-6)
    m = np.clip(np.ceil(L / h).astype(int), 1, 256) + 1  # samples per segment, both ends included
    sid = np.repeat(np.arange(len(a)), m)
    starts = np.r_[0, np.cumsum(m)[:-1]]
    f = (np.arange(sid.size) - np.repeat(starts, m)) / np.repeat(m - 1, m)
    c = np.minimum(s.obstacle_sdf(a[sid] + f[:, None] * (b - a)[sid]), s.no_fly_sdf(a[sid] + f[:, None] * (b - a)[sid]))
    low = np.minimum.reduceat(c - radius, starts)
    slack = world.tessellation_error + world.touch_tolerance
    clear = low - 0.5 * L / (m - 1) > slack
    out = clear.copy()
    undecided = np.flatnonzero(~clear & (low >= 0.0))
    if undecided.size:
        out[undecided] = world.segments_clear(a[undecided], b[undecided], radius)
    return out


class HazardChecker:
    """Swept-capsule checks of a timed route against the known bodies (radius ``vehicle.radius + margin``).

    Built for one knowledge version: one ``CollisionWorld`` per known body (a moving one at its believed
    shape at t = 0), so a hazard can be named.
    """

    def __init__(self, knowledge: Knowledge, margin: float, *, include_avoid: bool = True):
        s = knowledge.scenario
        self.radius = s.vehicle.radius + margin
        self.version = knowledge.version
        self.last_hits: tuple[int, ...] = ()  # event indices the last ``unsafe_segments`` call found, in order
        self._items: list[tuple[Track, CollisionWorld]] = []
        for tr in knowledge.bodies(0.0, include_avoid=include_avoid):
            shape = tr.shape_at(0.0) if tr.moving else tr.shape_at(tr.t_last)
            group = "obstacles" if tr.kind == "obstacle" else "no_fly"
            other = "no_fly" if group == "obstacles" else "obstacles"
            world = derive(s, **{group: (shape,), other: (), "terrain": None, "events": ()})
            self._items.append((tr, CollisionWorld(world)))

    def __len__(self) -> int:
        return len(self._items)

    def unsafe_segments(self, route: np.ndarray, times: np.ndarray, radius: float | None = None
                        ) -> tuple[np.ndarray, list[str]]:
        """(n-1,) bool: which segments of ``route`` (n, dim), flown at ``times`` (n,) s, touch a known body
        with a capsule of ``radius`` (m; default ``vehicle.radius + margin``); and the labels of the bodies
        touched, in order of first contact."""
        p, t = np.asarray(route, float), np.asarray(times, float)
        radius = self.radius if radius is None else radius
        bad = np.zeros(max(len(p) - 1, 0), bool)
        labels: list[tuple[int, str]] = []
        if len(p) < 2:
            return bad, []
        for tr, world in self._items:
            a, b = p[:-1], p[1:]
            if tr.moving:
                v = np.zeros(p.shape[1])
                v[: len(tr.velocity)] = tr.velocity[: p.shape[1]]
                a, b = a - t[:-1, None] * v, b - t[1:, None] * v
            hit = ~segments_clear(world, a, b, radius)
            if hit.any():
                labels.append((int(np.flatnonzero(hit)[0]), tr.label, tr.index))
            bad |= hit
        self.last_hits = tuple(i for _, _, i in sorted(labels))
        return bad, [label for _, label, _ in sorted(labels)]
