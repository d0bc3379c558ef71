"""Shapes of the world and their exact signed distances.

Every shape is a frozen pydantic model (it is also the file format, see ``scenario.py``) with a
vectorised ``sdf(points)``: the exact Euclidean signed distance in metres, negative inside, for an
``(n, d)`` array of points. These analytic distances are the reference that FCL (``collision.py``) is
tested against, and they are what the lattice and the optimiser use in their inner loops because they
are about 100x cheaper per point than an FCL query.

In 3D, planar shapes (circle-free: box with 2D corners, cylinder, prism, annulus) are extruded over
``[z_min, z_max]``; a missing bound means the shape spans the whole height.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, ClassVar, Literal

import numpy as np
from pydantic import Field, PrivateAttr, ValidationInfo, field_validator, model_validator

from .distance import (
    INF,
    balls_sdf,
    boxes_sdf,
    dist_to,
    ellipsoid_sdf,
    extrude,
    polygon_sdf,
    polygon_self_intersects,
    segments_distance_2d,
)
from .fields import BASE_DIR, FiniteFloat, FrozenModel, NonNegFloat, PositiveFloat


def _as_points(points, dim: int) -> np.ndarray:
    p = np.asarray(points, dtype=float)
    if p.ndim == 1:
        p = p[None, :]
    return p[:, :dim] if p.shape[1] >= dim else p


# --------------------------------------------------------------------------------------------
# Shapes.


class Shape(FrozenModel):
    """Common interface: ``dim`` (2 or 3, or 0 for 'either'), ``sdf(points)``, ``aabb(zlim)``."""

    name: str | None = None
    # Shapes whose exact distance costs about as much as a bounding-box test skip the culling in union_sdf.
    _cheap: ClassVar[bool] = False

    def label(self, index: int | None = None) -> str:
        kind = getattr(self, "type", "shape")
        if self.name:
            return f"{kind} '{self.name}'"
        return f"{kind} #{index}" if index is not None else kind

    @property
    def dims(self) -> tuple[int, ...]:
        """Dimensions of the worlds this shape may appear in."""
        return (2, 3)

    def sdf(self, points: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        raise TypeError(f"{type(self).__name__} has no distance")

    def aabb(self, dim: int, zlim: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover
        raise TypeError(f"{type(self).__name__} has no bounding box")


class _Ball(Shape):
    """Shared by Circle and Sphere: a centre and a radius in the shape's own dimension."""

    _cheap: ClassVar[bool] = True

    radius: PositiveFloat

    @property
    def dims(self):
        return (len(self.center),)

    def sdf(self, points):
        return balls_sdf(np.asarray([self.center], float), np.array([self.radius]), _as_points(points, len(self.center)))

    @staticmethod
    def batch(balls, dim: int):
        """A function: distance (m) from points (n, dim) to the nearest of ``balls``, (n,), in one pass
        (the balls' arrays stacked once)."""
        centres, radii = np.array([b.center for b in balls], float), np.array([b.radius for b in balls])
        return lambda p: balls_sdf(centres, radii, p)

    def aabb(self, dim, zlim):
        c = np.asarray(self.center)
        return c - self.radius, c + self.radius


class Circle(_Ball):
    """A disc (2D): ``center`` [x, y] m, ``radius`` m."""

    type: Literal["circle"] = "circle"
    center: tuple[FiniteFloat, FiniteFloat]


class Sphere(_Ball):
    """A ball (3D): ``center`` [x, y, z] m, ``radius`` m."""

    type: Literal["sphere"] = "sphere"
    center: tuple[FiniteFloat, FiniteFloat, FiniteFloat]


