"""Multi-route refinement: refine the plan and a few distinct colony routes, keep the cheapest verified one.

Refinement (``refine``) finds a local optimum in the corridor of the route it starts from. The exact
lattice optimum's corridor is not always the one whose refined trajectory is cheapest: a route a few
per cent dearer on the lattice may refine lower (its corridor is wider, or its turns smooth out). The
ant colony's population visits such routes; :func:`refine_best` refines the plan's own route, then
the colony's distinct alternatives (``Plan.alternatives``, distinct by discrete Fréchet distance)
whose discrete cost is close enough to the plan's to have a chance, within a budget of IPOPT
iterations (as many as the plan's own refinement took, by default: a count, not a time, so the result
does not depend on the host's speed), and returns the cheapest refined trajectory (SUCCESS; a fallback only if no route
refined). The plan's own refinement is one of the candidates, so the result is never worse than it
when it succeeded.

Entry point: ``skyroute.refine.multi.refine_best(plan, alternatives=K)`` (``K <= 4`` routes in all).
"""

from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np

from ..core.params import Interval, check_option
from ..core.plan import Plan, Termination
from ..core.planners import make_planner
from ..core.planners.routes import distinct_routes
from .pipeline import refine
from .result import RefineStatus, Trajectory

MAX_ROUTES = 4
SCREEN = 1.25
"""An alternative is refined only when its discrete objective is at most ``SCREEN`` times the plan's
(plus 2% of the objective per metre of straight flight, for worlds whose optimum is near 0): each
refinement is a full NLP solve, and the cheapest lattice routes are tried first."""
COLONY_ITERATIONS = 20
BUDGET = 1.0
"""The alternatives' IPOPT iterations together, as a multiple of the plan's own refinement's. On the colony
suite's 20 random 2D worlds: 0.3 refined at most one alternative per world and none ended cheaper; 1.0
found a cheaper route on 4 (up to 24%) at a median 1.8 x the single route's time; 3.0 on 7 at about the
same median (most worlds have at most two routes within ``SCREEN``)."""
ALT_ROUNDS = 2
"""NLP rounds of an alternative's refinement: for four alternatives on two random 2D worlds, two rounds
reached the full solve's cost in three cases (and 6% above it in the fourth), in less time."""
COLONY_BETA = 2.0
"""The alternatives' colony's heuristic exponent: at the default 4 its ants keep to the optimum's corridor
(0-1 distinct routes within SCREEN on eight random 2D worlds), at 2 they spread (0-3)."""


def candidate_routes(plan: Plan, count: int, *, seed: int = 0, planner: str = "aca") -> list[tuple[float, np.ndarray]]:
    """(discrete objective, waypoints) of up to ``count`` distinct routes, the plan's own first.

    The others are ``plan.alternatives``; a plan without them (``LatticeSearch``) gets them from a
    colony (``planner`` with ``beta = COLONY_BETA``, ``COLONY_ITERATIONS`` iterations, ``seed``) run on the
    plan's problem.
    """
    problem = plan.problem
    own = (plan.cost.objective, np.asarray(plan.waypoints, float))
    alts = list(plan.alternatives)
    if not alts and count > 1:
        colony = make_planner(planner, n_alternatives=count, beta=COLONY_BETA).plan(
            problem, termination=Termination(max_iterations=COLONY_ITERATIONS), seed=seed)
        if colony:
            alts = [colony.waypoints, *colony.alternatives]
    cands = [(problem.cost.evaluate(a).objective, np.asarray(a, float)) for a in alts]
    return distinct_routes(cands, count, problem.lattice.resolution, kept=[own])


