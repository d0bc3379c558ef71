"""Stage 3 of refinement: a CasADi NLP solved by IPOPT, with FCL half-space cuts in a sequential loop.

Decision variables are the N waypoints ``P_0..P_{N-1}`` (scaled: ``P = o + S x``); the start and the
goal are fixed through equal variable bounds. With ``u_i = P_{i+1} - P_i``, ``h_i`` its horizontal part,
``l_i = |u_i|`` and sample points ``P_i + t u_i`` (``t`` in ``{1/4, 1/2, 3/4}`` by default):

Objective (smooth surrogate of CostModel's weighted, normalised terms; weights ``w_k``, scales ``s_k``)::

    w_len (sum l_i) / s_len + w_turn (sum |theta_i|) / s_turn
      + sum over altitude, threat, obstacle, no_fly of  w_k / s_k * sum_i l_i * trapezoid_t f_k(P_i + t u_i)
      + rho * (N - 1) * sum |u_i|^2 / L0^2                    (small spacing regulariser)

with ``theta_i = atan2(h_{i-1} x h_i, h_{i-1} . h_i)`` (smooth; the turn limit keeps it off +-180 deg) and
``sum |theta_i|`` written exactly as ``sum tau_i`` over epigraph variables ``-tau_i <= theta_i <= tau_i``
(a smoothed ``|theta|`` is either stiff at 0 or under-charges many small alternating turns);
``f_altitude = sqrt((agl - cruise)^2 + eps)``, ``f_threat = sum_k I_k softplus(R_k / d_k - 1)`` and the
obstacle/no-fly ramps ``softplus(1 - c / influence)`` summed over shapes (an upper bound of CostModel's
max-ramp). The attack term is zero inside the tolerance, so it is a constraint here, not a cost.
Normalisation clipping is ignored (it is linear). The regulariser picks one of the equal-length
placements of waypoints along straight runs.

Constraints (``>= 0`` unless stated; convexity in the waypoints noted):

* turn, per interior waypoint (``d = h_{i-1} . h_i``, ``c = h_{i-1} x h_i``): ``d >= 0`` and
  ``tan^2(max_turn) d^2 - c^2 >= 0`` (polynomial, nonconvex; bounded curvature on short segments), or
  on a retry ``d / (|h_{i-1}| |h_i|) - cos(max_turn) >= 0``; turn limits of 90 deg or more use the latter;
* segment length: ``|h_i|^2 - l_min^2 >= 0`` (reverse-convex; keeps headings defined, and with
  ``l_min >= 2 R sin(max_turn / 2)`` keeps every turn's radius above ``min_turn_radius``) and
  ``|u_i|^2 - l_max^2 <= 0`` (convex; keeps the samples dense however the waypoints regroup);
* start course ``c_0`` (unit ``e_0``): ``e_0 x h_0 = 0`` and ``e_0 . h_0 >= l_min`` (affine);
* attack course ``c_a`` (unit ``e_a``), tolerance ``tau``: ``e_a . h_last / |h_last| - cos(tau) >= 0``
  (a second-order cone, convex), or ``e_a x h_last = 0`` when ``tau`` is below 0.2 deg;
* climb / dive: ``dz_i - tan(climb) |h_i| <= 0``, ``-dz_i - tan(dive) |h_i| <= 0`` (nonconvex);
* altitude band and terrain: ``agl - a_min >= 0``, ``a_max - agl >= 0`` at waypoints and samples
  (box bounds on z without terrain, convex; nonconvex over terrain);
* collision, per shape with an analytic distance, at waypoints and samples:
  ``sdf(p) - r - m_k >= 0`` with exact signed distances for circles, spheres, boxes, cylinders,
  cones, annuli and polygons/prisms (one exact polygon distance each); a scaled norm for ellipsoids
  (not exact, repaired by the cuts below). The margin ``m_k`` is the full margin at waypoints and
  half of it at interior samples (see ``SAMPLE_MARGIN``). Nonconvex in general;
* corners, per nearby (segment, convex corner of a box or polygon): the same distance at the point of
  the segment nearest the corner (``CORNER_MARGIN``), so a segment cannot clip a corner between samples;
* half-space cuts, per segment and slot: ``n . P_i - b >= 0`` and ``n . P_{i+1} - b >= 0`` (affine):
  the segment lies beyond a plane through the FCL nearest point ``q`` of a shape with normal ``n``,
  ``b = n . q + r + margin``. For a convex shape that plane separates it, so the whole segment is clear.

Cuts are parameters, so the solver is built once per structure (scenario, N, weights pattern, options)
and re-solved: meshes (no analytic distance) get cuts for every segment near them, re-linearised at
each round's solution; any segment FCL finds colliding after a solve gets a cut for the shape it
touches. Rounds stop when :func:`~skyroute.refine.verify.verify` passes, after ``max_rounds``, or
when IPOPT fails.
"""

from __future__ import annotations

import math
import time
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import fcl
import numpy as np

from ..core.collision import SEGMENTS, CollisionWorld, fcl_geometry, terrain_mesh
from ..core.cost import CostModel
from ..core.geometry import Annulus, Box, Circle, Cone, Cylinder, Ellipsoid, Mesh, Prism, Sphere, sdf_gradient
from ..core.scenario import Scenario
from ..core.terms import TERMS
from .verify import Tolerances, Verification, verify

_EPS = 1e-12  # squared-length smoothing of norms (scaled units): keeps sqrt differentiable at 0
_BETA = 20.0  # sharpness of softplus in the ramps (units of the ramp, which runs 0..1)
_TAU_EQ_DEG = 0.2  # attack tolerances below this use the equality form
SAMPLES = 3
REGULARISER = 1e-3
WINDOW = 4
TURN_FORMS = ("polynomial", "cosine")
"""Formulations of the turn limit: the first is used, the second is the retry when IPOPT fails."""
SAMPLE_MARGIN, CORNER_MARGIN = 0.5, 0.75
"""Fractions of the margin required at interior samples and at corner points (waypoints get all of it)."""
"""Segments on either side that share a near segment's constraints (waypoints slide along the path)."""
"""Weight of the spacing regulariser relative to the sum of the cost weights."""
"""Interior sample points per segment (t = 1/4, 1/2, 3/4) for distances and cost integrals."""
_SOLVERS: OrderedDict[tuple, NLPModel] = OrderedDict()
_SOLVER_CACHE_SIZE = 8

IPOPT_DEFAULTS: dict[str, Any] = {
    "print_level": 0,
    "sb": "yes",
    "max_iter": 500,
    "tol": 1e-6,
    "constr_viol_tol": 1e-7,
    "acceptable_tol": 1e-4,
    "acceptable_constr_viol_tol": 1e-7,
    "acceptable_iter": 10,
    "mu_strategy": "adaptive",
}
"""IPOPT options used unless overridden by ``ipopt_options`` (the acceptable-level constraint tolerance is
tightened so that an 'acceptable' point still meets the verification tolerances)."""


# ------------------------------------------------------------------------------------------------
# Analytic signed distances as CasADi expressions, vectorised over the columns of a (dim, M) matrix.


