"""What every replan shares: the flight's fixed data (``Mission``), a strategy's answer (``Outcome``),
where a piece may rejoin the global trajectory, the test every piece must pass (``accept``), and
turn-limited pursuit of a reference until a piece passes. The strategies are in ``replan.py`` (local)
and ``window.py`` (window); ``replan.py``'s docstring describes both."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..core.collision import CollisionWorld
from ..core.cost import CostModel
from ..core.local import PotentialFieldBug2
from ..core.polyline import arc_length, course_deg_of, path_length
from ..core.scenario import Goal, Scenario, Start
from ..refine.verify import Verification, verify
from .follow import Polyline, pursue
from .knowledge import HazardChecker, Knowledge

_STRAY = 1.3  # a pursued piece longer than this times the reference it covered has gone round in circles


@dataclass
class Mission:
    """Everything a replan needs, fixed for one flight (lengths in m, times in s)."""

    scenario: Scenario
    glob: Polyline  # the refined global trajectory
    knowledge: Knowledge
    cost: CostModel  # the global plan's cost model: its normaliser is fixed at take-off
    margin: float
    step: float
    chord: float
    seed: int
    planner: str
    local_planner: PotentialFieldBug2
    window_resolution: float | None
    refine_options: dict = field(default_factory=dict)

    @property
    def speed(self) -> float:
        return self.scenario.vehicle.speed

    @property
    def radius(self) -> float:
        return self.scenario.vehicle.radius

    @property
    def max_turn_rad(self) -> float:
        """The per-waypoint turn limit pursuit keeps, a hair inside the vehicle's (verification has 0.01 deg slack)."""
        return math.radians(self.scenario.vehicle.max_turn_deg) * 0.999


@dataclass
class Outcome:
    """A strategy's answer: the piece (from the vehicle to the rejoin point) or None, and why."""

    piece: np.ndarray | None
    s_merge: float | None
    attempts: int
    message: str
    verification: Verification | None = None


def seed_for(seed: int, *keys: int) -> int:
    """A seed derived from the flight's seed and a replan's numbers: same flight, same replans."""
    return int(np.random.SeedSequence([seed, *keys]).generate_state(1)[0])


def rejoin_candidates(ms: Mission, q: np.ndarray, t: float, s_lo: float, checker: HazardChecker,
                      zones: tuple = ()) -> list[float]:
    """Arc lengths (m) on the global trajectory where a piece may end, nearest first, the goal last.

    Beyond ``s_lo`` (the first global point still ahead) and beyond the last segment of the global
    trajectory that a known body makes unsafe (timed as if flown from ``q`` straight on) or that runs
    through one of the ``zones`` (shapes, e.g. the range of a threat that triggered a replan), spaced in
    a doubling sequence; each must keep the margin from every known body.
    """
    G = ms.glob
    rest = Polyline.of(G.after(s_lo))
    arc = s_lo + rest.arc
    times = t + (float(np.linalg.norm(rest.points[0] - q)) + rest.arc) / ms.speed
    bad, _ = checker.unsafe_segments(rest.points, times)
    s_end = float(arc[np.flatnonzero(bad)[-1] + 1]) if bad.any() else s_lo
    if zones:
        s_samples = np.linspace(s_lo, G.length, max(2, int(np.ceil((G.length - s_lo) / ms.step)) + 1))
        samples = np.array([G.at(x) for x in s_samples])
        inside = np.zeros(len(samples), bool)
        for shape in zones:
            inside |= shape.sdf(samples) <= ms.radius + ms.margin
        if inside.any():
            s_end = max(s_end, float(s_samples[np.flatnonzero(inside)[-1]]))
    d0 = max(3.0 * ms.margin, 4.0 * ms.step, 2.0 * ms.chord)
    out = []
    for k in range(10):
        s = s_end + d0 * 2.0**k
        if s >= G.length - 0.5 * d0:
            break
        t_s = t + (float(np.linalg.norm(G.at(s) - q)) + (s - s_lo)) / ms.speed
        if ms.knowledge.clearance(G.at(s), t_s) >= ms.margin:
            out.append(s)
    return out + [G.length]


def effective_margin(ms: Mission, q: np.ndarray, t: float) -> float:
    """The margin (m) a piece from ``q`` can keep: the flight's, or half the known clearance where the
    vehicle already is closer (a start inside an inflated body would make every piece fail)."""
    return max(0.0, min(ms.margin, 0.5 * ms.knowledge.clearance(q, t)))


