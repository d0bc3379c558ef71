"""The ant-colony engine shared by ACO and ACA (Paper A, formulas.md §1.6-1.8).

One colony, two strategy hooks. Ants walk the lattice from start to goal choosing the next node with
probability ``tau_j^alpha * eta_ij^beta`` over the unvisited, usable neighbours (Eq. 15); pheromone
``tau`` lives on nodes. ``heuristic`` gives ``eta`` and is what ACO and ACA differ by; ``update_pheromone``
is the global-update policy (ACS form on the iteration-best and global-best paths, Eq. 17).

Engineering choices (formulas.md §3 leaves them open; DESIGN.md "Global planners"):

* All ants advance together: each step is a few dozen numpy operations on ``(n_ants, k)`` arrays, and
  the next nodes of all ants are drawn at once by an exponential race (``argmin E / w`` with
  ``E ~ Exp(1)``, which picks each slot with probability ``w / sum(w)``). Ants that arrive or get stuck
  (no unvisited usable neighbour: dropped, never backtracked) keep stepping with ``live = False``, which
  is cheaper than compacting arrays. On small lattices ``(1/eta + turn)^beta`` and the score increment
  are tabulated per (node, previous heading, slot), so a step's desirability is one lookup.
* Ants are scored while they walk, from ``Problem.edge_objective`` plus the exact turn objective of
  every heading change and the terminal objective of the final course: the same number
  ``CostModel.evaluate(path).objective`` gives, before the clipping of saturated terms (the quantity
  ``LatticeSearch`` minimises too). The plan's cost is re-evaluated with ``CostModel.evaluate``.
* ``distance="euclidean"`` is Paper A's ``eta_j = r / d(j, G)`` (Eq. 18, made dimensionless by the
  lattice resolution ``r``). ``"geodesic"`` (default) measures a move by its reduced cost against the
  lattice cost-to-go ``h`` (a reverse Dijkstra from the goal over ``edge_objective``, once per problem):
  ``eta_ij = r / (r + x_ij)``, ``x_ij`` the metres of equivalent flight the move wastes over the
  cheapest continuation. ``1/d`` barely separates neighbours far from the goal (their distances differ
  by one step in thirty), which is the weakness Paper A's field term patches; the reduced cost separates
  them everywhere and knows about walls and costly zones. See :func:`base_eta`.
* ``turn_gain`` makes the step aware of the heading change it would make: the move's turn objective,
  converted to metres at the world's objective per metre ``c``, is added to the distance in ``eta``,
  ``1/eta <- 1/eta + turn_gain * t / (c r)``. 0 gives Paper A's heading-blind rule. Turns are a large
  part of Paper A's cost (a 45 deg turn weighs as much as about 7 m of extra flight on paper_2d), and
  heading-blind ants spend their iterations unlearning zigzags.
* Pheromone is dimensionless: a path of objective ``J`` deposits ``Q * J_ref / J`` (Paper A's ``Q/J``
  with ``J`` relative to ``J_ref``, the best objective of the first iteration that reached the goal), so
  ``rho``, ``Q``, ``tau0``, ``tau_min``, ``tau_max`` mean the same on a world whose objective is 0.09 and
  on one whose turn penalties make it 400. ``tau`` starts at ``tau0`` and stays in ``[tau_min, tau_max]``
  (MAX-MIN bounds, Stützle & Hoos 2000, against stagnation).
* ACS local update (Eq. 16) once per ant and node it passed, after the iteration's walks (the ants
  move simultaneously, so "as it passes" would only change which of them see it).
* Branch and bound: once a best path exists, a walk whose objective so far plus the cost-to-go lower
  bound exceeds it is abandoned (checked every second step): it cannot become the best path (at most a
  worse iteration-best). This keeps an iteration as long as its best walk, not its worst; the
  history's mean is over the ants that arrived.
* MAX-MIN trail reinitialisation: after ``restart_after`` iterations without improvement ``tau`` is
  reset to ``tau0`` (the best path is kept), so a colony that has locked onto one route explores again.
* Nodes from which the goal cannot be reached are never entered; a walk is capped at
  ``max_steps_factor`` times the fewest lattice steps from start to goal. A goal the lattice does not
  connect to the start returns NO_PATH at once; if no ant arrives within the budget, NO_PATH (or
  TIMEOUT when the time limit ended the run).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from ..plan import Plan, Status, Termination, iterations_to_converge
from ..problem import Problem
from .base import Param, Planner

_TINY = 1e-12  # scipy's csgraph drops explicit zeros: keep zero-cost edges as edges
_TABLE_MAX = 2_000_000  # largest (node, previous heading, slot) table the walk tabulates (entries)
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
    "turn_gain": Param(float, 0.0, 100.0, 0.15, doc="weight of the move's own turn cost in the step (0: heading-blind)"),
    "distance": Param(str, default="geodesic", doc="distance in eta: euclidean (Paper A) or geodesic (lattice cost-to-go)"),
    "max_steps_factor": Param(float, 1.0, 1000.0, 4.0, doc="walk cap, times the fewest lattice steps start-goal"),
    "max_iterations": Param(int, 0, None, 50, doc="iterations when no Termination is given (K of ACA)"),
    "restart_after": Param(int, 0, None, 10, doc="iterations without improvement before tau is reset to tau0 (0: never)"),
}

DISTANCES = ("euclidean", "geodesic")


@dataclass(frozen=True, eq=False)
class ColonyGraph:
    """Lattice arrays in the layout the walk needs, built once per problem (``problem._memo``).

    Row ``n`` is a sink: absent neighbours point to it, and its own slots are all absent.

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
    _cache: dict = field(default_factory=dict, repr=False)

    @classmethod
    def of(cls, problem: Problem) -> ColonyGraph:
        """The (cached) graph of ``problem``."""
        graph = problem._memo.get("colony_graph")
        if graph is None:
            graph = problem._memo["colony_graph"] = cls._build(problem)
        return graph

    def lookup(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Flat tables per (node, previous heading, slot) for the walk's fast path, built once.

        Returns the neighbour, the table row it leads to (``(neighbour * H + heading) * k``) and the
        score increment (edge objective plus the turn objective from the previous heading).
        """
        if "lookup" not in self._cache:
            n1, k = self.nbr.shape
            H = self.turn.shape[0]
            shape = (n1, H, k)
            nbr3 = np.broadcast_to(self.nbr[:, None, :], shape)
            next_row = (nbr3 * H + self.heading[:, None, :]) * k
            gain = self.edge[:, None, :] + self.turn[:, self.heading].transpose(1, 0, 2)
            self._cache["lookup"] = (nbr3.ravel(), next_row.ravel(), gain.ravel())
        return self._cache["lookup"]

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

    ``plan`` runs ``termination`` (default, and when it sets no limit at all,
    ``Termination(max_iterations=self.max_iterations)``) iterations of ``n_ants`` walks, scores them exactly, updates the pheromone, and returns the best
    walk as a Plan: ``history_best`` is the best-so-far objective after each iteration (inf before the
    first arrival), ``history_mean`` the mean objective of the ants that arrived (NaN if none), both
    the additive objective the search minimises (``CostModel.evaluate(path).objective`` unless a term
    saturates; the plan's ``cost`` is the evaluated one). ``extra`` holds ``search_objective``, the
    lattice ``nodes``, ``max_steps`` and ``arrivals_last``. ``seed=None`` draws a seed and records it.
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

        The default is :func:`base_eta` for ``self.distance`` (Paper A's Eq. 18 for ``"euclidean"``).
        ``iteration`` is 0-based and ``K`` the iteration budget. Return the same array object when
        nothing changed: the engine then reuses its inverse.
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
        term = termination if termination is not None else Termination(max_iterations=self.max_iterations)
        if term.max_iterations is None and term.stall_iterations is None and term.time_limit_s is None:
            term = Termination(max_iterations=self.max_iterations)  # never an unbounded loop
        term = term.restart()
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
        tau = np.full(lat.n_nodes + 1, float(self.tau0))  # the last entry is the sink's (never drawn)
        hist_best: list[float] = []
        hist_mean: list[float] = []
        best_nodes, best_j, j_ref = None, math.inf, None
        iteration = stall = 0
        arrivals_last = since = restarts = 0
        eta = inv_eta = weights = None
        while not term.done(iteration, stall):
            new_eta = self.heuristic(problem, iteration, K)
            if new_eta is not eta:  # a static heuristic is inverted and tabulated once
                eta, inv_eta = new_eta, inverse_eta(graph, new_eta)
                # A heuristic that changes every iteration (ACA's) pays for its table each time: worth
                # it only when the table is small next to the work of the steps it saves.
                rows = graph.nbr.shape[0] * graph.turn.shape[0]
                tabulate = iteration == 0 or rows <= 2 * max_steps * self.n_ants
                weights = step_weights(graph, inv_eta, self, lat.resolution) if tabulate else None
            walks = walk(graph, problem, tau, inv_eta, self, rng, max_steps, best_j, weights)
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
            since = 0 if stall == 0 else since + 1
            if self.restart_after and since >= self.restart_after:
                tau[:] = self.tau0  # MMAS trail reinitialisation: the colony has stagnated; the best path is kept
                since = 0
                restarts += 1
        stats = {"arrivals_last": arrivals_last, "restarts": restarts, "max_steps": max_steps, "distance": self.distance}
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
    """Dimensionless move desirability before pheromone and turns: (n,) or (n, k); 0 where the goal is unreachable.

    ``kind="euclidean"``: Paper A's Eq. 18, ``eta_j = r / d(j, G)`` (n,), ``d`` the straight-line
    distance floored at ``r / 2`` so the goal's own ``eta`` is finite. ``"geodesic"``: per (node,
    slot), ``eta_ij = r / (r + x_ij)`` with ``x_ij = (e_ij + h_j - h_i) / c`` the move's reduced
    cost in metres: ``e_ij`` its edge objective, ``h`` the lattice cost-to-go, ``c`` the objective per
    metre. A move on a cheapest route has ``x = 0`` and ``eta = 1``; one that wastes a lattice step's
    worth of cost has ``eta = 1/2``. Unlike ``1/d``, this separates good from bad moves as sharply far
    from the goal as near it, and it sees walls and costly zones.
    """
    key = ("colony_eta", kind)
    eta = problem._memo.get(key)
    if eta is None:
        g = ColonyGraph.of(problem)
        r = problem.lattice.resolution
        n = problem.lattice.n_nodes
        if kind == "euclidean":
            eta = np.where(np.isfinite(g.hops), r / np.maximum(g.dist, 0.5 * r), 0.0)
        else:
            togo = np.append(g.togo, np.inf)
            with np.errstate(invalid="ignore"):
                reduced = (g.edge[:n] + togo[g.nbr[:n]] - g.togo[:, None]) / g.per_metre
                eta = np.where(np.isfinite(reduced) & problem.lattice.mask, r / (r + np.maximum(reduced, 0.0)), 0.0)
        eta.setflags(write=False)
        problem._memo[key] = eta
    return eta


def inverse_eta(graph: ColonyGraph, eta: np.ndarray) -> np.ndarray:
    """``1 / eta`` per (node, slot), (n+1, k), inf where a slot is absent or ``eta`` is 0."""
    n = graph.nbr.shape[0] - 1
    if eta.ndim == 1:
        per_slot = np.append(eta, 0.0)[graph.nbr]
    else:
        per_slot = np.zeros(graph.nbr.shape)
        per_slot[:n] = eta
    per_slot[graph.nbr == n] = 0.0
    return np.divide(1.0, per_slot, out=np.full(per_slot.shape, np.inf), where=per_slot > 0)


def _turn_units(graph: ColonyGraph, params: ColonyPlanner, resolution: float) -> np.ndarray:
    """The turn table in units of ``1/eta`` (lattice steps of equivalent flight), times ``turn_gain``."""
    return graph.turn * (params.turn_gain / (graph.per_metre * resolution))


def step_weights(graph: ColonyGraph, inv_eta: np.ndarray, params: ColonyPlanner, resolution: float) -> np.ndarray | None:
    """``(1/eta + turn)^beta`` per (node, previous heading, slot), flat; None when the table would be too big.

    The turn term is the move's turn objective converted to metres of flight at the world's objective
    per metre and then to units of ``1/eta = d / r``, times ``turn_gain``.
    """
    n1, k = graph.nbr.shape
    H = graph.turn.shape[0]
    if n1 * H * k > _TABLE_MAX:
        return None
    key = ("turn_by_prev", params.turn_gain, resolution)
    if key not in graph._cache:  # (n+1, H, k): constant per problem, while eta may change every iteration
        graph._cache[key] = _turn_units(graph, params, resolution)[:, graph.heading].transpose(1, 0, 2).copy()
    x = inv_eta[:, None, :] + graph._cache[key]
    return _power(x, params.beta).ravel()


def _power(x: np.ndarray, beta: float) -> np.ndarray:
    """``x ** beta`` in place, by repeated multiplication for small integer ``beta`` (several times faster)."""
    if beta == int(beta) and 1 <= beta <= 8:
        base = x.copy() if beta > 1 else x
        for _ in range(int(beta) - 1):
            x *= base
        return x
    return np.power(x, beta, out=x)


def walk(graph: ColonyGraph, problem: Problem, tau: np.ndarray, inv_eta: np.ndarray, params: ColonyPlanner,
         rng: np.random.Generator, max_steps: int, bound: float = math.inf,
         weights: np.ndarray | None = None) -> Walks:
    """One iteration's walks, all ants advancing together, then the ACS local update of ``tau``.

    ``tau`` is (n+1,) with the sink last; ``inv_eta`` from :func:`inverse_eta`; ``weights`` from
    :func:`step_weights` (the same numbers, tabulated; None computes them per step). The draw is an
    exponential race, ``argmin E_s / w_s`` with ``E_s ~ Exp(1)``, which picks slot ``s`` with
    probability ``w_s / sum(w)`` in two array operations. Every second step, a walk is abandoned when
    its objective so far plus the cost-to-go lower bound exceeds ``bound`` (it cannot become the best).
    """
    lat = problem.lattice
    n, k = lat.mask.shape
    A = params.n_ants
    goal = lat.goal
    H = graph.turn.shape[0]
    inf = math.inf
    beta = params.beta
    tau_w = tau if params.alpha == 1.0 else tau**params.alpha
    if weights is not None:
        # Tables per (node, previous heading, slot): a step is one lookup for its weights, one for the
        # next node, one for the next table row and one for its score increment.
        nbr3, next_row, gain = graph.lookup()
        inv_w = weights / tau_w.take(nbr3) if params.alpha != 0.0 else weights
    else:
        turn_w = _turn_units(graph, params, lat.resolution).ravel()
        nbr_f, head_f, edge_f, turn_f = graph.nbr.ravel(), graph.heading.ravel(), graph.edge.ravel(), graph.turn.ravel()
    togo = np.append(graph.togo, np.inf)
    prune = math.isfinite(bound)
    slack = bound + 1e-9 * max(1.0, abs(bound)) if prune else math.inf
    terminal = graph.terminal
    track_course = bool(np.any(terminal != 0.0))

    ar = np.arange(A)
    slots = np.arange(k)
    row0_flat = ar * (n + 1)
    row0 = row0_flat[:, None]
    blocked = np.zeros(A * (n + 1))  # +inf once an ant has visited a node (tabu)
    blocked[row0_flat + lat.start] = np.inf
    cur = np.full(A, lat.start)
    row = cur * (H * k)  # table row of (node, previous heading 0)
    live = np.ones(A, bool)
    arrived = np.zeros(A, bool)
    score = np.full(A, problem.objective_offset)
    final = np.full(A, np.inf)
    prev_h = np.zeros(A, np.int64)  # heading class of the previous edge (0: none)
    last_h = np.zeros(A, np.int64)  # last edge with horizontal extent, for the final course
    paths = np.full((A, max_steps + 1), -1, np.int64)
    paths[:, 0] = lat.start
    length = np.ones(A, np.int64)
    race = np.maximum(rng.standard_exponential((max_steps, A, k)), 1e-300)  # > 0: no 0 * inf
    # Ants that have arrived or are stuck keep stepping with live = False (cheaper than compacting
    # arrays); nothing they do after that counts, and an arrival's score is frozen in ``final``.
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for step in range(max_steps):
            nb = graph.nbr.take(cur, 0)
            if weights is not None:
                cost = inv_w.take(row[:, None] + slots)
            else:
                cost = inv_eta.take(cur, 0) + turn_w.take(prev_h[:, None] * H + graph.heading.take(cur, 0))
                cost = _power(cost, beta)
                cost /= tau_w.take(nb)
            cost *= race[step]
            cost += blocked.take(row0 + nb)
            slot = cost.argmin(1)
            live &= cost.min(1) < inf  # a dead end: no unvisited usable neighbour
            if weights is not None:
                pick = row + slot
                nxt = nbr3.take(pick)
                score += gain.take(pick)
                row = next_row.take(pick)
                if track_course:
                    h_new = row // k % H
            else:
                flat = cur * k + slot
                nxt = nbr_f.take(flat)
                h_new = head_f.take(flat)
                score += edge_f.take(flat) + turn_f.take(prev_h * H + h_new)
                prev_h = h_new
            if track_course:
                last_h = np.where(h_new > 0, h_new, last_h)
            blocked[row0_flat + nxt] = inf
            paths[:, step + 1] = nxt
            length += live
            if prune and step & 1:
                live &= score + togo.take(nxt) <= slack
            done = live & (nxt == goal)
            if done.any():
                final[done] = score[done] + terminal.take(last_h[done])
                arrived |= done
                live &= ~done
                if not live.any():
                    break
            elif not live.any():
                break
            cur = nxt
    # ACS local update (Eq. 16), once per ant per node it passed: tau <- (1 - xi) tau + xi tau0.
    walked = paths[:, 1:][np.arange(max_steps)[None, :] < (length - 1)[:, None]]
    visits = np.bincount(walked, minlength=n + 1)
    tau[:] = params.tau0 + (tau - params.tau0) * (1.0 - params.xi) ** visits
    return Walks(paths, length, final, arrived)
