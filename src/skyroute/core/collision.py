"""Collision geometry on python-fcl, built once per scenario.

``CollisionWorld`` is the independent judge of every path: it answers point distances with nearest
points and whether a segment swept by the vehicle radius (a capsule, i.e. the exact swept volume of a
ball moving along the segment) enters anything. Touching a surface is allowed, entering is not, as
for the lattice (``lattice.py``): a capsule that FCL reports in contact is cleared when its copy moved
off the surface by ``touch_tolerance`` is free. 2D worlds are embedded in 3D as slabs around z = 0.
Round shapes that FCL cannot represent exactly are tessellated conservatively, so FCL may report contact
up to ``tessellation_error`` metres outside the exact shape, never inside it.

Terrain is judged at its own resolution by :mod:`.ground` (exact altitude above a bilinear heightmap
along each segment, hills bounded analytically), not by FCL: a triangulated surface is not the bilinear
one. FCL keeps a mesh of the terrain at the heightmap's own vertices for distance queries only.

This module owns the FCL objects it builds for scenario shapes (a cache keyed by the shape's identity);
it never stores them on the scenario's objects.

Two FCL facts shape this module (python-fcl 0.7): signed-distance mode is wrong for tiny query spheres
(it reports the distance to a box corner instead of a face), so outside distances use the unsigned mode
with a zero-radius sphere and only penetrating queries use the signed mode; and ``fcl.Cone`` is centred
at mid-height, not at its base.
"""

from __future__ import annotations

from dataclasses import dataclass

import fcl
import numpy as np

from .geometry import (
    Annulus,
    Box,
    Circle,
    Cone,
    Cylinder,
    Ellipsoid,
    Mesh,
    Prism,
    Shape,
    Sphere,
    sdf_gradient,
    union_sdf,
)
from .meshio import winding_numbers as _mesh_winding
from .ground import cell_size, segment_clearance
from .meshdist import MeshModel as _MeshModel
from .meshdist import bvh_model as _bvh
from .meshdist import mesh_unsigned_distance as mesh_unsigned_distance
from .scenario import Scenario

_CURVED = (Cone, Ellipsoid)  # convex primitives whose FCL (GJK) distances need refining
SEGMENTS = 96  # facets per circle when a round shape must be tessellated (circumscribed: conservative)
_SLAB = 1.0  # half-thickness (m) of the slab that embeds a 2D world in 3D
_TERRAIN_CELLS = 512  # cap on the cells per axis of an analytic terrain's distance mesh