def accept(ms: Mission, piece: np.ndarray, s_merge: float, t: float, checker: HazardChecker,
           margin: float) -> tuple[np.ndarray | None, str, Verification | None]:
    """The new route (piece, then the global trajectory beyond ``s_merge``) if the piece passes, else None.

    The piece is verified against the map and the known static bodies with the vehicle's true radius
    and limits (moving bodies are left to the timed sweep: a snapshot would veto passing behind one);
    then the whole new route, timed from ``t``, is swept through every known body with ``margin`` (m).
    Returns ``(route or None, message, verification of the piece)``.
    """
    G, s = ms.glob, ms.scenario
    q, u = piece[0], piece[1] - piece[0]
    if s_merge >= G.length - 1e-9:
        goal = s.goal
    else:  # the terminal course bounds the turn where the piece meets the trajectory
        goal = Goal(position=tuple(float(x) for x in G.at(s_merge)), attack_course_deg=course_deg_of(G.direction(s_merge)),
                    attack_tolerance_deg=s.vehicle.max_turn_deg)
    start = Start(position=tuple(float(x) for x in q), course_deg=course_deg_of(u))
    world = ms.knowledge.planning_world(t, 0.0, ms.radius, moving=False, extra={"start": start, "goal": goal})
    v = verify(world, piece, CollisionWorld(world))
    if not v.ok:
        return None, "piece failed verification: " + "; ".join(v.failures), v
    route = np.vstack([piece, G.after(s_merge)[1:]])
    bad, labels = checker.unsafe_segments(route, route_times(route, t, ms.speed), ms.radius + margin)
    if bad.any():
        return None, f"route would meet {labels[0]} (timed sweep, margin {margin:.2f} m)", v
    return route, "verified", v


def route_times(route: np.ndarray, t: float, speed: float) -> np.ndarray:
    return t + arc_length(route) / speed


def _pursuit_settings(ms: Mission) -> list[tuple[float, float]]:
    """(chord, lookahead) pairs to try, tightest tracking last: shorter chords cut corners less."""
    from ..refine.resample import min_spacing

    floor = min_spacing(ms.scenario)
    out = []
    for c, k in ((ms.chord, 3.0), (0.5 * ms.chord, 3.0), (0.25 * ms.chord, 4.0)):
        if c >= floor and (c, k * c) not in out:
            out.append((c, k * c))
    return out or [(floor, 3.0 * floor)]


def pursue_and_accept(ms: Mission, reference: Polyline, s_ref0: float, s_g0: float, q: np.ndarray,
                       u: np.ndarray, t: float, checker: HazardChecker, margin: float):
    """Pursuit of ``reference`` (global from its arc ``s_ref0``, which is ``s_g0`` on the trajectory), each
    setting in turn, until a piece passes. Returns (route, piece, s_merge, tries, message, verification)."""
    s = ms.scenario
    climb = math.radians(s.vehicle.max_climb_deg)
    dive = math.radians(s.vehicle.max_dive_deg)
    tries, message, ver, best = 0, "pursuit did not merge", None, None
    for chord, look in _pursuit_settings(ms):
        tries += 1
        cap = int(min(20_000, 4.0 * reference.length / chord + 200))
        res = pursue(reference, q, u, merge_from=s_ref0, chord=chord, lookahead=look, max_turn_rad=ms.max_turn_rad,
                     max_climb_rad=climb, max_dive_rad=dive, max_steps=cap)
        if res is None:
            message = f"pursuit (chord {chord:.2f} m) did not merge onto the trajectory"
            continue
        piece, s_ref = res
        flown = path_length(piece)
        if flown > _STRAY * s_ref + 4.0 * chord:  # circling round a point it overshot: not worth verifying
            message = f"pursuit (chord {chord:.2f} m) strayed: {flown:.1f} m for {s_ref:.1f} m of reference"
            continue
        s_merge = min(ms.glob.length, s_g0 + (s_ref - s_ref0))
        route, message, ver = accept(ms, piece, s_merge, t, checker, margin)
        if route is not None:
            found = (route, piece, s_merge, tries, f"pursuit chord {chord:.2f} m: {message}", ver)
            if roomy(ver, margin):
                return found
            if best is None or ver.min_clearance > best[-1].min_clearance:
                best = found
    if best is not None:
        return (*best[:3], tries, best[4], best[5])
    return None, None, None, tries, message, ver


def roomy(ver: Verification, margin: float) -> bool:
    """Whether a verified piece keeps half the margin from the map's bodies too (the timed sweep holds the
    whole margin from events). A thinner one is kept only when no roomier piece passes."""
    return ver.min_clearance >= 0.5 * margin
