"""Stage 1 of refinement: line-of-sight pruning that keeps clearance, then N waypoints with bounded spacing.

A lattice path is a staircase of short edges; its corners are lattice points, not the obstacle corners
the optimum bends around. Pruning replaces runs of edges by straight shortcuts whose swept capsule
(vehicle radius plus ``margin``) is clear, so the shortcut keeps at least ``margin`` of clearance. The
pruned polyline is then split into ``n`` waypoints: its corners are kept (a uniform arc-length
resampling would cut them, and the cut could collide), and the remaining points go to the pieces in
proportion to their length.
"""

from __future__ import annotations

import heapq
import math

import numpy as np

from ..core.collision import CollisionWorld
from ..core.scenario import Scenario


def min_spacing(scenario: Scenario) -> float:
    """Spacing (m) at which a turn of ``max_turn_deg`` per waypoint keeps radius >= the vehicle's limit.

    Three waypoints ``l`` apart that turn by ``theta`` lie on a circle of radius ``l / (2 sin(theta / 2))``,
    so ``l >= R * 2 sin(max_turn / 2)`` keeps every turn at radius ``R`` or more, with ``R`` the vehicle's
    ``turn_radius_limit`` (``min_turn_radius`` or the bank limit's ``v^2 / (g tan(bank))``). 0 without one.
    """
    veh = scenario.vehicle
    radius = veh.turn_radius_limit
    if radius <= 0:
        return 0.0
    return radius * 2.0 * math.sin(math.radians(min(veh.max_turn_deg, 180.0)) / 2.0)


def _dedupe(path: np.ndarray) -> np.ndarray:
    keep = np.r_[True, np.linalg.norm(np.diff(path, axis=0), axis=1) > 1e-12]
    return path[keep]


def _additive_coefficients(cost) -> np.ndarray:
    """Per raw term, its weight over its normaliser's scale; 0 for turn and attack (not additive)."""
    coef = cost.weights.as_array() / cost.normalizer.scales()
    coef[[1, 6]] = 0.0
    return coef


def _additive_cost(cost, a: np.ndarray, b: np.ndarray, coef: np.ndarray | None = None) -> np.ndarray:
    """Weighted, normalised additive terms (all but turn and attack) of segments a[k]-b[k]."""
    raw, _ = cost.segment_terms(a, b)
    return raw @ (_additive_coefficients(cost) if coef is None else coef)


