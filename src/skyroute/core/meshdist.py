"""FCL distances to triangle meshes, shared by the exact shape distances (``geometry.Mesh.sdf``) and the
collision world (``collision.py``) so that neither imports the other.

This module owns the FCL objects it builds for mesh shapes, in its own ``IdentityCache`` (keyed by the
shape's identity, dropped when the shape is garbage-collected); nothing is stored on the shapes.
"""

from __future__ import annotations

import fcl
import numpy as np

from .identity_cache import IdentityCache


class MeshModel(fcl.BVHModel):
    """A BVH model that keeps its triangles (m, 3, 3), so inside/outside can be decided by winding number."""

    triangles_xyz: np.ndarray


def bvh_model(vertices: np.ndarray, triangles: np.ndarray) -> MeshModel:
    """FCL BVH of a triangle mesh: vertices (n, 3) in m, triangles (m, 3) vertex indices."""
    model = MeshModel()
    model.triangles_xyz = np.asarray(vertices, float)[np.asarray(triangles, int)]
    model.beginModel(len(vertices), len(triangles))
    model.addSubModel(np.asarray(vertices, float), np.asarray(triangles, np.int32))
    model.endModel()
    return model


_OBJECTS = IdentityCache()


def mesh_object(mesh) -> fcl.CollisionObject:
    """The FCL object of a mesh shape (anything with ``vertices`` and ``triangles``), built once per shape."""
    return _OBJECTS.get(mesh, "fcl", lambda: fcl.CollisionObject(bvh_model(mesh.vertices, mesh.triangles), fcl.Transform()))


def mesh_unsigned_distance(mesh, points: np.ndarray) -> np.ndarray:
    """Unsigned distance (m) from points (n, 3) to a mesh shape's surface, by FCL (0 on or across it)."""
    obj = mesh_object(mesh)
    req = fcl.DistanceRequest()
    out = np.empty(len(points))
    probe = fcl.CollisionObject(fcl.Sphere(0.0), fcl.Transform())
    for k, p in enumerate(np.asarray(points, float)):
        probe.setTranslation(p)
        d = fcl.distance(obj, probe, req, fcl.DistanceResult())
        out[k] = max(d, 0.0)  # touching or crossing the surface: distance 0
    return out


def mesh_signed_distance(mesh, p: np.ndarray) -> np.ndarray:
    """Signed distance (m) from points (n, 3) to a closed ``Mesh``: FCL's magnitude, the sign from the
    generalised winding number (negative inside)."""
    d = mesh_unsigned_distance(mesh, p)
    # Only points inside the bounding box can be inside the mesh: the winding number is the costly part.
    lo, hi = mesh.vertices.min(axis=0), mesh.vertices.max(axis=0)
    in_box = np.all((p >= lo) & (p <= hi), axis=1)
    inside = np.zeros(len(p), bool)
    if in_box.any():
        inside[in_box] = np.abs(mesh.winding_number(p[in_box])) > 0.5  # either orientation of the triangles
    return np.where(inside, -d, d)
