"""The ant-colony engine shared by ACO and ACA (Paper A, formulas.md §1.6-1.8).

One colony, two strategy hooks. Ants walk the lattice from start to goal choosing the next node with
probability ``tau_j^alpha * eta_ij^beta`` over the unvisited, usable neighbours (Eq. 15); pheromone
``tau`` lives on nodes. The engine's ``eta`` (:func:`step_model`) knows distance or cost-to-go and the
ant's heading; :meth:`ColonyPlanner.eta_factor` is the strategy's factor on it (ACO: none, ACA: the
potential field); :meth:`ColonyPlanner.update_pheromone` is the global update (Eq. 17).

Two heuristics (the ``heuristic`` parameter):

* ``"cost-to-go"`` (default): ``eta = r / (r + x)``, ``x`` the metres of equivalent flight a move
  wastes against the exact lattice cost-to-go over (node, heading) states (``distance="geodesic"``,
  ``turn_gain=1``), or Paper A's ``r / d`` with a one-step turn charge (``distance="euclidean"``).
* ``"paper"``: Paper A as written: ``eta = r / d(j, G)`` (Eq. 18), heading-blind, on the 8/26-connected
  lattice; the allowed set ``N_i`` of Eq. 15 leaves out moves that turn beyond the vehicle's lattice
  turn allowance (Eq. 3's ``K_T`` penalty as a hard rule, formulas.md §3.3); pheromone update of
  Eq. 17 on the iteration-best and global-best paths with the defaults in :data:`PAPER_DEFAULTS`.

Implementation: all ants advance together (an exponential race draws every ant's next node at once);
ants that arrive or get stuck keep stepping with ``live = False``; walks are scored exactly while they
go (``Problem.edge_objective`` plus turn and terminal objectives, what ``CostModel.evaluate(path)``
gives before clipping); deposits are ``Q * J_ref / J`` with ``J_ref`` the first iteration's best, so the
pheromone parameters are dimensionless; ``tau`` stays in ``[tau_min, tau_max]`` (MAX-MIN bounds) and
is reset to ``tau0`` after ``restart_after`` iterations without improvement; a walk that cannot beat the
best so far (objective plus the lower bound on the rest) is abandoned. How the defaults were chosen is
in ``benchmarks/README.md`` ("Colony tuning").
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from ..plan import Plan, Status, Termination, iterations_to_converge
from ..problem import Problem
from .base import Param, Planner
from .routes import distinct_routes

_TINY = 1e-12  # scipy's csgraph drops explicit zeros: keep zero-cost edges as edges
_TABLE_MAX = 2_000_000  # largest (node, previous heading, slot) table the walk tabulates (entries)
_RACE_CHUNK = 16  # steps of exponential draws made at once
_STATE_MAX = 12_000_000  # largest (node, heading) transition graph the geodesic cost-to-go searches (~0.5 GB)
_BLIND_TURN_GAIN = 0.15  # one-step turn charge when the cost-to-go is heading-blind (the former default)
_POOL_MAX = 200  # cheapest distinct walks examined for alternatives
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
    "turn_gain": Param(float, 0.0, 100.0, 1.0, doc="weight of heading costs (turns, attack course) in eta (0: heading-blind; 1: exact)"),
    "distance": Param(str, default="geodesic", doc="distance in eta: euclidean (Paper A) or geodesic (lattice cost-to-go)"),
    "heuristic": Param(str, default="cost-to-go", doc="cost-to-go (the engine's eta, by distance) or paper (Paper A as written)"),
    "n_alternatives": Param(int, 0, 16, 4, doc="distinct routes kept in Plan.alternatives (0: none)"),
    "max_steps_factor": Param(float, 1.0, 1000.0, 4.0, doc="walk cap, times the fewest lattice steps start-goal"),
    "max_iterations": Param(int, 0, None, 50, doc="iterations when no Termination is given (K of ACA)"),
    "restart_after": Param(int, 0, None, 10, doc="iterations without improvement before tau is reset to tau0 (0: never)"),
}

DISTANCES = ("euclidean", "geodesic")
HEURISTICS = ("cost-to-go", "paper")

# ``heuristic="paper"``: Paper A's rule, and the values it states (the 0.2 floor of ACA's control factor)
# or, where it states none, formulas.md's suggested ranges; parameters given explicitly win.
PAPER_DEFAULTS: dict[str, object] = {
    "distance": "euclidean", "turn_gain": 0.0, "alpha": 1.0, "beta": 5.0, "rho": 0.5, "xi": 0.1, "Q": 1.0,
    "tau0": 1.0, "tau_min": 0.05, "tau_max": 4.0, "restart_after": 0, "max_iterations": 50,
}


@dataclass(frozen=True, eq=False)
class ColonyGraph:
    """Lattice arrays in the layout the walk needs, built once per problem (:meth:`Problem.cache`).

    Row ``n`` is a sink: absent neighbours point to it, and its own slots are all absent.

    Attributes
    ----------
    nbr : (n+1, k) int, neighbour per slot (sink where absent).
    edge : (n+1, k) float, additive edge objective (0 where absent: those slots are never drawn).
    heading : (n+1, k) int, heading class of each edge (0: no horizontal extent or absent).
    turn : (h, h) float, turn objective between heading classes (row/column 0 are zeros).
    turn_ok : (h, h) bool, the turn is within the cost model's turn limit (row/column 0: True).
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
    turn_ok: np.ndarray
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
        return problem.cache("colony_graph", lambda: cls._build(problem))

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

    def state_togo(self, problem: Problem, turn_weight: float) -> np.ndarray | None:
        """Cost-to-go of every (node, heading) state, (n+1, H), with heading costs weighted by ``turn_weight``.

        State ``(i, h)``: the ant is at node ``i`` having arrived along an edge of heading class ``h``
        (0: none yet, or vertical). Its cost-to-go is the cheapest ``edge objective + turn_weight *
        (turn objective)`` of the rest of a walk, the terminal objective counted at ``turn_weight`` too;
        at ``turn_weight = 1`` it is the exact lattice optimum from that state (what ``LatticeSearch``
        computes forward, except that a final vertical run onto the goal is scored with no course here), at 0 the heading-blind ``togo``. One
        reverse Dijkstra over the states that can occur (classes of the edges entering each node, and
        the start with no heading); the sink row and the others are inf. Cached per weight. None when
        the state graph would have more than ``_STATE_MAX`` transitions (a very fine lattice).
        """
        key = ("state_togo", float(turn_weight))
        if key in self._cache:
            return self._cache[key]
        n1, k = self.nbr.shape
        n = n1 - 1
        H = self.turn.shape[0]
        lat = problem.lattice
        if turn_weight == 0.0:
            out = np.repeat(np.append(self.togo, np.inf)[:, None], H, 1)
        else:
            usable = self.nbr[:n] < n
            src, slot = np.nonzero(usable)
            states = np.unique(np.append(self.nbr[src, slot] * H + self.heading[src, slot], lat.start * H))
            states = states[states // H != lat.goal]  # a walk ends at its first arrival
            if int(usable.sum(1).take(states // H).sum()) > _STATE_MAX:
                self._cache[key] = None
                return None
            s_idx, s_slot = np.nonzero(usable.take(states // H, 0))
            frm = states.take(s_idx)
            flat = frm // H * k + s_slot
            hs = self.heading.take(flat)
            to = self.nbr.take(flat) * H + hs
            w = self.edge.take(flat) + turn_weight * self.turn.take(frm % H * H + hs) + _TINY
            virtual = n1 * H  # the goal states lead to one virtual node through their terminal objective
            goal_states = lat.goal * H + np.arange(H)
            from scipy.sparse import csr_matrix  # here, not at import: `skyroute validate` needs no scipy
            from scipy.sparse.csgraph import dijkstra
            rev = csr_matrix((np.concatenate([w, turn_weight * self.terminal + _TINY]),
                              (np.concatenate([to, np.full(H, virtual)]), np.concatenate([frm, goal_states]))),
                             shape=(virtual + 1, virtual + 1))
            out = dijkstra(rev, directed=True, indices=virtual)[:virtual].reshape(n1, H)
            out[n] = np.inf
        out.setflags(write=False)
        self._cache[key] = out
        return out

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
        turn_ok = np.ones(turn.shape, bool)
        turn_ok[1:, 1:] = problem.cost.turn_violation(diff) <= 1e-9
        terminal = np.zeros(keys.size + 1)
        terminal[0] = problem.terminal_objective(np.array([np.nan]))[0]
        terminal[1:] = problem.terminal_objective(np.degrees(rep) % 360.0)

        # Reverse searches from the goal: steps (walk cap, reachability) and cost-to-go (heuristic).
        from scipy.sparse import csr_matrix  # here, not at import: `skyroute validate` needs no scipy
        from scipy.sparse.csgraph import dijkstra
        rev_hops = csr_matrix((np.ones(src.size), (dst, src)), shape=(n, n))
        hops = dijkstra(rev_hops, directed=True, indices=lat.goal, unweighted=True)
        rev_cost = csr_matrix((e_obj[src, slot] + _TINY, (dst, src)), shape=(n, n))
        togo = dijkstra(rev_cost, directed=True, indices=lat.goal)
        dist = np.linalg.norm(P - P[lat.goal], axis=1)
        per_metre = float(np.median(e_obj[src, slot] / lat.edge_length[src, slot])) if src.size else 1.0
        if not (per_metre > 0 and math.isfinite(per_metre)):
            per_metre = 1.0  # all-zero weights: any positive exchange rate keeps the rule well defined
        return cls(nbr, edge, heading, turn, turn_ok, terminal, hops, dist, togo, unit, per_metre)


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
    lattice ``nodes``, ``max_steps``, ``arrivals_last``, ``restarts`` and ``guide`` (see :class:`StepModel`). ``seed=None`` draws a seed and records it.
    """

    PARAMS: ClassVar[dict[str, Param]] = COLONY_PARAMS
    PAPER: ClassVar[dict[str, object]] = PAPER_DEFAULTS
    stochastic = True

    def __init__(self, **params):
        if params.get("heuristic") == "paper":
            params = {**self.PAPER, **params}
        super().__init__(**params)

    def _validate_params(self) -> None:
        super()._validate_params()
        owner = type(self).__name__
        if self.heuristic not in HEURISTICS:
            raise ValueError(f"The 'heuristic' parameter of {owner} must be one of {list(HEURISTICS)}. Got {self.heuristic!r} instead.")
        if self.distance not in DISTANCES:
            raise ValueError(f"The 'distance' parameter of {owner} must be one of {list(DISTANCES)}. Got {self.distance!r} instead.")
        if not self.tau_min <= self.tau0 <= self.tau_max:
            raise ValueError(
                f"The pheromone parameters of {owner} must satisfy tau_min <= tau0 <= tau_max. "
                f"Got tau_min={self.tau_min!r}, tau0={self.tau0!r}, tau_max={self.tau_max!r} instead."
            )

    # ---- strategy hooks ---------------------------------------------------------------------

    def eta_factor(self, problem: Problem, iteration: int, K: int) -> np.ndarray | None:
        """The strategy's factor on the engine's ``eta``: (n,) per node entered, (n, k) per (node, slot), or None (1).

        The engine's ``eta`` (:func:`step_model`) already knows distance or cost-to-go and headings;
        this hook shapes it (ACA: the potential field). ``iteration`` is 0-based and ``K`` the
        iteration budget. Return the same object when nothing changed: the engine then reuses its tables.
        """
        return None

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

    def plan(self, problem: Problem, *, termination: Termination | None = None, seed: int | None = None,
             warm_start: np.ndarray | None = None) -> Plan:
        """Run the colony on ``problem``; see the class notes.

        ``warm_start``: an earlier route ((m, dim) waypoints, m): moves onto lattice nodes near it get
        ``eta`` times ``1 + f b``, ``b = exp(-(d / 2r)^2)`` of the node's distance ``d`` to the route and
        ``f = (K - k) / K`` fading over the iterations, so the last iterations are the planner's own.
        """
        t0 = time.perf_counter()
        term = termination if termination is not None else Termination(max_iterations=self.max_iterations)
        if term.max_iterations is None and term.stall_iterations is None and term.time_limit_s is None:
            term = Termination(max_iterations=self.max_iterations)  # never an unbounded loop
        term = term.restart()
        if seed is None:
            seed = int(np.random.SeedSequence().entropy)  # recorded, so the plan can be reproduced
        rng = np.random.default_rng(seed)
        lat = problem.lattice
        empty = np.zeros((0, problem.scenario.dim))
        if term.done(0):
            return self._result(problem, Status.TIMEOUT, empty, t0, seed, message="zero budget")
        if lat.start == lat.goal:
            return self._result(problem, Status.SUCCESS, lat.points[[lat.start, lat.goal]], t0, seed)
        graph = ColonyGraph.of(problem)
        if not math.isfinite(graph.hops[lat.start]):
            return self._result(problem, Status.NO_PATH, empty, t0, seed,
                                message="the goal is not connected to the start on the lattice "
                                        "(try a finer resolution or check the world)")
        bias = None if warm_start is None else route_bias(graph, lat.points, np.asarray(warm_start, float),
                                                          2.0 * lat.resolution)
        run = self._search(problem, graph, term, rng, bias)
        stats = {"arrivals_last": run.arrivals_last, "restarts": run.restarts, "max_steps": run.max_steps,
                 "distance": self.distance, "heuristic": self.heuristic, "guide": run.guide}
        if run.best_nodes is None:
            status = Status.TIMEOUT if term.timed_out() else Status.NO_PATH
            return self._result(problem, status, empty, t0, seed, run.hist_best, run.hist_mean, run.iterations,
                                message=f"no ant reached the goal in {run.iterations} iteration(s)", extra=stats)
        stats["search_objective"] = run.best_j
        stats["nodes"] = run.best_nodes.tolist()
        ranked = sorted(run.pool.items(), key=lambda kv: kv[1])[:_POOL_MAX]
        candidates = [(j, lat.points[np.frombuffer(nodes, np.int64)]) for nodes, j in ranked]
        alts = distinct_routes(candidates, self.n_alternatives + 1, lat.resolution)[1:]
        stats["alternative_objectives"] = [j for j, _ in alts]
        return self._result(problem, Status.SUCCESS, lat.points[run.best_nodes], t0, seed, run.hist_best,
                            run.hist_mean, run.iterations, extra=stats, alternatives=tuple(p for _, p in alts))

    def _search(self, problem: Problem, graph: ColonyGraph, term: Termination, rng: np.random.Generator,
                bias: np.ndarray | None) -> _Run:
        """The iterations: walks, the best paths, the pheromone updates and restarts."""
        lat = problem.lattice
        K = term.max_iterations if term.max_iterations is not None else self.max_iterations
        run = _Run(max_steps=int(min(lat.n_nodes, math.ceil(self.max_steps_factor * graph.hops[lat.start]))))
        tau = np.full(lat.n_nodes + 1, float(self.tau0))  # the last entry is the sink's (never drawn)
        j_ref = None
        stall = since = 0
        model = step_model(problem, self._kind(), self.turn_gain)
        run.guide = model.guide
        weights = step_weights(graph, model, self.beta)  # None on large lattices: computed per step
        factor = inv_factor = None
        first = True
        while not term.done(run.iterations, stall):
            new_factor = self.eta_factor(problem, run.iterations, K)
            if bias is not None:  # the warm start fades with the iterations: a new factor each time
                fade = max(K - run.iterations, 0) / max(K, 1)
                new_factor = (1.0 if new_factor is None else new_factor) * (1.0 + fade * bias)
            if first or new_factor is not factor:  # a static factor is inverted once
                first = False
                factor, inv_factor = new_factor, inverse_eta(graph, new_factor)
            walks = walk(graph, problem, tau, model, inv_factor, self, rng, run.max_steps, run.best_j, weights)
            run.iterations += 1
            arrived = np.flatnonzero(walks.arrived)
            run.arrivals_last = int(arrived.size)
            if arrived.size:
                order = arrived[np.argsort(walks.score[arrived], kind="stable")]
                ib = int(order[0])
                j_ib = float(walks.score[ib])
                j_ref = j_ib if j_ref is None else j_ref
                if run.best_nodes is None or j_ib < run.best_j - 1e-12 * max(1.0, abs(run.best_j)):
                    run.best_nodes, run.best_j, stall = walks.nodes(ib).copy(), j_ib, 0
                else:
                    stall += 1
                if self.n_alternatives:  # every distinct arrival is a candidate alternative route
                    for ant in order:
                        run.pool.setdefault(walks.nodes(int(ant)).tobytes(), float(walks.score[ant]))
                self.update_pheromone(tau[:-1], walks.nodes(ib), j_ib, run.best_nodes, run.best_j, j_ref)
                run.hist_mean.append(float(walks.score[arrived].mean()))
            else:
                stall += 1
                run.hist_mean.append(math.nan)
            run.hist_best.append(run.best_j)
            since = 0 if stall == 0 else since + 1
            if self.restart_after and since >= self.restart_after:
                tau[:] = self.tau0  # MMAS trail reinitialisation: the colony has stagnated; the best path is kept
                since = 0
                run.restarts += 1
        return run

    def walk_log10_probability(self, problem: Problem, nodes: np.ndarray) -> float:
        """log10 of the probability that one ant of the first iteration (``tau = tau0`` everywhere) walks ``nodes``.

        ``nodes``: lattice node indices from the start to the goal. A diagnostic of the heuristic alone
        (uniform pheromone cancels from Eq. 15): how likely the colony is to sample a route at all
        before pheromone can reinforce it. ``-inf`` when a move is not allowed (absent, revisited, or
        a turn the step rule excludes).
        """
        nodes = np.asarray(nodes, np.int64)
        graph = ColonyGraph.of(problem)
        model = step_model(problem, self._kind(), self.turn_gain)
        inv = inverse_eta(graph, self.eta_factor(problem, 0, self.max_iterations))
        visited = np.zeros(graph.nbr.shape[0], bool)
        visited[[nodes[0], -1]] = True  # the start, and the sink row of absent slots
        prev_h, total = 0, 0.0
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            for a, b in zip(nodes[:-1], nodes[1:], strict=True):
                x = model.move[a] + model.turn[prev_h, graph.heading[a]] - model.offset[a, prev_h]
                if inv is not None:
                    x = x * inv[a]
                w = np.where(np.isfinite(x) & ~visited[graph.nbr[a]], 1.0 / x**self.beta, 0.0)
                slot = np.flatnonzero(graph.nbr[a] == b)
                if slot.size == 0 or w[slot[0]] <= 0.0:
                    return -math.inf
                total += math.log10(w[slot[0]] / w.sum())
                prev_h = int(graph.heading[a, slot[0]])
                visited[b] = True
        return total

    def _kind(self) -> str:
        """The step model's kind: ``paper``, or the ``distance`` of the cost-to-go heuristic."""
        return "paper" if self.heuristic == "paper" else self.distance

    def _result(self, problem, status, path, t0, seed, hist_best=(), hist_mean=(), iterations=0,
                message="", extra=None, alternatives=()) -> Plan:
        cost = problem.cost.evaluate(path) if len(path) > 1 else None
        extra = dict(extra or {})
        if cost is not None:
            extra["saturated"] = list(cost.saturated)
        hb = np.asarray(hist_best, float)
        return Plan(status=status, waypoints=path, cost=cost, planner=self.name, scenario_name=problem.scenario.name,
                    seed=seed, history_best=hb, history_mean=np.asarray(hist_mean, float), iterations=iterations,
                    iterations_to_converge=iterations_to_converge(hb) if hb.size else None,
                    wall_time_s=time.perf_counter() - t0, message=message, extra=extra, problem=problem,
                    alternatives=alternatives)


@dataclass
class _Run:
    """State of one colony run."""

    max_steps: int
    iterations: int = 0
    best_nodes: np.ndarray | None = None
    best_j: float = math.inf
    hist_best: list = field(default_factory=list)
    hist_mean: list = field(default_factory=list)
    pool: dict = field(default_factory=dict)  # node indices (int64 bytes) -> objective of walks that arrived (alternatives)
    arrivals_last: int = 0
    restarts: int = 0
    guide: str = ""


def route_bias(graph: ColonyGraph, points: np.ndarray, route: np.ndarray, width: float) -> np.ndarray:
    """Per (node, slot) ``exp(-(d / width)^2)``, (n, k): ``d`` (m) from the node a slot leads to to the polyline ``route``."""
    a, b = route[:-1], route[1:]
    d = b - a
    L2 = np.maximum(np.einsum("ij,ij->i", d, d), 1e-300)
    best = np.full(len(points), np.inf)
    for k in range(len(a)):  # a few dozen segments: a loop over them keeps memory at O(n)
        f = np.clip((points - a[k]) @ d[k] / L2[k], 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(points - (a[k] + f[:, None] * d[k]), axis=1))
    per_node = np.append(np.exp(-((best / width) ** 2)), 0.0)
    return per_node[graph.nbr[: len(points)]]


@dataclass(frozen=True, eq=False)
class StepModel:
    """The heading-aware part of the step rule, fixed per problem, distance and ``turn_gain``.

    ``1/eta(i, h, s) = move[i, s] + turn[h, heading[i, s]] - offset[i, h]`` for an ant at node ``i``
    that arrived with heading class ``h`` and considers slot ``s`` (inf where the slot is absent or
    leads where the goal cannot be reached); the strategy's factor then divides ``eta``.
    ``togo`` (flat ``(n+1) * H``) is the lower bound on the rest of a walk from each state that
    branch and bound uses (the cost-to-go at ``min(turn_gain, 1)``: heading costs over-weighted would
    overestimate).
    """

    move: np.ndarray  # (n+1, k)
    offset: np.ndarray  # (n+1, H)
    turn: np.ndarray  # (H, H), turn objective in units of 1/eta, times turn_gain
    togo: np.ndarray  # ((n+1) * H,) objective units
    guide: str  # "distance" (euclidean), "state" ((node, heading) cost-to-go) or "node" (heading-blind fallback)
    _cache: dict = field(default_factory=dict, repr=False)


def step_model(problem: Problem, kind: str, turn_gain: float) -> StepModel:
    """The engine's desirability before the strategy's factor (cached on the problem); see the module notes.

    ``kind="euclidean"``: Paper A's Eq. 18, ``1/eta = d(j, G) / r`` (``d`` floored at ``r / 2``), plus
    the move's own turn objective in lattice steps of flight, times ``turn_gain``. ``"paper"``: the
    same distance, heading-blind, with moves that turn beyond the cost model's turn limit left out of
    the allowed set (``1/eta = inf``). ``"geodesic"``:
    ``eta = r / (r + x)`` with ``x = (e_ij + g t_ij + H_g(j, h_ij) - H_g(i, h)) / c`` the move's reduced
    cost in metres against the (node, heading) cost-to-go ``H_g`` with heading costs weighted by
    ``g = turn_gain`` (:meth:`ColonyGraph.state_togo`): ``e`` the edge objective, ``t`` the turn
    objective of the move, ``c`` the objective per metre. A move on a cheapest continuation has
    ``x = 0`` and ``eta = 1``; one that wastes a lattice step's worth of cost has ``eta = 1/2``.
    """
    gain = 0.0 if kind == "paper" else float(turn_gain)
    return problem.cache(("colony_step", kind, gain), lambda: _build_step_model(problem, kind, gain))


def _build_step_model(problem: Problem, kind: str, turn_gain: float) -> StepModel:
    g = ColonyGraph.of(problem)
    r = problem.lattice.resolution
    n1, k = g.nbr.shape
    n = n1 - 1
    H = g.turn.shape[0]
    scale = 1.0 / (g.per_metre * r)  # objective -> lattice steps of straight flight
    turn = g.turn * (turn_gain * scale)
    absent = g.nbr == n
    with np.errstate(invalid="ignore"):
        if kind in ("euclidean", "paper"):
            dist = np.append(np.where(np.isfinite(g.hops), np.maximum(g.dist, 0.5 * r) / r, np.inf), np.inf)
            move = dist[g.nbr]
            offset = np.zeros((n1, H))
            togo = np.repeat(np.append(g.togo, np.inf), H)
            guide = "distance"
            if kind == "paper":
                turn = np.where(g.turn_ok, 0.0, np.inf)
        else:
            sg = g.state_togo(problem, turn_gain)
            guide = "state" if turn_gain > 0 else "node"
            if sg is None:  # too fine a lattice for the state search: heading-blind cost-to-go
                guide = "node"
                sg = g.state_togo(problem, 0.0)
                turn = g.turn * (min(turn_gain, _BLIND_TURN_GAIN) * scale)
            move = 1.0 + (g.edge + sg[g.nbr, g.heading]) * scale
            offset = np.where(np.isfinite(sg), sg * scale, 0.0)
            if turn_gain > 1.0:  # heading costs over-weighted: no longer a lower bound for pruning
                exact = g.state_togo(problem, 1.0)
                sg = exact if exact is not None else g.state_togo(problem, 0.0)
            togo = sg.ravel()
    move[absent | ~np.isfinite(move)] = np.inf
    for x in (move, offset, turn, togo):
        x.setflags(write=False)
    return StepModel(move, offset, turn, togo, guide)


def inverse_eta(graph: ColonyGraph, eta: np.ndarray | None) -> np.ndarray | None:
    """``1 / eta`` per (node, slot), (n+1, k), inf where a slot is absent or ``eta`` is 0; None for None."""
    if eta is None:
        return None
    n = graph.nbr.shape[0] - 1
    if eta.ndim == 1:
        per_slot = np.append(eta, 0.0)[graph.nbr]
    else:
        per_slot = np.zeros(graph.nbr.shape)
        per_slot[:n] = eta
    per_slot[graph.nbr == n] = 0.0
    return np.divide(1.0, per_slot, out=np.full(per_slot.shape, np.inf), where=per_slot > 0)


def step_weights(graph: ColonyGraph, model: StepModel, beta: float) -> np.ndarray | None:
    """``(1/eta)^beta`` of the step model per (node, previous heading, slot), (n+1, H, k), built once per
    model and ``beta``; None when the table would be too big (the walk then computes it per step).

    The strategy's factor and the pheromone are per (node, slot), so the walk applies them to this
    table with one broadcast product per iteration (``(a b)^beta = a^beta b^beta``).
    """
    n1, k = graph.nbr.shape
    H = graph.turn.shape[0]
    if n1 * H * k > _TABLE_MAX:
        return None
    key = ("weights", beta)
    if key not in model._cache:
        x = model.move[:, None, :] + model.turn[:, graph.heading].transpose(1, 0, 2) - model.offset[:, :, None]
        x = _power(x, beta)
        x.setflags(write=False)
        model._cache[key] = x
    return model._cache[key]


def _power(x: np.ndarray, beta: float) -> np.ndarray:
    """``x ** beta`` in place, by repeated multiplication for small integer ``beta`` (several times faster)."""
    if beta == int(beta) and 1 <= beta <= 8:
        base = x.copy() if beta > 1 else x
        for _ in range(int(beta) - 1):
            x *= base
        return x
    return np.power(x, beta, out=x)


def walk(graph: ColonyGraph, problem: Problem, tau: np.ndarray, model: StepModel, inv_factor: np.ndarray | None,
         params: ColonyPlanner, rng: np.random.Generator, max_steps: int, bound: float = math.inf,
         weights: np.ndarray | None = None) -> Walks:
    """One iteration's walks, all ants advancing together, then the ACS local update of ``tau``.

    ``tau`` is (n+1,) with the sink last; ``model`` from :func:`step_model`; ``inv_factor`` the
    inverse of the strategy's factor from :func:`inverse_eta` (None: 1); ``weights`` from
    :func:`step_weights` (the same numbers before the factor and pheromone, tabulated; None computes
    them per step). The draw is an
    exponential race, ``argmin E_s / w_s`` with ``E_s ~ Exp(1)``, which picks slot ``s`` with
    probability ``w_s / sum(w)`` in two array operations. Every second step, a walk is abandoned when
    its objective so far plus the state's cost-to-go lower bound exceeds ``bound`` (it cannot become the best).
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
        per_slot = 1.0 / tau_w.take(graph.nbr)  # (n+1, k): the factor and the pheromone of each move
        if inv_factor is not None:
            per_slot *= _power(inv_factor.copy(), beta)
        inv_w = (weights * per_slot[:, None, :]).ravel()
    else:
        move, offset, turn_w = model.move, model.offset.ravel(), model.turn.ravel()
        nbr_f, head_f, edge_f, turn_f = graph.nbr.ravel(), graph.heading.ravel(), graph.edge.ravel(), graph.turn.ravel()
    togo = model.togo
    prune = math.isfinite(bound)
    slack = bound + 1e-9 * max(1.0, abs(bound)) if prune else math.inf
    terminal = graph.terminal
    track_course = bool(np.any(terminal != 0.0))

    ar = np.arange(A)
    ar_k = ar * k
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
    race = None  # exponential draws, _RACE_CHUNK steps at a time (most walks end long before max_steps)
    # Ants that have arrived or are stuck keep stepping with live = False (cheaper than compacting
    # arrays); nothing they do after that counts, and an arrival's score is frozen in ``final``.
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for step in range(max_steps):
            if step % _RACE_CHUNK == 0:
                race = np.maximum(rng.standard_exponential((_RACE_CHUNK, A, k)), 1e-300)  # > 0: no 0 * inf
            nb = graph.nbr.take(cur, 0)
            if weights is not None:
                cost = inv_w.take(row[:, None] + slots)
            else:
                cost = move.take(cur, 0) + turn_w.take(prev_h[:, None] * H + graph.heading.take(cur, 0))
                cost -= offset.take(cur * H + prev_h)[:, None]
                if inv_factor is not None:
                    cost *= inv_factor.take(cur, 0)
                cost = _power(cost, beta)
                cost /= tau_w.take(nb)
            cost *= race[step % _RACE_CHUNK]
            cost += blocked.take(row0 + nb)
            slot = cost.argmin(1)
            live &= cost.take(ar_k + slot) < inf  # a dead end: no unvisited usable neighbour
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
                live &= score + togo.take(row // k if weights is not None else nxt * H + prev_h) <= slack
            done = live & (nxt == goal)
            if np.count_nonzero(done):
                final[done] = score[done] + terminal.take(last_h[done])
                arrived |= done
                live &= ~done
                if not np.count_nonzero(live):
                    break
            elif not np.count_nonzero(live):
                break
            cur = nxt
    # ACS local update (Eq. 16), once per ant per node it passed: tau <- (1 - xi) tau + xi tau0.
    walked = paths[:, 1:][np.arange(max_steps)[None, :] < (length - 1)[:, None]]
    visits = np.bincount(walked, minlength=n + 1)
    tau[:] = params.tau0 + (tau - params.tau0) * (1.0 - params.xi) ** visits
    return Walks(paths, length, final, arrived)
