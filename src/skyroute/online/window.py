"""The ``window`` replanning strategy (Paper A's local re-optimisation): the global planner and
``skyroute.refine`` on a sub-scenario round the vehicle and a rejoin point (see ``replan.py``)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from ..core.cost import CostModel
from ..core.lattice import default_resolution
from ..core.plan import Termination
from ..core.planners import make_planner
from ..core.polyline import course_deg_of
from ..core.problem import Problem
from ..core.scenario import Bounds, Goal, Scenario, Start
from ..core.terms import TERMS, Normalizer
from ..errors import SkyrouteError
from .follow import Polyline
from .knowledge import HazardChecker, derive
from .mission import (
    Mission,
    Outcome,
    accept,
    effective_margin,
    pursue_and_accept,
    route_times,
    seed_for,
)

WINDOW_REFINE = {"n_waypoints": 24, "ipopt_options": {"max_iter": 100}, "time_limit": 2.0}
"""``refine`` options of window pieces unless ``fly(refine_options=...)`` overrides them: a piece is a
fraction of the mission, and an IPOPT run capped at 100 iterations keeps a replan under a second (an
unconverged but verified iterate is still a SUCCESS; an unverified one falls back to pursuit)."""

_WINDOW_NODES = 1500  # lattice nodes a window aims at: coarse enough to replan in well under a second
_WINDOW_TRIES = 3  # rejoin candidates a window replan tries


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
    checker.unsafe_segments(route, route_times(route, t, ms.speed))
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
        position=tuple(float(x) for x in g), attack_course_deg=course_deg_of(G.direction(s_c)),
        attack_tolerance_deg=0.5 * s.vehicle.max_turn_deg)  # half the turn limit: room for the NLP
    gap = float(np.linalg.norm(g - q))
    known = ms.knowledge.planning_world(t, 3.0 * gap / ms.speed, ms.radius + margin, extra={
        "start": Start(position=tuple(float(x) for x in q), course_deg=course_deg_of(u)), "goal": goal})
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
    new, piece, s_merge, n, msg, ver2 = pursue_and_accept(ms, reference, s_ref0, s_c, q, u, t, checker, margin)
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
