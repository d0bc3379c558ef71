"""Replanning in flight: where to rejoin, the two strategies, and the test every piece must pass.

Both strategies make a piece from the vehicle's position and course to a rejoin point on the global
trajectory beyond the known hazards, then hand it to :func:`accept`:

- ``local`` (Paper B): APF+Bug2 (``PotentialFieldBug2``) steps from the vehicle towards the nearest
  rejoin candidate through the known world (the map plus the perceived events, bodies inflated by the
  margin, avoided threats as no-go discs), until from some step a straight, clear line reaches a rejoin
  candidate: from there the global trajectory is clear again. Turn-limited pursuit
  (:func:`~skyroute.online.follow.pursue`) turns that detour into waypoints the vehicle can fly and
  merges onto the global trajectory at the nearest point it can.
- ``window`` (Paper A's local re-optimisation): the global planner (ACA, its heuristic warm-started
  towards the remaining route) on a sub-scenario bounded by a window round the vehicle and a rejoin
  candidate (known bodies inflated by the margin, threats weighed on the take-off scale), then
  ``skyroute.refine`` with the vehicle's position and course as the start and the global trajectory's
  course at the rejoin point as the terminal course. Fallbacks, each named in the replan's message:
  LatticeSearch on the same lattice when the colony finds no path, and pursuit of the window plan
  when refinement gives no verified trajectory.

:func:`accept` verifies the piece with ``skyroute.refine.verify.verify`` against the map and the known
static bodies (turn, climb and dive limits, start course, the terminal course where it meets the
global trajectory or the goal's attack course, bounds, FCL capsule sweeps), then sweeps the whole new
route, timed, through every known body, moving ones included, with the margin. Nothing is flown
before it passes.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from ..core.collision import CollisionWorld
from ..core.cost import CostModel, Normalizer
from ..core.lattice import default_resolution
from ..core.local import Bug2, PotentialField, PotentialFieldBug2, simulate
from ..core.plan import Termination
from ..core.planners import REGISTRY, make_planner
from ..core.polyline import arc_length, path_length
from ..core.problem import Problem
from ..core.scenario import Bounds, Goal, Scenario, Start
from ..core.terms import TERMS
from ..errors import SkyrouteError
from ..refine.resample import prune
from ..refine.verify import Verification, verify
from .follow import Polyline, course_of, pursue
from .knowledge import HazardChecker, Knowledge, derive, segments_clear

WINDOW_REFINE = {"n_waypoints": 24, "ipopt_options": {"max_iter": 100}, "time_limit": 2.0}
"""``refine`` options of window pieces unless ``fly(refine_options=...)`` overrides them: a piece is a
fraction of the mission, and an IPOPT run capped at 100 iterations keeps a replan under a second (an
unconverged but verified iterate is still a SUCCESS; an unverified one falls back to pursuit)."""

_WINDOW_NODES = 1500  # lattice nodes a window aims at: coarse enough to replan in well under a second
_WINDOW_TRIES = 3  # rejoin candidates a window replan tries
_LOCAL_TRIES = 4  # (detour point, rejoin candidate) pairs a local replan tries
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


def default_local_planner(step: float, margin: float) -> PotentialFieldBug2:
    """APF+Bug2 scaled to the flight: steps of ``2 * step`` (m), walls followed and repelling within
    ``max(8 * step, 2 * margin)`` of the margin-inflated bodies."""
    s = 2.0 * step
    wall = max(4.0 * s, 2.0 * margin)
    return PotentialFieldBug2(apf=PotentialField(step=s, rho0=wall), bug2=Bug2(step=s, wall_distance=wall))


def course_deg(u: np.ndarray) -> float:
    """Course (deg clockwise from north, [0, 360)) of a direction."""
    return math.degrees(course_of(u)) % 360.0


# ---- where to rejoin -------------------------------------------------------------------------------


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


# ---- the test every piece passes ------------------------------------------------------------------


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
        goal = Goal(position=tuple(float(x) for x in G.at(s_merge)), attack_course_deg=course_deg(G.direction(s_merge)),
                    attack_tolerance_deg=s.vehicle.max_turn_deg)
    start = Start(position=tuple(float(x) for x in q), course_deg=course_deg(u))
    world = ms.knowledge.planning_world(t, 0.0, ms.radius, moving=False, extra={"start": start, "goal": goal})
    v = verify(world, piece, CollisionWorld(world))
    if not v.ok:
        return None, "piece failed verification: " + "; ".join(v.failures), v
    route = np.vstack([piece, G.after(s_merge)[1:]])
    bad, labels = checker.unsafe_segments(route, _times(route, t, ms.speed), ms.radius + margin)
    if bad.any():
        return None, f"route would meet {labels[0]} (timed sweep, margin {margin:.2f} m)", v
    return route, "verified", v


def _times(route: np.ndarray, t: float, speed: float) -> np.ndarray:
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


def _pursue_and_accept(ms: Mission, reference: Polyline, s_ref0: float, s_g0: float, q: np.ndarray,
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


# ---- the strategies --------------------------------------------------------------------------------


def local(ms: Mission, q: np.ndarray, u: np.ndarray, t: float, cands: list[float], checker: HazardChecker,
          number: int) -> tuple[np.ndarray | None, Outcome]:
    """Paper B's APF+Bug2 detour to where the global trajectory is clear again, made flyable. See module doc.

    APF+Bug2 flies towards the nearest candidate, keeping the obstacle on ``bug2.side``; if no piece
    comes of it, once more on the other side.
    """
    G = ms.glob
    margin = effective_margin(ms, q, t)
    radius = ms.radius + margin
    pts = np.array([G.at(s) for s in cands])
    first = ms.local_planner
    other = Bug2(step=first.bug2.step, wall_distance=first.bug2.wall_distance,
                 side="left" if first.bug2.side == "right" else "right")
    planners = (first, PotentialFieldBug2(apf=first.apf, bug2=other, timeout_s=first.timeout_s,
                                          follow_distance=first.follow_distance))
    tries, message, last = 0, "no rejoin point came into view", None
    gap = float(np.linalg.norm(pts[0] - q))
    for side, planner in enumerate(planners):
        world = ms.knowledge.planning_world(t, 3.0 * gap / ms.speed, radius, extra={
            "start": Start(position=tuple(float(x) for x in q)), "goal": Goal(position=tuple(float(x) for x in pts[0]))})
        cap = int(min(5000, 40.0 * gap / planner.nominal_step + 100))
        sim = simulate(world, planner, termination=Termination(max_iterations=cap), seed=seed_for(ms.seed, number, side))
        # Detour points from which a straight, clear line (with room for pursuit to cut the corner)
        # reaches a candidate: from there on the global trajectory is clear again. Shortest route first.
        cw = CollisionWorld(world)
        flown = arc_length(sim.path)
        pairs: list[tuple[float, int, int]] = []
        for i, p in enumerate(sim.path):
            clear = segments_clear(cw, np.repeat(p[None, :], len(pts), axis=0), pts, radius + ms.chord)
            for c in np.flatnonzero(clear):
                est = flown[i] + float(np.linalg.norm(pts[c] - p)) + G.length - cands[c]
                pairs.append((est, i, int(c)))
        why = "no rejoin point came into view"
        thin = None
        for _, i, c in sorted(pairs)[:_LOCAL_TRIES]:
            # Line-of-sight pruning drops the detour's dithering (pursuit would fly its loops too).
            detour = prune(np.vstack([q[None, :], sim.path[1 : i + 1], pts[c][None, :]]), cw, margin=ms.chord)
            reference = Polyline.of(np.vstack([detour, G.after(cands[c])[1:]]))
            s_ref0 = reference.length - (G.length - cands[c])
            route, piece, s_merge, n, msg, ver = _pursue_and_accept(ms, reference, s_ref0, cands[c], q, u, t,
                                                                     checker, margin)
            tries += n
            if route is not None:
                detail = (f"APF+Bug2 ({planner.bug2.side} side) detour of {i} steps, clear towards the trajectory "
                          f"{cands[c]:.1f} m along it; {msg}")
                if roomy(ver, margin):
                    return route, Outcome(piece, s_merge, tries, detail, ver)
                if thin is None or ver.min_clearance > thin[1].verification.min_clearance:
                    thin = (route, Outcome(piece, s_merge, tries, detail + " (thinnest clearance kept)", ver))
                continue
            why, last = msg, ver
        if thin is not None:
            thin[1].attempts = tries
            return thin
        message = f"APF+Bug2 ({planner.bug2.side} side) {sim.status.value}: {why}"
    return None, Outcome(None, None, tries, message, last)


def resolve_planner(name: str) -> str:
    """The registered global planner to use: ``name``, or ``lattice`` when ``aca`` is not registered."""
    if name == "aca" and "aca" not in REGISTRY:
        try:  # the ACA module registers itself on import
            from ..core.planners import aca  # noqa: F401
        except ImportError:
            pass
    if name in REGISTRY:
        return name
    if name == "aca":
        return "lattice"
    raise ValueError(f"The 'planner' parameter of fly must be one of {sorted(REGISTRY)}. Got {name!r} instead.")


def _window_planner(name: str):
    """The window's planner: the registered planner (the colonies take the remaining route as ``warm_start``)."""
    return make_planner(name)