def _norm(*parts):
    return ca.sqrt(sum(p**2 for p in parts) + _EPS)


def _softplus(x):
    """Smooth max(x, 0) with width 1 / _BETA; the fmax/fabs kinks cancel, the sum is smooth."""
    return ca.fmax(x, 0) + ca.log(1 + ca.exp(-_BETA * ca.fabs(x))) / _BETA


def _extrude(d2, z, z_min: float, z_max: float):
    """Exact SDF of a planar SDF ``d2`` extruded over [z_min, z_max] (either may be infinite)."""
    if z is None or (math.isinf(z_min) and math.isinf(z_max)):
        return d2
    if math.isinf(z_min):
        dz = z - z_max
    elif math.isinf(z_max):
        dz = z_min - z
    else:
        dz = ca.fmax(z_min - z, z - z_max)
    outside = ca.sqrt(ca.fmax(d2, 0) ** 2 + ca.fmax(dz, 0) ** 2 + _EPS**2) - _EPS
    return outside + ca.fmin(ca.fmax(d2, dz), 0)


def _segment_distance(x, y, a, b):
    """Distance from points (x, y) to segment a-b (2D), C^1 away from the segment."""
    ex, ey = b[0] - a[0], b[1] - a[1]
    t = ca.fmin(ca.fmax(((x - a[0]) * ex + (y - a[1]) * ey) / (ex * ex + ey * ey), 0), 1)
    return ca.sqrt((x - a[0] - t * ex) ** 2 + (y - a[1] - t * ey) ** 2 + _EPS**2)


def _convex_polygon_sdf(x, y, v: np.ndarray):
    """Exact SDF of a convex CCW polygon: min edge distance outside, max half-plane distance inside."""
    m = len(v)
    d_out, h_max = None, None
    for j in range(m):
        a, b = v[j], v[(j + 1) % m]
        e = b - a
        nrm = np.array([e[1], -e[0]]) / np.linalg.norm(e)  # outward normal of a CCW edge
        h = nrm[0] * (x - a[0]) + nrm[1] * (y - a[1])
        d = _segment_distance(x, y, a, b)
        d_out = d if d_out is None else ca.fmin(d_out, d)
        h_max = h if h_max is None else ca.fmax(h_max, h)
    return ca.if_else(h_max > 0, d_out, h_max)


def _polygon_sdf(x, y, v: np.ndarray):
    """Exact SDF of a simple polygon: the least edge distance, negative inside (crossing-number parity).

    One expression per polygon, so no two constraints coincide at a vertex (as those of convex pieces
    sharing it would, which IPOPT handles badly). The sign flips only where the distance is 0, so the
    result is continuous; it is C^1 outside except on the medial axis of concave pockets.
    """
    m = len(v)
    d_min, count = None, 0
    for j in range(m):
        a, b = v[j], v[(j + 1) % m]
        d = _segment_distance(x, y, a, b)
        d_min = d if d_min is None else ca.fmin(d_min, d)
        if a[1] != b[1]:  # a horizontal edge never straddles a horizontal ray
            straddle = ca.fabs((a[1] > y) - (b[1] > y))
            x_cross = a[0] + (y - a[1]) * (b[0] - a[0]) / (b[1] - a[1])
            count = count + straddle * (x < x_cross)
    inside = ca.fmod(count, 2) > 0.5
    return ca.if_else(inside, -d_min, d_min)


def _area(v: np.ndarray) -> float:
    return 0.5 * float(np.sum(v[:, 0] * np.roll(v[:, 1], -1) - np.roll(v[:, 0], -1) * v[:, 1]))


def _is_convex(v: np.ndarray) -> bool:
    e = np.roll(v, -1, axis=0) - v
    cross = e[:, 0] * np.roll(e[:, 1], -1) - e[:, 1] * np.roll(e[:, 0], -1)
    return bool(np.all(cross >= -1e-12 * float(np.max(np.abs(v)) ** 2 + 1.0)))


@dataclass(frozen=True)
class Piece:
    """One analytic distance used in the NLP: ``fn(P (dim, M)) -> (1, M)`` metres, from a shape of the scenario."""

    group: str
    index: int
    label: str
    fn: Callable
    shape: Any = None
    corners: np.ndarray | None = None  # (m, 2) corners of the shape that are vertices of this convex piece


def analytic_pieces(scenario: Scenario) -> tuple[list[Piece], list[tuple[str, int]]]:
    """Analytic distance pieces of every obstacle and no-fly zone, and the shapes that have none (meshes).

    Round shapes that FCL tessellates (annuli, 2D ellipses) use FCL's circumscribed radii, so the NLP
    and the verifier agree on their surface.
    """
    dim = scenario.dim
    k_out = 1.0 / math.cos(math.pi / SEGMENTS)
    pieces: list[Piece] = []
    cut_only: list[tuple[str, int]] = []
    for group, i, s in scenario.all_shapes():
        label = s.label(i)

        def add(fn, group=group, i=i, label=label, shape=s, corners=None):
            pieces.append(Piece(group, i, label, fn, shape, corners))

        if isinstance(s, Circle):
            c, r = np.asarray(s.center, float), s.radius
            add(lambda P, c=c, r=r: _norm(P[0, :] - c[0], P[1, :] - c[1]) - r)
        elif isinstance(s, Sphere):
            c, r = np.asarray(s.center, float), s.radius
            add(lambda P, c=c, r=r: _norm(P[0, :] - c[0], P[1, :] - c[1], P[2, :] - c[2]) - r)
        elif isinstance(s, Box):
            lo, hi = np.asarray(s.min, float), np.asarray(s.max, float)

            def box(P, lo=lo, hi=hi):
                q = [ca.fmax(lo[j] - P[j, :], P[j, :] - hi[j]) for j in range(len(lo))]
                out = ca.sqrt(sum(ca.fmax(qj, 0) ** 2 for qj in q) + _EPS**2) - _EPS
                inside = q[0]
                for qj in q[1:]:
                    inside = ca.fmax(inside, qj)
                return out + ca.fmin(inside, 0)

            full_height = dim == 2 or len(s.min) == 2
            add(box, corners=np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]]) if full_height else None)
        elif isinstance(s, Cylinder):
            c, r = np.asarray(s.center, float), s.radius
            zmax = math.inf if s.z_max is None else s.z_max
            add(lambda P, c=c, r=r, z0=s.z_min, z1=zmax: _extrude(_norm(P[0, :] - c[0], P[1, :] - c[1]) - r, P[2, :], z0, z1))
        elif isinstance(s, Cone):
            add(lambda P, s=s: _cone_sdf(P, np.asarray(s.base, float), s.radius, s.height))
        elif isinstance(s, Ellipsoid):
            c = np.asarray(s.center, float)
            radii = np.asarray(s.radii, float) * (k_out if len(s.radii) == 2 else 1.0)
            add(lambda P, c=c, radii=radii: _ellipsoid_surrogate(P, c, radii, scenario.vehicle.radius))
        elif isinstance(s, Prism):
            z0 = -math.inf if (dim == 2 or s.z_min is None) else s.z_min
            z1 = math.inf if (dim == 2 or s.z_max is None) else s.z_max
            poly = np.asarray(s.vertices, float)
            poly = poly if _area(poly) > 0 else poly[::-1]
            e_in, e_out = poly - np.roll(poly, 1, axis=0), np.roll(poly, -1, axis=0) - poly
            convex_corners = poly[e_in[:, 0] * e_out[:, 1] - e_in[:, 1] * e_out[:, 0] > 0]  # left turns (CCW)
            full_height = math.isinf(z0) and math.isinf(z1)
            fn2 = _convex_polygon_sdf if _is_convex(poly) else _polygon_sdf
            add(lambda P, v=poly, z0=z0, z1=z1, fn2=fn2: _extrude(fn2(P[0, :], P[1, :], v), P[2, :] if dim == 3 else None, z0, z1),
                corners=convex_corners if full_height else None)
        elif isinstance(s, Annulus):
            c = np.asarray(s.center, float)
            ro = s.r_outer * k_out
            ri = s.r_inner * math.cos(math.pi / SEGMENTS)  # FCL's inner wall is inscribed
            z0 = -math.inf if (dim == 2 or s.z_min is None) else s.z_min
            z1 = math.inf if (dim == 2 or s.z_max is None) else s.z_max

            def ring(P, c=c, ro=ro, ri=ri, z0=z0, z1=z1):
                rho = _norm(P[0, :] - c[0], P[1, :] - c[1])
                d2 = ca.fabs(rho - 0.5 * (ro + ri)) - 0.5 * (ro - ri) if ri > 0 else rho - ro
                return _extrude(d2, P[2, :] if dim == 3 else None, z0, z1)

            add(ring)
        elif isinstance(s, Mesh):
            cut_only.append((group, i))
        else:  # pragma: no cover - every shape type is handled above
            cut_only.append((group, i))
    return pieces, cut_only


