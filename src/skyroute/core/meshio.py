"""Triangle meshes: loading STL/OBJ through trimesh with the checks a hostile file needs, and a fast
inside test.

``load_mesh`` confines mesh paths to the scenario's folder (no absolute path, ``..`` or symlink out
of it, unless outside paths are allowed), bounds the file size and triangle count
(``skyroute.limits``), checks every OBJ face index before trimesh sees it (trimesh maps a 0 index to
the last vertex and reports an out-of-range one as a bare IndexError), and requires a closed
(watertight) surface, since inside and outside are only defined for one.

``winding_numbers`` decides inside/outside by counting signed crossings of a ray, with the triangles
bucketed on a grid across the ray, so its cost is linear in points and triangles rather than their
product (the generalised winding number is kept only for the few points on or next to the surface).
"""

from __future__ import annotations

import os
import weakref
from pathlib import Path

import numpy as np

from .. import limits
from ..errors import ScenarioError

ALLOW_OUTSIDE_ENV = "SKYROUTE_ALLOW_OUTSIDE_PATHS"  # "1": mesh paths may leave the scenario's folder


def allow_outside_paths(allow: bool = True) -> None:
    """Let mesh files lie outside the scenario's folder (``--allow-outside-paths``), in workers too."""
    os.environ[ALLOW_OUTSIDE_ENV] = "1" if allow else "0"


def resolve_mesh_path(file: str, base: Path, *, field: str = "file") -> Path:
    """The file ``file`` names relative to ``base``, refused when it leaves ``base`` (absolute, ``..``, symlink)."""
    path = Path(file)
    if os.environ.get(ALLOW_OUTSIDE_ENV) == "1":
        return path if path.is_absolute() else base / path
    if path.is_absolute():
        raise ScenarioError(f"{limits.excerpt(file)} is an absolute path; mesh files must lie in the scenario's "
                            "folder (or pass --allow-outside-paths)", field=field)
    full = base / path
    root = base.resolve()
    real = full.resolve()
    if real != root and root not in real.parents:
        raise ScenarioError(f"{limits.excerpt(file)} leads outside the scenario's folder (by '..' or a symlink); "
                            "move the mesh beside the scenario (or pass --allow-outside-paths)", field=field)
    return full


