"""Collision geometry on python-fcl, built once per scenario.

``CollisionWorld`` is the independent judge of every path: it answers point distances with nearest
points and whether a segment swept by the vehicle radius (a capsule, i.e. the exact swept volume of a
ball moving along the segment) touches anything. 2D worlds are embedded in 3D as slabs around z = 0.

Two FCL facts shape this module (python-fcl 0.7): signed-distance mode is wrong for tiny query spheres
(it reports the distance to a box corner instead of a face), so outside distances use the unsigned mode
with a zero-radius sphere and only penetrating queries use the signed mode; and ``fcl.Cone`` is centred
at mid-height, not at its base.
"""

from __future__ import annotations

from dataclasses import dataclass

import fcl
import numpy as np

from .geometry import Annulus, Box, Circle, Cone, Cylinder, Ellipsoid, Mesh, Prism, Shape, Sphere
from .scenario import Scenario

SEGMENTS = 96  # facets per circle when a round shape must be tessellated (circumscribed: conservative)
_SLAB = 1.0  # half-thickness (m) of the slab that embeds a 2D world in 3D


def _bvh(vertices: np.ndarray, triangles: np.ndarray) -> fcl.BVHModel:
    model = fcl.BVHModel()
    model.beginModel(len(vertices), len(triangles))
    model.addSubModel(np.asarray(vertices, float), np.asarray(triangles, np.int32))
    model.endModel()
    return model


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


def _circle_polygon(center, radius: float, inscribed: bool = False) -> np.ndarray:
    """Regular polygon around a circle: circumscribed (contains it) or inscribed (inside it)."""
    t = np.linspace(0.0, 2 * np.pi, SEGMENTS, endpoint=False)
    r = radius if inscribed else radius / np.cos(np.pi / SEGMENTS)
    return np.asarray(center, float) + r * np.column_stack([np.cos(t), np.sin(t)])


def _annulus_mesh(shape: Annulus, z0: float, z1: float) -> tuple[np.ndarray, np.ndarray]:
    outer = _circle_polygon(shape.center, shape.r_outer)
    inner = _circle_polygon(shape.center, shape.r_inner, inscribed=True) if shape.r_inner > 0 else None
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
    """FCL geometry and translation for ``shape`` (tessellated shapes are placed at the origin)."""
    z0, z1 = (-_SLAB, _SLAB) if dim == 2 else (zlim[0] - 1.0, zlim[1] + 1.0)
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
            t = np.linspace(0, 2 * np.pi, SEGMENTS, endpoint=False)
            k = 1.0 / np.cos(np.pi / SEGMENTS)
            poly = np.asarray(shape.center) + k * np.column_stack([shape.radii[0] * np.cos(t), shape.radii[1] * np.sin(t)])
            return _bvh(*extrude_polygon(poly, z0, z1)), np.zeros(3)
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


def terrain_mesh(scenario: Scenario, cells: int = 64) -> tuple[np.ndarray, np.ndarray]:
    """Closed slab mesh of the terrain surface over the bounds (down to below the floor)."""
    lo, hi = scenario.bounds.lo, scenario.bounds.hi
    xs, ys = np.linspace(lo[0], hi[0], cells + 1), np.linspace(lo[1], hi[1], cells + 1)
    gx, gy = np.meshgrid(xs, ys)
    gz = scenario.terrain.height(np.column_stack([gx.ravel(), gy.ravel()]))
    n = cells + 1
    top = np.column_stack([gx.ravel(), gy.ravel(), gz])
    bottom = top.copy()
    bottom[:, 2] = lo[2] - 10.0
    verts = np.vstack([top, bottom])
    tris = []
    for r in range(cells):
        for c in range(cells):
            a, b, d, e = r * n + c, r * n + c + 1, (r + 1) * n + c, (r + 1) * n + c + 1
            tris += [[a, b, e], [a, e, d], [n * n + a, n * n + e, n * n + b], [n * n + a, n * n + d, n * n + e]]
    return verts, np.asarray(tris, int)


