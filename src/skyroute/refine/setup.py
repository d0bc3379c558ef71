"""What the cached model is given for one scenario: its key, parameters, bounds and per-round planes.

:class:`Setup` turns a scenario, cost model and margin into the :class:`~.model.ModelKey` that selects a
cached model, the parameter vector (weights, threats, hills, courses), the variable and row bounds,
and, each round, the separating planes and the terrain bounds around the current path.
"""

from __future__ import annotations

import copy
import math

import numpy as np

from ..core import ground as ground_bounds
from ..core.cost import CostModel
from ..core.polyline import angle_between
from ..core.scenario import Scenario
from .corridor import Corridor
from .model import TERM_ORDER, ModelKey, RefineNLP

SLOTS = 3
"""Separating planes per segment: the nearest convex pieces within reach (every plane is two rows, and
IPOPT's cost per iteration grows with the rows; a piece a solution enters is pinned for the next round)."""
SAMPLES = 3
"""Interior samples per segment for the cost integrals and the altitude rows (Simpson-like with the ends)."""
REGULARISER = {2: 1e-2, 3: 1e-5}
"""Weight of the spacing regulariser relative to the sum of the cost weights, by dimension. Moving a
waypoint along a straight run changes no cost term, and near that flat direction warm rounds took huge,
cut-back steps. In 2D 1e-2 gives the direction curvature: 37-46% fewer IPOPT iterations on 60 random
worlds, weighted cost 0.1-0.4% lower on average, paper_2d's length-only ratio 1.00032 (1.00014 at 1e-5;
1e-1 gave 1.0036). In 3D it did not pay (1e-2: 6% more iterations, 3e-2: 58% more)."""
FAINT_REGULARISER = 1e-5
"""The regulariser's weight for a last start from a 2D result that its pull left above the plan's cost
(see ``pipeline._starts``): 1e-2 conditions the rounds but charges a little true cost for even spacing."""
TRUST = 1.0
"""With terrain, each round moves every waypoint at most this many mean spacings horizontally, so that
the ground bounds of the round (taken over that reach) hold for the whole of each segment."""
CONVERGED = 5e-4
"""Relative improvement of the weighted cost between rounds below which the loop stops."""
TRUST_RETRIES = 3
"""Times a start's first round is solved again inside a halved trust box when it ended above the start's
own weighted cost (the planes and ramps are linearised at the start, so a long step can be a worse one)."""
_ATTACK_EQUALITY_DEG = 0.2  # attack tolerances below this use the equality form
_BUCKETS = (0, 1, 2, 4, 8, 16, 32, 64, 128, 256)


def _bucket(k: int) -> int:
    """Slot count for ``k`` items: the next bucket, so similar worlds share one model."""
    return next((b for b in _BUCKETS if b >= k), k)


