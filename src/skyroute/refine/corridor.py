"""A safe corridor per segment: convex pieces of the world and the planes that separate segments from them.

Every obstacle and no-fly zone is covered by convex pieces whose union is the geometry the verifier
(FCL) uses: circles, spheres, boxes, cylinders, cones and ellipsoids are their own piece; a non-convex
polygon prism is split into triangles; an annulus into the trapezoids between FCL's circumscribed outer
and inscribed inner polygons; a 2D ellipse is FCL's circumscribed polygon.

For a convex piece ``C`` and any point ``p`` (outside or inside), with ``q`` the point of C's surface
nearest ``p`` and ``n`` the unit outward normal there, the plane ``n . x = n . q`` supports ``C``. A
segment whose two endpoints satisfy ``n . x >= n . q + r + margin`` is therefore clear of ``C`` by
``r + margin`` along its whole length: the constraint is exact for the swept segment, not sampled.
Taking ``p`` as the point of the current segment nearest ``C`` makes the plane touch the current
segment's clearance exactly, so re-linearising at each solution converges to the tangent planes of the
optimum (the convex feasible set method). Meshes, which may be non-convex, use FCL's nearest points;
their planes are not guaranteed to separate, and the verifier decides.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.collision import SEGMENTS, circle_polygon, ellipse_polygon, fcl_geometry, triangulate_polygon
from ..core.distance import sdf_gradient
from ..core.geometry import (
    Annulus,
    Box,
    Circle,
    Cylinder,
    Ellipsoid,
    Mesh,
    Prism,
    Shape,
    Sphere,
)
from ..core.identity_cache import IdentityCache
from ..core.scenario import Scenario

_COARSE = 8  # samples of a segment that bracket its nearest point before the zoom
_ZOOM_SAMPLES = 17
_ZOOM_LEVELS = 4  # bracket 1/4 -> 6e-5 of the segment; any t gives a valid (supporting) plane, but looser
# planes (a golden-section search cut to 10 steps, ~2e-3) moved paper_3d and random_3d_1 to worse optima


@dataclass(frozen=True, eq=False)
class Piece:
    """One convex part of a shape: ``group`` ('obstacles' | 'no_fly'), index and label of the shape it covers."""

    group: str
    index: int
    label: str
    shape: Shape | None  # a convex shape with an exact ``sdf``; None for a mesh (FCL decides)
    lo: np.ndarray  # axis-aligned bounding box, m
    hi: np.ndarray
    fcl_object: object = None  # meshes only

    @property
    def convex(self) -> bool:
        return self.shape is not None


def _polygon_pieces(vertices: np.ndarray) -> list[np.ndarray]:
    """Convex polygons whose union is the simple polygon ``vertices`` (itself when convex, else triangles)."""
    v = np.asarray(vertices, float)
    e = np.roll(v, -1, axis=0) - v
    cross = e[:, 0] * np.roll(e[:, 1], -1) - e[:, 1] * np.roll(e[:, 0], -1)
    tol = 1e-12 * (float(np.max(np.abs(v))) ** 2 + 1.0)
    if np.all(cross >= -tol) or np.all(cross <= tol):
        return [v]
    return [v[list(t)] for t in triangulate_polygon(v)]


def _convex_shapes(shape: Shape, dim: int) -> list[Shape]:
    """Convex shapes (with exact SDFs) covering ``shape`` as FCL represents it; [] for a mesh."""
    if isinstance(shape, Mesh):
        return []
    z = {} if dim == 2 else {"z_min": getattr(shape, "z_min", None), "z_max": getattr(shape, "z_max", None)}
    if isinstance(shape, Prism):
        return [Prism(vertices=[tuple(p) for p in piece], **z) for piece in _polygon_pieces(np.asarray(shape.vertices))]
    if isinstance(shape, Annulus):
        outer = circle_polygon(shape.center, shape.r_outer)
        if shape.r_inner <= 0:
            return [Prism(vertices=[tuple(p) for p in outer], **z)]
        inner = circle_polygon(shape.center, shape.r_inner, inscribed=True)
        pieces = []
        for i in range(SEGMENTS):
            j = (i + 1) % SEGMENTS
            pieces.append(Prism(vertices=[tuple(outer[i]), tuple(outer[j]), tuple(inner[j]), tuple(inner[i])], **z))
        return pieces
    if isinstance(shape, Ellipsoid) and len(shape.radii) == 2:
        return [Prism(vertices=[tuple(p) for p in ellipse_polygon(shape.center, shape.radii)])]
    return [shape]


_PIECES = IdentityCache()


def convex_pieces(scenario: Scenario) -> list[Piece]:
    """The convex pieces of every obstacle and no-fly zone (see the module docstring), built once per
    scenario object (an annulus's cover is 96 validated prisms: 45 ms, on every refinement)."""
    return list(_PIECES.get(scenario, "convex_pieces", lambda: tuple(_build_pieces(scenario))))


def _build_pieces(scenario: Scenario) -> list[Piece]:
    import fcl

    dim = scenario.dim
    pieces: list[Piece] = []
    for group, i, shape in scenario.all_shapes():
        label = shape.label(i)
        if isinstance(shape, Mesh):
            geom, t = fcl_geometry(shape, dim, scenario.zlim)
            lo, hi = shape.aabb(dim, scenario.zlim)
            pieces.append(Piece(group, i, label, None, np.asarray(lo, float), np.asarray(hi, float),
                                fcl.CollisionObject(geom, fcl.Transform(t))))
            continue
        for part in _convex_shapes(shape, dim):
            lo, hi = part.aabb(dim, scenario.zlim)
            pieces.append(Piece(group, i, label, part, np.asarray(lo, float)[:dim], np.asarray(hi, float)[:dim]))
    return pieces


def nearest_on_segments(shape: Shape, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Point of each segment a[k]-b[k] nearest the convex ``shape`` and its signed distance (m).

    ``sdf(a + t (b - a))`` is convex in ``t`` for a convex shape, so a coarse scan brackets the minimum
    and a zoom of a few sampled levels closes in on it. Circles and spheres are solved in closed form.
    """
    a, b = np.atleast_2d(a), np.atleast_2d(b)
    e = b - a
    if isinstance(shape, Circle | Sphere):
        c = np.asarray(shape.center, float)
        t = _nearest_to_centres(np.broadcast_to(c, (len(a), len(c))), a, e)
        p = a + t[:, None] * e
        return p, shape.sdf(p)
    dim = a.shape[1]
    polygon, z_lo, z_hi = None, -np.inf, np.inf
    if isinstance(shape, Prism):
        polygon = np.asarray(shape.vertices, float)
        z_lo = -np.inf if shape.z_min is None else shape.z_min
        z_hi = np.inf if shape.z_max is None else shape.z_max
    elif isinstance(shape, Box) and (dim == 2 or len(shape.min) == 2):
        polygon = _box_polygon(shape)
    if polygon is None:
        return _zoom(shape, a, e)
    # A segment within the piece's height band is nearest where its projection is nearest the polygon
    # (the extruded SDF is the polygon's there): the closed form, for segments that miss the piece.
    # The others (over or under a finite band: the cover of an annulus, a ridge) take the search.
    if dim == 3:
        zs = a[:, 2], a[:, 2] + e[:, 2]
        band = (np.minimum(*zs) >= z_lo) & (np.maximum(*zs) <= z_hi)
    else:
        band = np.ones(len(a), bool)
    p, d = np.zeros_like(a), np.zeros(len(a))
    done = np.zeros(len(a), bool)
    if band.any():
        t = _polygon_nearest_t(np.broadcast_to(polygon, (int(band.sum()), *polygon.shape)), a[band, :2], e[band, :2])
        pb = a[band] + t[:, None] * e[band]
        db = shape.sdf(pb)
        rows = np.flatnonzero(band)[db > 0]
        p[rows], d[rows], done[rows] = pb[db > 0], db[db > 0], True
    if not done.all():
        p[~done], d[~done] = _zoom(shape, a[~done], e[~done])
    return p, d


def _nearest_to_centres(C: np.ndarray, a: np.ndarray, e: np.ndarray) -> np.ndarray:
    """Parameter ``t`` in [0, 1] of the point of each segment ``a[k] + t e[k]`` nearest the centre C[k]
    (P, k), measured in the centre's k coordinates (a cylinder's axis: the first two)."""
    k = C.shape[1]
    ee = np.maximum(np.einsum("ij,ij->i", e[:, :k], e[:, :k]), 1e-300)
    return np.clip(np.einsum("ij,ij->i", C - a[:, :k], e[:, :k]) / ee, 0.0, 1.0)


def _box_polygon(box: Box) -> np.ndarray:
    """The horizontal rectangle of a box, counter-clockwise, (4, 2)."""
    (x0, y0), (x1, y1) = box.min[:2], box.max[:2]
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], float)


def _zoom(shape: Shape, a: np.ndarray, e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`nearest_on_segments` by search: a coarse scan of the convex ``sdf(a + t e)``, then a zoom."""
    m, dim = a.shape
    ts = np.linspace(0.0, 1.0, _COARSE + 1)
    pts = (a[:, None, :] + ts[None, :, None] * e[:, None, :]).reshape(-1, dim)
    vals = shape.sdf(pts).reshape(m, _COARSE + 1)
    k = np.argmin(vals, axis=1)
    lo, hi = ts[np.maximum(k - 1, 0)], ts[np.minimum(k + 1, _COARSE)]

    # Zoom in: each level samples _ZOOM_SAMPLES points over the bracket in one sdf call (per-call cost
    # dominates at these sizes) and keeps the best sample's two neighbours, which for a convex sdf
    # still hold the minimum; the bracket shrinks 8x per level.
    u = np.linspace(0.0, 1.0, _ZOOM_SAMPLES)
    rows = np.arange(m)
    for _ in range(_ZOOM_LEVELS):
        tt = lo[:, None] + (hi - lo)[:, None] * u[None, :]  # (m, samples)
        vv = shape.sdf((a[:, None, :] + tt[:, :, None] * e[:, None, :]).reshape(-1, dim)).reshape(m, -1)
        j = np.argmin(vv, axis=1)
        t, best = tt[rows, j], vv[rows, j]
        step = (hi - lo) / (_ZOOM_SAMPLES - 1)
        lo, hi = np.maximum(t - step, 0.0), np.minimum(t + step, 1.0)
    scan = vals[rows, k]
    t = np.where(scan < best, ts[k], t)  # a kink at the scan point (a box corner): keep the sample
    p = a + t[:, None] * e
    return p, shape.sdf(p)


_OFFSETS = np.array([[1.0, 0.37, 0.21], [-0.29, 1.0, -0.43], [0.53, -0.61, 1.0], [-1.0, -0.17, 0.59]])


def _unit_normals(shape: Shape, q: np.ndarray, size: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points, signed distances and outward unit normals (gradients of the SDF) near ``q``.

    On a kink of the SDF (the medial axis inside a box, the centre of a circle) the central
    difference is no unit vector; a point moved off it by a hair has a unique nearest surface point,
    whose tangent plane supports a convex shape as well as any other.
    """
    q = np.array(q, float)
    n = sdf_gradient([shape], q)
    for off in _OFFSETS:
        bad = np.linalg.norm(n, axis=1) < 0.999
        if not bad.any():
            break
        q[bad] += 1e-6 * max(size, 1e-9) * off[: q.shape[1]]
        n[bad] = sdf_gradient([shape], q[bad])
    return q, shape.sdf(q), n


def _support(pc: Piece, n: np.ndarray) -> np.ndarray | None:
    """Support function ``max over the piece of n . x`` (m) for unit normals n (k, dim); None if not closed form."""
    shape, dim = pc.shape, n.shape[1]
    if isinstance(shape, Circle | Sphere):
        return n @ np.asarray(shape.center, float)[:dim] + shape.radius
    vertical = np.maximum(n[:, 2] * pc.lo[2], n[:, 2] * pc.hi[2]) if dim == 3 else 0.0
    if isinstance(shape, Prism):
        return np.max(n[:, :2] @ np.asarray(shape.vertices, float).T, axis=1) + vertical
    if isinstance(shape, Box):
        return np.sum(np.maximum(n * pc.lo, n * pc.hi), axis=1)
    if isinstance(shape, Cylinder):
        c = np.asarray(shape.center, float)
        return n[:, :2] @ c + shape.radius * np.linalg.norm(n[:, :2], axis=1) + vertical
    return None


def _tangent_planes(pc: Piece, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Planes ``n . x = beta`` supporting convex piece ``pc`` at the surface points nearest ``q`` (k, dim),
    and whether each normal is a unit vector (False: no plane)."""
    q, d, n = _unit_normals(pc.shape, q, float(np.max(pc.hi - pc.lo)))
    beta = np.einsum("kd,kd->k", n, q) - d
    # A point inside the piece (or on an SDF kink) gives a normal that need not be the piece's face
    # normal, and n . q - sdf(q) then cuts the piece: lift beta to the piece's support in direction n,
    # which changes nothing for a point outside a convex piece.
    support = _support(pc, n)
    if support is not None:
        beta = np.maximum(beta, support)
    return n, beta, np.linalg.norm(n, axis=1) > 0.999


def _polygon_nearest_t(V: np.ndarray, a: np.ndarray, e: np.ndarray) -> np.ndarray:
    """Parameter of the point of each segment a[k] + t e[k] (2D) nearest its own convex polygon V[k]
    (P, n, 2), for segments that miss it.

    Two disjoint convex sets in the plane are closest at a vertex of one of them: a polygon vertex
    projected on the segment, or a segment endpoint. Segments that meet the polygon need the search.
    """
    ee = np.maximum(np.einsum("pj,pj->p", e, e), 1e-300)
    tv = np.clip(np.einsum("pnj,pj->pn", V - a[:, None, :], e) / ee[:, None], 0.0, 1.0)
    dv = np.linalg.norm(a[:, None, :] + tv[..., None] * e[:, None, :] - V, axis=2)
    k = np.argmin(dv, axis=1)
    rows = np.arange(len(a))
    t, best = tv[rows, k], dv[rows, k]
    for t_end, q in ((0.0, a), (1.0, a + e)):
        d_end, _ = _polygons_nearest(V, q)
        better = d_end < best
        t, best = np.where(better, t_end, t), np.where(better, d_end, best)
    return t


def _polygons_nearest(V: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Signed distance (P,) from each point q[k] (P, 2) to its own convex polygon V[k] (P, n, 2), and
    the polygon's boundary point nearest it (P, 2): every pair at once."""
    e = np.roll(V, -1, axis=1) - V
    w = q[:, None, :] - V
    t = np.clip(np.einsum("pnj,pnj->pn", w, e) / np.maximum(np.einsum("pnj,pnj->pn", e, e), 1e-300), 0.0, 1.0)
    foot = V + t[..., None] * e
    d2 = np.einsum("pnj,pnj->pn", q[:, None, :] - foot, q[:, None, :] - foot)
    k = np.argmin(d2, axis=1)
    rows = np.arange(len(q))
    cross = e[..., 0] * w[..., 1] - e[..., 1] * w[..., 0]
    inside = np.all(cross >= 0, axis=1) | np.all(cross <= 0, axis=1)  # convex: one side of every edge
    dist = np.sqrt(d2[rows, k])
    return np.where(inside, -dist, dist), foot[rows, k]


def _segments_cross(V: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Whether each 2D segment a[k]-b[k] meets its own convex polygon V[k] (P, n, 2): an endpoint inside
    or on it, or a crossing of one of its edges (boundary contacts count as meeting)."""
    e = np.roll(V, -1, axis=1) - V

    def side(p):  # (P, n): which side of each edge p lies on (> 0 left)
        w = p[:, None, :] - V
        return e[..., 0] * w[..., 1] - e[..., 1] * w[..., 0]

    sa, sb = side(a), side(b)
    inside = (np.all(sa >= 0, axis=1) | np.all(sa <= 0, axis=1)) | (np.all(sb >= 0, axis=1) | np.all(sb <= 0, axis=1))
    s = b - a
    w0, w1 = V - a[:, None, :], np.roll(V, -1, axis=1) - a[:, None, :]
    o0 = s[:, None, 0] * w0[..., 1] - s[:, None, 1] * w0[..., 0]  # edge ends either side of the segment's line
    o1 = s[:, None, 0] * w1[..., 1] - s[:, None, 1] * w1[..., 0]
    crossing = (sa * sb <= 0) & (o0 * o1 <= 0)
    return inside | np.any(crossing, axis=1)


def _prism_planes(V: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For each segment a[k]-b[k] and its convex prism's polygon V[k] (segments within the prism's height
    band, so the distance is the polygon's in the plane): signed distance (P,), supporting plane (P,
    dim+1) through the nearest point, and whether the segment misses the piece (False: use the search).

    The nearest point comes from :func:`_polygon_nearest_t`, and the plane through the piece's nearest
    point normal to the gap supports a convex piece: what :func:`nearest_on_segments` and
    :func:`_tangent_planes` give one piece at a time, for many pieces at once.
    """
    dim = a.shape[1]
    t = _polygon_nearest_t(V, a[:, :2], (b - a)[:, :2])
    q = a + t[:, None] * (b - a)
    d, foot = _polygons_nearest(V, q[:, :2])
    # The nearest point holds for segments that miss the polygon only: one that crosses it had a
    # positive distance and a plane offset as if clear (a box crossed through its middle: +70 m).
    ok = (d > 1e-9 * np.maximum(1.0, np.abs(q[:, :2]).max(axis=1))) & ~_segments_cross(V, a[:, :2], b[:, :2])
    n = np.zeros((len(a), dim))
    n[:, :2] = (q[:, :2] - foot) / np.where(ok, d, 1.0)[:, None]
    beta = np.einsum("pj,pj->p", n[:, :2], foot)
    return d, np.concatenate([n, beta[:, None]], axis=1), ok


def _height_band(shape: Shape) -> tuple[float | None, float | None]:
    """``(z_min, z_max)`` of a vertical prism, box or cylinder in 3D (None: unbounded that way)."""
    if isinstance(shape, Box):
        return (shape.min[2], shape.max[2]) if len(shape.min) == 3 else (None, None)
    return shape.z_min, shape.z_max


def _round_planes(C: np.ndarray, R: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For each segment a[k]-b[k] and its ball or vertical cylinder (centre C[k] of size 2 or 3, radius
    R[k]; a cylinder's segments within its height band): signed distance (P,), supporting plane (P,
    dim+1) through the nearest point, and whether the segment misses the piece (False: use the search).

    The point of the segment nearest the centre (in the centre's coordinates) is nearest the piece, and
    the plane normal to the gap through the surface point ``C + R n`` supports it: what
    :func:`nearest_on_segments` and :func:`_tangent_planes` give one piece at a time, in closed form.
    """
    dim, k = a.shape[1], C.shape[1]
    e = b - a
    t = _nearest_to_centres(C, a, e)
    w = a[:, :k] + t[:, None] * e[:, :k] - C
    gap = np.sqrt(np.einsum("pj,pj->p", w, w))
    d = gap - R
    ok = d > 1e-9 * np.maximum(1.0, np.abs(C).max(axis=1))
    n = np.zeros((len(a), dim))
    n[:, :k] = w / np.where(ok, gap, 1.0)[:, None]
    beta = np.einsum("pj,pj->p", n[:, :k], C) + R
    return d, np.concatenate([n, beta[:, None]], axis=1), ok


class Corridor:
    """Separating planes for the segments of a path against the convex pieces near them.

    Parameters
    ----------
    scenario : Scenario
    slots : int
        Planes per segment (the nearest pieces within ``reach`` get them).
    reach : float, m
        Pieces whose clearance from a segment is below this are candidates.
    """

    def __init__(self, scenario: Scenario, slots: int, reach: float):
        self.scenario, self.slots, self.reach = scenario, slots, float(reach)
        self.dim = scenario.dim
        self.pieces = convex_pieces(scenario)
        self._lo = np.array([pc.lo for pc in self.pieces]).reshape(-1, self.dim)
        self._hi = np.array([pc.hi for pc in self.pieces]).reshape(-1, self.dim)
        self._forced: set[tuple[int, int]] = set()  # (segment, piece) pairs kept whatever their distance
        # Convex prism pieces by vertex count (a ring's cover, a split U): planes() takes each group at
        # once; one call per piece cost 2 ms, most of a round's corridor on worlds with such shapes.
        # Boxes are prisms with four vertices here. Circles, spheres and vertical cylinders are grouped by
        # centre size, and their planes come in closed form: one call per piece cost 0.7 ms, about 10% of
        # a 2D re-solve on the random suite.
        groups: dict[int, list[int]] = {}
        polygons: dict[int, np.ndarray] = {}
        round_groups: dict[int, list[int]] = {}
        self._band = np.tile([-np.inf, np.inf], (len(self.pieces), 1))
        for j, pc in enumerate(self.pieces):
            shape = pc.shape
            if isinstance(shape, Prism | Box | Cylinder) and self.dim == 3:
                lo, hi = _height_band(shape)
                self._band[j] = [-np.inf if lo is None else lo, np.inf if hi is None else hi]
            if isinstance(shape, Prism):
                polygons[j] = np.asarray(shape.vertices, float)
            elif isinstance(shape, Box):
                polygons[j] = _box_polygon(shape)
            elif isinstance(shape, Circle | Sphere | Cylinder):
                round_groups.setdefault(len(shape.center), []).append(j)
            if j in polygons:
                groups.setdefault(len(polygons[j]), []).append(j)
        # vertex count -> (piece indices, their polygons stacked (pieces, vertices, 2))
        self._prisms = {k: (np.array(js), np.array([polygons[j] for j in js])) for k, js in groups.items()}
        # centre size -> (piece indices, centres (pieces, size), radii)
        self._round = [(np.array(js), np.array([self.pieces[j].shape.center for j in js], float),
                        np.array([self.pieces[j].shape.radius for j in js], float)) for js in round_groups.values()]
        self._mesh_planes: dict[tuple[int, int], np.ndarray] = {}  # last separating plane of a mesh pair

    def force(self, segment: int, group: str, index: int) -> int:
        """Keep every piece of shape ``(group, index)`` in ``segment``'s slots from now on; returns how many."""
        added = 0
        for j, pc in enumerate(self.pieces):
            if pc.group == group and pc.index == index and (segment, j) not in self._forced:
                self._forced.add((segment, j))
                added += 1
        return added

    def planes(self, path: np.ndarray) -> tuple[np.ndarray, np.ndarray, list[list[int]]]:
        """Planes ``(n, beta)`` (N-1, slots, dim+1) with the piece in ``n . x <= beta``, slot pieces, per segment.

        Returns ``(planes, clearance (N-1, slots), pieces per segment)``; unused slots have ``n = 0``.
        ``clearance`` is the segment's signed distance to the slot's piece (m; inf for unused slots).
        """
        p = np.asarray(path, float)
        a, b = p[:-1], p[1:]
        m = len(a)
        out = np.zeros((m, self.slots, self.dim + 1))
        dist = np.full((m, self.slots), np.inf)
        chosen: list[list[int]] = [[] for _ in range(m)]
        if not self.pieces or m == 0:
            return out, dist, chosen
        seg_lo, seg_hi = np.minimum(a, b), np.maximum(a, b)
        gap = np.maximum(0.0, np.maximum(self._lo[None, :, :] - seg_hi[:, None, :], seg_lo[:, None, :] - self._hi[None, :, :]))
        near = np.sqrt(np.einsum("ijk,ijk->ij", gap, gap)) < self.reach + self.scenario.vehicle.radius
        for i, j in self._forced:
            if i < m:
                near[i, j] = True
        cand: list[list[tuple[float, int, np.ndarray]]] = [[] for _ in range(m)]

        def add(i, j, d, plane):
            forced = (int(i), int(j)) in self._forced
            if plane is not None and (forced or d - self.scenario.vehicle.radius < self.reach):
                cand[i].append(((0 if forced else 1, d), int(j), plane, d))

        rest = near.copy()

        def pairs(js):
            """The near (segment, piece) pairs of pieces ``js``, within the pieces' height bands in 3D (there
            the distance is the horizontal shape's): segments, pieces, the pieces' positions in ``js``."""
            ii, local = np.nonzero(near[:, js])
            jj = js[local]
            if self.dim == 3:
                zlo, zhi = np.minimum(a[ii, 2], b[ii, 2]), np.maximum(a[ii, 2], b[ii, 2])
                keep = (zlo >= self._band[jj, 0]) & (zhi <= self._band[jj, 1])
                ii, jj, local = ii[keep], jj[keep], local[keep]
            return ii, jj, local

        for js, polygons in self._prisms.values():
            ii, jj, local = pairs(js)
            if not len(ii):
                continue
            d, planes, ok = _prism_planes(polygons[local], a[ii], b[ii])
            for i, j, dk, plane in zip(ii[ok], jj[ok], d[ok], planes[ok], strict=True):
                add(i, j, dk, plane)
            rest[ii[ok], jj[ok]] = False  # a segment that meets its piece takes the search below
        for js, centres, radii in self._round:
            ii, jj, local = pairs(js)
            if not len(ii):
                continue
            d, planes, ok = _round_planes(centres[local], radii[local], a[ii], b[ii])
            for i, j, dk, plane in zip(ii[ok], jj[ok], d[ok], planes[ok], strict=True):
                add(i, j, dk, plane)
            rest[ii[ok], jj[ok]] = False
        for j in np.flatnonzero(rest.any(axis=0)):
            segs = np.flatnonzero(rest[:, j])
            for i, d, plane in zip(segs, *self._separate(j, a[segs], b[segs], segs), strict=True):
                add(i, j, d, plane)
        for i in range(m):
            for k, (_, j, plane, d) in enumerate(self._rank(cand[i])[: self.slots]):
                out[i, k] = plane
                dist[i, k] = d
                chosen[i].append(j)
        return out, dist, chosen

    def _rank(self, cand: list) -> list:
        """One segment's candidates in slot order: the nearest piece of every shape before any shape's
        second piece, forced pieces first within each tier, then by distance. Ranked by distance alone,
        the pieces of one split shape took every slot (a U-shaped prism, a ring's convex cover), and a
        no-fly zone a metre away had neither a plane nor a ramp in the NLP."""
        seen: dict[tuple[str, int], int] = {}
        tiered = []
        for c in sorted(cand, key=lambda c: (c[0], c[1])):  # ties by piece index, whatever the order found
            shape = (self.pieces[c[1]].group, self.pieces[c[1]].index)
            tiered.append((min(seen.get(shape, 0), 1), c))
            seen[shape] = seen.get(shape, 0) + 1
        return [c for _, c in sorted(tiered, key=lambda tc: (tc[0], tc[1][0], tc[1][1]))]

    def ramp_planes(self, path: np.ndarray, planes: np.ndarray, chosen: list[list[int]], samples: int) -> np.ndarray:
        """(N-1, samples + 2, slots, dim+1) planes ``(n, beta)`` for the ramp of each slot's piece: tangent to
        the piece at the nearest point of each sample ``a + t (b - a)``, ``t = k / (samples + 1)``.

        Meshes (no exact distance) and empty slots reuse the slot's plane (``planes``). Pieces beyond the
        ramps' reach at the path get their tangent planes too: with the slot's plane alone they were
        overcharged once a round moved towards them (16% more iterations on the random 3D suite).
        """
        p = np.asarray(path, float)
        m, dim = len(p) - 1, self.dim
        ts = np.arange(samples + 2) / (samples + 1)
        out = np.repeat(planes[:, None], samples + 2, axis=1).copy()
        by_piece: dict[int, list[tuple[int, int]]] = {}
        for i, js in enumerate(chosen[:m]):
            for k, j in enumerate(js):
                if self.pieces[j].convex:
                    by_piece.setdefault(j, []).append((i, k))
        for j, pairs in by_piece.items():
            segs, ks = (np.array(v) for v in zip(*pairs, strict=True))
            a, b = p[segs], p[segs + 1]
            q = (a[:, None, :] + ts[None, :, None] * (b - a)[:, None, :]).reshape(-1, dim)
            n, beta, ok = _tangent_planes(self.pieces[j], q)
            ok = ok.reshape(len(segs), -1)
            cand = np.concatenate([n, beta[:, None]], axis=1).reshape(len(segs), samples + 2, dim + 1)
            out[segs, :, ks] = np.where(ok[:, :, None], cand, out[segs, :, ks])
        return out

    def _separate(self, j: int, a: np.ndarray, b: np.ndarray, segs: np.ndarray):
        """Signed distances (m) and supporting planes of piece ``j`` for segments a[k]-b[k]."""
        pc = self.pieces[j]
        if pc.convex:
            q, d = nearest_on_segments(pc.shape, a, b)
            n, beta, ok = _tangent_planes(pc, q)
            planes = [np.r_[n[k], beta[k]] if ok[k] else None for k in range(len(a))]
            return d, planes
        ds, planes = [], []
        for k, i in enumerate(segs):
            d, plane = self._mesh_plane(pc, a[k], b[k])
            if plane is not None and d > 0:
                self._mesh_planes[(int(i), j)] = plane
            elif (int(i), j) in self._mesh_planes:
                plane = self._mesh_planes[(int(i), j)]  # crossing the mesh: the last plane that separated
            ds.append(d)
            planes.append(plane)
        return np.asarray(ds), planes

    def _mesh_plane(self, pc: Piece, a: np.ndarray, b: np.ndarray) -> tuple[float, np.ndarray | None]:
        import fcl

        from ..core.collision import capsule_object

        req = fcl.DistanceRequest(enable_nearest_points=True)
        res = fcl.DistanceResult()
        d = float(fcl.distance(pc.fcl_object, capsule_object(a, b, 0.0), req, res))
        q, s = (np.asarray(v, float)[: self.dim] for v in res.nearest_points)
        nrm = s - q
        length = float(np.linalg.norm(nrm))
        if d <= 0 or length < 1e-12:
            return d, None
        nrm /= length
        return d, np.r_[nrm, nrm @ q]