def mesh_unsigned_distance(mesh: Mesh, points: np.ndarray) -> np.ndarray:
    """Unsigned distance (m) from points (n, 3) to a mesh surface, by FCL (cached BVH on the shape)."""
    if mesh._fcl is None:
        mesh._fcl = fcl.CollisionObject(_bvh(mesh.vertices, mesh.triangles), fcl.Transform())
    req = fcl.DistanceRequest()
    out = np.empty(len(points))
    probe = fcl.CollisionObject(fcl.Sphere(0.0), fcl.Transform())
    for k, p in enumerate(np.asarray(points, float)):
        probe.setTranslation(p)
        d = fcl.distance(mesh._fcl, probe, req, fcl.DistanceResult())
        out[k] = max(d, 0.0)  # touching or crossing the surface: distance 0
    return out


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
        self._objects: list[fcl.CollisionObject] = []
        self._tags: list[tuple[str, int, str]] = []
        groups = [("obstacles", scenario.obstacles)] + ([("no_fly", scenario.no_fly)] if include_no_fly else [])
        for group, shapes in groups:
            for i, shape in enumerate(shapes):
                geom, t = fcl_geometry(shape, self.dim, scenario.zlim)
                self._objects.append(fcl.CollisionObject(geom, fcl.Transform(t)))
                self._tags.append((group, i, shape.label(i)))
        if scenario.terrain is not None:
            self._objects.append(fcl.CollisionObject(_bvh(*terrain_mesh(scenario)), fcl.Transform()))
            self._tags.append(("terrain", 0, "terrain"))
        self._manager = fcl.DynamicAABBTreeCollisionManager()
        if self._objects:
            self._manager.registerObjects(self._objects)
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
        unsigned = fcl.DistanceRequest(enable_nearest_points=True)
        probe = fcl.CollisionObject(fcl.Sphere(0.0), fcl.Transform())
        for k, p in enumerate(pts):
            probe.setTranslation(self._lift(p))
            for j, obj in enumerate(self._objects):
                res = fcl.DistanceResult()
                dj = fcl.distance(obj, probe, unsigned, res)
                if dj < 0:
                    dj, nearest = self._penetration(obj, self._lift(p))
                else:
                    nearest = res.nearest_points[0]
                if dj < d[k]:
                    d[k], which[k], near[k] = dj, j, np.asarray(nearest)[: self.dim]
        return d, near, which

    @staticmethod
    def _penetration(obj, p: np.ndarray) -> tuple[float, np.ndarray]:
        eps = 1e-3
        req = fcl.DistanceRequest(enable_nearest_points=True, enable_signed_distance=True)
        res = fcl.DistanceResult()
        probe = fcl.CollisionObject(fcl.Sphere(eps), fcl.Transform(p))
        d = fcl.distance(obj, probe, req, res)
        return min(d + eps, 0.0), res.nearest_points[0]

    def _capsule(self, a: np.ndarray, b: np.ndarray, radius: float) -> fcl.CollisionObject:
        a, b = self._lift(a), self._lift(b)
        axis = b - a
        length = float(np.linalg.norm(axis))
        if length < 1e-12:
            return fcl.CollisionObject(fcl.Sphere(radius), fcl.Transform(a))
        z = axis / length
        # Rotation taking +z (FCL's capsule axis) onto the segment direction.
        helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        x = np.cross(helper, z)
        x /= np.linalg.norm(x)
        y = np.cross(z, x)
        rot = np.column_stack([x, y, z])
        return fcl.CollisionObject(fcl.Capsule(radius, length), fcl.Transform(rot, 0.5 * (a + b)))

    def segment_hits(self, a: np.ndarray, b: np.ndarray, radius: float | None = None) -> list[int]:
        """Indices of the shapes that the capsule swept by ``radius`` (default: vehicle radius) along a-b touches."""
        if not self._objects:
            return []
        r = self.scenario.vehicle.radius if radius is None else radius
        cap = self._capsule(a, b, r)
        req = fcl.CollisionRequest()
        return [j for j, obj in enumerate(self._objects) if fcl.collide(obj, cap, req, fcl.CollisionResult())]

    def segments_clear(self, a: np.ndarray, b: np.ndarray, radius: float | None = None) -> np.ndarray:
        """Boolean (n,): whether each swept segment a[k]-b[k] is clear. Continuous (capsule) checks, not sampling."""
        a, b = np.atleast_2d(a), np.atleast_2d(b)
        out = np.ones(len(a), bool)
        if not self._objects:
            return out
        r = self.scenario.vehicle.radius if radius is None else radius
        data = fcl.CollisionData(request=fcl.CollisionRequest())
        for k in range(len(a)):
            cap = self._capsule(a[k], b[k], r)
            data.result = fcl.CollisionResult()
            data.done = False
            self._manager.collide(cap, data, fcl.defaultCollisionCallback)
            out[k] = not data.result.is_collision
        return out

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