class Box(Shape):
    """Axis-aligned box: ``min``, ``max`` corners (m). In 3D, 2D corners span the whole height."""

    _cheap: ClassVar[bool] = True

    type: Literal["box"] = "box"
    min: tuple[FiniteFloat, ...] = Field(min_length=2, max_length=3)
    max: tuple[FiniteFloat, ...] = Field(min_length=2, max_length=3)

    @model_validator(mode="after")
    def _check(self):
        if len(self.min) != len(self.max):
            raise ValueError("min and max must have the same number of coordinates")
        if any(lo >= hi for lo, hi in zip(self.min, self.max, strict=True)):
            raise ValueError(f"every min coordinate must be below max, got min={list(self.min)} max={list(self.max)}")
        return self

    def _corners(self, dim: int) -> tuple[np.ndarray, np.ndarray]:
        lo, hi = np.asarray(self.min, float), np.asarray(self.max, float)
        if dim == 3 and lo.size == 2:
            lo, hi = np.append(lo, -INF), np.append(hi, INF)
        return lo, hi

    def sdf(self, points):
        p = np.asarray(points, dtype=float).reshape(-1, np.asarray(points).shape[-1])
        lo, hi = self._corners(p.shape[1])
        return boxes_sdf(lo[None], hi[None], p)

    @staticmethod
    def batch(boxes, dim: int):
        """A function: distance (m) from points (n, dim) to the nearest of ``boxes``, (n,), in one pass
        (the boxes' corners stacked once)."""
        corners = [b._corners(dim) for b in boxes]
        lo, hi = np.array([c[0] for c in corners]), np.array([c[1] for c in corners])
        return lambda p: boxes_sdf(lo, hi, p)

    def aabb(self, dim, zlim):
        lo, hi = self._corners(dim)
        if dim == 3:
            lo, hi = lo.copy(), hi.copy()
            lo[2], hi[2] = max(lo[2], zlim[0]), min(hi[2], zlim[1])
        return lo, hi


class Cylinder(Shape):
    """Vertical cylinder (3D): ``center`` [x, y], ``radius``, ``z_min`` (default 0), ``z_max`` (default top)."""

    _cheap: ClassVar[bool] = True

    type: Literal["cylinder"] = "cylinder"
    center: tuple[FiniteFloat, FiniteFloat]
    radius: PositiveFloat
    z_min: FiniteFloat = 0.0
    z_max: FiniteFloat | None = None

    @property
    def dims(self):
        return (3,)

    @model_validator(mode="after")
    def _check(self):
        if self.z_max is not None and self.z_max <= self.z_min:
            raise ValueError(f"z_max ({self.z_max}) must be above z_min ({self.z_min})")
        return self

    def sdf(self, points):
        p = _as_points(points, 3)
        d2 = dist_to(p, self.center) - self.radius
        return extrude(d2, p[:, 2], self.z_min, INF if self.z_max is None else self.z_max)

    def aabb(self, dim, zlim):
        c = np.asarray(self.center)
        top = zlim[1] if self.z_max is None else self.z_max
        return np.r_[c - self.radius, self.z_min], np.r_[c + self.radius, top]


class Cone(Shape):
    """Upright circular cone (3D), apex up: ``base`` [x, y, z] centre of the base disc, ``radius``, ``height`` (m)."""

    type: Literal["cone"] = "cone"
    base: tuple[FiniteFloat, FiniteFloat, FiniteFloat]
    radius: PositiveFloat
    height: PositiveFloat

    @property
    def dims(self):
        return (3,)

    def sdf(self, points):
        # A solid of revolution: its distance is the 2D distance, in the (radial, axial) half-plane,
        # to the triangle (0,0), (R,0), (0,H). Inside, the axis edge is not surface, so it is skipped.
        p = _as_points(points, 3)
        b = np.asarray(self.base)
        rho = dist_to(p, b[:2])
        q = np.column_stack([rho, p[:, 2] - b[2]])
        R, H = self.radius, self.height
        base_a, base_b = np.array([[0.0, 0.0]]), np.array([[R, 0.0]])
        slant_a, slant_b = np.array([[R, 0.0]]), np.array([[0.0, H]])
        d_base = segments_distance_2d(q, base_a, base_b)[:, 0]
        d_slant = segments_distance_2d(q, slant_a, slant_b)[:, 0]
        d_axis = segments_distance_2d(q, np.array([[0.0, 0.0]]), np.array([[0.0, H]]))[:, 0]
        inside = (q[:, 1] >= 0) & (q[:, 1] <= H) & (rho <= R * (1.0 - q[:, 1] / H))
        d_in = np.minimum(d_base, d_slant)
        d_out = np.minimum(np.minimum(d_base, d_slant), d_axis)
        return np.where(inside, -d_in, d_out)

    def aabb(self, dim, zlim):
        b = np.asarray(self.base)
        return np.r_[b[:2] - self.radius, b[2]], np.r_[b[:2] + self.radius, b[2] + self.height]


