"""Replanning in flight: where to rejoin, the two strategies, and the test every piece must pass.

This module is the ``local`` strategy; ``mission.py`` holds what both share (rejoin points, ``accept``,
pursuit) and ``window.py`` the ``window`` strategy.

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

import numpy as np

from ..core.collision import CollisionWorld
from ..core.local import Bug2, PotentialField, PotentialFieldBug2, simulate
from ..core.plan import Termination
from ..core.planners import REGISTRY
from ..core.polyline import arc_length
from ..core.polyline import course_deg_of as course_deg  # noqa: F401 - the scalar course, by its name here before the split
from ..core.scenario import Goal, Start
from ..refine.resample import prune
from .follow import Polyline
from .knowledge import HazardChecker, segments_clear
from .mission import Mission as Mission
from .mission import Outcome as Outcome
from .mission import accept as accept
from .mission import effective_margin as effective_margin
from .mission import pursue_and_accept
from .mission import rejoin_candidates as rejoin_candidates
from .mission import roomy as roomy
from .mission import seed_for as seed_for
from .window import WINDOW_REFINE as WINDOW_REFINE
from .window import route_objective as route_objective
from .window import window as window
from .window import window_box as window_box
from .window import window_cost as window_cost
from .window import window_resolution as window_resolution

_LOCAL_TRIES = 4  # (detour point, rejoin candidate) pairs a local replan tries


def default_local_planner(step: float, margin: float) -> PotentialFieldBug2:
    """APF+Bug2 scaled to the flight: steps of ``2 * step`` (m), walls followed and repelling within
    ``max(8 * step, 2 * margin)`` of the margin-inflated bodies."""
    s = 2.0 * step
    wall = max(4.0 * s, 2.0 * margin)
    return PotentialFieldBug2(apf=PotentialField(step=s, rho0=wall), bug2=Bug2(step=s, wall_distance=wall))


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
            route, piece, s_merge, n, msg, ver = pursue_and_accept(ms, reference, s_ref0, cands[c], q, u, t,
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


