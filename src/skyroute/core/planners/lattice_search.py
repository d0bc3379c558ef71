"""Exact search on the lattice: the reference optimum the colonies are measured against."""

from __future__ import annotations

import time

import numpy as np

from ..params import Param
from ..plan import Plan, Status, Termination
from ..problem import Problem
from .base import Planner, register
from .colony_model import ColonyGraph

_TINY = 1e-12  # scipy's csgraph drops explicit zeros: keep zero-cost transitions as edges


@register
class LatticeSearch(Planner):
    """Dijkstra over (node, incoming heading) states, so turn and terminal terms are exact on the lattice.

    The objective is the CostModel's ``total + penalty`` before the clipping of saturated terms (the
    plan's ``extra['saturated']`` lists any term whose normalisation clipped, where the optimum is exact
    only for the unclipped sum). Where the direction-augmented graph would exceed ``max_transitions``,
    it runs node Dijkstra on the per-edge terms only and says so in ``extra['exact'] = False``.
    A path ends at its first arrival at the goal; a final vertical run onto the goal is scored, like
    the CostModel does, by the course of the last segment with horizontal extent; the first edge is
    charged its turn from ``start.course_deg`` beyond the turn limit, as the CostModel charges it.
    """

    name = "lattice"
    PARAMS = {
        "max_transitions": Param(int, 1, None, 25_000_000, doc="largest (node, heading) graph searched exactly"),
    }

    def plan(self, problem: Problem, *, termination: Termination | None = None, seed: int | None = None) -> Plan:
        t0 = time.perf_counter()
        term = (termination or Termination(max_iterations=None)).restart()
        if term.max_iterations == 0 or (term.time_limit_s is not None and term.time_limit_s <= 0):
            return _plan(problem, Status.TIMEOUT, np.zeros((0, problem.scenario.dim)), t0, "zero budget")
        lat = problem.lattice
        if lat.start == lat.goal:
            return _plan(problem, Status.SUCCESS, lat.points[[lat.start, lat.goal]], t0, "", extra={
                "exact": True, "search_objective": 0.0, "transitions": 0, "lattice_nodes": lat.n_nodes,
                "resolution": lat.resolution})
        nodes, objective, n_trans = _heading_state_search(problem, self.max_transitions)
        exact = n_trans <= self.max_transitions
        if not exact:
            nodes, objective = _node_search(problem)
        if nodes is None:
            return _plan(problem, Status.NO_PATH, np.zeros((0, problem.scenario.dim)), t0,
                         "the goal is not reachable on the lattice (try a finer resolution or check the world)")
        path = lat.points[nodes]
        plan = _plan(problem, Status.SUCCESS, path, t0, "", extra={
            "exact": exact, "search_objective": objective, "transitions": n_trans, "lattice_nodes": lat.n_nodes,
            "resolution": lat.resolution,
        })
        return plan


def _plan(problem: Problem, status: Status, path: np.ndarray, t0: float, message: str, extra=None) -> Plan:
    cost = problem.cost.evaluate(path) if len(path) > 1 else None
    extra = dict(extra or {})
    if cost is not None:
        extra["saturated"] = list(cost.saturated)
    return Plan(status=status, waypoints=path, cost=cost, planner="lattice", scenario_name=problem.scenario.name,
                wall_time_s=time.perf_counter() - t0, message=message, extra=extra, problem=problem)