def refine_best(plan: Plan, *, alternatives: int = MAX_ROUTES, seed: int = 0, screen: float = SCREEN,
                budget: float = BUDGET, planner: str = "aca", first: Trajectory | None = None, **options) -> Trajectory:
    """The cheapest refinement (SUCCESS) among the plan's route and up to ``alternatives - 1`` distinct others;
    if none refined, the cheapest verified fallback, as ``refine`` would return it.

    ``alternatives``: routes refined at most, the plan's included (1..4; 1 is ``refine(plan)``).
    ``screen``: alternatives whose discrete objective exceeds ``screen`` times the plan's are skipped.
    ``budget``: the alternatives' refinements together take at most ``budget`` times the IPOPT iterations
    of the plan's own refinement (each gets the iterations left as its ``max_iterations`` and at most
    ``ALT_ROUNDS`` NLP rounds), so the whole call costs about ``1 + budget`` single refinements plus the
    colony's run, and the same call returns the same trajectory on any host (a ``time_limit`` in
    ``options`` still bounds each refinement's wall time, and can cut one short on a slow one).
    ``first``: ``refine(plan, **options)`` when the caller has it already (it is not recomputed).
    ``options`` go to every ``refine`` call. The returned trajectory's ``report.extra["multi"]`` lists
    each route's discrete objective, refined cost, status and time, and which was kept (``chosen``, 0
    the plan's own route).
    """
    check_option("refine_best", "alternatives", alternatives, Interval(int, 1, MAX_ROUTES, "both"))
    for name, value, low in (("screen", screen, 1.0), ("budget", budget, 0.0)):
        check_option("refine_best", name, value, Interval(float, low, None, "left"))
    t0 = time.perf_counter()
    best = first if first is not None else refine(plan, **options)
    per_metre = abs(plan.cost.objective) / max(plan.length, 1e-9) if plan else 0.0
    if not plan or alternatives == 1 or plan.problem is None or budget == 0 or plan.cost.objective <= 1e-9:
        return best  # nothing to compare, or the free straight line: no route is cheaper
    routes = candidate_routes(plan, alternatives, seed=seed, planner=planner)
    limit = screen * plan.cost.objective + 0.02 * per_metre * plan.length
    allowance = int(math.floor(budget * max(best.report.iterations, 1)))
    spent = 0
    log = [_entry(routes[0][0], best, best.report.wall_time_s)]
    chosen = 0
    cap = options.get("max_iterations")
    for i, (j, route) in enumerate(routes[1:], start=1):
        left = allowance - spent if cap is None else min(allowance - spent, int(cap))
        if j > limit or left <= 0:
            log.append({"objective": j, "refined": None, "status": "SKIPPED", "iterations": 0, "time_s": 0.0})
            continue
        t = time.perf_counter()
        alt = replace(plan, waypoints=route, cost=plan.problem.cost.evaluate(route), alternatives=())
        traj = refine(alt, **{**options, "max_iterations": left,
                              "max_rounds": min(options.get("max_rounds", ALT_ROUNDS), ALT_ROUNDS)})
        spent += traj.report.iterations
        log.append(_entry(j, traj, time.perf_counter() - t))
        if _better(traj, best):
            best, chosen = traj, i
    best.report.extra["multi"] = {"routes": log, "chosen": chosen, "wall_time_s": time.perf_counter() - t0}
    return best


def _entry(objective: float, traj: Trajectory, seconds: float) -> dict:
    return {"objective": objective, "refined": traj.report.cost_after.total, "status": traj.status.value,
            "iterations": traj.report.iterations, "time_s": seconds}


def _better(a: Trajectory, b: Trajectory) -> bool:
    """``a`` is preferable: a refined trajectory (SUCCESS) where ``b`` is a fallback or unusable, usable
    (verified) where ``b`` is not, or both alike and ``a`` cheaper. A cheaper fallback (an alternative
    whose refinement ran out of budget) does not replace a refined trajectory: the status returned would
    then say the refinement failed when it did not."""
    rank_a, rank_b = (a.status is RefineStatus.SUCCESS, bool(a)), (b.status is RefineStatus.SUCCESS, bool(b))
    if rank_a != rank_b:
        return rank_a > rank_b
    return a.report.cost_after.total < b.report.cost_after.total - 1e-12