def _cone_sdf(P, base: np.ndarray, R: float, H: float):
    """Exact SDF of an upright cone: 2D distance in the (radial, axial) half-plane to its triangle."""
    rho = _norm(P[0, :] - base[0], P[1, :] - base[1])
    zz = P[2, :] - base[2]
    t_b = ca.fmin(ca.fmax(rho / R, 0), 1)
    d_base = ca.sqrt((rho - t_b * R) ** 2 + zz**2 + _EPS**2)
    t_s = ca.fmin(ca.fmax(((rho - R) * (-R) + zz * H) / (R * R + H * H), 0), 1)
    d_slant = ca.sqrt((rho - R + t_s * R) ** 2 + (zz - t_s * H) ** 2 + _EPS**2)
    h_base = -zz
    h_slant = (H * rho + R * zz - R * H) / math.hypot(R, H)
    h = ca.fmax(h_base, h_slant)
    return ca.if_else(h > 0, ca.fmin(d_base, d_slant), h)


def _ellipsoid_surrogate(P, c: np.ndarray, radii: np.ndarray, inflate: float):
    """Scaled-norm distance surrogate: ``min(r') (|(p - c) / r'| - 1) + inflate`` with ``r' = radii + inflate``.

    Zero level at the ellipsoid inflated by ``inflate`` along each axis; close to the true distance near
    that level but not a bound, so the verification loop adds cuts where it is not enough.
    """
    rr = radii + inflate
    g = _norm(*[(P[j, :] - c[j]) / rr[j] for j in range(len(rr))])
    return float(rr.min()) * (g - 1.0) + inflate


def sample_points(path: np.ndarray, samples: int) -> np.ndarray:
    """Waypoints then interior samples ``t = k / (samples + 1)`` of every segment, in the model's column order."""
    p = np.asarray(path, float)
    ts = [(k + 1) / (samples + 1) for k in range(samples)]
    return np.vstack([p] + [p[:-1] + t * (p[1:] - p[:-1]) for t in ts])


@dataclass(frozen=True)
class Pairs:
    """Which constraints the model holds: per piece the sample columns near it, and (segment, corner) pairs.

    Fixed samples constrain points of a segment, not the segment: it can clip a polygon's corner between
    two samples. A corner pair adds one more sample, the point of the segment closest to the corner
    (it moves with the segment), where the piece's exact distance is constrained: clipping the corner on
    either side puts that point inside the piece. Pairs far from the initial path are left out to keep
    IPOPT's iterations cheap; if the solution moves into a shape whose pair is missing, verification
    catches it and the cut loop adds a cut.
    """

    columns: tuple[tuple[int, ...], ...]
    corners: tuple[tuple[int, tuple[int, ...], tuple[tuple[float, float], ...]], ...]  # per piece: (piece, segments, corners)
    corner_labels: tuple[str, ...]

    def key(self) -> tuple:
        return (self.columns, self.corners)

    def covers(self, piece: int, segment: int, n: int, samples: int) -> bool:
        """Whether the interior samples of ``segment`` are constrained against ``piece``."""
        return (n + segment) in set(self.columns[piece]) if samples else segment + 1 in set(self.columns[piece])

    def extended(self, pieces: list[Piece], missing: dict[int, set[int]], n: int, samples: int,
                 window: int = WINDOW) -> Pairs:
        """These pairs plus, for each piece, every sample and corner of the ``window``-neighbourhood of the
        segments in ``missing[piece]``."""
        columns = [set(c) for c in self.columns]
        corners = {k: (list(segs), list(cpts)) for k, segs, cpts in self.corners}
        labels = list(self.corner_labels)
        for k, segs in missing.items():
            near = {j for i in segs for j in range(max(i - window, 0), min(i + window, n - 2) + 1)}
            for i in near:
                columns[k].update(c for c in (i, i + 1) if 0 < c < n - 1)
                columns[k].update(n + t * (n - 1) + i for t in range(samples))
                pc = pieces[k]
                if pc.corners is not None:
                    segs_k, cpts_k = corners.setdefault(k, ([], []))
                    for v in pc.corners:
                        if not any(sg == i and np.allclose(cp, v) for sg, cp in zip(segs_k, cpts_k, strict=True)):
                            segs_k.append(i)
                            cpts_k.append((float(v[0]), float(v[1])))
                            labels.append(f"corner ({v[0]:g}, {v[1]:g}) of {pc.label} ({pc.group}[{pc.index}]), segment {i}")
        # Corner labels follow the order of ``corners``; rebuild them in that order.
        ordered, relabel = [], []
        for k in sorted(corners):
            segs_k, cpts_k = corners[k]
            ordered.append((k, tuple(segs_k), tuple(cpts_k)))
            pc = pieces[k]
            relabel += [f"corner ({v[0]:g}, {v[1]:g}) of {pc.label} ({pc.group}[{pc.index}]), segment {i}"
                        for i, v in zip(segs_k, cpts_k, strict=True)]
        return Pairs(tuple(tuple(sorted(c)) for c in columns), tuple(ordered), tuple(relabel))