class Ellipsoid(Shape):
    """Axis-aligned ellipsoid (3D) or ellipse (2D): ``center``, ``radii`` (m)."""

    type: Literal["ellipsoid"] = "ellipsoid"
    center: tuple[FiniteFloat, ...] = Field(min_length=2, max_length=3)
    radii: tuple[PositiveFloat, ...] = Field(min_length=2, max_length=3)

    @model_validator(mode="after")
    def _check(self):
        if len(self.center) != len(self.radii):
            raise ValueError("center and radii must have the same number of coordinates")
        return self

    @property
    def dims(self):
        return (len(self.center),)

    def sdf(self, points):
        p = _as_points(points, len(self.center))
        return ellipsoid_sdf(p - np.asarray(self.center), np.asarray(self.radii, dtype=float))

    def aabb(self, dim, zlim):
        c, r = np.asarray(self.center), np.asarray(self.radii)
        return c - r, c + r


class Prism(Shape):
    """Extruded simple polygon: ``vertices`` [[x, y], ...]; ``z_min``, ``z_max`` in 3D (default: full height)."""

    type: Literal["prism"] = "prism"
    vertices: tuple[tuple[FiniteFloat, FiniteFloat], ...] = Field(min_length=3)
    z_min: FiniteFloat | None = None
    z_max: FiniteFloat | None = None

    @model_validator(mode="after")
    def _check(self):
        v = np.asarray(self.vertices, float)
        area = 0.5 * np.sum(v[:, 0] * np.roll(v[:, 1], -1) - np.roll(v[:, 0], -1) * v[:, 1])
        if abs(area) < 1e-12:
            raise ValueError("vertices enclose no area (collinear or repeated points)")
        if polygon_self_intersects(v):
            raise ValueError("vertices must form a simple polygon (its edges cross each other)")
        if self.z_min is not None and self.z_max is not None and self.z_max <= self.z_min:
            raise ValueError(f"z_max ({self.z_max}) must be above z_min ({self.z_min})")
        return self

    def sdf(self, points):
        p = np.asarray(points, dtype=float).reshape(-1, np.asarray(points).shape[-1])
        d2 = polygon_sdf(p[:, :2], np.asarray(self.vertices, float))
        if p.shape[1] == 2:
            return d2
        zlo = -INF if self.z_min is None else self.z_min
        zhi = INF if self.z_max is None else self.z_max
        return extrude(d2, p[:, 2], zlo, zhi)

    def aabb(self, dim, zlim):
        v = np.asarray(self.vertices, float)
        lo, hi = v.min(axis=0), v.max(axis=0)
        if dim == 2:
            return lo, hi
        zlo = zlim[0] if self.z_min is None else self.z_min
        zhi = zlim[1] if self.z_max is None else self.z_max
        return np.r_[lo, zlo], np.r_[hi, zhi]