def _heading_state_search(problem: Problem, max_transitions: int):
    """Dijkstra over (node, heading class) states: the turn objective depends only on the horizontal
    headings of consecutive edges, so a state need not remember which edge it arrived by (the line
    graph's states collapse onto these, with the same costs and a quarter or less of the transitions).

    State ``node * H + h``: at ``node`` having arrived along an edge of heading class ``h`` (0: the
    start, or a vertical edge, after which the next turn costs 0 as in the CostModel). Heading classes
    and their turn, terminal and initial (start course) tables are the colonies' (:class:`ColonyGraph`). Returns ``(nodes,
    objective, transitions)``; nodes None when the goal is unreachable or the graph would have more
    than ``max_transitions`` transitions (it is then not built).
    """
    lat = problem.lattice
    g = ColonyGraph.of(problem)
    n1, k = g.nbr.shape
    n = n1 - 1
    H = g.turn.shape[0]
    usable = g.nbr[:n] < n
    src, slot = np.nonzero(usable)
    states = np.unique(np.append(g.nbr[src, slot] * H + g.heading[src, slot], lat.start * H))
    # A path ends at its first arrival at the goal (as an ant's walk does): goal states are not expanded.
    node, prev = np.divmod(states, H)
    expand = node != lat.goal
    n_trans = int(usable.sum(1)[node[expand]].sum())
    if n_trans > max_transitions:
        return None, np.inf, n_trans
    s_idx, s_slot = np.nonzero(usable[node[expand]])
    flat = node[expand][s_idx] * k + s_slot
    hs = g.heading.ravel()[flat]
    frm = states[expand][s_idx]
    to = g.nbr.ravel()[flat] * H + hs
    w = g.edge.ravel()[flat] + g.turn[prev[expand][s_idx], hs]
    w += np.where(frm == lat.start * H, g.initial[hs], 0.0)  # leaving the start: the turn from its course
    # Terminal transitions. The attack term scores the course of the path's last segment *with
    # horizontal extent* (CostModel.final_course), which a vertical edge into the goal does not have.
    # So when an attack course is required, a path that finishes with a vertical run up or down the
    # goal's column ends at the run's first node, from a horizontal heading, with the run's cost added.
    attack = problem.scenario.goal.attack_course_deg is not None
    run_cost, run_next = _goal_column(problem) if attack else ({lat.goal: 0.0}, {})
    column = np.fromiter(run_cost, dtype=np.int64)
    ends = np.isin(node, column) & ((prev != 0) | (len(run_cost) == 1))
    end_cost = g.terminal[prev[ends]] + np.array([run_cost[int(v)] for v in node[ends]])
    T = n1 * H
    rows, cols, vals = [frm, states[ends]], [to, np.full(int(ends.sum()), T)], [w, end_cost]
    if lat.start in run_cost and len(run_cost) > 1:  # straight up or down the goal's column: no course
        rows.append(np.array([lat.start * H]))
        cols.append(np.array([T]))
        vals.append(np.array([run_cost[lat.start]]))
    rows, cols, vals = (np.concatenate(x) for x in (rows, cols, vals))
    from scipy.sparse import csr_matrix  # here, not at import: `skyroute validate` needs no scipy
    from scipy.sparse.csgraph import dijkstra
    G = csr_matrix((vals + _TINY, (rows, cols)), shape=(T + 1, T + 1))
    dist, pred = dijkstra(G, directed=True, indices=lat.start * H, return_predecessors=True)
    if not np.isfinite(dist[T]):
        return None, np.inf, n_trans
    chain = [int(pred[T])]
    while chain[-1] != lat.start * H:
        chain.append(int(pred[chain[-1]]))
    nodes = [c // H for c in reversed(chain)]
    while nodes[-1] != lat.goal:  # the vertical run up or down the goal's column
        nodes.append(run_next[nodes[-1]])
    return np.asarray(nodes), float(dist[T] - _TINY * len(chain) + problem.objective_offset), n_trans


def _goal_column(problem: Problem) -> tuple[dict[int, float], dict[int, int]]:
    """Nodes joined to the goal by a run of vertical edges: objective of the run to the goal, next node."""
    lat = problem.lattice
    P, e_obj = lat.points, problem.edge_objective
    cost, nxt = {lat.goal: 0.0}, {}
    for sign in (1.0, -1.0):  # the run from above, then from below
        cur = lat.goal
        for _ in range(lat.n_nodes):
            slots = np.flatnonzero(lat.mask[cur])
            nb = lat.neighbors[cur, slots]
            d = P[nb] - P[cur]
            up = slots[(np.abs(d[:, 0]) <= 1e-12) & (np.abs(d[:, 1]) <= 1e-12) & (sign * d[:, 2] > 0)] if P.shape[1] == 3 else []
            if len(up) == 0:
                break
            prev = int(lat.neighbors[cur, up[0]])
            back = np.flatnonzero(lat.mask[prev] & (lat.neighbors[prev] == cur))
            if back.size == 0 or prev in cost:
                break
            cost[prev] = cost[cur] + float(e_obj[prev, back[0]])  # vertical-to-vertical turns cost 0
            nxt[prev] = cur
            cur = prev
    return cost, nxt


def _node_search(problem: Problem):
    """Node Dijkstra on the additive per-edge objective (turn and terminal terms not optimised)."""
    lat = problem.lattice
    n, k = lat.mask.shape
    src, slot = np.nonzero(lat.mask)
    dst = lat.neighbors[src, slot]
    from scipy.sparse import csr_matrix  # here, not at import: `skyroute validate` needs no scipy
    from scipy.sparse.csgraph import dijkstra
    G = csr_matrix((problem.edge_objective[src, slot] + _TINY, (src, dst)), shape=(n, n))
    dist, pred = dijkstra(G, directed=True, indices=lat.start, return_predecessors=True)
    if not np.isfinite(dist[lat.goal]):
        return None, np.inf
    nodes = [lat.goal]
    while nodes[-1] != lat.start:
        nodes.append(int(pred[nodes[-1]]))
    return np.asarray(nodes[::-1]), float(dist[lat.goal] + problem.objective_offset)
