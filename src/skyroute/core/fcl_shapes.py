"""The scenario's shapes as FCL geometry: exact primitives where FCL has them, conservative tessellations
(circumscribed polygons, extruded and triangulated) where it has not, the terrain as a triangle mesh,
and the capsule a vehicle sweeps along a segment.

A 2D world is embedded in 3D as slabs around z = 0. ``fcl.Cone`` is centred at mid-height, not at its
base (python-fcl 0.7).
"""

from __future__ import annotations

import math

import fcl
import numpy as np

from .geometry import Annulus, Box, Circle, Cone, Cylinder, Ellipsoid, Mesh, Prism, Shape, Sphere
from .ground import cell_size
from .meshdist import bvh_model as _bvh
from .scenario import Scenario

SEGMENTS = 96  # facets per circle when a round shape must be tessellated (circumscribed: conservative)
_SLAB = 1.0  # half-thickness (m) of the slab that embeds a 2D world in 3D
_TERRAIN_CELLS = 512  # cap on the cells per axis of an analytic terrain's distance mesh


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


def annulus_mesh(shape: Annulus, z0: float, z1: float) -> tuple[np.ndarray, np.ndarray]:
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
        return _bvh(*annulus_mesh(shape, lo, hi)), np.zeros(3)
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
    a, b = (np.array((v[0], v[1], 0.0), float) if len(v) == 2 else np.asarray(v, float) for v in (a, b))
    axis = b - a
    length = float(np.linalg.norm(axis))
    if length < 1e-12:
        return fcl.CollisionObject(fcl.Sphere(max(radius, 0.0)), fcl.Transform(a))
    zx, zy, zz = axis / length
    # Rotation taking +z (FCL's capsule axis) onto the segment direction: x = helper x z with helper e_x
    # or e_y, y = z x x. Written out, because np.cross costs 0.1 ms a call and the lattice makes thousands.
    if abs(zx) < 0.9:
        xx, xy, xz = 0.0, -zz, zy
    else:
        xx, xy, xz = zz, 0.0, -zx
    nx = math.sqrt(xx * xx + xy * xy + xz * xz)
    xx, xy, xz = xx / nx, xy / nx, xz / nx
    rot = np.array([[xx, zy * xz - zz * xy, zx],
                    [xy, zz * xx - zx * xz, zy],
                    [xz, zx * xy - zy * xx, zz]])
    return fcl.CollisionObject(fcl.Capsule(radius, length), fcl.Transform(rot, 0.5 * (a + b)))