def select_pairs(scenario: Scenario, pieces: list[Piece], path: np.ndarray, samples: int, reach: float,
                 window: int = WINDOW) -> Pairs:
    """Constraints near ``path``: a segment gets a shape's constraints when it, or one of the ``window``
    segments on either side, comes within ``reach`` (m) of it. The window covers waypoints sliding along
    the path during the solve (segment indices shift); start and goal are fixed, so never constrained."""
    p = np.asarray(path, float)
    n = len(p)
    pts = sample_points(p, samples)
    seg_of_col = np.r_[np.arange(n), np.tile(np.arange(n - 1), samples)]

    def dilate(mask: np.ndarray) -> np.ndarray:
        out = mask.copy()
        for k in range(1, window + 1):
            out[k:] |= mask[:-k]
            out[:-k] |= mask[k:]
        return out

    dist_cache: dict[int, np.ndarray] = {}
    columns = []
    for pc in pieces:
        key = id(pc.shape)
        if key not in dist_cache:
            d = pc.shape.sdf(pts)
            near = np.zeros(n - 1, bool)
            np.logical_or.at(near, np.minimum(seg_of_col, n - 2), d < reach)
            np.logical_or.at(near, np.maximum(seg_of_col[:n] - 1, 0), d[:n] < reach)  # a waypoint ends the previous segment
            near = dilate(near)
            use = np.r_[near[:1], near[:-1] | near[1:], near[-1:], np.tile(near, samples)]
            use[[0, n - 1]] = False
            dist_cache[key] = use
        columns.append(tuple(int(j) for j in np.flatnonzero(dist_cache[key])))
    corner_pairs, labels = [], []
    a, b = p[:-1, :2], p[1:, :2]
    e = b - a
    ee = np.maximum(np.einsum("ij,ij->i", e, e), 1e-300)
    for k, pc in enumerate(pieces):
        if pc.corners is None:
            continue
        segs, cpts = [], []
        for v in pc.corners:
            t = np.clip(np.einsum("ij,ij->i", v - a, e) / ee, 0, 1)
            near = dilate(np.linalg.norm(a + t[:, None] * e - v, axis=1) < reach)
            for i in np.flatnonzero(near):
                segs.append(int(i))
                cpts.append((float(v[0]), float(v[1])))
                labels.append(f"corner ({v[0]:g}, {v[1]:g}) of {pc.label} ({pc.group}[{pc.index}]), segment {i}")
        if segs:
            corner_pairs.append((k, tuple(segs), tuple(cpts)))
    return Pairs(tuple(columns), tuple(corner_pairs), tuple(labels))


# ------------------------------------------------------------------------------------------------
# The model: built once per structure, solved many times.


@dataclass(frozen=True)
class Block:
    """A contiguous group of constraint rows: name (the binding-constraint message) and row range."""

    name: str
    start: int
    stop: int
    labels: tuple[str, ...] = ()


@dataclass
class SolveOutput:
    """One IPOPT solve: waypoints (N, dim) m, success flag, return status, iterations, wall time (s), raw stats."""

    waypoints: np.ndarray
    success: bool
    return_status: str
    iterations: int
    time_s: float
    stats: dict
    x: np.ndarray
    lam_g: np.ndarray
    lam_x: np.ndarray
    g: np.ndarray


