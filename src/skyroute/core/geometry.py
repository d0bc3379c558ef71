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

import math
from contextvars import ContextVar
from pathlib import Path
from typing import Annotated, ClassVar, Literal

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    PrivateAttr,
    ValidationInfo,
    field_validator,
    model_validator,
)

from ..limits import COORD_MAX_M

_INF = math.inf
# Folder that relative file names (meshes, heightmaps) resolve against while a scenario is validated.
# A context variable rather than pydantic's validation context, because Scenario's own __init__ (which
# pydantic also calls from model_validate) cannot forward that context.
BASE_DIR: ContextVar[str] = ContextVar("skyroute_base_dir", default=".")
# Every coordinate and length is bounded by limits.COORD_MAX_M, so that sums, squares and products of a
# few of them stay finite in float64 (bounds of 1e308 would overflow the first extent computed).
FiniteFloat = Annotated[float, Field(allow_inf_nan=False, ge=-COORD_MAX_M, le=COORD_MAX_M)]
PositiveFloat = Annotated[float, Field(gt=0, le=COORD_MAX_M, allow_inf_nan=False)]
NonNegFloat = Annotated[float, Field(ge=0, le=COORD_MAX_M, allow_inf_nan=False)]


class FrozenModel(BaseModel):
    """Base of every file-format model: immutable, unknown keys rejected, compared by fields."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    def __eq__(self, other: object) -> bool:
        # Equal when of the same type with equal fields. Private attributes hold data derived from the
        # fields (a mesh or heightmap read from its file, caches) and numpy arrays, which would make
        # pydantic's default comparison fail or raise.
        if type(self) is not type(other):
            return NotImplemented
        return all(getattr(self, k) == getattr(other, k) for k in type(self).model_fields)


_Model = FrozenModel  # this module's short name for it


# --------------------------------------------------------------------------------------------
# Building blocks: exact 2D distances and extrusion.


def _segments_distance_2d(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance from points ``p`` (n, 2) to each segment ``a_k b_k`` (m, 2): returns (n, m)."""
    ab = b - a
    denom = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300)
    ap = p[:, None, :] - a[None, :, :]
    t = np.clip(np.einsum("nmj,mj->nm", ap, ab) / denom, 0.0, 1.0)
    d = ap - t[..., None] * ab[None]
    return np.sqrt(np.einsum("nmj,nmj->nm", d, d))