def load_mesh(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Read ``path`` and return ``(vertices (n, 3) float, triangles (m, 3) int)`` of a closed mesh."""
    name = limits.excerpt(path.name)
    if not path.is_file():
        raise ScenarioError(f"mesh file {limits.excerpt(str(path))} not found; paths are relative to the scenario file", field="file")
    limits.check("mesh_bytes", path.stat().st_size, field="file")
    data = path.read_bytes()
    kind = path.suffix.lower().lstrip(".")
    if kind == "obj":
        _check_obj(data, name)
    import trimesh

    try:
        raw = trimesh.load(trimesh.util.wrap_as_stream(data), file_type=kind, process=False, force="mesh")
    except Exception as exc:  # trimesh's parsers raise anything from ValueError to struct.error
        raise ScenarioError(f"cannot read mesh {name}: {limits.one_line(str(exc) or type(exc).__name__, 120)}",
                            field="file") from None
    v = np.asarray(getattr(raw, "vertices", np.zeros((0, 3))), float)
    t = np.asarray(getattr(raw, "faces", np.zeros((0, 3))), np.int64)
    if len(t) == 0 or v.ndim != 2 or v.shape[1] != 3:
        raise ScenarioError(f"mesh {name} has no triangles", field="file")
    limits.check("mesh_triangles", len(t), field="file")
    if not np.all(np.isfinite(v)) or np.abs(v).max() > limits.COORD_MAX_M:
        raise ScenarioError(f"mesh {name} has non-finite vertices or coordinates beyond {limits.COORD_MAX_M:g}", field="file")
    if t.min() < 0 or t.max() >= len(v):
        raise ScenarioError(f"mesh {name} has face indices outside its {len(v)} vertices", field="file")
    mesh = trimesh.Trimesh(v, t, process=True)  # merges the duplicated vertices of STL triangle soups
    if not mesh.is_watertight:
        raise ScenarioError(f"mesh {name} is not closed (watertight): inside and outside are undefined; "
                            "close its holes", field="file")
    if not mesh.is_winding_consistent:
        trimesh.repair.fix_winding(mesh)
    return np.asarray(mesh.vertices, float), np.asarray(mesh.faces, np.int64)


def _check_obj(data: bytes, name: str) -> None:
    """Vertex and face records of an OBJ file: 3D vertices, face indices that name an existing vertex."""
    if b"\x00" in data[:65536]:
        raise ScenarioError(f"mesh {name} is a binary file, not a Wavefront OBJ", field="file")
    n_vertices = 0
    for lineno, line in enumerate(data.splitlines(), start=1):
        parts = line.split()
        if not parts:
            continue
        if parts[0] == b"v":
            if len(parts) < 4:
                raise ScenarioError(f"mesh {name} line {lineno}: a vertex needs 3 coordinates (x y z), got {len(parts) - 1}", field="file")
            n_vertices += 1
        elif parts[0] == b"f":
            if len(parts) < 4:
                raise ScenarioError(f"mesh {name} line {lineno}: a face needs at least 3 vertices", field="file")
            for token in parts[1:]:
                try:
                    idx = int(token.split(b"/")[0])
                except ValueError:
                    raise ScenarioError(f"mesh {name} line {lineno}: face index {limits.excerpt(token.decode('utf-8', 'replace'), 20)} "
                                        "is not an integer", field="file") from None
                # OBJ indices start at 1; negative ones count back from the last vertex defined so far.
                if idx == 0 or idx > n_vertices or idx < -n_vertices:
                    raise ScenarioError(f"mesh {name} line {lineno}: face index {idx} names no vertex (1..{n_vertices} "
                                        f"or -{n_vertices}..-1 so far)", field="file")


# ---- inside / outside ----------------------------------------------------------------------------

# Ray direction: irrational, with no zero component, so that the ray is parallel to no axis-aligned
# face or edge and meets lattice points exactly on an edge only by accident. _ROT's last row is the ray.
def _frame(d: np.ndarray) -> np.ndarray:
    d = d / np.linalg.norm(d)
    u = np.cross(d, [1.0, 0.0, 0.0])
    u /= np.linalg.norm(u)
    return np.vstack([u, np.cross(d, u), d])


_ROT = _frame(np.array([0.3141592653, 0.5123456789, 0.8017837257]))
_PAIRS_PER_CHUNK = 1_000_000  # (point, candidate triangle) pairs evaluated at once: ~150 MB
_EPS = 1e-9  # relative tolerance below which a crossing is ambiguous and settled exactly


class _RayIndex:
    """Triangles (m, 3, 3) rotated into the ray frame (ray along +z) and bucketed on a grid in x, y."""

    def __init__(self, tri: np.ndarray):
        r = np.asarray(tri, float) @ _ROT.T
        self.tri = np.asarray(tri, float)
        self.xy, self.z = r[:, :, :2], r[:, :, 2]
        a, b, c = self.xy[:, 0], self.xy[:, 1], self.xy[:, 2]
        self.area2 = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
        # Nearly parallel to the ray: barycentric coordinates and heights are ill-conditioned there.
        normal = np.linalg.norm(np.cross(r[:, 1] - r[:, 0], r[:, 2] - r[:, 0]), axis=1)
        self.grazing = np.abs(self.area2) <= 1e-6 * normal
        flat = r.reshape(-1, 3)
        self.scale = float(max(1.0, np.abs(flat).max(initial=0.0)))
        lo, hi = self.xy.min(axis=1), self.xy.max(axis=1)
        self.lo, self.hi = lo.min(axis=0), hi.max(axis=0)
        m = len(tri)
        g = int(np.clip(np.ceil(np.sqrt(m)), 1, 1024))
        while True:  # halve the grid until long triangles do not flood it (memory stays O(m))
            self.g = g
            self.cell = np.maximum((self.hi - self.lo) / g, 1e-300)
            i0, i1 = self._cells(lo), self._cells(hi)
            spans = (i1[:, 0] - i0[:, 0] + 1) * (i1[:, 1] - i0[:, 1] + 1)
            if spans.sum() <= 16 * m + g * g or g == 1:
                break
            g = max(1, g // 2)
        tri_of = np.repeat(np.arange(m), spans)
        first = np.repeat(np.cumsum(spans) - spans, spans)
        k = np.arange(len(tri_of)) - first
        w = (i1[:, 0] - i0[:, 0] + 1)[tri_of]
        cx, cy = i0[tri_of, 0] + k % w, i0[tri_of, 1] + k // w
        cells = cx * g + cy
        order = np.argsort(cells, kind="stable")
        self.members = tri_of[order]
        self.start = np.searchsorted(cells[order], np.arange(g * g + 1))

    def _cells(self, xy: np.ndarray) -> np.ndarray:
        return np.clip(((xy - self.lo) / self.cell).astype(np.int64), 0, self.g - 1)

    def winding(self, points: np.ndarray) -> np.ndarray:
        p = np.asarray(points, float).reshape(-1, 3)
        q = p @ _ROT.T
        out = np.zeros(len(p))
        inside_box = np.all((q[:, :2] >= self.lo) & (q[:, :2] <= self.hi), axis=1)
        ids = np.flatnonzero(inside_box)
        if ids.size == 0:
            return out
        cell = self._cells(q[ids, :2])
        cid = cell[:, 0] * self.g + cell[:, 1]
        counts = self.start[cid + 1] - self.start[cid]
        ambiguous = np.zeros(len(ids), bool)
        cum = np.cumsum(counts)
        cuts = np.searchsorted(cum, np.arange(1, int(cum[-1]) // _PAIRS_PER_CHUNK + 1) * _PAIRS_PER_CHUNK, side="right")
        cuts = np.unique(np.r_[0, cuts, len(ids)])
        for lo_i, hi_i in zip(cuts[:-1], cuts[1:], strict=True):
            sl = slice(int(lo_i), int(hi_i))
            out[ids[sl]], ambiguous[sl] = self._crossings(q[ids[sl]], cid[sl], counts[sl])
        redo = ids[ambiguous]
        if redo.size:
            out[redo] = exact_winding_numbers(self.tri, p[redo])
        return out

    def _crossings(self, q: np.ndarray, cid: np.ndarray, counts: np.ndarray):
        n = len(q)
        total = int(counts.sum())
        pt = np.repeat(np.arange(n), counts)
        offset = np.arange(total) - np.repeat(np.cumsum(counts) - counts, counts)
        tri = self.members[np.repeat(self.start[cid], counts) + offset]
        x, y = q[pt, 0], q[pt, 1]
        xy, area = self.xy[tri], self.area2[tri]
        a, b, c = xy[:, 0], xy[:, 1], xy[:, 2]

        def orient(u, v):
            return (v[:, 0] - u[:, 0]) * (y - u[:, 1]) - (v[:, 1] - u[:, 1]) * (x - u[:, 0])

        safe = np.where(area == 0, 1.0, area)
        l0, l1, l2 = orient(b, c) / safe, orient(c, a) / safe, orient(a, b) / safe  # barycentric coordinates
        flat = self.grazing[tri]
        lmin = np.minimum(np.minimum(l0, l1), l2)
        zt = self.z[tri]
        dz = l0 * zt[:, 0] + l1 * zt[:, 1] + l2 * zt[:, 2] - q[pt, 2]  # height of the triangle above the point
        tol = _EPS * self.scale
        crossing = (lmin > _EPS) & (dz > tol) & ~flat
        wn = np.bincount(pt[crossing], weights=np.sign(area[crossing]), minlength=n)
        # Undecidable by this ray: on a crossing's edge, on the surface, or a triangle grazing the ray.
        edge = (np.abs(lmin) <= _EPS) & (dz > -tol)
        near = (lmin > -_EPS) & (np.abs(dz) <= tol)
        graze = flat & (lmin > -1e3)
        amb = np.bincount(pt, weights=((edge | near) & ~flat | graze).astype(float), minlength=n) > 0
        return wn, amb


_INDEX: dict[int, tuple[weakref.ref, _RayIndex]] = {}


def _forget(key: int, cache: dict):
    """Weakref callback dropping ``cache[key]`` (bound now: module globals are gone at interpreter exit)."""
    return lambda _: cache.pop(key, None)


def winding_numbers(triangles_xyz: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Winding number of points (n, 3) about a closed triangle mesh (m, 3, 3): +-1 inside (by orientation), 0 outside.

    Signed ray crossings on a grid index cached per triangle array (O(n + m) for ordinary meshes);
    points within 1e-9 of the surface or of a crossing's edge get :func:`exact_winding_numbers` (1/2 on a face).
    """
    tri = np.asarray(triangles_xyz)
    entry = _INDEX.get(id(tri))
    if entry is None or entry[0]() is not tri:
        index = _RayIndex(tri)
        try:
            ref = weakref.ref(tri, _forget(id(tri), _INDEX))
            _INDEX[id(tri)] = (ref, index)
        except TypeError:  # not weak-referenceable: no caching
            pass
    else:
        index = entry[1]
    return index.winding(points)


def exact_winding_numbers(triangles_xyz: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Generalised winding number (Jacobson et al. 2013) of points (n, 3), O(n m): 1/2 on a face, 0 outside."""
    out = np.zeros(len(points))
    chunk = max(1, 2_000_000 // max(len(triangles_xyz), 1))
    for start in range(0, len(points), chunk):
        q = points[start : start + chunk]
        a, b, c = (triangles_xyz[None, :, k, :] - q[:, None, :] for k in range(3))
        la, lb, lc = (np.sqrt(np.einsum("nmj,nmj->nm", v, v)) for v in (a, b, c))
        det = np.einsum("nmj,nmj->nm", a, np.cross(b, c))
        den = (la * lb * lc + np.einsum("nmj,nmj->nm", a, b) * lc + np.einsum("nmj,nmj->nm", b, c) * la
               + np.einsum("nmj,nmj->nm", c, a) * lb)
        # A point in a triangle's plane gets 0 from it, not +-1/2 by the sign of a rounding error, so a
        # point on the surface has |winding| 1/2 (at most 3/4 on an edge), never 1.
        ang = np.where(np.abs(det) <= 1e-12 * la * lb * lc, 0.0, np.arctan2(det, den))
        out[start : start + chunk] = ang.sum(axis=1) / (2.0 * np.pi)
    return out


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