def window_resolution(sub: Scenario) -> float:
    """Lattice spacing (m) of a window: the library's default for about ``_WINDOW_NODES`` nodes (2D; four
    times as many in 3D), never finer than that budget allows (the default refines for small shapes)."""
    target = _WINDOW_NODES * (1 if sub.dim == 2 else 4)
    by_size = float(np.prod(sub.bounds.hi - sub.bounds.lo) / target) ** (1.0 / sub.dim)
    return max(default_resolution(sub, target_nodes=target), _round125(by_size))


def _round125(x: float) -> float:
    """The 1-2-5 number nearest ``x`` (m) from below or above, as lattices use."""
    mag = 10 ** math.floor(math.log10(x))
    return float(min((m * mag for m in (1, 2, 5, 10)), key=lambda v: abs(math.log(v / x))))


def window_box(world: Scenario, q: np.ndarray, g: np.ndarray, pad: float, zones: tuple = ()
               ) -> tuple[np.ndarray, np.ndarray]:
    """Bounds (lo, hi) of a window: the box round ``q`` and ``g`` grown by ``pad`` (m), then by every shape
    it overlaps (plus ``pad``), so a wall is never cut off at the window's edge; within the world's bounds.
    ``zones`` (e.g. a threat's range) grow it the same way. The vertical extent in 3D is the world's."""
    lo, hi = np.minimum(q, g) - pad, np.maximum(q, g) + pad
    boxes = [shape.aabb(world.dim, world.zlim) for shape in (*world.obstacles, *world.no_fly, *zones)]
    for _ in range(3):  # a few rounds: shapes pulled in may overlap further ones
        grown = False
        for blo, bhi in boxes:
            blo, bhi = blo[:2], bhi[:2]
            if np.all(blo <= hi[:2]) and np.all(bhi >= lo[:2]) and (np.any(blo < lo[:2]) or np.any(bhi > hi[:2])):
                lo[:2], hi[:2] = np.minimum(lo[:2], blo - pad), np.maximum(hi[:2], bhi + pad)
                grown = True
        if not grown:
            break
    lo, hi = np.maximum(lo, world.bounds.lo), np.minimum(hi, world.bounds.hi)
    if world.dim == 3:
        lo[2], hi[2] = world.bounds.lo[2], world.bounds.hi[2]
    return lo, hi