class _Shortcuts:
    """Whether the shortcut ``p[i] -> p[j]`` of a path may replace the edges between (see :func:`prune`),
    memoised, with batches of candidates evaluated in one pass: per-call overhead, not the samples,
    dominated pruning (about 0.4 ms a candidate on a 30-shape world, 100-200 candidates a plan)."""

    def __init__(self, p: np.ndarray, world: CollisionWorld, margin: float, cost, coef):
        scenario = world.scenario
        self.p, self.world, self.margin, self.cost, self.coef = p, world, margin, cost, coef
        self.radius = scenario.vehicle.radius + margin
        # Analytic distances settle most shortcuts without FCL (about 100x cheaper per point); meshes and
        # terrain have no cheap exact distance, so there FCL decides every shortcut.
        self.analytic = scenario.terrain is None and not any(s.type == "mesh" for _, _, s in scenario.all_shapes())
        self.slack = getattr(world, "tessellation_error", 0.0) + 1e-9 * float(np.max(scenario.bounds.hi - scenario.bounds.lo))
        self.spacing = max(scenario.feature_size / 8.0, 1e-12)
        self.edge_cost = np.r_[0.0, np.cumsum(_additive_cost(cost, p[:-1], p[1:], coef))] if cost is not None else None
        self.known: dict[tuple[int, int], bool] = {}

    def clear(self, i: int, j: int) -> bool:
        if (i, j) not in self.known:
            self.prefetch(i, [j])
        return self.known[i, j]

    def prefetch(self, i: int, js) -> None:
        """Decide the shortcuts from ``i`` to each of ``js`` (indices past the path's end are skipped)."""
        p, n = self.p, len(self.p)
        js = np.array(sorted({j for j in js if i < j < n and (i, j) not in self.known}), int)
        if js.size == 0:
            return
        ok = np.ones(js.size, bool)
        scored = np.zeros(js.size, bool)  # candidates the cost sampled, with its clearance bound (low, gap)
        low, gap = np.zeros(js.size), np.zeros(js.size)
        if self.edge_cost is not None:
            scored = js > i + 1
            if scored.any():
                replaced = self.edge_cost[js[scored]] - self.edge_cost[i]
                raw, _, (low[scored], gap[scored]) = self.cost.segment_terms(
                    np.repeat(p[i : i + 1], scored.sum(), axis=0), p[js[scored]], clearance=True)
                ok[scored] = raw @ self.coef <= replaced + 1e-12 * np.maximum(np.abs(replaced), 1.0)
        todo, scored, low, gap = js[ok], scored[ok], low[ok], gap[ok]
        decided = np.zeros(todo.size, bool)
        verdict = np.zeros(todo.size, bool)
        if self.analytic and todo.size:
            # The cost's own samples settle most shortcuts it scored; only the rest are sampled again at
            # the clearance's finer spacing (a second pass over all of them made pruning 20% slower, for
            # the same verdicts on 65 worlds).
            if scored.any():
                influence = self.cost.influence
                decided[scored], verdict[scored] = self._decide(np.minimum(low[scored], influence), gap[scored],
                                                                low[scored] < influence)
            again = ~decided
            if again.any():
                length = np.linalg.norm(p[todo[again]] - p[i], axis=1)
                m = np.minimum(np.maximum(8, np.ceil(length / self.spacing)), 512).astype(int)
                t = np.concatenate([np.linspace(0.0, 1.0, k + 1) for k in m])[:, None]
                ends = np.repeat(p[todo[again]], m + 1, axis=0)
                c = self.world.scenario.clearance(p[i] + t * (ends - p[i]))
                fine = np.minimum.reduceat(c, np.r_[0, np.cumsum(m + 1)[:-1]])
                decided[again], verdict[again] = self._decide(fine, 0.5 * length / m, np.ones(again.sum(), bool))
        rest = todo[~decided]
        if rest.size:
            verdict[~decided] = self.world.segments_clear(np.repeat(p[i : i + 1], rest.size, axis=0), p[rest], self.radius)
        ok[ok] = verdict
        self.known.update({(i, int(j)): bool(v) for j, v in zip(js, ok, strict=True)})

    def _decide(self, low: np.ndarray, gap: np.ndarray, exact: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(decided, clear)`` per shortcut from ``low`` (m), a lower bound on the clearance at its samples
        (their true smallest value where ``exact``), no point of it farther than ``gap`` (m) from a sample."""
        blocked = exact & (low < self.margin)  # a sample within the margin: FCL's capsule would touch too
        free = ~blocked & (low - self.margin - gap > self.slack)  # 1-Lipschitz: the whole capsule is clear
        return blocked | free, free


def _bisection_probes(good: int, bad: int, depth: int) -> list[int]:
    """Every index the bisection between ``good`` and ``bad`` can probe in its first ``depth`` steps."""
    probes, level = [], [(good, bad)]
    for _ in range(depth):
        nxt = []
        for lo, hi in level:
            if hi - lo > 1:
                mid = (lo + hi) // 2
                probes.append(mid)
                nxt += [(lo, mid), (mid, hi)]
        level = nxt
    return probes


def prune(path: np.ndarray, world: CollisionWorld, *, margin: float = 0.0, passes: int = 2,
          cost=None) -> np.ndarray:
    """Greedy line-of-sight shortcutting that keeps ``margin`` (m) of clearance.

    From each kept vertex, the farthest vertex reachable by a monotone run of clear shortcuts is found
    by galloping then bisection over the remaining vertices (``O(log n)`` capsule checks per kept vertex);
    a shortcut is clear when its capsule of radius ``vehicle.radius + margin`` touches nothing. Where
    even the next original edge is not clear with the margin (lattice edges may graze a surface), that
    edge is kept as it is, so pruning never makes a path worse than its input.

    Parameters
    ----------
    path : (n, dim) float array, m
    world : CollisionWorld
    margin : float, m
    passes : int
        Repetitions; a second pass shortcuts across the first pass's vertices.
    cost : CostModel, optional
        With it, a shortcut is taken only if its additive weighted cost (length, altitude, threat and
        the ramps) is no higher than that of the edges it replaces: a plan that keeps its distance from
        obstacles on purpose keeps it, and the refinement starts where the plan's cost is.

    Returns
    -------
    (m, dim) float array, m <= n, same first and last point.
    """
    p = _dedupe(np.asarray(path, float))
    coef = _additive_coefficients(cost) if cost is not None else None
    for _ in range(max(1, passes)):
        if len(p) <= 2:
            break
        shortcuts = _Shortcuts(p, world, margin, cost, coef)
        clear = shortcuts.clear
        kept = [0]
        i, n = 0, len(p)
        while i < n - 1:
            # The gallop's probes from i, evaluated together: one batch instead of a call each.
            shortcuts.prefetch(i, [n - 1, *(i + 2**k for k in range(1, int(math.log2(max(n - i, 2))) + 1))])
            if clear(i, n - 1):
                kept.append(n - 1)
                break
            good, step = i + 1, 1
            bad = n - 1
            while good + step < n - 1:  # gallop: i -> good + step while clear
                if clear(i, good + step):
                    good += step
                    step *= 2
                else:
                    bad = good + step
                    break
            shortcuts.prefetch(i, _bisection_probes(good, bad, depth=4))
            while bad - good > 1:  # bisect between the last clear and the first blocked vertex
                mid = (good + bad) // 2
                if clear(i, mid):
                    good = mid
                else:
                    bad = mid
            kept.append(good)
            i = good
        new = p[kept]
        if len(new) == len(p):
            break
        p = new
    return p


def resample(path: np.ndarray, n: int, *, min_spacing: float = 0.0) -> np.ndarray:
    """``n`` waypoints along a polyline, keeping its corners, spacing as even as the corners allow.

    Each piece of the polyline gets ``k_j >= 1`` equal sub-segments with ``sum k_j = n - 1``, allotted
    so that the longest sub-segment is as short as possible, then rebalanced so that no sub-segment is shorter than
    ``min_spacing`` where the piece is long enough (a piece shorter than ``min_spacing`` stays whole).

    Parameters
    ----------
    path : (m, dim) float array, m
    n : int
        Number of waypoints, at least the number of corners plus the two ends.
    min_spacing : float, m

    Returns
    -------
    (n, dim) float array; if the polyline has more vertices than ``n``, it is returned unchanged.
    """
    p = _dedupe(np.asarray(path, float))
    pieces = len(p) - 1
    if pieces < 1:
        return np.repeat(p[:1], max(n, 2), axis=0)
    if n - 1 <= pieces:
        return p
    L = np.linalg.norm(np.diff(p, axis=0), axis=1)
    # Each piece gets one sub-segment, then each further one goes to the piece whose sub-segments are
    # longest: this minimises the largest spacing (a proportional share cannot, once short pieces
    # have each taken their one).
    k = np.ones(pieces, dtype=int)
    heap = [(-L[j], j) for j in range(pieces)]
    heapq.heapify(heap)
    for _ in range(n - 1 - pieces):
        _, j = heapq.heappop(heap)
        k[j] += 1
        heapq.heappush(heap, (-L[j] / k[j], j))
    if min_spacing > 0:
        # Move sub-segments from pieces whose spacing is below the bound to the piece with most room.
        for _ in range(int(k.sum())):
            short = np.flatnonzero((L / k < min_spacing) & (k > 1))
            if short.size == 0:
                break
            j = int(short[np.argmin(L[short] / k[short])])
            k[j] -= 1
            k[int(np.argmax(L / (k + 1)))] += 1
    out = [p[:1]]
    for j in range(pieces):
        t = np.arange(1, k[j] + 1)[:, None] / k[j]
        out.append(p[j] + t * (p[j + 1] - p[j]))
    return np.vstack(out)


def resample_uniform(path: np.ndarray, n: int) -> np.ndarray:
    """``n`` waypoints evenly spaced in arc length along a polyline (m); corners between them are cut."""
    from ..core.polyline import arc_length

    p = _dedupe(np.asarray(path, float))
    s = arc_length(p)
    t = np.linspace(0.0, s[-1], n)
    return np.column_stack([np.interp(t, s, p[:, k]) for k in range(p.shape[1])])


def with_courses(path: np.ndarray, world: CollisionWorld, *, lead: float, margin: float = 0.0) -> np.ndarray:
    """Prepend a lead-out along ``start.course_deg`` and append a lead-in along ``goal.attack_course_deg``.

    The NLP must leave along the start course and arrive within the attack tolerance; a warm start that
    already does so is far easier for it. Each point ``lead`` (m) from the start (goal) is added only if
    it lies in bounds and the new segment and its join to the path are clear with ``margin``; the
    path is left unchanged otherwise.
    """
    p = np.asarray(path, float)
    s = world.scenario
    radius = s.vehicle.radius + margin
    lo, hi = s.bounds.lo, s.bounds.hi

    def point(origin, course_deg, sign):
        c = math.radians(course_deg)
        e = np.zeros(s.dim)
        e[0], e[1] = math.sin(c), math.cos(c)
        return origin + sign * lead * e

    if s.start.course_deg is not None and len(p) >= 2:
        q = point(p[0], s.start.course_deg, 1.0)
        if np.all((q >= lo) & (q <= hi)) and world.segments_clear(np.array([p[0], q]), np.array([q, p[1]]), radius).all():
            p = np.vstack([p[:1], q, p[1:]])
    if s.goal.attack_course_deg is not None and len(p) >= 2:
        q = point(p[-1], s.goal.attack_course_deg, -1.0)
        if np.all((q >= lo) & (q <= hi)) and world.segments_clear(np.array([p[-2], q]), np.array([q, p[-1]]), radius).all():
            p = np.vstack([p[:-1], q, p[-1:]])
    return p


def spacing(path: np.ndarray) -> np.ndarray:
    """Segment lengths (m) of a polyline."""
    return np.linalg.norm(np.diff(np.asarray(path, float), axis=0), axis=1)


def straight_line(scenario: Scenario, n: int) -> np.ndarray:
    """``n`` evenly spaced waypoints from start to goal (the cold start of the NLP)."""
    t = np.linspace(0.0, 1.0, n)[:, None]
    return scenario.start_point + t * (scenario.goal_point - scenario.start_point)