class NLPModel:
    """The NLP of this module for one scenario and N (see the module docstring); ``solve`` re-solves it.

    Parameters
    ----------
    scenario : Scenario
    cost : CostModel
        Supplies the normaliser, influence distance and (as a pattern) which weights are non-zero;
        the weight values themselves are parameters of each solve.
    n : int
        Number of waypoints (>= 3).
    margin : float, m
        Clearance kept beyond the vehicle radius at every sample and cut.
    samples : int
        Interior sample points per segment for the distance constraints and cost integrals.
    slots : int
        Half-space cut slots per segment.
    ipopt_options : dict
        Merged over :data:`IPOPT_DEFAULTS` (keys without the ``ipopt.`` prefix).
    tighten_deg : float
        The NLP's angle limits are this much inside the scenario's, so verification passes.
    """

    def __init__(self, scenario: Scenario, cost: CostModel, n: int, *, margin: float, pairs: Pairs | None = None,
                 samples: int = SAMPLES, slots: int = 4, ipopt_options: dict | None = None, tighten_deg: float = 0.005,
                 turn_form: str = TURN_FORMS[0]):
        self.scenario, self.n, self.dim = scenario, n, scenario.dim
        self.margin, self.samples, self.slots = margin, samples, slots
        if turn_form not in TURN_FORMS:
            raise ValueError(f"The 'turn_form' parameter of NLPModel must be one of {TURN_FORMS}. Got {turn_form!r} instead.")
        self.turn_form = turn_form
        s = scenario
        dim = self.dim
        lo, hi = s.bounds.lo, s.bounds.hi
        self.origin = 0.5 * (lo + hi)
        self.scale = float(max(s.straight_distance, 1e-9))
        S, o = self.scale, self.origin
        veh = s.vehicle
        r = veh.radius
        self.pieces, self.cut_only = analytic_pieces(s)
        n_pts = n + samples * (n - 1)
        if pairs is None:  # every sample against every piece
            free = tuple(j for j in range(n_pts) if j not in (0, n - 1))
            pairs = Pairs(tuple(free for _ in self.pieces), (), ())
        self.pairs = pairs
        weights_on = cost.weights.as_array() > 0

        X = ca.SX.sym("x", dim, n)  # scaled waypoints, one per column
        # Epigraph variables of |theta_i| for the turn term (exact L1 with smooth constraints; a smoothed
        # |theta| either is stiff at 0 or under-charges many small alternating turns).
        self.n_tau = n - 2 if (weights_on[1] and n > 2) else 0
        T = ca.SX.sym("tau", self.n_tau)
        xvec = ca.vertcat(ca.vec(X), T)
        W = o[:, None] + S * X  # world metres
        n_cut = (n - 1) * slots * (dim + 1)
        p_coef = ca.SX.sym("coef", len(TERMS))
        p_lmin = ca.SX.sym("lmin")  # scaled
        p_lmax = ca.SX.sym("lmax")  # scaled
        p_reg = ca.SX.sym("reg")
        p_L0 = ca.SX.sym("L0")  # scaled reference length
        p_cut = ca.SX.sym("cut", n_cut)
        P = ca.vertcat(p_coef, p_lmin, p_lmax, p_reg, p_L0, p_cut)

        U = X[:, 1:] - X[:, :-1]  # scaled segment vectors
        Hx, Hy = U[0, :], U[1, :]
        l_seg = S * ca.sqrt(ca.sum1(U**2) + _EPS)  # metres
        h2 = Hx**2 + Hy**2  # scaled squared horizontal lengths
        hn = ca.sqrt(h2 + _EPS)

        ts = [(k + 1) / (samples + 1) for k in range(samples)]
        interior = [W[:, :-1] + t * (W[:, 1:] - W[:, :-1]) for t in ts]
        pts = ca.horzcat(W, *interior)  # (dim, n + samples (n-1))
        free_cols = [j for j in range(n_pts) if j not in (0, n - 1)]  # start and goal are fixed

        def integrate(values):
            """sum_i l_i * trapezoid over t of values at the waypoints and interior samples (metres x unit)."""
            v_w = values[:, :n]
            acc = 0.5 * (v_w[:, :-1] + v_w[:, 1:])
            for k in range(samples):
                acc = acc + values[:, n + k * (n - 1) : n + (k + 1) * (n - 1)]
            return ca.dot(l_seg, acc / (samples + 1))

        g_parts: list = []
        lbg: list[float] = []
        ubg: list[float] = []
        blocks: list[Block] = []

        def add(name, expr, lower, upper, labels=()):
            expr = ca.vec(expr)
            k = expr.numel()
            if k == 0:
                return
            start = sum(int(b.stop - b.start) for b in blocks)
            blocks.append(Block(name, start, start + k, tuple(labels)))
            g_parts.append(expr)
            lbg.extend(np.broadcast_to(lower, k).tolist())
            ubg.extend(np.broadcast_to(upper, k).tolist())

        # Objective.
        J = p_coef[0] * ca.sum2(l_seg)
        if weights_on[1] and n > 2:
            cross = Hx[:-1] * Hy[1:] - Hy[:-1] * Hx[1:]
            dot = Hx[:-1] * Hx[1:] + Hy[:-1] * Hy[1:]
            theta = ca.atan2(cross, dot).T  # signed and smooth: the turn limit keeps it away from +-180 deg
            J = J + p_coef[1] * ca.sum1(T)
            tau_rows = ca.vertcat(theta - T, -theta - T)  # |theta_i| <= tau_i, added with the constraints
        else:
            tau_rows = None
        if dim == 3 and veh.altitude is not None and weights_on[2]:
            agl = pts[2, :] - self._terrain_height(pts)
            J = J + p_coef[2] * integrate(ca.sqrt((agl - veh.altitude.cruise) ** 2 + (1e-3 * S) ** 2))
        if s.threats and weights_on[3]:
            f = 0
            for th in s.threats:
                c = np.zeros(dim)
                c[: len(th.position)] = th.position
                d = ca.fmax(_norm(*[pts[j, :] - c[j] for j in range(dim)]), 1e-3)
                f = f + th.intensity * _softplus(th.radius / d - 1.0)
            J = J + p_coef[3] * integrate(f)
        # Each piece's distance only at the sample columns near it (Pairs); elsewhere its ramp is ~0.
        sdf_values = [pc.fn(pts[:, list(cols)]) if cols else None for pc, cols in zip(self.pieces, pairs.columns, strict=True)]
        for col, group in ((4, "obstacles"), (5, "no_fly")):
            if not weights_on[col]:
                continue
            ramp = ca.SX.zeros(1, n_pts)
            for pc, cols, d in zip(self.pieces, pairs.columns, sdf_values, strict=True):
                if pc.group == group and cols:
                    ramp[0, list(cols)] = ramp[0, list(cols)] + _softplus(1.0 - (d - r) / cost.influence)
            J = J + p_coef[col] * integrate(ramp)
        # Spacing regulariser: waypoints may slide along straight runs at no cost; this picks one.
        J = J + p_reg * (n - 1) * ca.sumsqr(U) / (p_L0**2)

        # Constraints.
        if tau_rows is not None:
            add("turn term epigraph (|theta| <= tau)", tau_rows, -math.inf, 0.0)
        turn_max = math.radians(max(veh.max_turn_deg - tighten_deg, 0.0))
        where = [f"waypoint {i}" for i in range(1, n - 1)]
        if turn_max < math.pi / 2 and n > 2 and turn_form == "polynomial":
            # cos(theta) >= cos(max) <=> dot >= 0 and cross^2 <= tan^2(max) dot^2: polynomial, so its curvature
            # stays bounded on the short segments that gather at sharp corners (the normalised cosine's
            # grows like 1 / l^2). Rows are scaled by the mean spacing so their values are O(1).
            dot = Hx[:-1] * Hx[1:] + Hy[:-1] * Hy[1:]
            cross = Hx[:-1] * Hy[1:] - Hy[:-1] * Hx[1:]
            l_ref2 = (p_L0 / (n - 1)) ** 2
            add("turn limit (vehicle.max_turn_deg)", dot / l_ref2, 0.0, math.inf, where)
            add("turn limit (vehicle.max_turn_deg)", (math.tan(turn_max) ** 2 * dot**2 - cross**2) / l_ref2**2,
                0.0, math.inf, where)
        elif veh.max_turn_deg < 180.0 and n > 2:
            dot = Hx[:-1] * Hx[1:] + Hy[:-1] * Hy[1:]
            add("turn limit (vehicle.max_turn_deg)", dot / (hn[:-1] * hn[1:]) - math.cos(turn_max), 0.0, math.inf, where)
        add("segment length lower bound (vehicle.min_turn_radius / spacing)", h2 - p_lmin**2, 0.0, math.inf,
            [f"segment {i}" for i in range(n - 1)])
        # Upper bound (convex): samples stay dense on every segment however the waypoints regroup.
        add("segment length upper bound (spacing)", ca.sum1(U**2) - p_lmax**2, -math.inf, 0.0,
            [f"segment {i}" for i in range(n - 1)])
        if s.start.course_deg is not None:
            c0 = math.radians(s.start.course_deg)
            e0 = (math.sin(c0), math.cos(c0))
            add("start course (start.course_deg)", e0[0] * Hy[0] - e0[1] * Hx[0], 0.0, 0.0)
            add("start course (start.course_deg)", e0[0] * Hx[0] + e0[1] * Hy[0] - p_lmin, 0.0, math.inf)
        if s.goal.attack_course_deg is not None:
            ca_ = math.radians(s.goal.attack_course_deg)
            ea = (math.sin(ca_), math.cos(ca_))
            tau = s.goal.attack_tolerance_deg - tighten_deg
            name = "terminal attack course (goal.attack_course_deg, attack_tolerance_deg)"
            if tau < _TAU_EQ_DEG:
                add(name, ea[0] * Hy[-1] - ea[1] * Hx[-1], 0.0, 0.0)
                add(name, ea[0] * Hx[-1] + ea[1] * Hy[-1] - p_lmin, 0.0, math.inf)
            else:
                add(name, (ea[0] * Hx[-1] + ea[1] * Hy[-1]) / hn[-1] - math.cos(math.radians(tau)), 0.0, math.inf)
        if dim == 3:
            dz = U[2, :]
            for lim, sign, key in ((veh.max_climb_deg, 1.0, "climb limit (vehicle.max_climb_deg)"),
                                   (veh.max_dive_deg, -1.0, "dive limit (vehicle.max_dive_deg)")):
                if lim >= 90.0:
                    continue
                tan = math.tan(math.radians(max(lim - tighten_deg, 0.0)))
                add(key, sign * dz - tan * hn, -math.inf, 0.0, [f"segment {i}" for i in range(n - 1)])
            band = veh.altitude
            if s.terrain is not None:
                a_min = max(band.min if band else 0.0, r + margin)
                agl = pts[2, :] - self._terrain_height(pts)
                agl = agl[free_cols]
                add("terrain clearance / altitude band minimum (vehicle.altitude.min)", (agl - a_min) / S, 0.0, math.inf)
                if band is not None:
                    add("altitude band maximum (vehicle.altitude.max)", (band.max - agl) / S, 0.0, math.inf)
        for pc, cols, d in zip(self.pieces, pairs.columns, sdf_values, strict=True):
            if cols:
                # Graded margins: a segment along a face has every sample at the same distance, and equal
                # margins would make all those constraints active at once (linearly dependent, which IPOPT
                # handles badly); with interior samples at half the margin only waypoints bind there.
                m_col = np.array([margin if j < n else SAMPLE_MARGIN * margin for j in cols])
                add(f"collision with {pc.label} ({pc.group}[{pc.index}])", (d - r - m_col[None, :]) / S, 0.0, math.inf,
                    [f"sample {j}" for j in cols])
        first = 0
        for k, seg, cpts in pairs.corners:
            V = np.asarray(cpts, float).T  # (2, m)
            A, B = W[:, list(seg)], W[:, [i + 1 for i in seg]]
            E = B - A
            t = ca.fmin(ca.fmax(ca.sum1((V - A[:2, :]) * E[:2, :]) / (ca.sum1(E[:2, :] ** 2) + _EPS * S**2), 0), 1)
            closest = A + ca.repmat(t, dim, 1) * E  # the segment's point nearest the corner, moving with it
            pc = self.pieces[k]
            add(f"collision with {pc.label} ({pc.group}[{pc.index}]) at a corner", (pc.fn(closest) - r - CORNER_MARGIN * margin) / S,
                0.0, math.inf, pairs.corner_labels[first : first + len(seg)])
            first += len(seg)

        if slots:
            C = ca.reshape(p_cut, dim + 1, (n - 1) * slots)
            rows_a, rows_b = [], []
            for i in range(n - 1):
                for k in range(slots):
                    col = i * slots + k
                    nrm, b = C[:dim, col], C[dim, col]
                    rows_a.append(ca.dot(nrm, X[:, i]) - b)
                    rows_b.append(ca.dot(nrm, X[:, i + 1]) - b)
            add("half-space cuts (FCL nearest points)", ca.vertcat(*rows_a, *rows_b), 0.0, math.inf)

        self.blocks = blocks
        self._lbg, self._ubg = np.asarray(lbg), np.asarray(ubg)
        g = ca.vertcat(*g_parts)
        self._g_fn = ca.Function("g", [xvec, P], [g])
        opts = dict(IPOPT_DEFAULTS)
        opts.update(ipopt_options or {})
        self.ipopt_options = opts
        self._solver = ca.nlpsol("skyroute_refine", "ipopt", {"x": xvec, "p": P, "f": J, "g": g},
                                 {"ipopt": opts, "print_time": False, "error_on_fail": False})

        # Variable bounds (scaled): the world box, the altitude band without terrain, fixed endpoints.
        blo, bhi = lo.copy(), hi.copy()
        if dim == 3 and veh.altitude is not None and s.terrain is None:
            blo[2], bhi[2] = max(blo[2], veh.altitude.min), min(bhi[2], veh.altitude.max)
        lbx = np.tile(((blo - o) / S)[:, None], (1, n))
        ubx = np.tile(((bhi - o) / S)[:, None], (1, n))
        for j, pnt in ((0, s.start_point), (n - 1, s.goal_point)):
            lbx[:, j] = ubx[:, j] = (pnt - o) / S
        self._lbx = np.r_[lbx.ravel(order="F"), np.zeros(self.n_tau)]
        self._ubx = np.r_[ubx.ravel(order="F"), np.full(self.n_tau, math.pi)]
        self.n_constraints = len(self._lbg)

    # ---- helpers ------------------------------------------------------------------------------

    def _terrain_height(self, pts):
        terrain = self.scenario.terrain
        if terrain is None:
            return 0
        h = terrain.base
        grid = getattr(terrain, "_grid", None)
        if grid is not None:
            gx, gy, gz = grid
            interp = ca.interpolant("terrain", "linear", [gy, gx], np.asarray(gz, float).ravel(order="F"))
            h = h + interp(ca.vertcat(pts[1, :], pts[0, :]))
        for hill in terrain.hills:
            r2 = (pts[0, :] - hill.center[0]) ** 2 + (pts[1, :] - hill.center[1]) ** 2
            h = h + hill.height * ca.exp(-0.5 * r2 / hill.sigma**2)
        return h

    def to_x(self, path: np.ndarray) -> np.ndarray:
        """Scaled decision vector of a (N, dim) path (m): waypoints, then the turn epigraph ``|theta_i|``."""
        p = np.asarray(path, float)
        x = ((p - self.origin) / self.scale).ravel()
        if self.n_tau:
            h = np.diff(p[:, :2], axis=0)
            theta = np.arctan2(h[:-1, 0] * h[1:, 1] - h[:-1, 1] * h[1:, 0], np.einsum("ij,ij->i", h[:-1], h[1:]))
            x = np.r_[x, np.abs(theta) + 1e-9]
        return x

    def to_path(self, x: np.ndarray) -> np.ndarray:
        """(N, dim) path (m) of a scaled decision vector."""
        return np.asarray(x, float)[: self.n * self.dim].reshape(self.n, self.dim) * self.scale + self.origin

    def parameters(self, cost: CostModel, l_min: float, l_max: float, ref_length: float, cuts: np.ndarray,
                   regulariser: float = REGULARISER) -> np.ndarray:
        """Parameter vector: coefficients ``w_k / s_k``, l_min, l_max (m), regulariser, reference length (m), cuts."""
        coef = cost.weights.as_array() / cost.normalizer.scales()
        coef[6] = 0.0  # attack: a constraint here
        scale_obj = float(np.sum(cost.weights.as_array()[:6]))
        return np.concatenate([coef, [l_min / self.scale, l_max / self.scale, regulariser * max(scale_obj, 1e-12),
                                      ref_length / self.scale],
                               np.asarray(cuts, float).ravel()])

    def empty_cuts(self) -> np.ndarray:
        """(N-1, slots, dim+1) inactive cuts (n = 0, b = -1: the constraint reads 1 >= 0)."""
        c = np.zeros((self.n - 1, self.slots, self.dim + 1))
        c[..., self.dim] = -1.0
        return c

    def scale_cuts(self, cuts_world: np.ndarray) -> np.ndarray:
        """Cuts ``n . p >= b`` in metres to the scaled variables: ``n . x >= (b - n . o) / S``."""
        c = np.array(cuts_world, float)
        active = np.any(c[..., : self.dim] != 0, axis=-1)
        b = (c[..., self.dim] - c[..., : self.dim] @ self.origin) / self.scale
        c[..., self.dim] = np.where(active, b, -1.0)
        return c

    def solve(self, x0: np.ndarray, p: np.ndarray, lam_g0=None, lam_x0=None) -> SolveOutput:
        """One IPOPT solve from ``x0`` (scaled) with parameters ``p``; never raises for a solver failure."""
        args = {"x0": x0, "p": p, "lbx": self._lbx, "ubx": self._ubx, "lbg": self._lbg, "ubg": self._ubg}
        if lam_g0 is not None:
            args["lam_g0"], args["lam_x0"] = lam_g0, lam_x0
        t0 = time.perf_counter()
        sol = self._solver(**args)
        elapsed = time.perf_counter() - t0
        stats = self._solver.stats()
        # IPOPT relaxes bounds by ~1e-8 (bound_relax_factor); project back so waypoints stay in bounds.
        x = np.clip(np.asarray(sol["x"], float).ravel(), self._lbx, self._ubx)
        status = str(stats.get("return_status", "unknown"))
        success = bool(stats.get("success", False)) or status in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
        return SolveOutput(self.to_path(x), success and np.all(np.isfinite(x)), status, int(stats.get("iter_count", 0)),
                           elapsed, _plain(stats), x, np.asarray(sol["lam_g"], float).ravel(),
                           np.asarray(sol["lam_x"], float).ravel(), np.asarray(sol["g"], float).ravel())

    def violations(self, x: np.ndarray, p: np.ndarray) -> list[tuple[str, float, str]]:
        """Violated constraint blocks at ``x``: (name, largest violation in scaled units, where), worst first."""
        g = np.asarray(self._g_fn(x, p), float).ravel()
        v = np.maximum(np.maximum(self._lbg - g, g - self._ubg), 0.0)
        out = []
        for b in self.blocks:
            seg = v[b.start : b.stop]
            if seg.size and seg.max() > 1e-6:
                k = int(np.argmax(seg))
                where = b.labels[k] if k < len(b.labels) else ""
                out.append((b.name, float(seg.max()), where))
        return sorted(out, key=lambda t: -t[1])