class Setup:
    """Parameters and bounds of the cached model for one scenario, cost model and margin.

    Parameters
    ----------
    scenario, cost : the world and its cost model (weights are the objective's)
    n : int, waypoints
    margin : float, m, clearance kept beyond the vehicle radius
    l_min, l_max : float, m, bounds on horizontal and full segment length
    ref_length : float, m, length of the start path (scales the regulariser)
    ipopt_options : dict, merged over :data:`~.model.IPOPT_DEFAULTS`
    """

    def __init__(self, scenario: Scenario, cost: CostModel, n: int, *, margin: float, l_min: float, l_max: float,
                 ref_length: float, ipopt_options: dict | None = None, slots: int = SLOTS, samples: int = SAMPLES,
                 regulariser: float | None = None):
        self.scenario, self.cost, self.n, self.margin = scenario, cost, n, float(margin)
        self.regulariser = REGULARISER[scenario.dim] if regulariser is None else float(regulariser)
        s = scenario
        dim = s.dim
        terrain = s.terrain
        grid = None
        if terrain is not None and terrain.grid is not None:
            grid = tuple(tuple(np.asarray(v, float).ravel().tolist()) for v in terrain.grid[:2])
            grid = (*grid, tuple(map(tuple, np.asarray(terrain.grid[2], float).tolist())))
        hills = len(terrain.hills) if terrain is not None else 0
        self.key = ModelKey(dim, n, slots, samples, _bucket(len(s.threats)), _bucket(hills) if dim == 3 else 0, grid,
                            tuple(sorted((ipopt_options or {}).items())))
        lo, hi = s.bounds.lo, s.bounds.hi
        self.origin = 0.5 * (lo + hi)
        self.scale = float(max(s.straight_distance, 1e-9))
        self.l_min, self.l_max, self.ref_length = float(l_min), float(l_max), float(ref_length)
        self.trust = TRUST * self.ref_length / max(n - 1, 1) if (dim == 3 and terrain is not None) else math.inf

    def with_regulariser(self, weight: float) -> Setup:
        """This setup (same model) with the spacing regulariser at ``weight`` of the cost weights' sum."""
        out = copy.copy(self)
        out.regulariser = float(weight)
        return out

    # ---- frames ---------------------------------------------------------------------------------

    def scaled(self, points: np.ndarray) -> np.ndarray:
        """Points (m) in the model's frame, flattened: ``(P - origin) / scale``."""
        return ((np.asarray(points, float) - self.origin) / self.scale).ravel()

    def to_x(self, path: np.ndarray) -> np.ndarray:
        """Scaled decision vector of a (N, dim) path (m): interior waypoints, then the turn epigraph ``|theta_i|``."""
        p = np.asarray(path, float)
        h = np.diff(p[:, :2], axis=0)
        return np.r_[self.scaled(p[1:-1]), angle_between(h[:-1], h[1:])]

    def to_path(self, x: np.ndarray) -> np.ndarray:
        """(N, dim) path (m) of a scaled decision vector, with the scenario's start and goal at its ends."""
        s, d = self.scenario, self.scenario.dim
        inner = np.asarray(x, float)[: (self.n - 2) * d].reshape(self.n - 2, d) * self.scale + self.origin
        return np.vstack([s.start_point, inner, s.goal_point])

    # ---- parameters and bounds ------------------------------------------------------------------

    def parameters(self, model: RefineNLP) -> np.ndarray:
        """The parameter vector with every slot empty (see :meth:`set_planes`)."""
        s, cost, key = self.scenario, self.cost, self.key
        dim = s.dim
        lay = model.parameters.slices
        p = np.zeros(model.parameters.size)
        w = cost.weights.as_array()
        p[lay["origin"]] = self.origin
        p[lay["scale"]] = self.scale
        p[lay["coef"]] = (w / cost.normalizer.scales())[: len(TERM_ORDER)]
        p[lay["reg"]] = self.regulariser * max(float(np.sum(w[:6])), 1e-12)
        p[lay["L0"]] = max(self.ref_length, 1e-12)
        p[lay["lmin"]], p[lay["lmax"]] = self.l_min, self.l_max
        for name, course in (("start_course", s.start.course_deg), ("attack_course", s.goal.attack_course_deg)):
            c = math.radians(course or 0.0)
            p[lay[name]] = (math.sin(c), math.cos(c))
        p[lay["attack_cos"]] = math.cos(math.radians(s.goal.attack_tolerance_deg)) if s.goal.attack_course_deg is not None else -2.0
        p[lay["margin"]], p[lay["influence"]] = self.margin, cost.influence
        p[lay["fence"]] = self.fence()
        p[lay["radius"]] = s.vehicle.radius
        th = np.zeros((key.threats, dim + 2))
        th[:, :dim] = self.origin
        th[:, dim] = 1.0
        for k, t in enumerate(s.threats):
            th[k, : len(t.position)] = t.position  # a 2D threat in a 3D world sits on z = 0
            if len(t.position) < dim:
                th[k, 2] = 0.0
            th[k, dim], th[k, dim + 1] = t.radius, t.intensity
        p[lay["threats"]] = th.ravel()
        band = s.vehicle.altitude
        p[lay["cruise"]] = band.cruise if band is not None else 0.0
        hills = np.zeros((key.hills, 4))
        hills[:, 3] = 1.0
        if s.terrain is not None:
            p[lay["terrain_base"]] = s.terrain.base
            for k, hill in enumerate(s.terrain.hills[: key.hills]):
                hills[k] = (*hill.center, hill.height, hill.sigma)
        p[lay["hills"]] = hills.ravel()
        p[lay["ends"]] = self.scaled(np.vstack([s.start_point, s.goal_point]))
        p[lay["planes"]] = self.empty_planes(model).ravel()
        p[lay["ramp_planes"]] = np.repeat(self.empty_planes(model)[:, None], self.key.samples + 2, axis=1).ravel()
        return p

    def set_ground(self, model: RefineNLP, p: np.ndarray, path: np.ndarray, lbx: np.ndarray,
                   ubx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per-segment ground floor and ceiling (m) for a round linearised at ``path``, and the bounds
        ``lbx, ubx`` narrowed to the round's horizontal trust boxes (a no-op without terrain).

        Segment i may move ``delta_i`` (m) in x and y this round, so it stays inside the box around its
        current endpoints widened by ``delta_i``. Its floor is the highest ground over that box plus the
        clearance (the altitude floor, and ``radius sqrt(1 + L^2)`` with ``L`` the box's steepest slope),
        its ceiling the lowest ground plus ``altitude.max``; affine rows on both ends then hold the whole
        segment, not just the sampled points. ``delta_i`` is the largest of ``trust, trust / 2, ...`` (down
        to the terrain's cell size) whose floor the segment already clears: wide moves over open ground,
        small ones beside a narrow peak, which a wide box would make the segment climb over.
        """
        lay = model.parameters.slices
        if "ground_floor" not in lay:
            return lbx, ubx
        s, dim, S = self.scenario, self.scenario.dim, self.scale
        q = np.asarray(path, float)
        z_low = np.minimum(q[:-1, 2], q[1:, 2])
        smallest = ground_bounds.cell_size(s.terrain)
        levels = [self.trust / 2.0**k for k in range(12) if self.trust / 2.0**k >= smallest] or [smallest]
        delta = np.full(len(z_low), levels[-1])
        floor = ceiling = None
        for level in reversed(levels):  # smallest first: it is the fallback
            f, c = self._ground_box(q, level)
            if floor is None:
                floor, ceiling = f, c
            ok = f <= z_low
            delta[ok], floor[ok], ceiling[ok] = level, f[ok], c[ok]
        # Start and goal are fixed: where one sits under its segment's floor (a goal 0.07 m above the
        # altitude floor, under the margin and the box's higher ground), that row could never hold and IPOPT
        # called a feasible request infeasible. The floor drops to the endpoint there; the sampled altitude
        # rows and the verifier still hold the segment to the band.
        floor[0], floor[-1] = min(floor[0], q[0, 2]), min(floor[-1], q[-1, 2])
        ceiling[0], ceiling[-1] = max(ceiling[0], q[0, 2]), max(ceiling[-1], q[-1, 2])
        p[lay["ground_floor"]] = floor
        p[lay["ground_ceiling"]] = ceiling
        reach = np.minimum(np.r_[delta[0], delta], np.r_[delta, delta[-1]])  # per waypoint: both segments' boxes
        lbx, ubx = lbx.copy(), ubx.copy()
        x0 = self.scaled(q[1:-1])
        for k in (0, 1):
            idx = np.arange(self.n - 2) * dim + k
            lbx[idx] = np.maximum(lbx[idx], x0[idx] - reach[1:-1] / S)
            ubx[idx] = np.minimum(ubx[idx], x0[idx] + reach[1:-1] / S)
        return lbx, ubx

    def trust_box(self, path: np.ndarray, lbx: np.ndarray, ubx: np.ndarray, delta: float) -> tuple[np.ndarray, np.ndarray]:
        """``lbx, ubx`` narrowed so that no interior waypoint moves more than ``delta`` (m) per coordinate
        from ``path``; unchanged for an infinite ``delta``."""
        if not math.isfinite(delta):
            return lbx, ubx
        k = (self.n - 2) * self.scenario.dim
        x0 = self.scaled(np.asarray(path, float)[1:-1])
        lbx, ubx = lbx.copy(), ubx.copy()
        lbx[:k] = np.minimum(np.maximum(lbx[:k], x0 - delta / self.scale), ubx[:k])
        ubx[:k] = np.maximum(np.minimum(ubx[:k], x0 + delta / self.scale), lbx[:k])
        return lbx, ubx

    def _ground_box(self, q: np.ndarray, delta: float) -> tuple[np.ndarray, np.ndarray]:
        """Floor and ceiling (m) of every segment of ``q`` over its box widened by ``delta`` (m)."""
        s = self.scenario
        veh, band = s.vehicle, s.vehicle.altitude
        lo = np.maximum(np.minimum(q[:-1, :2], q[1:, :2]) - delta, s.bounds.lo[:2])
        hi = np.minimum(np.maximum(q[:-1, :2], q[1:, :2]) + delta, s.bounds.hi[:2])
        h_min, h_max = ground_bounds.box_height_range(s.terrain, lo, hi)
        clearance = np.full(len(lo), band.min if band is not None else 0.0)
        if veh.radius > 0:
            slope = ground_bounds.box_slope(s.terrain, lo - veh.radius, hi + veh.radius)
            clearance = np.maximum(clearance, veh.radius * np.sqrt(1.0 + slope**2))
        ceiling = h_min + band.max if band is not None else np.full(len(lo), s.bounds.hi[2] + self.scale)
        return h_max + clearance + self.margin, ceiling

    def fence(self) -> np.ndarray:
        """The model's boundary-fence parameters: centre (m) and half-widths (m) of the side walls offset
        inwards by the vehicle radius, the cost model's ``boundary_margin`` (m) and 1 (0 when it is off)."""
        s, bm = self.scenario, self.cost.boundary_margin
        lo, hi = s.bounds.lo[:2], s.bounds.hi[:2]
        return np.r_[0.5 * (lo + hi), 0.5 * (hi - lo) - s.vehicle.radius, (bm, 1.0) if bm > 0 else (1.0, 0.0)]

    def empty_planes(self, model: RefineNLP) -> np.ndarray:
        """(N-1, slots, dim+1) inactive planes: ``0 . P >= -S`` holds everywhere."""
        planes = np.zeros((self.n - 1, self.key.slots, self.scenario.dim + 1))
        planes[..., -1] = -self.scale
        return planes

    def set_planes(self, model: RefineNLP, p: np.ndarray, planes: np.ndarray, clearance: np.ndarray,
                   chosen: list[list[int]], corridor: Corridor, path: np.ndarray) -> None:
        """Write the corridor's planes into ``p``: constraint offset ``r + margin``, ramp weights per group.

        Where the linearisation path itself is closer than ``r + margin`` to a piece (a lattice edge
        along a face), the offset is half its own clearance beyond ``r`` (at least 1% of the margin, which
        IPOPT's tolerance and FCL's contact test both resolve): the path stays a (nearly) feasible
        start, and every solution is still collision-free. Each slot's ramp weighs 1 in its piece's group
        (obstacles or no-fly) and 0 in the other; the model takes each group's largest ramp, so a shape
        split into several convex pieces costs what the whole shape costs.
        """
        lay = model.parameters.slices
        r = self.scenario.vehicle.radius
        out = self.empty_planes(model)
        weights = np.zeros((self.n - 1, self.key.slots, 2))
        for i, js in enumerate(chosen):
            for k, j in enumerate(js):
                out[i, k, :-1] = planes[i, k, :-1]
                out[i, k, -1] = planes[i, k, -1] + r + min(self.margin, max(0.5 * (clearance[i, k] - r), 0.01 * self.margin))
                weights[i, k, 0 if corridor.pieces[j].group == "obstacles" else 1] = 1.0
        p[lay["planes"]] = out.ravel()
        p[lay["ramp_weights"]] = weights.ravel()
        if self.scenario.dim == 3:  # the 2D model reads the slots' planes only (see segment_functions)
            used = np.arange(self.key.slots) < np.array([len(js) for js in chosen])[:, None]  # (N-1, slots)
            ramp = corridor.ramp_planes(path, planes, chosen, self.key.samples)  # (N-1, samples + 2, slots, dim+1)
            ramp[..., -1] += np.where(used[:, None, :], r, 0.0)  # the ramp reads the clearance beyond the radius
            empty = np.broadcast_to(self.empty_planes(model)[:, None], ramp.shape)
            p[lay["ramp_planes"]] = np.where(used[:, None, :, None], ramp, empty).ravel()

    def bounds(self, model: RefineNLP) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``lbx, ubx, lbg, ubg`` for this scenario (variables scaled, rows in the model's units)."""
        s, n, dim = self.scenario, self.n, self.scenario.dim
        veh, inf = s.vehicle, math.inf
        o, S = self.origin, self.scale
        blo, bhi = s.bounds.lo.copy(), s.bounds.hi.copy()
        band = veh.altitude
        if dim == 3 and band is not None and s.terrain is None:
            blo[2], bhi[2] = max(blo[2], band.min), min(bhi[2], band.max)
        lbx = np.tile((blo - o) / S, (n - 2, 1))
        ubx = np.tile((bhi - o) / S, (n - 2, 1))
        turn = math.radians(min(veh.max_turn_deg, 180.0))
        # tau has no lower bound: -tau <= theta <= tau already implies tau >= 0, and the bound made a straight
        # stretch a degenerate vertex (three active constraints in theta and tau) where warm rounds took
        # tiny steps for 10-20 iterations; without it 7-23% fewer iterations in 2D, 18% in 3D.
        lbx = np.r_[lbx.ravel(), np.full(n - 2, -inf)]
        ubx = np.r_[ubx.ravel(), np.full(n - 2, turn)]
        rows = model.rows
        lbg, ubg = np.full(rows.size, -inf), np.full(rows.size, inf)

        def put(name, lower, upper):
            lbg[rows.slices[name]], ubg[rows.slices[name]] = lower, upper

        put("turn_upper", -inf, 0.0)
        put("turn_lower", -inf, 0.0)
        put("length_min", 0.0, inf)
        if "length_max" in rows.slices:
            put("length_max", -inf, 0.0)
        if s.start.course_deg is not None:
            put("start_cross", 0.0, 0.0)
            put("start_dot", 0.0, inf)
        if s.goal.attack_course_deg is not None:
            if s.goal.attack_tolerance_deg < _ATTACK_EQUALITY_DEG:
                put("attack_cross", 0.0, 0.0)
                put("attack_dot", 0.0, inf)
            else:
                put("attack_cos", 0.0, inf)
        if dim == 3:
            up = math.radians(veh.climb_limit_deg) if veh.climb_limit_deg < 90 else inf
            down = math.radians(veh.max_dive_deg) if veh.max_dive_deg < 90 else inf
            put("climb", -down, up)
            if "altitude" in rows.slices:
                # Samples, not the whole segment: keep the margin so the ground between them is cleared too.
                a_min = max(band.min if band else 0.0, veh.radius) + self.margin
                put("altitude", a_min / S, (band.max / S) if band else inf)
                put("ground_floor", 0.0, inf)
                put("ground_ceiling", 0.0, inf)
        put("planes_start", 0.0, inf)
        put("planes_end", 0.0, inf)
        return lbx, ubx, lbg, ubg

    def binding(self, model: RefineNLP, x: np.ndarray, p: np.ndarray, lbg: np.ndarray, ubg: np.ndarray) -> str | None:
        """The most violated row block at ``x`` with where it is, or None if none is violated."""
        g = model.residual_rows(x, p)
        v = np.maximum(np.maximum(lbg - g, g - ubg), 0.0)
        worst, name, where = 1e-6, None, ""
        for block, sl in model.rows.slices.items():
            seg = v[sl]
            if seg.size and seg.max() > worst:
                worst, name, where = float(seg.max()), block, int(np.argmax(seg))
        if name is None:
            return None
        return f"{_ROW_NAMES.get(name, name)} (row {where}, violation {worst:.3g})"


_ROW_NAMES = {
    "turn_upper": "turn limit (vehicle.max_turn_deg)", "turn_lower": "turn limit (vehicle.max_turn_deg)",
    "length_min": "segment length lower bound (vehicle.min_turn_radius / spacing)",
    "length_max": "segment length upper bound (spacing)", "start_cross": "start course (start.course_deg)",
    "start_dot": "start course (start.course_deg)",
    "attack_cross": "terminal attack course (goal.attack_course_deg, attack_tolerance_deg)",
    "attack_dot": "terminal attack course (goal.attack_course_deg, attack_tolerance_deg)",
    "attack_cos": "terminal attack course (goal.attack_course_deg, attack_tolerance_deg)",
    "climb": "climb/dive limit (vehicle.max_climb_deg, max_climb_rate, max_dive_deg)",
    "altitude": "altitude band / terrain clearance (vehicle.altitude)",
    "ground_floor": "terrain clearance over a segment (vehicle.altitude.min, vehicle.radius)",
    "ground_ceiling": "altitude ceiling over a segment (vehicle.altitude.max)",
    "planes_start": "collision (separating planes)", "planes_end": "collision (separating planes)",
}
