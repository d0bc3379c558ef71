"""The ant-colony engine shared by ACO and ACA (Paper A, formulas.md §1.6-1.8).

One colony, two strategy hooks. Ants walk the lattice from start to goal choosing the next node with
probability ``tau_j^alpha * eta_ij^beta`` over the unvisited, usable neighbours (Eq. 15); pheromone
``tau`` lives on nodes. ``heuristic`` gives ``eta`` and is what ACO and ACA differ by; ``update_pheromone``
is the global-update policy (ACS form on the iteration-best and global-best paths, Eq. 17).

Engineering choices (formulas.md §3 leaves them open; DESIGN.md "Global planners"):

* All ants advance together: each step is a handful of numpy operations on ``(n_ants, k)`` arrays;
  next nodes are drawn by inverse transform (cumulative weights against one uniform per ant). Finished
  and stuck ants are parked on a sink node whose weights are all zero, so no array is ever compacted.
* Ants are scored while they walk, from ``Problem.edge_objective`` plus the exact turn objective of
  every heading change and the terminal objective of the final course: the same number
  ``CostModel.evaluate(path).objective`` gives, before the clipping of saturated terms (the quantity
  ``LatticeSearch`` minimises too). The plan's cost is re-evaluated with ``CostModel.evaluate``.
* ``distance="euclidean"`` is Paper A's ``eta_j = 1/d(j, G)`` (Eq. 18). ``"geodesic"`` replaces the
  straight-line distance by the lattice cost-to-go (a reverse Dijkstra from the goal over
  ``edge_objective``, once per problem), which knows about walls and costly zones. Either way ``eta`` is
  made dimensionless as ``r / d`` (``r`` the lattice resolution), i.e. 1 one step from the goal, which is
  the scale ACA's potential-field term is written against.
* ``turn_gain`` makes the step aware of the heading change it would make: the move's turn objective,
  converted to metres at the world's cost per metre, is added to the heuristic's distance,
  ``eta <- 1 / (1/eta + turn_gain * t / (c r))``. 0 gives Paper A's heading-blind rule. The turn term is
  a large part of Paper A's cost, so heading-blind ants need many more iterations to unlearn zigzags.
* Pheromone is dimensionless: a path of objective ``J`` deposits ``Q * J_ref / J`` (Paper A's ``Q/J``
  with ``J`` relative to ``J_ref``, the best objective of the first iteration that reached the goal), so
  ``rho``, ``Q``, ``tau0``, ``tau_min``, ``tau_max`` mean the same on a world whose objective is 0.09 and
  on one whose turn penalties make it 400. ``tau`` starts at ``tau0`` and stays in ``[tau_min, tau_max]``
  (MAX-MIN bounds, Stützle & Hoos 2000, against stagnation).
* Nodes from which the goal cannot be reached are never entered; a walk is capped at
  ``max_steps_factor`` times the fewest lattice steps from start to goal. A goal the lattice does not
  connect to the start returns NO_PATH at once.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from ..plan import Plan, Status, Termination, iterations_to_converge
from ..problem import Problem
from .base import Param, Planner

_TINY = 1e-12  # scipy's csgraph drops explicit zeros: keep zero-cost edges as edges
_HEADING_DECIMALS = 9  # headings (rad) equal to this many decimals share one turn-table entry

COLONY_PARAMS: dict[str, Param] = {
    "n_ants": Param(int, 1, 10_000, 30, doc="ants per iteration"),
    "alpha": Param(float, 0.0, 10.0, 1.0, doc="pheromone exponent"),
    "beta": Param(float, 0.0, 20.0, 4.0, doc="heuristic exponent"),
    "rho": Param(float, 0.0, 1.0, 0.2, closed="right", doc="global evaporation (volatilisation) factor"),
    "xi": Param(float, 0.0, 1.0, 0.1, doc="ACS local-update (pheromone reduction) factor"),
    "Q": Param(float, 0.0, None, 1.0, closed="neither", doc="deposit of a path as good as the reference"),
    "tau0": Param(float, 0.0, None, 1.0, closed="neither", doc="initial pheromone and local-update target"),
    "tau_min": Param(float, 0.0, None, 0.05, closed="neither", doc="lower pheromone bound"),
    "tau_max": Param(float, 0.0, None, 4.0, closed="neither", doc="upper pheromone bound"),
    "turn_gain": Param(float, 0.0, 100.0, 1.0, doc="weight of the move's own turn cost in the step (0: heading-blind)"),
    "distance": Param(str, default="geodesic", doc="distance in eta: euclidean (Paper A) or geodesic (lattice cost-to-go)"),
    "max_steps_factor": Param(float, 1.0, 1000.0, 4.0, doc="walk cap, times the fewest lattice steps start-goal"),
    "max_iterations": Param(int, 0, None, 50, doc="iterations when no Termination is given (K of ACA)"),
}

DISTANCES = ("euclidean", "geodesic")


@dataclass(frozen=True, eq=False)
class ColonyGraph:
    """Lattice arrays in the layout the walk needs, built once per problem (``problem._memo``).

    Row ``n`` is a sink: absent neighbours point to it, and finished or stuck ants are parked on it.

    Attributes
    ----------
    nbr : (n+1, k) int, neighbour per slot (sink where absent).
    edge : (n+1, k) float, additive edge objective (0 where absent: those slots are never drawn).
    heading : (n+1, k) int, heading class of each edge (0: no horizontal extent or absent).
    turn : (h, h) float, turn objective between heading classes (row/column 0 are zeros).
    terminal : (h,) float, terminal objective of arriving with the last horizontal heading class.
    hops : (n,) float, fewest lattice steps to the goal (inf if unreachable).
    dist : (n,) float, straight-line distance to the goal (m).
    togo : (n,) float, lattice cost-to-go over ``edge_objective`` (objective units; inf if unreachable).
    unit : (n+1, k, dim) float, unit direction of each edge.
    per_metre : float, typical objective of one metre of straight flight (converts turns to metres).
    """

    nbr: np.ndarray
    edge: np.ndarray
    heading: np.ndarray
    turn: np.ndarray
    terminal: np.ndarray
    hops: np.ndarray
    dist: np.ndarray
    togo: np.ndarray
    unit: np.ndarray
    per_metre: float

    @classmethod
    def of(cls, problem: Problem) -> ColonyGraph:
        """The (cached) graph of ``problem``."""
        graph = problem._memo.get("colony_graph")
        if graph is None:
            graph = problem._memo["colony_graph"] = cls._build(problem)
        return graph

    @classmethod
    def _build(cls, problem: Problem) -> ColonyGraph:
        lat = problem.lattice
        n, k = lat.mask.shape
        P = lat.points
        src, slot = np.nonzero(lat.mask)
        dst = lat.neighbors[src, slot]
        nbr = np.full((n + 1, k), n, np.int64)
        nbr[src, slot] = dst
        e_obj = problem.edge_objective
        edge = np.zeros((n + 1, k))
        edge[src, slot] = e_obj[src, slot]
        vec = P[dst] - P[src]
        unit = np.zeros((n + 1, k, P.shape[1]))
        unit[src, slot] = vec / np.linalg.norm(vec, axis=1, keepdims=True)

        # Heading classes: the lattice has few distinct horizontal headings, so the turn objective of
        # every pair is tabulated once and a step's turn cost is one lookup.
        horiz = np.linalg.norm(vec[:, :2], axis=1) > 1e-12
        course = np.arctan2(vec[:, 0], vec[:, 1])  # rad clockwise from north, as the cost model's course
        keys, inverse = np.unique(np.round(course[horiz], _HEADING_DECIMALS), return_inverse=True)
        rep = np.zeros(keys.size)
        rep[inverse] = course[horiz]  # an exact representative of each class
        heading = np.zeros((n + 1, k), np.int64)
        heading[src[horiz], slot[horiz]] = inverse + 1
        diff = np.abs((rep[:, None] - rep[None, :] + math.pi) % (2 * math.pi) - math.pi)
        turn = np.zeros((keys.size + 1, keys.size + 1))
        turn[1:, 1:] = problem.turn_objective(diff)
        terminal = np.zeros(keys.size + 1)
        terminal[0] = problem.terminal_objective(np.array([np.nan]))[0]
        terminal[1:] = problem.terminal_objective(np.degrees(rep) % 360.0)

        # Reverse searches from the goal: steps (walk cap, reachability) and cost-to-go (heuristic).
        rev_hops = csr_matrix((np.ones(src.size), (dst, src)), shape=(n, n))
        hops = dijkstra(rev_hops, directed=True, indices=lat.goal, unweighted=True)
        rev_cost = csr_matrix((e_obj[src, slot] + _TINY, (dst, src)), shape=(n, n))
        togo = dijkstra(rev_cost, directed=True, indices=lat.goal)
        dist = np.linalg.norm(P - P[lat.goal], axis=1)
        per_metre = float(np.median(e_obj[src, slot] / lat.edge_length[src, slot])) if src.size else 1.0
        if not (per_metre > 0 and math.isfinite(per_metre)):
            per_metre = 1.0  # all-zero weights: any positive exchange rate keeps the rule well defined
        return cls(nbr, edge, heading, turn, terminal, hops, dist, togo, unit, per_metre)


@dataclass
class Walks:
    """The ants of one iteration: node sequences, objectives, and which reached the goal."""

    paths: np.ndarray  # (n_ants, max_steps + 1) node indices, -1 after the end
    length: np.ndarray  # (n_ants,) number of nodes
    score: np.ndarray  # (n_ants,) objective (inf for ants that did not arrive)
    arrived: np.ndarray  # (n_ants,) bool

    def nodes(self, ant: int) -> np.ndarray:
        return self.paths[ant, : self.length[ant]]


class ColonyPlanner(Planner):
    """Ant colony on the lattice; subclasses choose the heuristic (and may change the pheromone policy).

    ``plan`` runs ``termination`` (default ``Termination(max_iterations=self.max_iterations)``)
    iterations of ``n_ants`` walks, scores them exactly, updates the pheromone, and returns the best
    walk as a Plan whose history holds the best-so-far and mean objective of each iteration.
    """

    PARAMS: ClassVar[dict[str, Param]] = COLONY_PARAMS
    stochastic = True

    def _validate_params(self) -> None:
        super()._validate_params()
        owner = type(self).__name__
        if self.distance not in DISTANCES:
            raise ValueError(f"The 'distance' parameter of {owner} must be one of {list(DISTANCES)}. Got {self.distance!r} instead.")
        if not self.tau_min <= self.tau0 <= self.tau_max:
            raise ValueError(
                f"The pheromone parameters of {owner} must satisfy tau_min <= tau0 <= tau_max. "
                f"Got tau_min={self.tau_min!r}, tau0={self.tau0!r}, tau_max={self.tau_max!r} instead."
            )

    # ---- strategy hooks ---------------------------------------------------------------------

    def heuristic(self, problem: Problem, iteration: int, K: int) -> np.ndarray:
        """Desirability ``eta``: (n,) per node entered, or (n, k) per (node, slot); dimensionless.

        The default is Paper A's Eq. 18, ``eta_j = r / d(j, G)`` with ``d`` the straight-line or the
        lattice (``distance="geodesic"``) distance and ``r`` the resolution. ``iteration`` is 0-based
        and ``K`` the iteration budget.
        """
        return base_eta(problem, self.distance)

    def update_pheromone(self, tau: np.ndarray, best_iter: np.ndarray, j_iter: float,
                         best_global: np.ndarray, j_global: float, j_ref: float) -> None:
        """Global update in place (Eq. 17): evaporate everywhere, deposit on the two best paths.

        ``tau <- (1 - rho) tau + rho * dtau`` with ``dtau_j = Q j_ref / J`` summed over the
        iteration-best and global-best paths through ``j``, then clamped to ``[tau_min, tau_max]``.
        """
        deposit = np.zeros_like(tau)
        deposit[best_iter] += self.Q * j_ref / max(j_iter, _TINY)  # tabu walks visit a node once
        deposit[best_global] += self.Q * j_ref / max(j_global, _TINY)
        tau *= 1.0 - self.rho
        tau += self.rho * deposit
        np.clip(tau, self.tau_min, self.tau_max, out=tau)

    # ---- the search -------------------------------------------------------------------------

    def plan(self, problem: Problem, *, termination: Termination | None = None, seed: int | None = None) -> Plan:
        t0 = time.perf_counter()
        term = (termination or Termination(max_iterations=self.max_iterations)).restart()
        if seed is None:
            seed = int(np.random.SeedSequence().entropy)  # recorded, so the plan can be reproduced
        rng = np.random.default_rng(seed)
        lat = problem.lattice
        dim = problem.scenario.dim
        empty = np.zeros((0, dim))
        if term.done(0):
            return self._result(problem, Status.TIMEOUT, empty, t0, seed, message="zero budget")
        if lat.start == lat.goal:
            return self._result(problem, Status.SUCCESS, lat.points[[lat.start, lat.goal]], t0, seed)
        graph = ColonyGraph.of(problem)
        if not math.isfinite(graph.hops[lat.start]):
            return self._result(problem, Status.NO_PATH, empty, t0, seed,
                                message="the goal is not connected to the start on the lattice "
                                        "(try a finer resolution or check the world)")
        K = term.max_iterations if term.max_iterations is not None else self.max_iterations
        max_steps = int(min(lat.n_nodes, math.ceil(self.max_steps_factor * graph.hops[lat.start])))
        tau = np.full(lat.n_nodes + 1, float(self.tau0))
        tau[-1] = 0.0  # the sink is never attractive
        hist_best: list[float] = []
        hist_mean: list[float] = []
        best_nodes, best_j, j_ref = None, math.inf, None
        iteration = stall = 0
        arrivals_last = 0
        while not term.done(iteration, stall):
            eta = self.heuristic(problem, iteration, K)
            walks = walk(graph, problem, tau, eta, self, rng, max_steps)
            iteration += 1
            arrived = np.flatnonzero(walks.arrived)
            arrivals_last = int(arrived.size)
            if arrived.size:
                ib = int(arrived[np.argmin(walks.score[arrived])])
                j_ib = float(walks.score[ib])
                j_ref = j_ib if j_ref is None else j_ref
                if best_nodes is None or j_ib < best_j - 1e-12 * max(1.0, abs(best_j)):
                    best_nodes, best_j, stall = walks.nodes(ib).copy(), j_ib, 0
                else:
                    stall += 1
                self.update_pheromone(tau[:-1], walks.nodes(ib), j_ib, best_nodes, best_j, j_ref)
                hist_mean.append(float(walks.score[arrived].mean()))
            else:
                stall += 1
                hist_mean.append(math.nan)
            hist_best.append(best_j)
        stats = {"arrivals_last": arrivals_last, "max_steps": max_steps, "distance": self.distance}
        if best_nodes is None:
            status = Status.TIMEOUT if term.timed_out() else Status.NO_PATH
            return self._result(problem, status, empty, t0, seed, hist_best, hist_mean, iteration,
                                message=f"no ant reached the goal in {iteration} iteration(s)", extra=stats)
        stats["search_objective"] = best_j
        stats["nodes"] = best_nodes.tolist()
        return self._result(problem, Status.SUCCESS, lat.points[best_nodes], t0, seed, hist_best, hist_mean,
                            iteration, extra=stats)

    def _result(self, problem, status, path, t0, seed, hist_best=(), hist_mean=(), iterations=0,
                message="", extra=None) -> Plan:
        cost = problem.cost.evaluate(path) if len(path) > 1 else None
        extra = dict(extra or {})
        if cost is not None:
            extra["saturated"] = list(cost.saturated)
        hb = np.asarray(hist_best, float)
        return Plan(status=status, waypoints=path, cost=cost, planner=self.name, scenario_name=problem.scenario.name,
                    seed=seed, history_best=hb, history_mean=np.asarray(hist_mean, float), iterations=iterations,
                    iterations_to_converge=iterations_to_converge(hb) if hb.size else None,
                    wall_time_s=time.perf_counter() - t0, message=message, extra=extra, problem=problem)


def base_eta(problem: Problem, kind: str) -> np.ndarray:
    """Paper A's ``eta_j = r / d(j, G)`` (n,), dimensionless; 0 where the goal is unreachable.

    ``kind="euclidean"``: ``d`` is the straight-line distance (m). ``"geodesic"``: ``d`` is the
    lattice cost-to-go divided by the world's objective per metre, i.e. metres of equivalent flight.
    ``d`` is floored at ``r / 2`` so the goal's own ``eta`` is finite (2).
    """
    key = ("colony_eta", kind)
    eta = problem._memo.get(key)
    if eta is None:
        g = ColonyGraph.of(problem)
        r = problem.lattice.resolution
        d = g.dist if kind == "euclidean" else g.togo / g.per_metre
        eta = np.where(np.isfinite(g.hops), r / np.maximum(d, 0.5 * r), 0.0)
        eta.setflags(write=False)
        problem._memo[key] = eta
    return eta


def walk(graph: ColonyGraph, problem: Problem, tau: np.ndarray, eta: np.ndarray, params: ColonyPlanner,
         rng: np.random.Generator, max_steps: int) -> Walks:
    """One iteration's walks, all ants advancing together; applies the ACS local update to ``tau``.

    ``tau`` is (n+1,) with the sink last; ``eta`` is (n,) or (n, k) (see ``ColonyPlanner.heuristic``).
    """
    lat = problem.lattice
    n, k = lat.mask.shape
    A = params.n_ants
    sink, goal = n, lat.goal
    alpha, beta, xi, tau0 = params.alpha, params.beta, params.xi, params.tau0
    eta_slot = np.zeros((n + 1, k))
    eta_slot[:n] = np.append(eta, 0.0)[graph.nbr[:n]] if eta.ndim == 1 else np.where(lat.mask, eta, 0.0)
    inv_eta = np.divide(1.0, eta_slot, out=np.full_like(eta_slot, np.inf), where=eta_slot > 0)
    # Turn objective -> metres of flight -> units of 1/eta (eta = r / d).
    turn_scale = params.turn_gain / (graph.per_metre * lat.resolution)
    turn_aware = turn_scale > 0
    static = None if turn_aware else eta_slot ** beta

    ar = np.arange(A)
    free = np.ones((A, n + 1), bool)
    free[:, lat.start] = False
    cur = np.full(A, lat.start)
    live = np.ones(A, bool)
    arrived = np.zeros(A, bool)
    score = np.full(A, problem.objective_offset)
    prev_h = np.zeros(A, np.int64)  # heading class of the previous edge (0: none)
    last_h = np.zeros(A, np.int64)  # last edge with horizontal extent, for the final course
    paths = np.full((A, max_steps + 1), -1, np.int64)
    paths[:, 0] = lat.start
    length = np.ones(A, np.int64)
    uniforms = rng.random((max_steps, A))
    for step in range(max_steps):
        nb = graph.nbr[cur]
        hd = graph.heading[cur]
        if turn_aware:
            w = 1.0 / (inv_eta[cur] + turn_scale * graph.turn[prev_h[:, None], hd])
            w **= beta
        else:
            w = static[cur]
        w = w * (tau[nb] if alpha == 1.0 else tau[nb] ** alpha)
        w *= free[ar[:, None], nb]
        cum = np.cumsum(w, axis=1)
        total = cum[:, -1]
        slot = np.minimum((cum <= (uniforms[step] * total)[:, None]).sum(axis=1), k - 1)
        live &= total > 0  # dead end: no unvisited usable neighbour
        nxt = np.where(live, nb[ar, slot], sink)
        h_new = hd[ar, slot]
        score += np.where(live, graph.edge[cur, slot] + graph.turn[prev_h, h_new], 0.0)
        last_h = np.where(live & (h_new > 0), h_new, last_h)
        prev_h = h_new
        free[ar, nxt] = False
        # ACS local update (Eq. 16): the nodes just entered fade towards tau0.
        tau[nxt] = (1.0 - xi) * tau[nxt] + xi * tau0
        tau[sink] = 0.0
        paths[:, step + 1] = np.where(live, nxt, -1)
        length += live
        done = live & (nxt == goal)
        if done.any():
            score[done] += graph.terminal[last_h[done]]
            arrived |= done
            live &= ~done
        if not live.any():
            break
        cur = nxt
    score[~arrived] = np.inf
    return Walks(paths, length, score, arrived)