def _plain(x):
    """IPOPT stats as plain Python (no CasADi types)."""
    if isinstance(x, dict):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_plain(v) for v in x]
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, bool | int | float | str) or x is None:
        return x
    if isinstance(x, np.generic):
        return x.item()
    try:
        return float(x)
    except (TypeError, ValueError):
        return str(x)


def model_for(scenario: Scenario, cost: CostModel, n: int, *, margin: float, pairs: Pairs | None = None,
              samples: int = SAMPLES, slots: int = 4, ipopt_options: dict | None = None,
              turn_form: str = TURN_FORMS[0]) -> NLPModel:
    """The cached :class:`NLPModel` for this structure, built on first use.

    The key is the scenario's content, N, the pattern of non-zero weights, margin, samples, slots and
    the IPOPT options; weights, cuts, the length bound and the start are parameters of each solve.
    """
    key = (scenario.model_dump_json(), n, tuple(cost.weights.as_array() > 0), round(margin, 12), samples, slots,
           tuple(sorted((ipopt_options or {}).items())), float(cost.influence), None if pairs is None else pairs.key(), turn_form)
    if key in _SOLVERS:
        _SOLVERS.move_to_end(key)
        return _SOLVERS[key]
    model = NLPModel(scenario, cost, n, margin=margin, pairs=pairs, samples=samples, slots=slots,
                     ipopt_options=ipopt_options, turn_form=turn_form)
    _SOLVERS[key] = model
    if len(_SOLVERS) > _SOLVER_CACHE_SIZE:
        _SOLVERS.popitem(last=False)
    return model