def winding_numbers(triangles_xyz: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Winding number of points (n, 3) w.r.t. a closed triangle mesh (m, 3, 3): +-1 inside, 0 outside, 1/2 on a face.

    Linear in points and triangles (``meshio.winding_numbers``: signed ray crossings on a grid index).
    """
    return _mesh_winding(triangles_xyz, points)


def tessellation_error(shape: Shape) -> float:
    """How far (m) outside the exact ``shape`` its FCL geometry may reach (0 for exact FCL primitives)."""
    k = 1.0 / np.cos(np.pi / SEGMENTS) - 1.0
    if isinstance(shape, Annulus):
        return k * shape.r_outer  # the outer circumscribed polygon; the inscribed hole errs by less
    if isinstance(shape, Ellipsoid) and len(shape.radii) == 2:
        return k * max(shape.radii)
    return 0.0


def triangulate_polygon(vertices: np.ndarray) -> np.ndarray:
    """Ear-clipping triangulation of a simple polygon (m, 2), returning (m - 2, 3) vertex indices."""
    v = np.asarray(vertices, float)
    area = 0.5 * np.sum(v[:, 0] * np.roll(v[:, 1], -1) - np.roll(v[:, 0], -1) * v[:, 1])
    idx = list(range(len(v))) if area > 0 else list(range(len(v)))[::-1]
    tris = []

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    guard = 0
    while len(idx) > 3 and guard < 10 * len(v) ** 2:
        guard += 1
        for k in range(len(idx)):
            i0, i1, i2 = idx[k - 1], idx[k], idx[(k + 1) % len(idx)]
            a, b, c = v[i0], v[i1], v[i2]
            if cross(a, b, c) <= 1e-15:
                continue
            others = [v[j] for j in idx if j not in (i0, i1, i2)]
            if any(cross(a, b, p) >= 0 and cross(b, c, p) >= 0 and cross(c, a, p) >= 0 for p in others):
                continue
            tris.append((i0, i1, i2))
            idx.pop(k)
            break
    tris.append(tuple(idx))
    return np.asarray(tris, int)


def extrude_polygon(vertices: np.ndarray, z0: float, z1: float) -> tuple[np.ndarray, np.ndarray]:
    """Closed triangle mesh of a polygon extruded over [z0, z1]."""
    v = np.asarray(vertices, float)
    m = len(v)
    caps = triangulate_polygon(v)
    verts = np.vstack([np.column_stack([v, np.full(m, z0)]), np.column_stack([v, np.full(m, z1)])])
    tris = [caps[:, ::-1], caps + m]
    for i in range(m):
        j = (i + 1) % m
        tris.append(np.array([[i, j, m + j], [i, m + j, m + i]]))
    return verts, np.vstack(tris)


def circle_polygon(center, radius: float, inscribed: bool = False) -> np.ndarray:
    """Regular polygon around a circle: circumscribed (contains it) or inscribed (inside it)."""
    t = np.linspace(0.0, 2 * np.pi, SEGMENTS, endpoint=False)
    r = radius if inscribed else radius / np.cos(np.pi / SEGMENTS)
    return np.asarray(center, float) + r * np.column_stack([np.cos(t), np.sin(t)])


def ellipse_polygon(center, radii) -> np.ndarray:
    """Polygon around a 2D ellipse (circumscribed, like :func:`circle_polygon`): FCL's ellipse."""
    t = np.linspace(0, 2 * np.pi, SEGMENTS, endpoint=False)
    k = 1.0 / np.cos(np.pi / SEGMENTS)
    return np.asarray(center) + k * np.column_stack([radii[0] * np.cos(t), radii[1] * np.sin(t)])


def _annulus_mesh(shape: Annulus, z0: float, z1: float) -> tuple[np.ndarray, np.ndarray]:
    outer = circle_polygon(shape.center, shape.r_outer)
    inner = circle_polygon(shape.center, shape.r_inner, inscribed=True) if shape.r_inner > 0 else None
    if inner is None:
        return extrude_polygon(outer, z0, z1)
    m = SEGMENTS
    ring = np.vstack([outer, inner])  # 0..m-1 outer, m..2m-1 inner
    verts = np.vstack([np.column_stack([ring, np.full(2 * m, z0)]), np.column_stack([ring, np.full(2 * m, z1)])])
    tris = []
    top = 2 * m
    for i in range(m):
        j = (i + 1) % m
        o0, o1, i0, i1 = i, j, m + i, m + j
        tris += [[o0, i1, o1], [o0, i0, i1]]  # bottom cap
        tris += [[top + o0, top + o1, top + i1], [top + o0, top + i1, top + i0]]  # top cap
        tris += [[o0, o1, top + o1], [o0, top + o1, top + o0]]  # outer wall
        tris += [[i0, top + i1, i1], [i0, top + i0, top + i1]]  # inner wall
    return verts, np.asarray(tris, int)


def fcl_geometry(shape: Shape, dim: int, zlim: tuple[float, float]) -> tuple[object, np.ndarray]:
    """FCL geometry and translation for ``shape`` (tessellated shapes are placed at the origin).

    Shapes without a z range (all of them in 2D) are extruded past the world by at least their own
    horizontal extent, so that for a point inside, the nearest surface is a side wall, never a cap.
    """
    lo, hi = shape.aabb(dim, zlim if dim == 3 else (0.0, 0.0))
    pad = max(_SLAB, float(np.max(np.asarray(hi, float)[:2] - np.asarray(lo, float)[:2])))
    z0, z1 = (-pad, pad) if dim == 2 else (zlim[0] - pad, zlim[1] + pad)
    if isinstance(shape, Sphere):
        return fcl.Sphere(shape.radius), np.asarray(shape.center, float)
    if isinstance(shape, Circle):
        return fcl.Cylinder(shape.radius, z1 - z0), np.r_[shape.center, 0.5 * (z0 + z1)]
    if isinstance(shape, Box):
        lo, hi = (np.asarray(shape.min, float), np.asarray(shape.max, float))
        if lo.size == 2:
            lo, hi = np.r_[lo, z0], np.r_[hi, z1]
        return fcl.Box(*(hi - lo)), 0.5 * (lo + hi)
    if isinstance(shape, Cylinder):
        top = z1 if shape.z_max is None else shape.z_max
        return fcl.Cylinder(shape.radius, top - shape.z_min), np.r_[shape.center, 0.5 * (shape.z_min + top)]
    if isinstance(shape, Cone):
        return fcl.Cone(shape.radius, shape.height), np.asarray(shape.base, float) + [0.0, 0.0, 0.5 * shape.height]
    if isinstance(shape, Ellipsoid):
        if len(shape.radii) == 2:  # an ellipse in 2D: a slab-thick ellipsoid would not be a prism; tessellate
            return _bvh(*extrude_polygon(ellipse_polygon(shape.center, shape.radii), z0, z1)), np.zeros(3)
        return fcl.Ellipsoid(*shape.radii), np.asarray(shape.center, float)
    if isinstance(shape, Prism):
        lo = z0 if (dim == 2 or shape.z_min is None) else shape.z_min
        hi = z1 if (dim == 2 or shape.z_max is None) else shape.z_max
        return _bvh(*extrude_polygon(np.asarray(shape.vertices, float), lo, hi)), np.zeros(3)
    if isinstance(shape, Annulus):
        lo = z0 if (dim == 2 or shape.z_min is None) else shape.z_min
        hi = z1 if (dim == 2 or shape.z_max is None) else shape.z_max
        return _bvh(*_annulus_mesh(shape, lo, hi)), np.zeros(3)
    if isinstance(shape, Mesh):
        return _bvh(shape.vertices, shape.triangles), np.zeros(3)
    raise TypeError(f"no FCL geometry for {type(shape).__name__}")


def terrain_mesh(scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """Triangulated terrain surface for FCL distance queries: the heightmap's own vertices, or for
    analytic hills a grid of :func:`~.ground.cell_size` over the bounds (at most 512 cells a side)."""
    terrain = scenario.terrain
    lo, hi = scenario.bounds.lo, scenario.bounds.hi
    if terrain.grid is not None:
        xs, ys = terrain.grid[0], terrain.grid[1]
    else:
        step = cell_size(terrain)
        nx, ny = (int(min(_TERRAIN_CELLS, max(1, np.ceil((hi[k] - lo[k]) / step)))) for k in (0, 1))
        xs, ys = np.linspace(lo[0], hi[0], nx + 1), np.linspace(lo[1], hi[1], ny + 1)
    gx, gy = np.meshgrid(xs, ys)
    gz = terrain.height(np.column_stack([gx.ravel(), gy.ravel()]))
    nx = len(xs)
    r, c = np.meshgrid(np.arange(len(ys) - 1), np.arange(nx - 1), indexing="ij")
    a, b = (r * nx + c).ravel(), (r * nx + c + 1).ravel()
    d, e = a + nx, b + nx
    tris = np.vstack([np.column_stack([a, b, e]), np.column_stack([a, e, d])])
    return np.column_stack([gx.ravel(), gy.ravel(), gz]), tris


def capsule_object(a: np.ndarray, b: np.ndarray, radius: float) -> fcl.CollisionObject:
    """FCL capsule of ``radius`` (m) along segment a-b (2D points are lifted to z = 0): its swept volume."""
    a, b = (np.r_[np.asarray(v, float), 0.0] if len(v) == 2 else np.asarray(v, float) for v in (a, b))
    axis = b - a
    length = float(np.linalg.norm(axis))
    if length < 1e-12:
        return fcl.CollisionObject(fcl.Sphere(max(radius, 0.0)), fcl.Transform(a))
    z = axis / length
    # Rotation taking +z (FCL's capsule axis) onto the segment direction.
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    rot = np.column_stack([x, np.cross(z, x), z])
    return fcl.CollisionObject(fcl.Capsule(radius, length), fcl.Transform(rot, 0.5 * (a + b)))


@dataclass(frozen=True)
class Hit:
    """The first thing a segment touches: segment index, group ('obstacles' | 'no_fly' | 'terrain'), index, label."""

    segment: int
    group: str
    index: int
    label: str


class CollisionWorld:
    """FCL objects for a scenario's obstacles, no-fly zones and terrain; built once, queried many times.

    Parameters
    ----------
    scenario : Scenario
    include_no_fly : bool
        Whether no-fly zones count as collisions (they do for planning and verification).
    """

    def __init__(self, scenario: Scenario, *, include_no_fly: bool = True):
        self.scenario = scenario
        self.dim = scenario.dim
        self.include_no_fly = include_no_fly
        self._objects: list[fcl.CollisionObject] = []
        self._tags: list[tuple[str, int, str]] = []
        self._shapes: list[Shape] = []
        self._meshes: dict[int, np.ndarray] = {}  # object index -> triangles (m, 3, 3) of tessellated shapes
        groups = [("obstacles", scenario.obstacles)] + ([("no_fly", scenario.no_fly)] if include_no_fly else [])
        for group, shapes in groups:
            for i, shape in enumerate(shapes):
                geom, t = fcl_geometry(shape, self.dim, scenario.zlim)
                if isinstance(geom, _MeshModel):
                    self._meshes[len(self._objects)] = geom.triangles_xyz + np.asarray(t, float)
                self._objects.append(fcl.CollisionObject(geom, fcl.Transform(t)))
                self._tags.append((group, i, shape.label(i)))
                self._shapes.append(shape)
        self._terrain_index = -1
        if scenario.terrain is not None:
            self._terrain_index = len(self._objects)
            self._objects.append(None)  # its FCL mesh serves distance queries only: built on the first one
            self._tags.append(("terrain", 0, "terrain"))
        self._n_shapes = len(self._shapes)  # FCL decides collisions with objects 0.._n_shapes-1 only
        extent = float(np.max(scenario.bounds.hi - scenario.bounds.lo))
        self.touch_tolerance = 1e-9 * max(1.0, extent)
        """Contacts shallower than this (m) are touching, not entering."""
        self.tessellation_error = max((tessellation_error(s) for s in self._shapes), default=0.0)
        """Largest distance (m) by which FCL's geometry reaches outside the exact shapes."""
        self._manager = fcl.DynamicAABBTreeCollisionManager()
        if self._n_shapes:
            self._manager.registerObjects(self._objects[: self._n_shapes])
            self._manager.setup()
        self._index = {id(o): k for k, o in enumerate(self._objects)}

    def __len__(self) -> int:
        return len(self._objects)

    def _lift(self, p: np.ndarray) -> np.ndarray:
        p = np.asarray(p, float)
        return np.r_[p, 0.0] if p.shape[-1] == 2 else p

    def distance(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """FCL signed distance (m) from each point to the nearest shape, the nearest surface point and its index.

        Returns ``(d (n,), nearest (n, dim), which (n,))``; ``d`` is +inf and ``which`` -1 in an empty world.
        """
        pts = np.atleast_2d(np.asarray(points, float))
        n = len(pts)
        d = np.full(n, np.inf)
        near = np.full((n, self.dim), np.nan)
        which = np.full(n, -1)
        if not self._objects:
            return d, near, which
        if self._terrain_index >= 0 and self._objects[self._terrain_index] is None:
            self._objects[self._terrain_index] = fcl.CollisionObject(_bvh(*terrain_mesh(self.scenario)), fcl.Transform())
        unsigned = fcl.DistanceRequest(enable_nearest_points=True)
        probe = fcl.CollisionObject(fcl.Sphere(0.0), fcl.Transform())
        lifted = np.array([self._lift(p) for p in pts])
        # A triangle mesh is only a surface to FCL: a point inside is at a positive distance from it.
        # The sign comes from the winding number (closed meshes) or the terrain height.
        inside = {}
        for j, tri in self._meshes.items():
            lo, hi = tri.reshape(-1, 3).min(axis=0), tri.reshape(-1, 3).max(axis=0)
            in_box = np.all((lifted >= lo) & (lifted <= hi), axis=1)
            inside[j] = np.zeros(n, bool)
            if in_box.any():
                inside[j][in_box] = np.abs(winding_numbers(tri, lifted[in_box])) > 0.5
        if self._terrain_index >= 0:
            inside[self._terrain_index] = lifted[:, 2] < self.scenario.terrain.height(lifted)
        for k, p in enumerate(lifted):
            probe.setTranslation(p)
            found = []
            for j, obj in enumerate(self._objects):
                res = fcl.DistanceResult()
                dj = fcl.distance(obj, probe, unsigned, res)
                if dj < 0:
                    dj, nearest = self._penetration(obj, p)
                else:
                    nearest = res.nearest_points[0]
                    if j in inside and inside[j][k]:
                        dj = -dj
                found.append((dj, j, np.asarray(nearest)))
            best = min(f[0] for f in found)
            window = 1e-3 * max(1.0, abs(best))
            for dj, j, nearest in found:
                if dj > 0 and dj <= best + window and isinstance(self._shapes[j] if j < len(self._shapes) else None, _CURVED):
                    dj, nearest = self._refine_curved(self._objects[j], p, dj, nearest)
                if dj < d[k]:
                    d[k], which[k], near[k] = dj, j, nearest[: self.dim]
        return d, near, which

    @staticmethod
    def _refine_curved(obj, p: np.ndarray, d_gjk: float, nearest: np.ndarray) -> tuple[float, np.ndarray]:
        """Outside distance to a cone or ellipsoid by bisection on the radius of a probe ball.

        FCL's GJK distance to these curved primitives is only good to about 1e-4 m (libccd's stopping
        rule), while its intersection test is good to about 1e-6 m. GJK's answer is an upper bound (its
        witness lies in the shape); the bisection tightens it. The nearest point is GJK's witness moved
        onto the sphere of the refined radius around ``p``.
        """
        def hits(radius: float) -> bool:
            return bool(fcl.collide(obj, fcl.CollisionObject(fcl.Sphere(radius), fcl.Transform(p))))

        hi = d_gjk
        lo = max(0.0, d_gjk - 1e-3 * max(1.0, d_gjk))
        for _ in range(8):  # widen the bracket if GJK erred by more than expected
            if lo <= 0.0 or not hits(lo):
                break
            lo = max(0.0, hi - 4.0 * (hi - lo))
        if lo > 0.0 and hits(lo):
            return d_gjk, nearest
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            if mid <= lo or mid >= hi:
                break
            if hits(mid):
                hi = mid
            else:
                lo = mid
        d = 0.5 * (lo + hi)
        u = nearest - p
        nu = float(np.linalg.norm(u))
        return d, (p + u * (d / nu) if nu > 0 else nearest)

    @staticmethod
    def _penetration(obj, p: np.ndarray) -> tuple[float, np.ndarray]:
        eps = 1e-3
        req = fcl.DistanceRequest(enable_nearest_points=True, enable_signed_distance=True)
        res = fcl.DistanceResult()
        probe = fcl.CollisionObject(fcl.Sphere(eps), fcl.Transform(p))
        d = fcl.distance(obj, probe, req, res)
        return min(d + eps, 0.0), res.nearest_points[0]

    def _capsule(self, a: np.ndarray, b: np.ndarray, radius: float) -> fcl.CollisionObject:
        return capsule_object(self._lift(a), self._lift(b), radius)

    def segment_hits(self, a: np.ndarray, b: np.ndarray, radius: float | None = None) -> list[int]:
        """Indices of the shapes that the capsule swept by ``radius`` (default: vehicle radius) along a-b touches."""
        if not self._objects:
            return []
        r = self.scenario.vehicle.radius if radius is None else radius
        cap = self._capsule(a, b, r)
        req = fcl.CollisionRequest()
        shapes = self._objects[: self._n_shapes]
        hits = [j for j, obj in enumerate(shapes) if fcl.collide(obj, cap, req, fcl.CollisionResult())]
        if hits:
            moved = self._moved_off(a, b, r)
            if moved is not None:
                hits = [j for j in hits if fcl.collide(self._objects[j], moved, req, fcl.CollisionResult())]
        if self._meshes:  # wholly inside a mesh: no triangle is touched
            inside = np.flatnonzero(self._inside_meshes(np.atleast_2d(a), np.atleast_2d(b))[0])
            hits = sorted(set(hits) | {int(j) for j in inside})
        if self._terrain_index >= 0 and not self._ground_clear(np.atleast_2d(a), np.atleast_2d(b), r)[0]:
            hits.append(self._terrain_index)
        return hits

    def _ground_clear(self, a: np.ndarray, b: np.ndarray, r: float) -> np.ndarray:
        """Whether each segment's ball of radius ``r`` stays off the ground (exact, :mod:`.ground`)."""
        a3 = np.array([self._lift(q) for q in np.asarray(a, float)]).reshape(-1, 3)
        b3 = np.array([self._lift(q) for q in np.asarray(b, float)]).reshape(-1, 3)
        return segment_clearance(self.scenario.terrain, a3, b3, r) >= -self.touch_tolerance

    def _moved_off(self, a: np.ndarray, b: np.ndarray, r: float) -> fcl.CollisionObject | None:
        """The capsule a-b, shortened by ``touch_tolerance`` at both ends and moved that far along the
        outward normal at its most critical sample; None when the segment plainly enters a shape.

        If the original only touches surfaces (a waypoint on a face, a segment sliding along one), the
        copy is clear; if it enters anything by more than twice the tolerance, so does the copy.
        """
        a, b = np.asarray(a, float), np.asarray(b, float)
        tol = self.touch_tolerance
        t = np.linspace(0.0, 1.0, 33)
        pts = a + t[:, None] * (b - a)
        groups = [self.scenario.obstacles] + ([self.scenario.no_fly] if self.include_no_fly else [])
        shapes = [s for g in groups for s in g]
        c = union_sdf(shapes, pts) - r
        k = int(np.argmin(c))
        if c[k] < -10.0 * tol - self.tessellation_error:
            return None
        n = sdf_gradient(shapes, pts[k : k + 1])[0]
        if not np.any(n):
            return None
        axis = b - a
        length = float(np.linalg.norm(axis))
        shrink = axis / length * min(tol, 0.25 * length) if length > 0 else 0.0 * axis
        return self._capsule(a + tol * n + shrink, b + tol * n - shrink, r)

    def segments_clear(self, a: np.ndarray, b: np.ndarray, radius: float | None = None) -> np.ndarray:
        """Boolean (n,): whether each swept segment a[k]-b[k] is clear. Continuous (capsule) checks, not sampling.

        Clear means the capsule enters no shape; touching a surface (within ``touch_tolerance``) is allowed.
        """
        a, b = np.atleast_2d(a), np.atleast_2d(b)
        out = np.ones(len(a), bool)
        if not self._objects:
            return out
        r = self.scenario.vehicle.radius if radius is None else radius
        if self._terrain_index >= 0:
            out &= self._ground_clear(a, b, r)
        if not self._n_shapes:
            return out
        data = fcl.CollisionData(request=fcl.CollisionRequest())

        def clear(cap) -> bool:
            data.result = fcl.CollisionResult()
            data.done = False
            self._manager.collide(cap, data, fcl.defaultCollisionCallback)
            return not data.result.is_collision

        for k in np.flatnonzero(out):
            out[k] = clear(self._capsule(a[k], b[k], r))
            if not out[k]:  # in contact: touching is allowed, entering is not
                moved = self._moved_off(a[k], b[k], r)
                out[k] = moved is not None and clear(moved)
        # A capsule that meets no triangle of a mesh is either wholly outside it or wholly inside.
        if out.any() and self._meshes:
            ids = np.flatnonzero(out)
            out[ids] = ~self._inside_meshes(a[ids], b[ids]).any(axis=1)
        return out

    def _inside_meshes(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """(n, number of objects) bool: whether segment a[k]-b[k], known to cross no surface, lies inside
        each closed triangle-mesh object (by winding number).

        Three interior points are probed and all must be inside: a point exactly on a surface (a
        segment touching or sliding along a face) has a winding number of 1/2 (3/4 on a concave edge),
        a point inside has exactly 1."""
        a3 = np.array([self._lift(q) for q in np.atleast_2d(np.asarray(a, float))]).reshape(-1, 3)
        b3 = np.array([self._lift(q) for q in np.atleast_2d(np.asarray(b, float))]).reshape(-1, 3)
        t = np.array([0.25, 0.5, 0.75])
        p = (a3[:, None, :] + t[None, :, None] * (b3 - a3)[:, None, :]).reshape(-1, 3)
        inside = np.zeros((len(p), len(self._objects)), bool)
        for j, tri in self._meshes.items():
            flat = tri.reshape(-1, 3)
            in_box = np.all((p >= flat.min(axis=0)) & (p <= flat.max(axis=0)), axis=1)
            if in_box.any():
                inside[in_box, j] = np.abs(winding_numbers(tri, p[in_box])) > 0.9
        return inside.reshape(len(a3), len(t), -1).all(axis=1)

    def first_hit(self, path: np.ndarray, radius: float | None = None) -> Hit | None:
        """The first segment of ``path`` (n, dim) that touches something, or None when the path is clear."""
        path = np.asarray(path, float)
        clear = self.segments_clear(path[:-1], path[1:], radius) if len(path) > 1 else np.ones(0, bool)
        if len(path) == 1:
            clear = self.segments_clear(path, path, radius)
        bad = np.flatnonzero(~clear)
        if bad.size == 0:
            return None
        k = int(bad[0])
        hits = self.segment_hits(path[k], path[min(k + 1, len(path) - 1)], radius)
        group, idx, label = self._tags[hits[0]] if hits else ("?", -1, "?")
        return Hit(k, group, idx, label)

    def path_clear(self, path: np.ndarray, radius: float | None = None) -> bool:
        """Whether every swept segment of ``path`` is clear."""
        return self.first_hit(path, radius) is None

    def min_clearance(self, path: np.ndarray, samples_per_segment: int = 16) -> float:
        """Smallest FCL distance (m) from the path's surface (vehicle radius removed) to any shape.

        Sampled along segments for the value; collision itself is decided by the capsule checks.
        """
        path = np.asarray(path, float)
        if not self._objects:
            return float("inf")
        t = np.linspace(0.0, 1.0, samples_per_segment + 1)[:-1]
        pts = (path[:-1, None, :] + t[None, :, None] * (path[1:] - path[:-1])[:, None, :]).reshape(-1, path.shape[1])
        pts = np.vstack([pts, path[-1:]])
        d, _, _ = self.distance(pts)
        return float(d.min() - self.scenario.vehicle.radius)

    def tag(self, index: int) -> tuple[str, int, str]:
        """(group, index in group, label) of FCL object ``index``."""
        return self._tags[index]
