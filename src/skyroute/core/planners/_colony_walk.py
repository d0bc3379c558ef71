"""The colony's hot loop: one iteration's walks, all ants advancing together (the engine is in ``_colony``).

An ant's state is ``node * H + h``, ``h`` the heading class of the edge it arrived by (0: none yet);
on lattices small enough for :func:`~.colony_model.step_weights` every step is a handful of lookups in
tables per (state, slot), built once per problem (:func:`_state_tables`), and one per (node, slot) of
the pheromone and the strategy's factor, built once per iteration. Larger lattices compute the step weights per step from the
:class:`~.colony_model.StepModel` instead; both give the same walks for the same draws.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..problem import Problem
from .colony_model import ColonyGraph, StepModel, power

if TYPE_CHECKING:
    from ._colony import ColonyPlanner

_RACE_CHUNK = 16  # steps of exponential draws made at once


@dataclass
class Walks:
    """The ants of one iteration: node sequences, objectives, and which reached the goal."""

    paths: np.ndarray  # (n_ants, max_steps + 1) node indices; only the first ``length`` of a row are the walk
    length: np.ndarray  # (n_ants,) number of nodes
    score: np.ndarray  # (n_ants,) objective (inf for ants that did not arrive)
    arrived: np.ndarray  # (n_ants,) bool

    def nodes(self, ant: int) -> np.ndarray:
        return self.paths[ant, : self.length[ant]]


def walk(graph: ColonyGraph, problem: Problem, tau: np.ndarray, model: StepModel, inv_factor: np.ndarray | None,
         params: ColonyPlanner, rng: np.random.Generator, max_steps: int, bound: float = math.inf,
         weights: np.ndarray | None = None) -> Walks:
    """One iteration's walks, all ants advancing together, then the ACS local update of ``tau``.

    ``tau`` is (n+1,) with the sink last; ``model`` from :func:`step_model`; ``inv_factor`` the
    inverse of the strategy's factor from :func:`inverse_eta` (None: 1); ``weights`` from
    :func:`step_weights` (the same numbers before the factor and pheromone, tabulated; None computes
    them per step). The draw is an exponential race, ``argmin E_s / w_s`` with ``E_s ~ Exp(1)``, which
    picks slot ``s`` with probability ``w_s / sum(w)`` in two array operations. Every second step, a
    walk is abandoned when its objective so far plus the state's cost-to-go lower bound exceeds
    ``bound`` (it cannot become the best).
    """
    # One function on purpose: this is the colony's hot loop (every ant step of every iteration, ~1 us
    # per array operation on arrays of n_ants x k), and the lookups, the race and the bound share locals
    # that helper calls would re-fetch per step. Set-up and the local update are helpers (once a walk).
    lat = problem.lattice
    n, k = lat.mask.shape
    A, H = params.n_ants, graph.turn.shape[0]
    goal, inf = np.int64(lat.goal), math.inf
    tau_w = tau if params.alpha == 1.0 else tau**params.alpha
    tabulated = weights is not None
    if tabulated:
        nbr_rows, next_state, gain, w_rows, per_slot = _iteration_tables(problem, graph, weights, tau_w,
                                                                         inv_factor, params.beta)
    else:
        move, offset, turn_w = model.move, model.offset.ravel(), model.turn.ravel()
        head_f, edge_f, turn_f = graph.heading.ravel(), graph.edge.ravel(), graph.turn.ravel()
    togo, terminal = model.togo, graph.terminal
    prune = math.isfinite(bound)
    slack = np.float64(bound + 1e-9 * max(1.0, abs(bound)) if prune else inf)  # numpy scalars compare faster
    track_course = problem.cache("colony_track_course", lambda: bool(np.any(terminal != 0.0)))
    hops = graph.hops[lat.start]  # no ant, live or not, is on the goal before step hops - 1
    first_arrival = int(hops) - 1 if math.isfinite(hops) else max_steps

    ar_k, row0_flat, row0 = _ant_offsets(A, n + 1, k)
    blocked = np.zeros(A * (n + 1))  # +inf once an ant has visited a node (tabu)
    blocked[row0_flat + lat.start] = inf
    cur = np.full(A, lat.start)
    state = cur * H  # (node, previous heading 0)
    prev_h = np.zeros(A, np.int64)  # per-step weights: heading class of the previous edge
    last_h = np.zeros(A, np.int64)  # last edge with horizontal extent, for the final course
    live, arrived = np.ones(A, bool), np.zeros(A, bool)
    score, final = np.full(A, problem.objective_offset), np.full(A, inf)
    paths = np.full((A, max_steps + 1), -1, np.int64)
    paths[:, 0] = lat.start
    length = np.ones(A, np.int64)
    race, step = None, -1  # exponential draws, _RACE_CHUNK steps at a time (most walks end long before max_steps)
    # Ants that have arrived or are stuck keep stepping with live = False (cheaper than compacting
    # arrays); nothing they do after that counts, and an arrival's score is frozen in ``final``.
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for step in range(max_steps):
            if step % _RACE_CHUNK == 0:
                race = rng.standard_exponential((_RACE_CHUNK, A, k))
                np.maximum(race, 1e-300, out=race)  # > 0: no 0 * inf
            if tabulated:
                nb = nbr_rows.take(state, 0)
                cost = w_rows.take(state, 0)
                cost *= per_slot.take(cur, 0)  # per step: cheaper than a (state, slot) table per iteration
            else:
                nb = graph.nbr.take(cur, 0)
                cost = move.take(cur, 0) + turn_w.take(prev_h[:, None] * H + graph.heading.take(cur, 0))
                cost -= offset.take(state)[:, None]
                if inv_factor is not None:
                    cost *= inv_factor.take(cur, 0)
                cost = power(cost, params.beta)
                cost /= tau_w.take(nb)
            cost *= race[step % _RACE_CHUNK]
            cost += blocked.take(nb + row0)
            slot = cost.argmin(1)
            pick = ar_k + slot
            live &= np.isfinite(cost.take(pick))  # a dead end: no unvisited usable neighbour
            nxt = nb.take(pick)
            if tabulated:
                flat = state * k + slot
                score += gain.take(flat)
                state = next_state.take(flat)
                h_new = state % H if track_course else None
            else:
                flat = cur * k + slot
                h_new = head_f.take(flat)
                score += edge_f.take(flat) + turn_f.take(prev_h * H + h_new)
                if step == 0:
                    score += graph.initial.take(h_new)  # leaving the start: the turn from its course
                prev_h, state = h_new, nxt * H + h_new
            cur = nxt
            if track_course:
                last_h = np.where(h_new > 0, h_new, last_h)
            blocked.put(row0_flat + nxt, inf)
            paths[:, step + 1] = nxt
            length += live
            if prune and step & 1:
                live &= score + togo.take(state) <= slack
            if step >= first_arrival:
                at_goal = nxt == goal
                if np.count_nonzero(at_goal):
                    at_goal &= live
                    final[at_goal] = score[at_goal] + terminal.take(last_h[at_goal])
                    arrived |= at_goal
                    live &= ~at_goal
            if not np.count_nonzero(live):
                break
    _local_update(tau, paths[:, 1 : step + 2], length - 1, params)
    return Walks(paths, length, final, arrived)


def _iteration_tables(problem: Problem, graph: ColonyGraph, weights: np.ndarray, tau_w: np.ndarray,
                      inv_factor: np.ndarray | None, beta: float) -> tuple[np.ndarray, ...]:
    """The tabulated walk's tables: per problem (:func:`_state_tables`) and, per iteration, ``per_slot``.

    ``per_slot`` (n+1, k) is the pheromone and the strategy's factor of each move, ``tau_j^-alpha
    inv_factor^beta``; the walk multiplies the rows of ``w_rows`` (``weights`` per (state, slot)) by it.
    """
    k = graph.nbr.shape[1]
    per_slot = 1.0 / tau_w.take(graph.nbr)
    if inv_factor is not None:
        per_slot *= power(inv_factor.copy(), beta)
    return (*_state_tables(problem, graph), np.ascontiguousarray(weights).reshape(-1, k), per_slot)


def _local_update(tau: np.ndarray, steps: np.ndarray, n_steps: np.ndarray, params: ColonyPlanner) -> None:
    """ACS local update (Eq. 16) in place, once per ant per node it entered: ``tau <- (1 - xi) tau + xi tau0``.

    ``steps`` (n_ants, m): the nodes entered, of which the first ``n_steps`` of each row count.
    """
    walked = steps[np.arange(steps.shape[1])[None, :] < n_steps[:, None]]
    visits = np.bincount(walked, minlength=tau.size)  # <= n_ants: a walk enters a node once
    tau[:] = params.tau0 + (tau - params.tau0) * _decay(1.0 - params.xi, params.n_ants).take(visits)


@functools.lru_cache(maxsize=16)
def _ant_offsets(n_ants: int, n1: int, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each ant's offset in a flat (n_ants, k) array, in its (n1,) tabu row, and that one as a full (n_ants, k)."""
    ar_k = np.arange(n_ants) * k
    row0_flat = np.arange(n_ants) * n1
    row0 = np.repeat(row0_flat[:, None], k, 1)  # full: a same-shape add is cheaper than a broadcast one
    for x in (ar_k, row0_flat, row0):
        x.setflags(write=False)
    return ar_k, row0_flat, row0


def _state_tables(problem: Problem, graph: ColonyGraph) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per (state, slot): the neighbour ((n+1) H, k), and flat, the next state and the score increment (cached)."""
    def build():
        nbr3, next_row, gain = graph.lookup()
        k = graph.nbr.shape[1]
        next_state = next_row // k
        next_state.setflags(write=False)
        return nbr3.reshape(-1, k), next_state, gain
    return problem.cache("colony_state_tables", build)


@functools.lru_cache(maxsize=16)
def _decay(base: float, n_ants: int) -> np.ndarray:
    """``base ** v`` for ``v = 0 .. n_ants`` (the same numbers as ``base ** visits``, looked up)."""
    out = base ** np.arange(n_ants + 1)
    out.setflags(write=False)
    return out