def window(ms: Mission, q: np.ndarray, u: np.ndarray, t: float, cands: list[float], checker: HazardChecker,
           number: int, route: np.ndarray, zones: tuple = (),
           judge: Callable[[np.ndarray], str | None] | None = None) -> tuple[np.ndarray | None, Outcome]:
    """The global planner and ``refine`` on a window round the vehicle and a rejoin point. See module doc.

    ``judge(new_route)`` may reject a verified route with a reason (a cost-triggered replan keeps only a
    cheaper route); the next candidate is tried then. The window is a ball of radius ``W`` round the vehicle, twice the larger of the sensor's range and the
    extent of the bodies blocking the route; the rejoin point is the farthest candidate inside it (room
    to come back at a gentle angle), then the goal, then nearer candidates.
    """
    margin = effective_margin(ms, q, t)
    s = ms.scenario
    checker.unsafe_segments(route, _times(route, t, ms.speed))
    span = 0.0
    for shape in [ms.knowledge.tracks[i].shape_at(t) for i in checker.last_hits] + list(zones):
        lo, hi = shape.aabb(s.dim, s.zlim)
        span = max(span, float(np.max((hi - lo)[:2])))
    reach = ms.knowledge.sensor.detection_range
    radius_w = 2.0 * max(span, reach if math.isfinite(reach) else 0.0, 4.0 * ms.margin)
    inside = [c for c in cands[:-1] if np.linalg.norm(ms.glob.at(c) - q) <= radius_w]
    order = ([inside[-1]] if inside else []) + [cands[-1]] + [c for c in reversed(inside[:-1])]
    chosen = order[:_WINDOW_TRIES]
    tries, notes, last = 0, [], None
    for c, s_c in enumerate(chosen):
        new, out = _window_try(ms, q, u, t, s_c, checker, number, c, route, margin, zones, judge)
        tries += out.attempts
        if new is not None:
            out.attempts = tries
            return new, out
        notes.append(f"window {c} (rejoin {s_c:.1f} m): {out.message}")
        last = out.verification or last
    return None, Outcome(None, None, tries, " | ".join(notes) or "no rejoin candidate", last)


