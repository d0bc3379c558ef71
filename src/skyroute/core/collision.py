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
at mid-height, not at its base (the shapes' FCL forms are built in ``fcl_shapes.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

import fcl
import numpy as np

from .distance import sdf_gradient, union_sdf
from .fcl_shapes import SEGMENTS as SEGMENTS
from .fcl_shapes import capsule_object as capsule_object
from .fcl_shapes import circle_polygon as circle_polygon
from .fcl_shapes import ellipse_polygon as ellipse_polygon
from .fcl_shapes import extrude_polygon as extrude_polygon
from .fcl_shapes import fcl_geometry as fcl_geometry
from .fcl_shapes import terrain_mesh as terrain_mesh
from .fcl_shapes import tessellation_error as tessellation_error
from .fcl_shapes import triangulate_polygon as triangulate_polygon
from .geometry import (
    Cone,
    Ellipsoid,
    Shape,
)
from .ground import segment_clearance
from .meshdist import MeshModel as _MeshModel
from .meshdist import bvh_model as _bvh
from .meshdist import mesh_unsigned_distance as mesh_unsigned_distance
from .meshio import winding_numbers as _mesh_winding
from .scenario import Scenario

_CURVED = (Cone, Ellipsoid)  # convex primitives whose FCL (GJK) distances need refining


def winding_numbers(triangles_xyz: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Winding number of points (n, 3) w.r.t. a closed triangle mesh (m, 3, 3): +-1 inside, 0 outside, 1/2 on a face.

    Linear in points and triangles (``meshio.winding_numbers``: signed ray crossings on a grid index).
    """
    return _mesh_winding(triangles_xyz, points)


@dataclass(frozen=True)
class Hit:
    """The first thing a segment touches: segment index, group ('obstacles' | 'no_fly' | 'terrain'), index, label."""

    segment: int
    group: str
    index: int
    label: str


def _moved_copy(a: np.ndarray, b: np.ndarray, offset: np.ndarray, d: float) -> tuple[np.ndarray, np.ndarray]:
    """Segments a[k]-b[k] moved by offset[k] and shortened by ``d`` (m) at each end (by at most a quarter
    of their length): a copy that no longer touches what the original only touched."""
    u = b - a
    length = np.linalg.norm(u, axis=1, keepdims=True)
    shrink = u / np.maximum(length, 1e-300) * np.minimum(d, 0.25 * length)
    return a + offset + shrink, b + offset - shrink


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
        self.edge_probe = 1e-6 * max(1.0, extent)
        """A gap (m) between a shape and the world's bounds narrower than this is no passage."""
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
        return np.array((p[0], p[1], 0.0)) if p.shape[-1] == 2 else p  # np.r_ costs 15 us a call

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
        """:meth:`_moved_off_many` for one segment."""
        return self._moved_off_many(np.atleast_2d(a), np.atleast_2d(b), r)[0]

    def _moved_off_many(self, a: np.ndarray, b: np.ndarray, r: float) -> list[fcl.CollisionObject | None]:
        """Each capsule a[k]-b[k], shortened by ``touch_tolerance`` at both ends and moved that far along
        the outward normal at its most critical sample; None where the segment plainly enters a shape.

        If the original only touches surfaces (a waypoint on a face, a segment sliding along one), the
        copy is clear; if it enters anything by more than twice the tolerance, so does the copy. The
        SDF and its gradient are evaluated for all segments at once: the lattice sends thousands of
        face-sliding edges here, and one call per edge cost 1.5 ms each.
        """
        a, b = np.asarray(a, float), np.asarray(b, float)
        if len(a) == 0:
            return []
        tol = self.touch_tolerance
        t = np.linspace(0.0, 1.0, 33)
        pts = a[:, None, :] + t[None, :, None] * (b - a)[:, None, :]
        groups = [self.scenario.obstacles] + ([self.scenario.no_fly] if self.include_no_fly else [])
        shapes = [s for g in groups for s in g]
        c = (union_sdf(shapes, pts.reshape(-1, a.shape[1])) - r).reshape(len(a), len(t))
        k = np.argmin(c, axis=1)
        rows = np.arange(len(a))
        entered = c[rows, k] < -10.0 * tol - self.tessellation_error
        normals = sdf_gradient(shapes, pts[rows, k])
        pa, pb = _moved_copy(a, b, tol * normals, tol)
        out: list[fcl.CollisionObject | None] = []
        for j in range(len(a)):
            if entered[j] or not np.any(normals[j]):
                out.append(None)
                continue
            out.append(self._capsule(pa[j], pb[j], r))
        return out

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

        todo = np.flatnonzero(out)
        for k in todo:
            out[k] = clear(self._capsule(a[k], b[k], r))
        contact = todo[~out[todo]]  # in contact: touching is allowed, entering is not
        for k, moved in zip(contact, self._moved_off_many(a[contact], b[contact], r), strict=True):
            out[k] = moved is not None and clear(moved)
        # A segment on a face of the bounds that slides along a shape's face on the same plane (a box
        # from min y = 0) touches both, but in a passage of zero width: no refinement can keep such a
        # path clear (its feasible set has no interior) and no operator would fly it. Such a segment is
        # blocked when its copy moved ``edge_probe`` into the world (and shortened as much) enters a shape.
        inward = self._into_bounds(a, b)
        edge = np.flatnonzero(out & inward.any(axis=1))
        if len(edge):
            pa, pb = _moved_copy(a[edge], b[edge], self.edge_probe * inward[edge], self.edge_probe)
            probe_ok = np.array([clear(self._capsule(p, q, r)) for p, q in zip(pa, pb, strict=True)])
            if self._meshes and probe_ok.any():
                probe_ok[probe_ok] = ~self._inside_meshes(pa[probe_ok], pb[probe_ok]).any(axis=1)
            out[edge] = probe_ok
        # A capsule that meets no triangle of a mesh is either wholly outside it or wholly inside.
        if out.any() and self._meshes:
            ids = np.flatnonzero(out)
            out[ids] = ~self._inside_meshes(a[ids], b[ids]).any(axis=1)
        return out

    def _into_bounds(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """(n, dim): for each segment with both ends on a face of the bounds (within ``touch_tolerance``),
        the unit axis direction(s) into the world from that face; zeros elsewhere."""
        lo, hi, tol = self.scenario.bounds.lo, self.scenario.bounds.hi, self.touch_tolerance
        on_lo = (np.abs(a - lo) <= tol) & (np.abs(b - lo) <= tol)
        on_hi = (np.abs(a - hi) <= tol) & (np.abs(b - hi) <= tol)
        return on_lo.astype(float) - on_hi.astype(float)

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
