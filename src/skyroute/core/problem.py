"""A planning problem: scenario, lattice, collision world and cost model, bundled once."""

from __future__ import annotations

import math
from collections.abc import Callable, Hashable
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, TypeVar

import numpy as np

from .collision import CollisionWorld
from .cost import CostModel
from .lattice import Lattice
from .scenario import Scenario
from .terms import Weights

T = TypeVar("T")

LATTICE_HEADING_STEP_DEG = 45.0  # smallest non-zero heading change between lattice edges (8/26-connected)


def judging_cost(scenario: Scenario, weights: Weights | None = None) -> CostModel:
    """The cost model whose violations judge a path's status: the vehicle's limits, turns counted from
    the lattice allowance (the larger of ``max_turn_deg`` and the 45 deg lattice heading step)."""
    return CostModel(scenario, weights=weights,
                     turn_limit_deg=max(scenario.vehicle.max_turn_deg, LATTICE_HEADING_STEP_DEG))


@dataclass(eq=False)
class Problem:
    """What every discrete planner needs; expensive parts are built once and cached.

    ``edge_objective`` is the additive part of the objective per directed lattice edge (n, k): the
    weighted, normalised per-segment terms plus the penalty of additive violations. Turn and terminal
    parts are added by :meth:`turn_objective` and :meth:`terminal_objective`, so that for any lattice
    path ``objective = offset + sum(edges) + sum(turns) + terminal`` exactly, before clipping.
    """

    scenario: Scenario
    lattice: Lattice
    world: CollisionWorld
    cost: CostModel
    _memo: dict = field(default_factory=dict, repr=False)

    @classmethod
    def build(cls, scenario: Scenario, *, resolution: float | None = None, weights: Weights | None = None,
              cost: CostModel | None = None, world: CollisionWorld | None = None) -> Problem:
        """Build the lattice, FCL world and cost model of ``scenario``.

        Lattice headings are 45 deg apart, so a vehicle turn limit below 45 deg cannot be met by any
        lattice path; the default cost model then counts turn violations from 45 deg (every turn still
        costs in the turn term) and leaves the true limit to refinement. Pass ``cost`` to override.
        """
        world = world or CollisionWorld(scenario)
        lattice = Lattice.build(scenario, resolution, world=world)
        if cost is None:
            cost = judging_cost(scenario, weights)
        return cls(scenario, lattice, world, cost)

    def cache(self, key: Hashable, build: Callable[[], T]) -> T:
        """The value kept under ``key`` on this problem, made by ``build()`` on first use.

        For data derived from the problem alone (a planner's graph, a field, a heuristic table) that
        several plans on the same problem reuse. Keys are the caller's: include every parameter the
        value depends on. Values are shared, so builders should return read-only arrays.
        """
        try:
            return self._memo[key]
        except KeyError:
            value = self._memo[key] = build()
            return value

    def cached(self, key: Hashable) -> Any | None:
        """The value kept under ``key`` by :meth:`cache`, or None when none was built yet."""
        return self._memo.get(key)

    def with_weights(self, weights: Weights) -> Problem:
        """Same lattice and geometry under other weights (edge raw values are reused)."""
        other = Problem(self.scenario, self.lattice, self.world, self.cost.with_weights(weights))
        other._memo["edge_raw"] = self.edge_raw
        return other

    @cached_property
    def edge_raw(self) -> tuple[np.ndarray, np.ndarray]:
        """Raw terms (m, 7) and violations (m, 6) of the lattice's directed edges, in ``np.nonzero(mask)`` order."""
        if "edge_raw" in self._memo:
            return self._memo["edge_raw"]
        lat = self.lattice
        n = lat.n_nodes
        src, slot = np.nonzero(lat.mask)
        dst = lat.neighbors[src, slot]
        # Every term but the climb excess is the same both ways along an edge, and the endpoints are
        # shared by all of a node's edges: sample each undirected edge once and each node once.
        key = np.minimum(src, dst) * n + np.maximum(src, dst)
        _, first, pair = np.unique(key, return_index=True, return_inverse=True)
        P = lat.points
        r, v = self.cost.segment_terms(P[src[first]], P[dst[first]], endpoints=False)
        r, v = r[pair], v[pair]
        at_node = self.cost.point_violations(P)
        v = np.maximum(v, np.maximum(at_node[src], at_node[dst]))
        if P.shape[1] == 3:
            v[:, 3] = self.cost.climb_violation(P[dst] - P[src])
        return r, v

    @cached_property
    def edge_objective(self) -> np.ndarray:
        """(n, k) additive objective of each directed edge (inf where the edge is absent)."""
        raw, viol = self.edge_raw
        coef = self.cost.weights.as_array() / self.cost.normalizer.scales()
        coef[1] = coef[6] = 0.0  # turn and attack are not per-edge
        out = np.full(self.lattice.mask.shape, np.inf)
        out[self.lattice.mask] = raw @ coef + self.cost.penalty_weight * viol.sum(axis=1)
        return out

    @property
    def objective_offset(self) -> float:
        """Constant of the length normalisation: -w_length * d_sg / (L_max - d_sg)."""
        nz = self.cost.normalizer
        return -self.cost.weights.length * nz.d_sg / (nz.length_max - nz.d_sg)

    def turn_objective(self, theta: np.ndarray) -> np.ndarray:
        """Objective of heading changes ``theta`` (rad) at interior nodes."""
        c = self.cost
        return c.weights.turn * np.asarray(theta) / c.normalizer.turn_max + c.penalty_weight * c.turn_violation(theta)

    def initial_objective(self, course_deg: np.ndarray) -> np.ndarray:
        """Objective of leaving the start on first ``course_deg`` (vectorised; NaN course costs 0): the
        penalty of a turn from ``start.course_deg`` beyond the turn limit (see ``CostModel.start_violation``)."""
        c = self.cost
        return c.penalty_weight * c.start_violation(np.atleast_1d(np.asarray(course_deg, float)))

    def terminal_objective(self, course_deg: np.ndarray) -> np.ndarray:
        """Objective of arriving with final ``course_deg`` (vectorised; NaN course costs 0)."""
        c = self.cost
        course = np.atleast_1d(np.asarray(course_deg, float))
        if self.scenario.goal.attack_course_deg is None:
            return np.zeros_like(course)
        out = np.zeros_like(course)
        for i, cd in enumerate(course):
            if math.isnan(cd):
                continue
            _, norm, exc = c.attack_terms(float(cd))
            out[i] = c.weights.attack * norm + c.penalty_weight * exc
        return out