def polygon_sdf(p: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """Signed distance of 2D points (n, 2) to a simple polygon (m, 2), negative inside.

    Few points (the corridor's golden-section searches call this thousands of times with a handful):
    all edges at once on (points, edges) arrays. Many points: one vectorised pass per edge, which
    keeps the temporaries small (4x faster than the (points, edges) arrays at 10^5 points).
    """
    v = np.asarray(vertices, float)
    e = np.roll(v, -1, axis=0) - v
    px, py = p[:, 0:1], p[:, 1:2]
    if len(p) * len(v) <= 4096:
        wx, wy = px - v[None, :, 0], py - v[None, :, 1]
        t = np.clip((wx * e[:, 0] + wy * e[:, 1]) / np.maximum(np.einsum("ij,ij->i", e, e), 1e-300), 0.0, 1.0)
        dx, dy = wx - t * e[:, 0], wy - t * e[:, 1]
        best = np.min(dx * dx + dy * dy, axis=1)
        # Crossing-number parity: a ray towards +x crosses the edge when the edge straddles the point's y.
        straddle = (v[:, 1] > py) != ((v[:, 1] + e[:, 1]) > py)
        with np.errstate(divide="ignore", invalid="ignore"):
            x_cross = v[:, 0] + (py - v[:, 1]) * e[:, 0] / e[:, 1]
        inside = np.count_nonzero(straddle & (px < x_cross), axis=1) % 2 == 1
    else:
        px, py = p[:, 0], p[:, 1]
        best = np.full(len(p), np.inf)
        inside = np.zeros(len(p), bool)
        for (ax, ay), (ex, ey) in zip(v, e, strict=True):
            wx, wy = px - ax, py - ay
            t = np.clip((wx * ex + wy * ey) / max(ex * ex + ey * ey, 1e-300), 0.0, 1.0)
            dx, dy = wx - t * ex, wy - t * ey
            np.minimum(best, dx * dx + dy * dy, out=best)
            straddle = (ay > py) != (ay + ey > py)
            with np.errstate(divide="ignore", invalid="ignore"):
                x_cross = ax + (py - ay) * ex / ey
            inside ^= straddle & (px < x_cross)
    dist = np.sqrt(best)
    return np.where(inside, -dist, dist)


def _extrude(d2: np.ndarray, z: np.ndarray, z_min: float, z_max: float) -> np.ndarray:
    """Exact SDF of a planar SDF ``d2`` extruded over ``[z_min, z_max]`` (either bound may be infinite)."""
    dz = np.maximum(z_min - z, z - z_max)
    outside = np.hypot(np.maximum(d2, 0.0), np.maximum(dz, 0.0))
    return np.minimum(np.maximum(d2, dz), 0.0) + outside


def dist_to(p: np.ndarray, c) -> np.ndarray:
    """Row norms of ``p - c`` computed column by column (numpy's axis=1 reductions on (n, 2|3) arrays are
    an order of magnitude slower than column arithmetic)."""
    acc = None
    for k in range(len(c)):
        d = p[:, k] - c[k]
        acc = d * d if acc is None else acc + d * d
    return np.sqrt(acc)


def arc_length(path) -> np.ndarray:
    """Cumulative length (m) along a polyline (n, d): 0 at the first point, (n,)."""
    p = np.asarray(path, float)
    if len(p) < 2:
        return np.zeros(len(p))
    return np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))]


def path_length(path) -> float:
    """Length (m) of a polyline (n, d); 0 for fewer than two points."""
    return float(arc_length(path)[-1]) if len(path) > 1 else 0.0


def _as_points(points, dim: int) -> np.ndarray:
    p = np.asarray(points, dtype=float)
    if p.ndim == 1:
        p = p[None, :]
    return p[:, :dim] if p.shape[1] >= dim else p


# --------------------------------------------------------------------------------------------
# Shapes.


class Shape(_Model):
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
        p = _as_points(points, len(self.center))
        return dist_to(p, self.center) - self.radius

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
            lo, hi = np.append(lo, -_INF), np.append(hi, _INF)
        return lo, hi

    def sdf(self, points):
        p = np.asarray(points, dtype=float).reshape(-1, np.asarray(points).shape[-1])
        dim = p.shape[1]
        lo, hi = self._corners(dim)
        out2 = np.zeros(len(p))
        qmax = np.full(len(p), -np.inf)
        for k in range(dim):
            q = np.maximum(lo[k] - p[:, k], p[:, k] - hi[k])  # signed excess along axis k; <= 0 inside
            np.maximum(qmax, q, out=qmax)
            qp = np.maximum(q, 0.0)
            out2 += qp * qp
        return np.sqrt(out2) + np.minimum(qmax, 0.0)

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
        return _extrude(d2, p[:, 2], self.z_min, _INF if self.z_max is None else self.z_max)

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
        d_base = _segments_distance_2d(q, base_a, base_b)[:, 0]
        d_slant = _segments_distance_2d(q, slant_a, slant_b)[:, 0]
        d_axis = _segments_distance_2d(q, np.array([[0.0, 0.0]]), np.array([[0.0, H]]))[:, 0]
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
        return _ellipsoid_sdf(p - np.asarray(self.center), np.asarray(self.radii, dtype=float))

    def aabb(self, dim, zlim):
        c, r = np.asarray(self.center), np.asarray(self.radii)
        return c - r, c + r