def _window_try(ms: Mission, q: np.ndarray, u: np.ndarray, t: float, s_c: float, checker: HazardChecker,
                number: int, c: int, route: np.ndarray, margin: float, zones: tuple = (),
                judge: Callable[[np.ndarray], str | None] | None = None) -> tuple[np.ndarray | None, Outcome]:
    """One window: plan, refine, accept; pursuit of the window plan when refinement gives nothing usable."""
    from ..refine import refine

    G, s = ms.glob, ms.scenario
    g = G.at(s_c)
    goal = s.goal if s_c >= G.length - 1e-9 else Goal(
        position=tuple(float(x) for x in g), attack_course_deg=course_deg(G.direction(s_c)),
        attack_tolerance_deg=0.5 * s.vehicle.max_turn_deg)  # half the turn limit: room for the NLP
    gap = float(np.linalg.norm(g - q))
    known = ms.knowledge.planning_world(t, 3.0 * gap / ms.speed, ms.radius + margin, extra={
        "start": Start(position=tuple(float(x) for x in q), course_deg=course_deg(u)), "goal": goal})
    lo, hi = window_box(known, q, g, max(0.5 * gap, 4.0 * ms.margin, 8.0 * ms.step), zones)
    # margin 0: a window's edges are not the geofence, so they carry no boundary fence.
    sub = derive(known, name=f"{s.name}-window-{number}-{c}", bounds=Bounds(min=tuple(lo.tolist()), max=tuple(hi.tolist()), margin=0.0))
    res = ms.window_resolution or window_resolution(sub)
    # Put the rejoin point on a lattice point: the colony does not reach a goal joined to the lattice by a
    # segment (LatticeSearch does), so the window's origin is shifted down to a multiple of res below g.
    lo2 = g - res * np.ceil((g - lo) / res - 1e-9)
    if np.all(lo2 >= s.bounds.lo - 1e-9):
        sub = derive(sub, bounds=Bounds(min=tuple(np.maximum(lo2, s.bounds.lo).tolist()), max=tuple(hi.tolist()), margin=0.0))
    try:
        problem = Problem.build(sub, resolution=res, cost=window_cost(ms, sub))
    except SkyrouteError as exc:
        return None, Outcome(None, None, 1, f"no lattice: {exc}")
    planner = _window_planner(ms.planner)
    warm = {"warm_start": route} if planner.stochastic else {}  # the colonies start from the remaining route
    plan = planner.plan(problem, termination=Termination(max_iterations=30, stall_iterations=10),
                        seed=seed_for(ms.seed, number, c), **warm)
    where = f"{plan.planner} ({plan.length:.1f} m) on {problem.lattice.n_nodes} nodes at {res:g} m"
    if not plan and ms.planner != "lattice":
        # The colony can miss a path the lattice has (its ants are dropped at dead ends); the exact
        # search on the same lattice costs a few milliseconds, so the window never fails for that.
        why = f"{plan.planner} {plan.status.value}"
        plan = make_planner("lattice").plan(problem)
        where = f"lattice search ({plan.length:.1f} m) on {problem.lattice.n_nodes} nodes at {res:g} m ({why})"
    if not plan:
        return None, Outcome(None, None, 1, f"{where}: {plan.status.value} {plan.message}".strip())
    try:
        traj = refine(plan, **{**WINDOW_REFINE, **ms.refine_options})
        why = f"refine {traj.status.value}: {traj.report.message}"
    except SkyrouteError as exc:  # e.g. an infeasible terminal course: the pursuit fallback still applies
        traj, why = None, f"refine raised {exc}"
    ver = None
    if traj:
        new, msg, ver = accept(ms, traj.waypoints, s_c, t, checker, margin)
        if new is not None and judge is not None and (verdict := judge(new)) is not None:
            new, msg = None, verdict
        if new is not None:
            return new, Outcome(traj.waypoints, s_c, 1, f"{where} + refine {traj.status.value}: {msg}", ver)
        why = f"refined piece rejected: {msg}"
    # Fallback: fly the window plan by pursuit, merging onto the trajectory beyond its rejoin point.
    reference = Polyline.of(np.vstack([q[None, :], plan.waypoints, G.after(s_c)[1:]]))
    s_ref0 = reference.length - (G.length - s_c)
    new, piece, s_merge, n, msg, ver2 = _pursue_and_accept(ms, reference, s_ref0, s_c, q, u, t, checker, margin)
    if new is not None and judge is not None and (verdict := judge(new)) is not None:
        new, msg = None, verdict
    if new is not None:
        return new, Outcome(piece, s_merge, 1 + n, f"{where}; {why}; pursuit of the window plan: {msg}", ver2)
    return None, Outcome(None, None, 1 + n, f"{where}; {why}; pursuit fallback: {msg}", ver2 or ver)


