"""Minimal, safe readers for triangle meshes (STL ASCII/binary, Wavefront OBJ)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import ScenarioError


def load_mesh(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Read ``path`` and return ``(vertices (n, 3) float, triangles (m, 3) int)``."""
    if not path.is_file():
        raise ScenarioError(f"mesh file {str(path)!r} not found; paths are relative to the scenario file", field="file")
    data = path.read_bytes()
    try:
        if path.suffix.lower() == ".obj":
            v, t = _read_obj(data.decode("utf-8", errors="replace"))
        else:
            v, t = _read_stl(data)
    except (ValueError, IndexError) as exc:
        raise ScenarioError(f"cannot read mesh {path.name!r}: {exc}", field="file") from None
    if len(t) == 0:
        raise ScenarioError(f"mesh {path.name!r} has no triangles", field="file")
    if not np.all(np.isfinite(v)):
        raise ScenarioError(f"mesh {path.name!r} has non-finite vertices", field="file")
    return v, t


def _read_obj(text: str) -> tuple[np.ndarray, np.ndarray]:
    verts, tris = [], []
    for line in text.splitlines():
        parts = line.split()
        if not parts:
            continue
        if parts[0] == "v":
            verts.append([float(x) for x in parts[1:4]])
        elif parts[0] == "f":
            idx = [int(p.split("/")[0]) for p in parts[1:]]
            idx = [i - 1 if i > 0 else len(verts) + i for i in idx]
            # Fan-triangulate polygons; OBJ faces are convex in practice.
            tris.extend([idx[0], idx[k], idx[k + 1]] for k in range(1, len(idx) - 1))
    return np.asarray(verts, float).reshape(-1, 3), np.asarray(tris, int).reshape(-1, 3)


def _read_stl(data: bytes) -> tuple[np.ndarray, np.ndarray]:
    if len(data) >= 84:
        n = int(np.frombuffer(data[80:84], dtype="<u4")[0])
        if 84 + 50 * n == len(data):
            rec = np.dtype([("normal", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])
            tri = np.frombuffer(data[84:], dtype=rec, count=n)["v"].astype(float)
            return _weld(tri.reshape(-1, 3))
    text = data.decode("ascii", errors="replace")
    pts = [[float(x) for x in line.split()[1:4]] for line in text.splitlines() if line.strip().startswith("vertex")]
    if not pts or len(pts) % 3:
        raise ValueError("not a valid STL file")
    return _weld(np.asarray(pts, float))


def _weld(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    verts, inverse = np.unique(points, axis=0, return_inverse=True)
    return verts, inverse.reshape(-1, 3)


def write_obj(path: Path, vertices: np.ndarray, triangles: np.ndarray) -> None:
    """Write a mesh as OBJ (used to ship example meshes)."""
    lines = [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in triangles]
    Path(path).write_text("\n".join(lines) + "\n")


def icosphere(subdivisions: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Unit icosphere (outward-facing triangles)."""
    t = (1.0 + 5**0.5) / 2.0
    v = np.array([[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t],
                  [0, -1, -t], [0, 1, -t], [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]], float)
    f = [[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4], [11, 10, 2],
         [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9], [4, 9, 5],
         [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]]
    verts = list(v / np.linalg.norm(v, axis=1, keepdims=True))
    faces = f
    for _ in range(subdivisions):
        cache: dict[tuple[int, int], int] = {}

        def mid(a, b, cache=cache):
            key = (min(a, b), max(a, b))
            if key not in cache:
                m = (verts[a] + verts[b]) / 2.0
                verts.append(m / np.linalg.norm(m))
                cache[key] = len(verts) - 1
            return cache[key]

        new = []
        for a, b, c in faces:
            ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
            new += [[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]
        faces = new
    return np.asarray(verts), np.asarray(faces, int)