def _ellipsoid_sdf(x: np.ndarray, radii: np.ndarray, iterations: int = 90) -> np.ndarray:
    """Exact distance to an axis-aligned ellipsoid centred at 0 (Eberly's method, vectorised).

    The closest point is ``y_i = r_i^2 x_i / (r_i^2 - r_0^2 + u)`` for the root ``u > 0`` of
    ``g(u) = sum (r_i x_i / (r_i^2 - r_0^2 + u))^2 - 1`` (``u = t + r_0^2`` in Eberly's notation, so
    that ``u`` keeps full relative precision near the smallest-axis plane), bracketed by
    ``[r_0 x_0, |r x|]``. ``g`` is convex and decreasing there, so Newton steps kept inside the bracket
    (bisection when a step would leave it) converge in a handful of iterations where plain bisection
    took 90. The degenerate case (``x`` inside, on the plane of the smallest axis, within the evolute)
    has the closed form at ``u = 0``; it replaces the iteration's result there.
    """
    if np.all(radii == radii[0]):  # a ball
        return np.linalg.norm(x, axis=1) - radii[0]
    order = np.argsort(radii)
    r = radii[order]
    z = np.abs(x[:, order])
    r0 = r[0]
    inside = ((z / r) ** 2).sum(axis=1) <= 1.0
    shift = r * r - r0 * r0  # r_i^2 - r_0^2 >= 0
    lo = r0 * z[:, 0]
    hi = np.maximum(np.sqrt(((r * z) ** 2).sum(axis=1)), lo)
    u = 0.5 * (lo + hi)
    act = np.arange(len(z))  # points still iterating
    for _ in range(iterations):
        za, ua, la, ha = z[act], u[act], lo[act], hi[act]
        with np.errstate(divide="ignore", invalid="ignore"):
            den = shift + ua[:, None]
            t2 = (r * za / den) ** 2
            g = t2.sum(axis=1) - 1.0
            newton = ua + g / (2.0 * (t2 / den).sum(axis=1))
        pos = g > 0
        la, ha = np.where(pos, ua, la), np.where(pos, ha, ua)
        ok = np.isfinite(newton) & (newton > la) & (newton < ha)
        nxt = np.where(ok, newton, 0.5 * (la + ha))
        u[act], lo[act], hi[act] = nxt, la, ha
        done = (np.abs(nxt - ua) <= 1e-14 * np.maximum(ua, 1e-300)) | (ha - la <= 1e-14 * np.maximum(ha, 1e-300))
        act = act[~done]
        if not len(act):
            break
    lo = hi = u
    u = 0.5 * (lo + hi)
    with np.errstate(divide="ignore", invalid="ignore"):
        y = r * r * z / (shift + u[:, None])
    y = np.where(np.isfinite(y), y, 0.0)
    dist = np.linalg.norm(y - z, axis=1)
    # Degenerate branch: the point is inside with zero coordinates along every smallest axis (several
    # axes may share the smallest radius). The closest points then form the set with
    # y_k = r_k^2 z_k / (r_k^2 - r_0^2) on the other axes when that lies within the ellipsoid.
    small = shift <= 1e-12 * r0 * r0
    tiny = 1e-12 * max(r0, 1.0)
    deg = inside & np.all(z[:, small] <= tiny, axis=1)
    if np.any(deg):
        big = ~small
        with np.errstate(divide="ignore", invalid="ignore"):
            yk = r[big] ** 2 * z[:, big] / shift[big]
        s = 1.0 - ((yk / r[big]) ** 2).sum(axis=1)
        ok = deg & (s >= 0)
        if np.any(ok):
            d_deg = np.sqrt(r0 * r0 * np.maximum(s, 0.0) + ((yk - z[:, big]) ** 2).sum(axis=1))
            dist = np.where(ok, d_deg, dist)
    return np.where(inside, -dist, dist)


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
        if _polygon_self_intersects(v):
            raise ValueError("vertices must form a simple polygon (its edges cross each other)")
        if self.z_min is not None and self.z_max is not None and self.z_max <= self.z_min:
            raise ValueError(f"z_max ({self.z_max}) must be above z_min ({self.z_min})")
        return self

    def sdf(self, points):
        p = np.asarray(points, dtype=float).reshape(-1, np.asarray(points).shape[-1])
        d2 = polygon_sdf(p[:, :2], np.asarray(self.vertices, float))
        if p.shape[1] == 2:
            return d2
        zlo = -_INF if self.z_min is None else self.z_min
        zhi = _INF if self.z_max is None else self.z_max
        return _extrude(d2, p[:, 2], zlo, zhi)

    def aabb(self, dim, zlim):
        v = np.asarray(self.vertices, float)
        lo, hi = v.min(axis=0), v.max(axis=0)
        if dim == 2:
            return lo, hi
        zlo = zlim[0] if self.z_min is None else self.z_min
        zhi = zlim[1] if self.z_max is None else self.z_max
        return np.r_[lo, zlo], np.r_[hi, zhi]