# ------------------------------------------------------------------------------------------------
# Half-space cuts from FCL nearest points, and the sequential loop.


def _bvh(vertices: np.ndarray, triangles: np.ndarray) -> fcl.BVHModel:
    model = fcl.BVHModel()
    model.beginModel(len(vertices), len(triangles))
    model.addSubModel(np.asarray(vertices, float), np.asarray(triangles, np.int32))
    model.endModel()
    return model


def _capsule(a: np.ndarray, b: np.ndarray, radius: float = 0.0) -> fcl.CollisionObject:
    """FCL capsule along a-b (3D points)."""
    axis = b - a
    length = float(np.linalg.norm(axis))
    if length < 1e-12:
        return fcl.CollisionObject(fcl.Sphere(max(radius, 1e-9)), fcl.Transform(a))
    z = axis / length
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    rot = np.column_stack([x, np.cross(z, x), z])
    return fcl.CollisionObject(fcl.Capsule(radius, length), fcl.Transform(rot, 0.5 * (a + b)))


class CutBuilder:
    """Linearises shapes around segments into planes ``n . p >= n . q + r + margin`` (world metres)."""

    def __init__(self, scenario: Scenario, margin: float):
        self.scenario, self.margin = scenario, margin
        self.dim = scenario.dim
        self._objects: dict[tuple[str, int], tuple[fcl.CollisionObject, bool, Any]] = {}

    def _object(self, key: tuple[str, int]):
        if key not in self._objects:
            s = self.scenario
            if key[0] == "terrain":
                obj, primitive, shape = fcl.CollisionObject(_bvh(*terrain_mesh(s)), fcl.Transform()), False, s.terrain
            else:
                shape = getattr(s, key[0])[key[1]]
                geom, t = fcl_geometry(shape, self.dim, s.zlim)
                obj = fcl.CollisionObject(geom, fcl.Transform(t))
                primitive = not isinstance(geom, fcl.BVHModel)
            self._objects[key] = (obj, primitive, shape)
        return self._objects[key]

    def _lift(self, p):
        return np.r_[p, 0.0] if self.dim == 2 else np.asarray(p, float)

    def distance(self, key, a, b) -> float:
        """Unsigned FCL distance (m) between segment a-b and the shape (0 when touching or crossing)."""
        obj, _, _ = self._object(key)
        res = fcl.DistanceResult()
        d = fcl.distance(obj, _capsule(self._lift(a), self._lift(b)), fcl.DistanceRequest(), res)
        return max(float(d), 0.0)

    def plane(self, key, a: np.ndarray, b: np.ndarray) -> np.ndarray | None:
        """``(n, b)`` (dim + 1,) of the cut separating segment a-b from the shape, or None if undefined."""
        obj, primitive, shape = self._object(key)
        A, B = self._lift(a), self._lift(b)
        req = fcl.DistanceRequest(enable_nearest_points=True, enable_signed_distance=True)
        res = fcl.DistanceResult()
        d = float(fcl.distance(obj, _capsule(A, B), req, res))
        q_obs, p_seg = (np.asarray(v, float)[: self.dim] for v in res.nearest_points)
        offset = self.scenario.vehicle.radius + self.margin
        if d > 1e-9:
            nrm = p_seg - q_obs
        elif d < 0 and primitive:
            nrm = q_obs - p_seg  # penetration: the minimum translation separating the segment
        else:
            return self._analytic_plane(shape, a, b, offset)
        length = float(np.linalg.norm(nrm))
        if length < 1e-12:
            return self._analytic_plane(shape, a, b, offset)
        nrm = nrm / length
        return np.r_[nrm, nrm @ q_obs + offset]

    def _analytic_plane(self, shape, a: np.ndarray, b: np.ndarray, offset: float) -> np.ndarray | None:
        """Fallback when FCL gives no witness (a segment crossing a mesh): a plane along the segment,
        pushed out of the shape's exact distance by bisection on the shift."""
        terrain = shape is self.scenario.terrain
        sdf = self.scenario.terrain.sdf if terrain else shape.sdf
        t = np.linspace(0.0, 1.0, 65)[:, None]
        pts = a + t * (b - a)
        d = sdf(pts)
        k = int(np.argmin(d))
        g = np.r_[0.0, 0.0, 1.0] if terrain else sdf_gradient([shape], pts[k : k + 1])[0]
        e = (b - a) / max(float(np.linalg.norm(b - a)), 1e-12)
        nrm = g - (g @ e) * e  # across the segment, so the plane can be met by moving it sideways
        if np.linalg.norm(nrm) < 1e-6:
            nrm = g
        if np.linalg.norm(nrm) < 1e-12:
            return None
        nrm = nrm / np.linalg.norm(nrm)
        lo_s, hi_s = 0.0, 2.0 * max(float(-d.min()), 0.0) + 1e-9
        for _ in range(60):  # grow the shift until the moved segment is clear, then bisect
            if sdf(pts + hi_s * nrm).min() > 0:
                break
            hi_s *= 2.0
        for _ in range(40):
            mid = 0.5 * (lo_s + hi_s)
            if sdf(pts + mid * nrm).min() > 0:
                hi_s = mid
            else:
                lo_s = mid
        return np.r_[nrm, nrm @ a + hi_s + offset]


