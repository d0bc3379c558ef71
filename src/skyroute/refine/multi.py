"""Multi-route refinement: refine the plan and a few distinct colony routes, keep the cheapest verified one.

Refinement (``refine``) finds a local optimum in the corridor of the route it starts from. The exact
lattice optimum's corridor is not always the one whose refined trajectory is cheapest: a route a few
per cent dearer on the lattice may refine lower (its corridor is wider, or its turns smooth out). The
ant colony's population visits such routes; :func:`refine_best` refines the plan's own route, then
the colony's distinct alternatives (``Plan.alternatives``, distinct by discrete Fréchet distance)
whose discrete cost is close enough to the plan's to have a chance, and returns the cheapest
trajectory that verifies. The first route is the plan's, so the result is never worse than
``refine(plan)`` under the same options.

Entry point: ``skyroute.refine.multi.refine_best(plan, alternatives=K)`` (``K <= 4`` routes in all).
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from ..core.plan import Plan, Termination
from ..core.planners import make_planner
from ..core.planners.routes import distinct_routes
from .pipeline import Trajectory, refine

MAX_ROUTES = 4
SCREEN = 1.25
"""An alternative is refined only when its discrete objective is at most ``SCREEN`` times the plan's
(plus 2% of the objective per metre of straight flight, for worlds whose optimum is near 0): dearer
routes have not refined lower on the random 2D suite, and each refinement costs a full NLP solve."""
COLONY_ITERATIONS = 50


def candidate_routes(plan: Plan, count: int, *, seed: int = 0, planner: str = "aca") -> list[tuple[float, np.ndarray]]:
    """(discrete objective, waypoints) of up to ``count`` distinct routes, the plan's own first.

    The others are ``plan.alternatives``; a plan without them (``LatticeSearch``) gets them from a
    colony (``planner``, default parameters, 50 iterations, ``seed``) run on the plan's problem.
    """
    problem = plan.problem
    own = (plan.cost.objective, np.asarray(plan.waypoints, float))
    alts = list(plan.alternatives)
    if not alts and count > 1:
        colony = make_planner(planner, n_alternatives=count).plan(
            problem, termination=Termination(max_iterations=COLONY_ITERATIONS), seed=seed)
        if colony:
            alts = [colony.waypoints, *colony.alternatives]
    cands = [(problem.cost.evaluate(a).objective, np.asarray(a, float)) for a in alts]
    return distinct_routes(cands, count, problem.lattice.resolution, kept=[own])


def refine_best(plan: Plan, *, alternatives: int = MAX_ROUTES, seed: int = 0, screen: float = SCREEN,
                planner: str = "aca", **options) -> Trajectory:
    """The cheapest verified refinement among the plan's route and up to ``alternatives - 1`` distinct others.

    ``alternatives``: routes refined at most, the plan's included (1..4; 1 is ``refine(plan)``).
    ``screen``: alternatives whose discrete objective exceeds ``screen`` times the plan's are skipped.
    ``options`` go to every ``refine`` call. The returned trajectory's ``report.extra["multi"]`` lists
    each route's discrete objective, refined cost, status and time, and which was kept (``chosen``, 0
    the plan's own route).
    """
    if isinstance(alternatives, bool) or not isinstance(alternatives, int) or not 1 <= alternatives <= MAX_ROUTES:
        raise ValueError(f"The 'alternatives' parameter of refine_best must be an int in the range [1, {MAX_ROUTES}]. "
                         f"Got {alternatives!r} instead.")
    if not (isinstance(screen, int | float) and screen >= 1.0):
        raise ValueError(f"The 'screen' parameter of refine_best must be a float in the range [1, inf). Got {screen!r} instead.")
    t0 = time.perf_counter()
    best = refine(plan, **options)
    if not plan or alternatives == 1 or plan.problem is None:
        return best
    routes = candidate_routes(plan, alternatives, seed=seed, planner=planner)
    per_metre = abs(plan.cost.objective) / max(plan.length, 1e-9)
    limit = screen * plan.cost.objective + 0.02 * per_metre * plan.length
    log = [_entry(routes[0][0], best, 0.0)]
    chosen = 0
    for i, (j, route) in enumerate(routes[1:], start=1):
        if j > limit:
            log.append({"objective": j, "refined": None, "status": "SKIPPED", "time_s": 0.0})
            continue
        t = time.perf_counter()
        traj = refine(replace(plan, waypoints=route, cost=plan.problem.cost.evaluate(route), alternatives=()), **options)
        log.append(_entry(j, traj, time.perf_counter() - t))
        if _better(traj, best):
            best, chosen = traj, i
    best.report.extra["multi"] = {"routes": log, "chosen": chosen, "wall_time_s": time.perf_counter() - t0}
    return best


def _entry(objective: float, traj: Trajectory, seconds: float) -> dict:
    return {"objective": objective, "refined": traj.report.cost_after.total, "status": traj.status.value, "time_s": seconds}


def _better(a: Trajectory, b: Trajectory) -> bool:
    """``a`` is preferable: usable (verified) where ``b`` is not, or both alike and ``a`` cheaper."""
    ok_a, ok_b = bool(a), bool(b)
    if ok_a != ok_b:
        return ok_a
    return a.report.cost_after.total < b.report.cost_after.total - 1e-12