def _polygon_self_intersects(v: np.ndarray) -> bool:
    n = len(v)
    a, b = v, np.roll(v, -1, axis=0)

    def orient(p, q, r):
        return np.sign((q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1]) - (q[..., 1] - p[..., 1]) * (r[..., 0] - p[..., 0]))

    for i in range(n):
        js = [j for j in range(n) if j != i and (j + 1) % n != i and (i + 1) % n != j]
        if not js:
            continue
        c, d = a[js], b[js]
        o1, o2 = orient(a[i], b[i], c), orient(a[i], b[i], d)
        o3, o4 = orient(c, d, a[i]), orient(c, d, b[i])
        if np.any((o1 * o2 < 0) & (o3 * o4 < 0)):
            return True
    return False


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
        zlo = -_INF if self.z_min is None else self.z_min
        zhi = _INF if self.z_max is None else self.z_max
        return _extrude(d2, p[:, 2], zlo, zhi)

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
        from .meshdist import mesh_unsigned_distance

        p = _as_points(points, 3)
        d = mesh_unsigned_distance(self, p)
        # Only points inside the bounding box can be inside the mesh: the winding number is the costly part.
        lo, hi = self._vertices.min(axis=0), self._vertices.max(axis=0)
        in_box = np.all((p >= lo) & (p <= hi), axis=1)
        inside = np.zeros(len(p), bool)
        if in_box.any():
            inside[in_box] = np.abs(self.winding_number(p[in_box])) > 0.5  # either orientation of the triangles
        return np.where(inside, -d, d)

    def aabb(self, dim, zlim):
        return self._vertices.min(axis=0), self._vertices.max(axis=0)


SHAPE_TYPES: dict[str, type[Shape]] = {
    cls.model_fields["type"].default: cls
    for cls in (Circle, Sphere, Box, Cylinder, Cone, Ellipsoid, Prism, Annulus, Mesh)
}

AnyShape = Annotated[
    Circle | Sphere | Box | Cylinder | Cone | Ellipsoid | Prism | Annulus | Mesh, Field(discriminator="type")
]


def union_sdf(shapes, points: np.ndarray, cap: float | None = None, zlim=(-_INF, _INF)) -> np.ndarray:
    """Signed distance to the union of ``shapes`` (``+inf`` when there are none).

    With ``cap``, values are exact below ``cap`` and only known to be >= ``cap`` above it: points
    farther than ``cap`` from a shape's bounding box skip its exact distance, which is what makes
    sampling long paths cheap in sparse worlds.
    """
    p = np.asarray(points, dtype=float)
    out = np.full(len(p), _INF)
    dim = p.shape[1] if p.ndim == 2 else len(p)
    if cap is not None and p.ndim == 2 and len(shapes) >= _SWEEP_MIN_SHAPES and len(p) >= _SWEEP_MIN_POINTS:
        return _union_sdf_sweep(shapes, p, cap, zlim, out)
    for s in shapes:
        if cap is None or s._cheap:
            out = np.minimum(out, s.sdf(p))
            continue
        lo, hi = s.aabb(dim, zlim)
        gap2 = np.zeros(len(p))
        for k in range(dim):
            g = np.maximum(0.0, np.maximum(lo[k] - p[:, k], p[:, k] - hi[k]))
            gap2 += g * g
        gap = np.sqrt(gap2)
        near = gap < cap
        if near.all():
            out = np.minimum(out, s.sdf(p))
        elif near.any():
            d = np.maximum(gap, cap)
            d[near] = s.sdf(p[near])
            out = np.minimum(out, d)
        else:
            out = np.minimum(out, np.maximum(gap, cap))
    return out