class Annulus(Shape):
    """A ring: ``center`` [x, y], ``r_inner``, ``r_outer`` (m); ``z_min``, ``z_max`` in 3D (default: full height)."""

    _cheap: ClassVar[bool] = True

    type: Literal["annulus"] = "annulus"
    center: tuple[FiniteFloat, FiniteFloat]
    r_inner: NonNegFloat
    r_outer: PositiveFloat
    z_min: FiniteFloat | None = None
    z_max: FiniteFloat | None = None

    @model_validator(mode="after")
    def _check(self):
        if self.r_inner >= self.r_outer:
            raise ValueError(f"r_inner ({self.r_inner}) must be smaller than r_outer ({self.r_outer})")
        return self

    def sdf(self, points):
        p = np.asarray(points, dtype=float).reshape(-1, np.asarray(points).shape[-1])
        rho = dist_to(p, self.center)
        mid, half = 0.5 * (self.r_inner + self.r_outer), 0.5 * (self.r_outer - self.r_inner)
        # r_inner = 0 is a disc: its centre is not a boundary point.
        d2 = np.abs(rho - mid) - half if self.r_inner > 0 else rho - self.r_outer
        if p.shape[1] == 2:
            return d2
        zlo = -INF if self.z_min is None else self.z_min
        zhi = INF if self.z_max is None else self.z_max
        return extrude(d2, p[:, 2], zlo, zhi)

    def aabb(self, dim, zlim):
        c = np.asarray(self.center)
        lo, hi = c - self.r_outer, c + self.r_outer
        if dim == 2:
            return lo, hi
        zlo = zlim[0] if self.z_min is None else self.z_min
        zhi = zlim[1] if self.z_max is None else self.z_max
        return np.r_[lo, zlo], np.r_[hi, zhi]


class Mesh(Shape):
    """A closed triangle mesh (3D) from an STL or OBJ ``file`` (relative to the scenario file).

    ``offset`` [x, y, z] m and ``scale`` are applied as ``vertex * scale + offset``. Its distance has no
    closed form: the magnitude comes from FCL and the sign from the generalised winding number.
    """

    type: Literal["mesh"] = "mesh"
    file: str
    offset: tuple[FiniteFloat, FiniteFloat, FiniteFloat] = (0.0, 0.0, 0.0)
    scale: PositiveFloat = 1.0
    _vertices: np.ndarray = PrivateAttr()
    _triangles: np.ndarray = PrivateAttr()
    _tri_xyz: np.ndarray | None = PrivateAttr(default=None)

    @property
    def dims(self):
        return (3,)

    @field_validator("file")
    @classmethod
    def _suffix(cls, v: str) -> str:
        if Path(v).suffix.lower() not in (".stl", ".obj"):
            raise ValueError(f"mesh file must be .stl or .obj, got {v!r}")
        return v

    @model_validator(mode="after")
    def _load(self, info: ValidationInfo):
        from .meshio import load_mesh, resolve_mesh_path

        base = Path((info.context or {}).get("base_dir") or BASE_DIR.get())
        vertices, triangles = load_mesh(resolve_mesh_path(self.file, base))
        self._vertices = vertices * self.scale + np.asarray(self.offset)
        self._triangles = triangles
        return self

    @property
    def vertices(self) -> np.ndarray:
        """(n, 3) vertex positions in the world frame (m)."""
        return self._vertices

    @property
    def triangles(self) -> np.ndarray:
        """(m, 3) vertex indices."""
        return self._triangles

    def winding_number(self, points: np.ndarray) -> np.ndarray:
        """Winding number (+-1 inside a closed mesh, by its orientation; 0 outside), linear in points and triangles."""
        from .meshio import winding_numbers

        if self._tri_xyz is None:
            self._tri_xyz = self._vertices[self._triangles]  # (m, 3, 3), one array so its index is cached
        return winding_numbers(self._tri_xyz, _as_points(points, 3))

    def sdf(self, points):
        from .meshdist import mesh_signed_distance

        return mesh_signed_distance(self, _as_points(points, 3))

    def aabb(self, dim, zlim):
        return self._vertices.min(axis=0), self._vertices.max(axis=0)


SHAPE_TYPES: dict[str, type[Shape]] = {
    cls.model_fields["type"].default: cls
    for cls in (Circle, Sphere, Box, Cylinder, Cone, Ellipsoid, Prism, Annulus, Mesh)
}

AnyShape = Annotated[
    Circle | Sphere | Box | Cylinder | Cone | Ellipsoid | Prism | Annulus | Mesh, Field(discriminator="type")
]
