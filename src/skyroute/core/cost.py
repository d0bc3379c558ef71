"""The seven-term normalised weighted cost that scores every path (Paper A, Eqs. 1-11).

For a polyline ``P_0..P_n`` (order everywhere: ``length, turn, altitude, threat, obstacle, no_fly, attack``):

=========  ====================================================================  ==============================
term       raw value                                                             normalised by (linear, clipped)
=========  ====================================================================  ==============================
length     sum l_i (m)                                                           [d_sg, L_max]
turn       sum theta_i, horizontal heading change at interior nodes (rad)        [0, 2 pi]
altitude   sum l_i * mean_m |h - cruise| (3D only; m^2)                           [0, d_sg (h_max - cruise)]
threat     sum l_i * mean_m sum_k I_k max(0, R_k / d - 1)                        [0, d_sg max_k I_k]
obstacle   sum l_i * mean_m max(ramp(clearance), fence): ramp 1 at contact,       [0, d_sg]
           0 at ``influence``; fence the same ramp of the side-wall clearance,
           0 at ``boundary_margin``
no_fly     the same against no-fly zones                                         [0, d_sg]
attack     deviation of the final course from ``attack_course_deg`` (rad)        trapezoid: 0 in tolerance, 1 at 90 deg
=========  ====================================================================  ==============================

"mean_m" averages over the midpoints of ``M`` equal pieces of the segment, ``M = max(2, ceil(l_i / h))``
with ``h`` the sample spacing. Every term but ``turn`` and ``attack`` is therefore a sum of per-segment
values that depend only on the segment's endpoints, which is what lets ``LatticeSearch`` be exact and the
colony score ants incrementally from precomputed edge values.

The boundary fence: an operator rejects a route flown along the geofence, so the side walls of the
bounds (x and y) weigh like an obstacle in the obstacle term (the ramp of the clearance to the nearest
hazard, walls included). The floor and ceiling are not fenced: the altitude band and the cruise term
already govern height. The fence is a cost, never a violation (the lattice and the NLP keep paths inside
the box as hard bounds), and its ramp is clipped to [0, 1], so a start or goal on the map edge stays
feasible and pays the same bounded toll for every way out: plans leave the edge by the shortest way
and keep off it elsewhere.

Hard-constraint violations are reported separately and never folded into the normalised terms; discrete
planners minimise ``total + penalty_weight * sum(violations)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from ..errors import ScenarioError
from .distance import dist_to
from .polyline import angle_between, climb_angles, course_deg, course_deg_of, dedupe
from .scenario import Scenario
from .terms import TERMS, Weights
from .terms import CostBreakdown as CostBreakdown
from .terms import Normalizer as Normalizer

VIOLATIONS: tuple[str, ...] = ("collision", "no_fly", "turn", "climb", "altitude", "attack", "start_course")
"""Violation keys: penetration depths as a fraction of the influence distance; angle excesses in rad
(turn and climb/dive summed over nodes/segments, attack beyond tolerance, the first segment's turn
from ``start.course_deg`` beyond the turn limit); altitude excursion as a fraction of the altitude band."""

PENALTY_WEIGHT = 100.0
"""Default K: a violation of 0.01 (e.g. 0.6 deg of excess turn) outweighs the whole normalised cost (<= 1)."""

_THREAT_EPS = 1e-3  # floor on threat distances (m): keeps R/d finite on top of a threat


@dataclass(frozen=True, eq=False)
class CostModel:
    """Scores paths of a scenario with the seven-term cost.

    Parameters
    ----------
    scenario : Scenario
    weights : Weights, default ``Weights.paper_default()``
    normalizer : Normalizer, default ``Normalizer.for_scenario(scenario)``
    influence : float, m
        Clearance at which the obstacle and no-fly ramps reach 0; default 10% of the smaller horizontal extent.
    boundary_margin : float, m
        Side-wall clearance at which the boundary fence reaches 0; default the scenario's
        ``bounds.margin``, else ``influence``. 0 turns the fence off.
    sample_spacing : float, m
        Spacing ``h`` of the per-segment samples; default from the smallest world feature.
    penalty_weight : float
        K in ``total + K * sum(violations)``.
    turn_limit_deg : float, deg
        Heading change per node above which the turn violation counts; default the vehicle's
        ``max_turn_deg``. Lattice problems raise it to the lattice's 45 deg heading step when the vehicle's
        limit is finer (see ``Problem.build``), because no lattice path could meet it; refinement then
        enforces the vehicle's true limit.
    """

    scenario: Scenario
    weights: Weights = None  # type: ignore[assignment]
    normalizer: Normalizer = None  # type: ignore[assignment]
    influence: float = None  # type: ignore[assignment]
    sample_spacing: float = None  # type: ignore[assignment]
    penalty_weight: float = PENALTY_WEIGHT
    turn_limit_deg: float = None  # type: ignore[assignment]
    boundary_margin: float = None  # type: ignore[assignment]
    _cache: dict = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        s = self.scenario
        if self.weights is None:
            object.__setattr__(self, "weights", Weights.paper_default())
        elif isinstance(self.weights, dict):
            object.__setattr__(self, "weights", Weights.from_dict(self.weights))
        if self.normalizer is None:
            object.__setattr__(self, "normalizer", Normalizer.for_scenario(s))
        extent = float(np.min(s.bounds.hi[:2] - s.bounds.lo[:2]))
        if self.influence is None:
            object.__setattr__(self, "influence", 0.1 * extent)
        if self.sample_spacing is None:
            radii = [t.radius for t in s.threats]
            h = min([self.influence, s.feature_size] + radii) / 4.0
            object.__setattr__(self, "sample_spacing", max(h, 1e-6 * extent))
        if self.turn_limit_deg is None:
            object.__setattr__(self, "turn_limit_deg", float(s.vehicle.max_turn_deg))
        for name in ("influence", "sample_spacing", "penalty_weight", "turn_limit_deg"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ScenarioError(f"must be a positive finite number, got {v!r}", field=f"CostModel.{name}")
        if self.boundary_margin is None:
            object.__setattr__(self, "boundary_margin", s.bounds.margin if s.bounds.margin is not None else self.influence)
        v = self.boundary_margin
        if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
            raise ScenarioError(f"must be a finite number >= 0 (0: no fence), got {v!r}", field="CostModel.boundary_margin")

    def with_weights(self, weights: Weights) -> CostModel:
        """The same model (same normaliser and sampling) under other weights."""
        return replace(self, weights=weights, _cache={})

    # ---- per-segment parts ------------------------------------------------------------------

    def segment_terms(self, a: np.ndarray, b: np.ndarray, *, endpoints: bool = True, clearance: bool = False):
        """Additive raw parts of segments a[k] -> b[k].

        Returns ``(raw (m, 7), viol (m, 6))``: raw has length, 0 (turn), altitude, threat, obstacle,
        no_fly, 0 (attack); viol has collision depth, no-fly depth, 0, climb excess, altitude excursion, 0.
        Collision depths are maxima over the samples (combine with ``max``); the others add.
        ``endpoints=False`` leaves the endpoints out of the depth maxima, for callers that evaluate
        shared endpoints once with :meth:`point_violations` (a lattice's nodes).

        With ``clearance``, also ``(low, gap)``, each (m,): the smallest clearance (m, beyond the vehicle
        radius, to obstacles and no-fly zones) over the segment's samples and endpoints, exact where it is
        below ``influence`` and only known to be at least ``influence`` above it, and the distance (m)
        within which every point of the segment has a sample (half a sample spacing): the segment's
        clearance is at least ``min(low, influence) - gap``, the SDF being 1-Lipschitz.
        """
        a = np.atleast_2d(np.asarray(a, float))
        b = np.atleast_2d(np.asarray(b, float))
        m = len(a)
        s = self.scenario
        raw = np.zeros((m, len(TERMS)))
        viol = np.zeros((m, len(VIOLATIONS)))
        if m == 0:
            return (raw, viol, (np.zeros(0), np.zeros(0))) if clearance else (raw, viol)
        seg = b - a
        L = dist_to(seg, np.zeros(seg.shape[1]))
        raw[:, 0] = L
        M = np.maximum(2, np.ceil(L / self.sample_spacing).astype(np.int64))
        seg_id = np.repeat(np.arange(m), M)
        starts = np.concatenate([[0], np.cumsum(M)[:-1]])
        j = np.arange(seg_id.size) - np.repeat(starts, M)
        t = (j + 0.5) / np.repeat(M, M)
        pts = a[seg_id] + t[:, None] * seg[seg_id]
        # Endpoints join the collision samples only (not the integrals), so node violations count too.
        cpts = np.vstack([pts, a, b]) if endpoints else pts
        r = s.vehicle.radius
        cap = self.influence + r  # beyond the influence distance only "no contact" matters
        surface = agl = None
        if s.dim == 3:  # the ground under the samples once, for the clearance, the cruise term and the band
            surface = s.terrain.surface(cpts) if s.terrain is not None else None
            agl = cpts[:, 2] - (surface[0] if surface is not None else 0.0)
        c_obs = s.obstacle_sdf(cpts, cap, surface) - r
        c_nf = s.no_fly_sdf(cpts, cap) - r
        n_s = len(pts)
        inf = self.influence
        ramp_o = np.maximum(np.clip(1.0 - c_obs[:n_s] / inf, 0.0, 1.0), self.boundary_ramp(pts))
        ramp_n = np.clip(1.0 - c_nf[:n_s] / inf, 0.0, 1.0)
        per = [ramp_o, ramp_n]
        cols = [4, 5]
        if s.threats:
            per.append(self._threat_field(pts))
            cols.append(3)
        if s.dim == 3 and s.vehicle.altitude is not None:
            per.append(np.abs(agl[:n_s] - s.vehicle.altitude.cruise))
            cols.append(2)
        for col, values in zip(cols, per, strict=True):
            raw[:, col] = L * np.add.reduceat(values, starts) / M
        seg_all = np.concatenate([seg_id, np.arange(m), np.arange(m)]) if endpoints else seg_id
        depth_o = np.zeros(m)
        depth_n = np.zeros(m)
        np.maximum.at(depth_o, seg_all, np.maximum(0.0, -c_obs))
        np.maximum.at(depth_n, seg_all, np.maximum(0.0, -c_nf))
        viol[:, 0] = depth_o / inf
        viol[:, 1] = depth_n / inf
        if s.dim == 3:
            viol[:, 3] = self.climb_violation(seg)
            if s.vehicle.altitude is not None:
                ex = np.zeros(m)
                np.maximum.at(ex, seg_all, self._altitude_excursion(cpts, agl))
                viol[:, 4] = ex
        if clearance:
            c = np.minimum(c_obs, c_nf)
            low = np.minimum.reduceat(c[:n_s], starts)
            if endpoints:
                low = np.minimum(low, np.minimum(c[n_s : n_s + m], c[n_s + m :]))
            return raw, viol, (low, 0.5 * L / M)
        return raw, viol

    def boundary_ramp(self, pts: np.ndarray) -> np.ndarray:
        """The boundary fence at points (n, dim): ``clip(1 - (d - r) / boundary_margin, 0, 1)``, (n,).

        ``d`` is the horizontal distance to the nearest side wall, ``r`` the vehicle radius; 0 everywhere
        when ``boundary_margin`` is 0.
        """
        pts = np.atleast_2d(np.asarray(pts, float))
        if self.boundary_margin <= 0:
            return np.zeros(len(pts))
        c = self.scenario.boundary_distance(pts) - self.scenario.vehicle.radius
        return np.clip(1.0 - c / self.boundary_margin, 0.0, 1.0)

    def _altitude_excursion(self, pts: np.ndarray, agl: np.ndarray | None = None) -> np.ndarray:
        """Height above ground outside the altitude band, as a fraction of the band's width (3D, band set);
        ``agl``: the points' altitudes above ground, if the caller has them."""
        band = self.scenario.vehicle.altitude
        agl = self.scenario.altitude_agl(pts) if agl is None else agl
        return np.maximum(0.0, np.maximum(band.min - agl, agl - band.max)) / (band.max - band.min)

    def climb_violation(self, seg: np.ndarray) -> np.ndarray:
        """Flight-path angle beyond the climb (``climb_limit_deg``: climb rate included) or dive limit (rad)
        of each 3D segment vector, (m,)."""
        v = self.scenario.vehicle
        gamma = climb_angles(seg)
        return np.maximum(0.0, gamma - np.radians(v.climb_limit_deg)) + np.maximum(0.0, -gamma - np.radians(v.max_dive_deg))

    def point_violations(self, pts: np.ndarray) -> np.ndarray:
        """Violations at points, (m, 6) in :data:`VIOLATIONS` order: collision and no-fly depth, altitude excursion."""
        s = self.scenario
        pts = np.atleast_2d(np.asarray(pts, float))
        out = np.zeros((len(pts), len(VIOLATIONS)))
        r = s.vehicle.radius
        cap = self.influence + r
        out[:, 0] = np.maximum(0.0, r - s.obstacle_sdf(pts, cap)) / self.influence
        out[:, 1] = np.maximum(0.0, r - s.no_fly_sdf(pts, cap)) / self.influence
        if s.dim == 3 and s.vehicle.altitude is not None:
            out[:, 4] = self._altitude_excursion(pts)
        return out

    def _threat_field(self, pts: np.ndarray) -> np.ndarray:
        total = np.zeros(len(pts))
        for th in self.scenario.threats:
            c = np.zeros(pts.shape[1])
            c[: len(th.position)] = th.position  # a 2D threat in a 3D world sits on z = 0
            d = np.maximum(dist_to(pts, c), _THREAT_EPS)
            total += th.intensity * np.maximum(0.0, th.radius / d - 1.0)
        return total

    def turn_angles(self, path: np.ndarray) -> np.ndarray:
        """Horizontal heading change (rad) at each interior node; 0 where a segment has no horizontal extent."""
        p = dedupe(path)
        if len(p) < 3:
            return np.zeros(0)
        h = np.diff(p[:, :2], axis=0)
        return angle_between(h[:-1], h[1:])

    def final_course(self, path: np.ndarray) -> float | None:
        """Course (deg clockwise from north) of the last segment with horizontal extent, None if there is none."""
        p = np.asarray(path, float)
        h = np.diff(p[:, :2], axis=0)
        nz = np.flatnonzero(np.linalg.norm(h, axis=1) > 1e-12)
        if nz.size == 0:
            return None
        return course_deg_of(h[nz[-1]])

    def attack_terms(self, course_deg: float | None) -> tuple[float, float, float]:
        """(raw deviation rad, normalised trapezoid, violation rad beyond tolerance) of a final course."""
        goal = self.scenario.goal
        if goal.attack_course_deg is None or course_deg is None:
            return 0.0, 0.0, 0.0
        dev = abs((course_deg - goal.attack_course_deg + 180.0) % 360.0 - 180.0)
        tol, full = goal.attack_tolerance_deg, max(self.normalizer.attack_full_deg, goal.attack_tolerance_deg + 1e-9)
        norm = float(np.clip((dev - tol) / (full - tol), 0.0, 1.0))
        return math.radians(dev), norm, math.radians(max(0.0, dev - tol))

    def start_violation(self, course: np.ndarray) -> np.ndarray:
        """Excess (rad) over ``turn_limit_deg`` of the turn from ``start.course_deg`` to first courses (deg,
        clockwise from north; NaN: no horizontal extent, no turn); 0 without a start course."""
        course = np.asarray(course, float)
        start = self.scenario.start.course_deg
        if start is None:
            return np.zeros_like(course)
        dev = np.abs((course - start + 180.0) % 360.0 - 180.0)
        return np.where(np.isnan(course), 0.0, self.turn_violation(np.radians(np.nan_to_num(dev))))

    def turn_violation(self, theta: np.ndarray) -> np.ndarray:
        """Excess heading change (rad) over ``turn_limit_deg`` per turn."""
        return np.maximum(0.0, np.asarray(theta) - math.radians(self.turn_limit_deg))

    # ---- combination ------------------------------------------------------------------------

    def combine(self, raw: np.ndarray, attack_norm: np.ndarray, viol: np.ndarray, *, clip: bool = True):
        """Vectorised normalisation and weighting: raw (B, 7), attack_norm (B,), viol (B, 6).

        Returns ``(normalized (B, 7), weighted (B, 7), total (B,), penalty (B,))``. ``clip=False`` leaves
        saturated terms above 1 (the lattice search's exactly additive sum).
        """
        nz = self.normalizer
        shifted = raw.copy()
        shifted[:, 0] = raw[:, 0] - nz.d_sg
        norm = shifted / nz.scales()
        if clip:
            norm = np.clip(norm, 0.0, 1.0)
        norm[:, 6] = attack_norm
        weighted = norm * self.weights.as_array()
        return norm, weighted, weighted.sum(axis=1), self.penalty_weight * viol.sum(axis=1)

    def evaluate(self, path: np.ndarray) -> CostBreakdown:
        """Evaluate one path (n, dim) in metres."""
        return self.evaluate_batch([path])[0]

    def evaluate_batch(self, paths) -> list[CostBreakdown]:
        """Evaluate many paths (a list of (n_i, dim) arrays) in one vectorised pass."""
        raw, att, viol = self.raw_batch(paths)
        norm, weighted, total, penalty = self.combine(raw, att, viol)
        nz = self.normalizer
        shifted = raw.copy()
        shifted[:, 0] -= nz.d_sg
        sat = shifted / nz.scales() > 1.0
        sat[:, 6] = False
        out = []
        for i in range(len(raw)):
            out.append(CostBreakdown(
                raw=dict(zip(TERMS, raw[i].tolist(), strict=True)),
                normalized=dict(zip(TERMS, norm[i].tolist(), strict=True)),
                weighted=dict(zip(TERMS, weighted[i].tolist(), strict=True)),
                violations=dict(zip(VIOLATIONS, viol[i].tolist(), strict=True)),
                total=float(total[i]),
                penalty=float(penalty[i]),
                saturated=tuple(t for t, f in zip(TERMS, sat[i], strict=True) if f),
            ))
        return out

    def objective(self, path: np.ndarray, *, clip: bool = True) -> float:
        """What the discrete planners minimise for one path (n, dim) in m: ``total + penalty``.

        The one way to get it. ``clip=True`` is ``evaluate(path).objective`` (each normalised term capped
        at 1); ``clip=False`` is the uncapped sum that the lattice search adds up edge by edge.
        """
        raw, att, viol = self.raw_batch([np.asarray(path, float)])
        _, _, total, penalty = self.combine(raw, att, viol, clip=clip)
        return float(total[0] + penalty[0])

    def objective_batch(self, paths) -> np.ndarray:
        """``total + penalty`` for each path, without building breakdowns (the colonies' hot path)."""
        raw, att, viol = self.raw_batch(paths)
        _, _, total, penalty = self.combine(raw, att, viol)
        return total + penalty

    def raw_batch(self, paths) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Raw terms (B, 7), normalised attack (B,) and violations (B, 6) of many paths.

        All paths are concatenated once so the work is a handful of numpy passes, whatever B is.
        """
        paths = [np.atleast_2d(np.asarray(p, float)) for p in paths]
        B = len(paths)
        raw = np.zeros((B, len(TERMS)))
        viol = np.zeros((B, len(VIOLATIONS)))
        att = np.zeros(B)
        if B == 0:
            return raw, att, viol
        sizes = np.array([len(p) for p in paths])
        pts = np.vstack(paths)
        owner_pt = np.repeat(np.arange(B), sizes)
        same = owner_pt[:-1] == owner_pt[1:]  # consecutive points of one path form a segment
        a, b = pts[:-1][same], pts[1:][same]
        owner = owner_pt[:-1][same]
        if len(a):
            seg_raw, seg_viol = self.segment_terms(a, b)
            np.add.at(raw, owner, seg_raw)
            for col in (2, 3):
                np.add.at(viol[:, col], owner, seg_viol[:, col])
            for col in (0, 1, 4):
                np.maximum.at(viol[:, col], owner, seg_viol[:, col])
        # Turns: between consecutive non-degenerate segments of the same path (repeated points carry no heading).
        seg = b - a
        keep = dist_to(seg, np.zeros(seg.shape[1])) > 1e-12
        h, own = seg[keep][:, :2], owner[keep]
        pair = own[:-1] == own[1:]
        theta = angle_between(h[:-1][pair], h[1:][pair])
        if theta.size:
            np.add.at(raw[:, 1], own[:-1][pair], theta)
            np.add.at(viol[:, 2], own[:-1][pair], self.turn_violation(theta))
        if self.scenario.start.course_deg is not None:
            # The vehicle leaves the start on its course: the first segment turns from it, as a waypoint's
            # turn does (a first segment without horizontal extent has no course and turns nothing).
            paths_, first = np.unique(own, return_index=True)  # each path's first non-degenerate segment
            h0 = h[first]
            viol[paths_, 6] = self.start_violation(np.where(dist_to(h0, (0.0, 0.0)) > 1e-12, course_deg(h0), np.nan))
        if self.scenario.goal.attack_course_deg is not None:
            course = np.full(B, np.nan)
            horiz = np.flatnonzero(dist_to(h, (0.0, 0.0)) > 1e-12)
            last = np.full(B, -1)
            last[own[horiz]] = horiz  # fancy assignment keeps the last write: each path's last horizontal segment
            ok = last >= 0
            course[ok] = course_deg(h[last[ok]])
            for i in range(B):
                dev, norm, exc = self.attack_terms(None if np.isnan(course[i]) else float(course[i]))
                raw[i, 6], att[i], viol[i, 5] = dev, norm, exc
        return raw, att, viol
