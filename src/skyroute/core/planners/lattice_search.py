"""Exact search on the lattice: the reference optimum the colonies are measured against."""

from __future__ import annotations

import time

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from ..cost import _angle_between
from ..plan import Plan, Status, Termination
from ..problem import Problem
from .base import Param, Planner, register

_TINY = 1e-12  # scipy's csgraph drops explicit zeros: keep zero-cost transitions as edges


@register
class LatticeSearch(Planner):
    """Dijkstra over (node, incoming edge) states, so turn and terminal terms are exact on the lattice.

    The objective is the CostModel's ``total + penalty`` before the clipping of saturated terms (the
    plan's ``extra['saturated']`` lists any term whose normalisation clipped, where the optimum is exact
    only for the unclipped sum). Where the direction-augmented graph would exceed ``max_transitions``,
    it runs node Dijkstra on the per-edge terms only and says so in ``extra['exact'] = False``.
    A path ends at its first arrival at the goal; a final vertical run onto the goal is scored, like
    the CostModel does, by the course of the last segment with horizontal extent.
    """

    name = "lattice"
    PARAMS = {
        "max_transitions": Param(int, 1, None, 25_000_000, doc="largest edge-to-edge graph searched exactly"),
    }

    def plan(self, problem: Problem, *, termination: Termination | None = None, seed: int | None = None) -> Plan:
        t0 = time.perf_counter()
        term = (termination or Termination(max_iterations=None)).restart()
        if term.max_iterations == 0 or (term.time_limit_s is not None and term.time_limit_s <= 0):
            return _plan(problem, Status.TIMEOUT, np.zeros((0, problem.scenario.dim)), t0, "zero budget")
        lat = problem.lattice
        n, k = lat.mask.shape
        src, slot = np.nonzero(lat.mask)
        n_trans = int(lat.mask[lat.neighbors[src, slot]].sum())
        exact = n_trans <= self.max_transitions
        nodes, objective = (_edge_state_search if exact else _node_search)(problem)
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


def _edge_state_search(problem: Problem):
    """Dijkstra on the line graph: a state is a directed edge (u -> v), id = u * k + slot."""
    lat = problem.lattice
    n, k = lat.mask.shape
    P = lat.points
    e_obj = problem.edge_objective  # (n, k)
    src, slot = np.nonzero(lat.mask)
    dst = lat.neighbors[src, slot]
    eid = src * k + slot
    # Transitions e=(u->v) -> e'=(v->w) for every usable slot of v.
    # A path ends at its first arrival at the goal (as an ant's walk does): no transition leaves an
    # edge into the goal.
    nxt_slot = np.nonzero(lat.mask[dst] & (dst != lat.goal)[:, None])  # rows index into edges, cols = slot'
    e_from = eid[nxt_slot[0]]
    v = dst[nxt_slot[0]]
    e_to = v * k + nxt_slot[1]
    w = lat.neighbors[v, nxt_slot[1]]
    d_in = P[v] - P[src[nxt_slot[0]]]
    d_out = P[w] - P[v]
    theta = _angle_between(d_in[:, :2], d_out[:, :2])
    weight = problem.turn_objective(theta) + e_obj[v, nxt_slot[1]]
    S = n * k  # super source
    T = n * k + 1  # super sink
    s_slots = np.flatnonzero(lat.mask[lat.start])
    rows = [e_from, np.full(s_slots.size, S)]
    cols = [e_to, lat.start * k + s_slots]
    vals = [weight, e_obj[lat.start, s_slots]]
    # Terminal transitions. The attack term scores the course of the path's last segment *with
    # horizontal extent* (CostModel.final_course), which a vertical edge into the goal does not have.
    # So when an attack course is required, a path that finishes with a vertical run up or down the
    # goal's column enters T from its last non-vertical edge, with the run's (unique) cost added.
    attack = problem.scenario.goal.attack_course_deg is not None
    run_cost, run_next = _goal_column(problem) if attack else ({lat.goal: 0.0}, {})
    d_last = P[dst] - P[src]
    horiz = np.linalg.norm(d_last[:, :2], axis=1) > 1e-12
    if len(run_cost) > 1:  # a vertical edge never ends a path: the run's shortcut does
        ends = np.isin(dst, np.fromiter(run_cost, dtype=np.int64)) & horiz
    else:
        ends = dst == lat.goal
    if ends.any():
        course = np.degrees(np.arctan2(d_last[ends, 0], d_last[ends, 1])) % 360.0
        course = np.where(horiz[ends], course, np.nan)
        rows.append(eid[ends])
        cols.append(np.full(int(ends.sum()), T))
        vals.append(problem.terminal_objective(course) + np.array([run_cost[int(v)] for v in dst[ends]]))
    if lat.start in run_cost and lat.start != lat.goal and len(run_cost) > 1:  # straight up or down: no course
        rows.append(np.array([S]))
        cols.append(np.array([T]))
        vals.append(np.array([run_cost[lat.start]]))
    rows, cols, vals = (np.concatenate(x) for x in (rows, cols, vals))
    if lat.start == lat.goal:
        return np.array([lat.start, lat.goal]), 0.0
    G = csr_matrix((vals + _TINY, (rows, cols)), shape=(n * k + 2, n * k + 2))
    dist, pred = dijkstra(G, directed=True, indices=S, return_predecessors=True)
    if not np.isfinite(dist[T]):
        return None, np.inf
    chain = []
    cur = pred[T]
    while cur != S and cur >= 0:
        chain.append(cur)
        cur = pred[cur]
    chain = chain[::-1]
    nodes = [int(chain[0] // k)] + [int(lat.neighbors[c // k, c % k]) for c in chain] if chain else [lat.start]
    while nodes[-1] != lat.goal:  # the vertical run up or down the goal's column
        nodes.append(run_next[nodes[-1]])
    return np.asarray(nodes), float(dist[T] - _TINY * (len(chain) + 1) + problem.objective_offset)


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
    G = csr_matrix((problem.edge_objective[src, slot] + _TINY, (src, dst)), shape=(n, n))
    dist, pred = dijkstra(G, directed=True, indices=lat.start, return_predecessors=True)
    if not np.isfinite(dist[lat.goal]):
        return None, np.inf
    nodes = [lat.goal]
    while nodes[-1] != lat.start:
        nodes.append(int(pred[nodes[-1]]))
    return np.asarray(nodes[::-1]), float(dist[lat.goal] + problem.objective_offset)
