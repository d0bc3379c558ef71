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

Implementation (the walk: :mod:`._colony_walk`): all ants advance together (an exponential race draws
every ant's next node at once); ants that arrive or get stuck keep stepping with ``live = False``;
walks are scored exactly while they go (``Problem.edge_objective`` plus turn and terminal objectives,
what ``CostModel.evaluate(path)`` gives before clipping); deposits are ``Q * J_ref / J`` with ``J_ref`` the first iteration's best, so the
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
from ._colony_walk import Walks, walk
from .base import Param, Planner
from .colony_model import (
    TINY,
    ColonyGraph,
    inverse_eta,
    route_bias,
    step_model,
    step_weights,
)
from .routes import distinct_routes

_POOL_MAX = 200  # cheapest distinct walks examined for alternatives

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
        deposit[best_iter] += self.Q * j_ref / max(j_iter, TINY)  # tabu walks visit a node once
        deposit[best_global] += self.Q * j_ref / max(j_global, TINY)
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
        model = step_model(problem, self._kind(), self.turn_gain)
        run.guide = model.guide
        weights = step_weights(graph, model, self.beta)  # None on large lattices: computed per step
        if weights is not None:
            weights = np.ascontiguousarray(weights)  # the walk takes its rows per (node, heading) state
        factor = inv_factor = None
        first = True
        while not term.done(run.iterations, run.stall):
            new_factor = self.eta_factor(problem, run.iterations, K)
            if bias is not None:  # the warm start fades with the iterations: a new factor each time
                fade = max(K - run.iterations, 0) / max(K, 1)
                new_factor = (1.0 if new_factor is None else new_factor) * (1.0 + fade * bias)
            if first or new_factor is not factor:  # a static factor is inverted once
                first = False
                factor, inv_factor = new_factor, inverse_eta(graph, new_factor)
            walks = walk(graph, problem, tau, model, inv_factor, self, rng, run.max_steps, run.best_j, weights)
            run.iterations += 1
            self._absorb(run, walks, tau)
            run.since = 0 if run.stall == 0 else run.since + 1
            if self.restart_after and run.since >= self.restart_after:
                tau[:] = self.tau0  # MMAS trail reinitialisation: the colony has stagnated; the best path is kept
                run.since = 0
                run.restarts += 1
        return run

    def _absorb(self, run: _Run, walks: Walks, tau: np.ndarray) -> None:
        """One iteration's walks into ``run`` (best, stall count, alternatives pool, history) and ``tau`` (Eq. 17)."""
        arrived = np.flatnonzero(walks.arrived)
        run.arrivals_last = int(arrived.size)
        if not arrived.size:
            run.stall += 1
            run.hist_mean.append(math.nan)
            run.hist_best.append(run.best_j)
            return
        order = arrived[np.argsort(walks.score[arrived], kind="stable")]
        ib = int(order[0])
        j_ib = float(walks.score[ib])
        run.j_ref = j_ib if run.j_ref is None else run.j_ref
        if run.best_nodes is None or j_ib < run.best_j - 1e-12 * max(1.0, abs(run.best_j)):
            run.best_nodes, run.best_j, run.stall = walks.nodes(ib).copy(), j_ib, 0
        else:
            run.stall += 1
        if self.n_alternatives:  # every distinct arrival is a candidate alternative route
            lengths, scores = walks.length[order].tolist(), walks.score[order].tolist()
            for ant, n_nodes, j in zip(order.tolist(), lengths, scores, strict=True):
                run.pool.setdefault(walks.paths[ant, :n_nodes].tobytes(), j)
        self.update_pheromone(tau[:-1], walks.nodes(ib), j_ib, run.best_nodes, run.best_j, run.j_ref)
        run.hist_mean.append(float(walks.score[arrived].mean()))
        run.hist_best.append(run.best_j)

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
    j_ref: float | None = None  # the first iteration's best objective: deposits are Q j_ref / J
    stall: int = 0  # iterations without improvement
    since: int = 0  # iterations without improvement since the last restart
    pool: dict = field(default_factory=dict)  # node indices (int64 bytes) -> objective of walks that arrived (alternatives)
    arrivals_last: int = 0
    restarts: int = 0
    guide: str = ""