_SWEEP_MIN_SHAPES, _SWEEP_MIN_POINTS = 8, 4096  # below these the plain per-shape sweep is faster


def _union_sdf_sweep(shapes, p: np.ndarray, cap: float, zlim, out: np.ndarray) -> np.ndarray:
    """``union_sdf`` with ``cap`` for many shapes: the points sorted by x once, each shape evaluates
    only the slab of points within ``cap`` of its bounding box in x, then in the other axes, so the
    cost grows with the points near shapes rather than with points times shapes. Values above
    ``cap`` are returned as ``cap``: a shape left out may be nearer than the ones evaluated, but
    never nearer than ``cap``."""
    order = np.argsort(p[:, 0], kind="stable")
    xs = p[order, 0]
    for s in shapes:
        lo, hi = s.aabb(p.shape[1], zlim)
        i0, i1 = np.searchsorted(xs, [lo[0] - cap, hi[0] + cap])
        if i0 == i1:
            continue
        idx = order[i0:i1]
        keep = np.ones(idx.size, bool)
        for k in range(1, p.shape[1]):
            c = p[idx, k]
            keep &= (c >= lo[k] - cap) & (c <= hi[k] + cap)
        idx = idx[keep]
        if idx.size:
            out[idx] = np.minimum(out[idx], s.sdf(p[idx]))
    return np.minimum(out, cap, out=out)


def sdf_gradient(shapes, points: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """Central-difference gradient of the union SDF, (n, d); a unit vector away from the nearest surface."""
    p = np.asarray(points, dtype=float)
    n, d = p.shape
    scale = h * max(1.0, float(np.abs(p).max(initial=1.0)))
    stacked = np.concatenate([p + scale * e for e in np.eye(d)] + [p - scale * e for e in np.eye(d)])
    vals = union_sdf(shapes, stacked).reshape(2 * d, n)
    g = ((vals[:d] - vals[d:]) / (2 * scale)).T
    norm = np.linalg.norm(g, axis=1, keepdims=True)
    return np.where(norm > 0, g / np.maximum(norm, 1e-300), 0.0)


def outline_xy(shape, segments: int = 96) -> np.ndarray:
    """Closed horizontal outline (m, 2) of a shape's footprint (the convex hull for meshes), for maps and fences."""
    t = np.linspace(0, 2 * np.pi, segments + 1)
    circle = np.column_stack([np.cos(t), np.sin(t)])
    kind = shape.type
    if kind in ("circle", "sphere", "cylinder"):
        return np.asarray(shape.center)[:2] + shape.radius * circle
    if kind == "cone":
        return np.asarray(shape.base)[:2] + shape.radius * circle
    if kind == "annulus":
        return np.asarray(shape.center) + shape.r_outer * circle
    if kind == "ellipsoid":
        return np.asarray(shape.center)[:2] + circle * np.asarray(shape.radii)[:2]
    if kind == "box":
        (x0, y0), (x1, y1) = shape.min[:2], shape.max[:2]
        return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1], [x0, y0]], float)
    if kind == "prism":
        v = np.asarray(shape.vertices, float)
        return np.vstack([v, v[:1]])
    if kind == "mesh":
        from scipy.spatial import ConvexHull

        v = shape.vertices[:, :2]
        hull = ConvexHull(v)
        return np.vstack([v[hull.vertices], v[hull.vertices[:1]]])
    raise TypeError(f"no outline for {kind}")