@dataclass
class NLPOutcome:
    """Result of :func:`optimise`: the last solution, whether it verified, and how it went."""

    waypoints: np.ndarray
    verified: bool
    verification: Verification | None
    ipopt_ok: bool
    return_status: str
    message: str
    iterations: int
    solve_time_s: float
    rounds: int
    cuts: int
    stats: dict = field(default_factory=dict)
    binding: list = field(default_factory=list)
    infeasible: bool = False
    missing: dict = field(default_factory=dict)  # piece index -> segments it collided with, unconstrained


def optimise(model: NLPModel, cost: CostModel, world: CollisionWorld, start_path: np.ndarray, *,
             l_min: float, l_max: float, max_rounds: int = 4, tolerances: Tolerances | None = None) -> NLPOutcome:
    """Solve the NLP from ``start_path`` (N, dim) m, adding and re-linearising FCL cuts until verified.

    Each cut of segment ``i`` against a shape is linearised at the latest iterate (the start path
    included) where that segment was clear of the shape: there FCL's nearest points define a plane
    that separates the two (exactly, for a convex shape), and the new segment is held beyond it.

    Parameters
    ----------
    model : NLPModel
    cost : CostModel
        Its weights are the objective's.
    world : CollisionWorld
        The verifier's collision world.
    start_path : (N, dim) float array, m
        Initial guess (the smoothed path, or the straight line for a cold start).
    l_min, l_max : float, m
        Bounds on (horizontal, resp. full) segment length.
    max_rounds : int
        Bound on IPOPT solves.
    tolerances : Tolerances, optional
        Passed to :func:`verify`.
    """
    s = model.scenario
    builder = CutBuilder(s, model.margin)
    pairs: list[set[tuple[str, int]]] = [set() for _ in range(model.n - 1)]
    path = np.asarray(start_path, float)
    ref_length = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
    reach = max(2.0 * l_max, 0.05 * s.straight_distance)
    history = [path]

    def near_meshes(p):
        for i in range(model.n - 1):
            for key in model.cut_only:
                if builder.distance(key, p[i], p[i + 1]) < reach:
                    pairs[i].add(key)

    def plane_for(i, key):
        for past in reversed(history):
            if builder.distance(key, past[i], past[i + 1]) > 0:
                return builder.plane(key, past[i], past[i + 1])
        return builder.plane(key, history[-1][i], history[-1][i + 1])

    near_meshes(path)
    x = model.to_x(path)
    lam_g = lam_x = None
    total_iter, total_time, stats = 0, 0.0, {}
    verification = None
    out: SolveOutput | None = None
    rnd = 0
    for rnd in range(1, max_rounds + 1):
        cuts = model.empty_cuts()
        current = history[-1]
        for i, keys in enumerate(pairs):
            ranked = sorted(keys, key=lambda k, i=i: builder.distance(k, current[i], current[i + 1]))
            for slot, key in enumerate(ranked[: model.slots]):
                plane = plane_for(i, key)
                if plane is not None:
                    cuts[i, slot] = plane
        p = model.parameters(cost, l_min, l_max, ref_length, model.scale_cuts(cuts))
        out = model.solve(x, p, lam_g, lam_x)
        total_iter += out.iterations
        total_time += out.time_s
        stats = out.stats
        if not out.success:
            binding = model.violations(out.x, p)
            infeasible = out.return_status in ("Infeasible_Problem_Detected",)
            what = _describe(binding) if binding else "no constraint is violated at the last iterate"
            return NLPOutcome(out.waypoints, False, None, False, out.return_status,
                              f"IPOPT: {out.return_status} (round {rnd}); {what}", total_iter, total_time, rnd,
                              sum(len(k) for k in pairs), stats, binding, infeasible)
        x, lam_g, lam_x = out.x, out.lam_g, out.lam_x
        path = out.waypoints
        history.append(path)
        verification = verify(s, path, world, tolerances)
        if verification.ok:
            return NLPOutcome(path, True, verification, True, out.return_status,
                              f"IPOPT: {out.return_status}; verified after {rnd} round(s)", total_iter, total_time,
                              rnd, sum(len(k) for k in pairs), stats)
        added = 0
        missing: dict[int, set[int]] = {}
        for seg, _label in verification.colliding_segments:
            for j in world.segment_hits(path[seg], path[seg + 1]):
                group, idx, _ = world.tag(j)
                # A shape with an analytic distance that this segment does not constrain: its exact
                # constraints are the remedy (the caller rebuilds with them), not a cut.
                unpaired = [k for k, pc in enumerate(model.pieces) if (pc.group, pc.index) == (group, idx)
                            and not model.pairs.covers(k, seg, model.n, model.samples)]
                if unpaired:
                    for k in unpaired:
                        missing.setdefault(k, set()).add(seg)
                elif (group, idx) not in pairs[seg]:
                    pairs[seg].add((group, idx))
                    added += 1
        if missing:
            return NLPOutcome(path, False, verification, True, out.return_status,
                              f"the solution entered shapes whose constraints were left out near it (round {rnd})",
                              total_iter, total_time, rnd, sum(len(k) for k in pairs), stats, missing=missing)
        if model.cut_only:
            before = sum(len(k) for k in pairs)
            near_meshes(path)
            added += sum(len(k) for k in pairs) - before
        only_collisions = all(f.startswith("collision") for f in verification.failures)
        if not only_collisions or (added == 0 and not model.cut_only):
            break
    msg = "; ".join(verification.failures) if verification is not None else "no solve"
    return NLPOutcome(path, False, verification, True, out.return_status if out else "none",
                      f"verification failed after {rnd} round(s): {msg}", total_iter, total_time, rnd,
                      sum(len(k) for k in pairs), stats)


def _describe(binding: list[tuple[str, float, str]]) -> str:
    name, value, where = binding[0]
    text = f"binding constraint: {name}" + (f" at {where}" if where else "") + f" (violation {value:.3g})"
    others = [b[0] for b in binding[1:3] if b[0] != name]
    if others:
        text += "; also violated: " + ", ".join(dict.fromkeys(others))
    return text
