"""Horizontal outlines of shapes, for maps, KML/GeoJSON export and fences."""

from __future__ import annotations

import numpy as np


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