def route_objective(ms: Mission, path: np.ndarray, t: float) -> float:
    """The global cost model's objective of a whole path (flown part and route ahead) in the known world,
    without the clipping at 1 of each normalised term.

    Weights and normaliser are the global plan's, so a pop-up threat of intensity 5 weighs five times one
    of intensity 1, and a route through a threat keeps counting worse the longer it stays there (clipped,
    any two routes through it would tie at 1). ``total + penalty`` with each term ``w_k * raw_k / scale_k``
    (length offset by d_sg; the attack term is its trapezoid).
    """
    world = ms.knowledge.planning_world(t, 0.0, ms.radius, include_avoid=False)
    c = ms.cost
    model = CostModel(world, weights=c.weights, normalizer=c.normalizer, influence=c.influence,
                      sample_spacing=c.sample_spacing)
    b = model.evaluate(path)
    raw = np.array([b.raw[k] for k in TERMS])
    raw[0] -= c.normalizer.d_sg
    norm = raw / c.normalizer.scales()
    norm[-1] = b.normalized["attack"]
    return float(c.weights.as_array() @ norm + b.penalty)


def window_cost(ms: Mission, sub: Scenario) -> CostModel:
    """The window's cost model: the global weights, the window's own length scale, and threats measured
    on the take-off threat scale (``d_sub * I_max`` with the take-off ``I_max``), so that a threat weighs
    in the window as it would in the global plan."""
    base = Normalizer.for_scenario(sub)
    i_max = ms.cost.normalizer.threat_max / ms.cost.normalizer.d_sg
    return CostModel(sub, weights=ms.cost.weights, normalizer=replace(base, threat_max=base.d_sg * i_max))
