"""The colony's lattice graph and step rule: what an ant's next-node probabilities are made of (formulas.md §1.6).

:class:`ColonyGraph` holds the lattice in the layout the walk needs (built once per problem);
:func:`step_model` is the engine's ``1/eta`` per (node, previous heading, slot) for each heuristic
(see :mod:`skyroute.core.planners._colony` for the walk and the planners).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..polyline import course_rad
from ..problem import Problem

TINY = 1e-12  # scipy's csgraph drops explicit zeros: keep zero-cost edges as edges
_TABLE_MAX = 2_000_000  # largest (node, previous heading, slot) table the walk tabulates (entries)
_STATE_MAX = 12_000_000  # largest (node, heading) transition graph the geodesic cost-to-go searches (~0.5 GB)
_BLIND_TURN_GAIN = 0.15  # one-step turn charge when the cost-to-go is heading-blind (the former default)
_HEADING_DECIMALS = 9  # headings (rad) equal to this many decimals share one turn-table entry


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
    initial : (h,) float, objective of leaving the start along a heading class (the start course's penalty).
    hops : (n,) float, fewest lattice steps to the goal (inf if unreachable).
    dist : (n,) float, straight-line distance to the goal (m).
    togo : (n,) float, lattice cost-to-go over ``edge_objective`` (objective units; inf if unreachable).
    unit : (n+1, k, dim) float, unit direction of each edge.
    per_metre : float, typical objective of one metre of straight flight (converts turns to metres).
    start : int, the start node.
    """

    nbr: np.ndarray
    edge: np.ndarray
    heading: np.ndarray
    turn: np.ndarray
    turn_ok: np.ndarray
    terminal: np.ndarray
    initial: np.ndarray
    hops: np.ndarray
    dist: np.ndarray
    togo: np.ndarray
    unit: np.ndarray
    per_metre: float
    start: int
    _cache: dict = field(default_factory=dict, repr=False)

    @classmethod
    def of(cls, problem: Problem) -> ColonyGraph:
        """The (cached) graph of ``problem``."""
        return problem.cache("colony_graph", lambda: cls._build(problem))

    def lookup(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Flat tables per (node, previous heading, slot) for the walk's fast path, built once.

        Returns the neighbour, the table row it leads to (``(neighbour * H + heading) * k``) and the
        score increment (edge objective plus the turn objective from the previous heading; from the start
        state, the start course's penalty instead, see ``initial``).
        """
        if "lookup" not in self._cache:
            n1, k = self.nbr.shape
            H = self.turn.shape[0]
            shape = (n1, H, k)
            nbr3 = np.broadcast_to(self.nbr[:, None, :], shape)
            next_row = (nbr3 * H + self.heading[:, None, :]) * k
            gain = self.edge[:, None, :] + self.turn[:, self.heading].transpose(1, 0, 2)
            gain[self.start, 0] += self.initial[self.heading[self.start]]  # the start state: no previous heading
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
            w = self.edge.take(flat) + turn_weight * self.turn.take(frm % H * H + hs) + TINY
            virtual = n1 * H  # the goal states lead to one virtual node through their terminal objective
            goal_states = lat.goal * H + np.arange(H)
            from scipy.sparse import csr_matrix  # here, not at import: `skyroute validate` needs no scipy
            from scipy.sparse.csgraph import dijkstra
            rev = csr_matrix((np.concatenate([w, turn_weight * self.terminal + TINY]),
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
        course = course_rad(vec)  # rad clockwise from north, as the cost model's course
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
        initial = np.zeros(keys.size + 1)
        initial[1:] = problem.initial_objective(np.degrees(rep) % 360.0)

        # Reverse searches from the goal: steps (walk cap, reachability) and cost-to-go (heuristic).
        from scipy.sparse import csr_matrix  # here, not at import: `skyroute validate` needs no scipy
        from scipy.sparse.csgraph import dijkstra
        rev_hops = csr_matrix((np.ones(src.size), (dst, src)), shape=(n, n))
        hops = dijkstra(rev_hops, directed=True, indices=lat.goal, unweighted=True)
        rev_cost = csr_matrix((e_obj[src, slot] + TINY, (dst, src)), shape=(n, n))
        togo = dijkstra(rev_cost, directed=True, indices=lat.goal)
        dist = np.linalg.norm(P - P[lat.goal], axis=1)
        per_metre = float(np.median(e_obj[src, slot] / lat.edge_length[src, slot])) if src.size else 1.0
        if not (per_metre > 0 and math.isfinite(per_metre)):
            per_metre = 1.0  # all-zero weights: any positive exchange rate keeps the rule well defined
        return cls(nbr, edge, heading, turn, turn_ok, terminal, initial, hops, dist, togo, unit, per_metre, lat.start)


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
        x = power(x, beta)
        x.setflags(write=False)
        model._cache[key] = x
    return model._cache[key]


def power(x: np.ndarray, beta: float) -> np.ndarray:
    """``x ** beta`` in place, by repeated multiplication for small integer ``beta`` (several times faster)."""
    if beta == int(beta) and 1 <= beta <= 8:
        base = x.copy() if beta > 1 else x
        for _ in range(int(beta) - 1):
            x *= base
        return x
    return np.power(x, beta, out=x)
