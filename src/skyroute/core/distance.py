"""Exact distance kernels under the shapes of ``geometry.py``: 2D segment and polygon distances, extrusion
of a planar distance into 3D, the ellipsoid's closest-point root, and signed distances to unions of shapes.

Everything here works on numpy arrays of points (n, d) in metres and on duck-typed shapes (``sdf``,
``aabb``, ``_cheap``); it imports nothing of skyroute.
"""

from __future__ import annotations

import math

import numpy as np

INF = math.inf


def segments_distance_2d(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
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


def extrude(d2: np.ndarray, z: np.ndarray, z_min: float, z_max: float) -> np.ndarray:
    """Exact SDF of a planar SDF ``d2`` extruded over ``[z_min, z_max]`` (either bound may be infinite)."""
    dz = np.maximum(z_min - z, z - z_max)
    outside = np.hypot(np.maximum(d2, 0.0), np.maximum(dz, 0.0))
    return np.minimum(np.maximum(d2, dz), 0.0) + outside


def boxes_sdf(lo: np.ndarray, hi: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Exact signed distance (m) from points (n, d) to the nearest of m axis-aligned boxes with corners
    ``lo``, ``hi`` (m, d; infinite bounds allowed), (n,)."""
    out2 = np.zeros((len(p), len(lo)))
    qmax = np.full_like(out2, -np.inf)
    for k in range(p.shape[1]):
        q = np.maximum(lo[None, :, k] - p[:, k, None], p[:, k, None] - hi[None, :, k])  # <= 0 inside along k
        np.maximum(qmax, q, out=qmax)
        qp = np.maximum(q, 0.0)
        out2 += qp * qp
    return (np.sqrt(out2) + np.minimum(qmax, 0.0)).min(axis=1)


def balls_sdf(centres: np.ndarray, radii: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Exact signed distance (m) from points (n, d) to the nearest of m balls (``centres`` (m, d), ``radii``
    (m,)), (n,); column arithmetic, like :func:`dist_to`."""
    acc = None
    for k in range(centres.shape[1]):
        d = p[:, k, None] - centres[None, :, k]
        acc = d * d if acc is None else acc + d * d
    return (np.sqrt(acc) - radii).min(axis=1)


def dist_to(p: np.ndarray, c) -> np.ndarray:
    """Row norms of ``p - c`` computed column by column (numpy's axis=1 reductions on (n, 2|3) arrays are
    an order of magnitude slower than column arithmetic)."""
    acc = None
    for k in range(len(c)):
        d = p[:, k] - c[k]
        acc = d * d if acc is None else acc + d * d
    return np.sqrt(acc)


def ellipsoid_sdf(x: np.ndarray, radii: np.ndarray, iterations: int = 90) -> np.ndarray:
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


def polygon_self_intersects(v: np.ndarray) -> bool:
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


def union_sdf(shapes, points: np.ndarray, cap: float | None = None, zlim=(-INF, INF), start: np.ndarray | None = None) -> np.ndarray:
    """Signed distance to the union of ``shapes`` (``+inf`` when there are none), or its minimum with
    ``start`` (n,) (another union's distances, e.g. the ground's).

    With ``cap``, values are exact below ``cap`` and only known to be >= ``cap`` above it: points
    farther than ``cap`` from a shape's bounding box skip its exact distance, which is what makes
    sampling long paths cheap in sparse worlds. Without it the result is exact; costly shapes (meshes,
    prisms) still skip the points whose distance to their bounding box, a lower bound on their own,
    is beyond the nearest distance the cheap shapes already gave.
    """
    p = np.asarray(points, dtype=float)
    out = np.full(len(p), INF) if start is None else np.array(start, dtype=float).reshape(len(p))
    dim = p.shape[1] if p.ndim == 2 else len(p)
    if cap is not None and p.ndim == 2 and len(shapes) >= _SWEEP_MIN_SHAPES and len(p) >= _SWEEP_MIN_POINTS:
        return _union_sdf_sweep(shapes, p, cap, zlim, out)
    batched, singles, costly = _grouped(shapes, dim) if p.ndim == 2 else ((), shapes, ())
    for s in singles:
        out = np.minimum(out, s.sdf(p))
    for size, batch in batched:
        # Shapes of one kind at once; in blocks of points so the (points, shapes) arrays stay small.
        step = max(1, _BATCH_ELEMENTS // size)
        for i in range(0, len(p), step):
            out[i : i + step] = np.minimum(out[i : i + step], batch(p[i : i + step]))
    for s in costly:
        lo, hi = s.aabb(dim, zlim)
        gap2 = np.zeros(len(p))
        for k in range(dim):
            g = np.maximum(0.0, np.maximum(lo[k] - p[:, k], p[:, k] - hi[k]))
            gap2 += g * g
        gap = np.sqrt(gap2)
        # Exact where it matters: inside the box (the shape may be deeper than another), or nearer than
        # both the current minimum and the cap. Elsewhere the box distance bounds the shape's.
        need = (gap == 0.0) | (gap < (out if cap is None else np.minimum(out, cap)))
        if need.all():
            out = np.minimum(out, s.sdf(p))
            continue
        if cap is not None:
            out = np.minimum(out, np.where(need, INF, np.maximum(gap, cap)))
        if need.any():
            out[need] = np.minimum(out[need], s.sdf(p[need]))
    return out


_BATCH_ELEMENTS = 1 << 18

_GROUPS: dict[tuple[int, int], tuple] = {}
_GROUPS_SIZE = 64


def _grouped(shapes, dim: int) -> tuple:
    """``shapes`` split for :func:`union_sdf`: ``(size, batch)`` per kind with several cheap shapes (their
    arrays stacked once), the other cheap shapes, the costly ones. Cached for tuples (a scenario's shape
    lists are, and are frozen): rebuilding this per call was most of a short call's time (the refinement's
    pruning makes a few hundred calls of a few dozen points each)."""
    key = (id(shapes), dim)
    hit = _GROUPS.get(key)
    if hit is not None and hit[0] is shapes:
        return hit[1]
    kinds: dict[type, list] = {}
    singles, costly = [], []
    for s in shapes:
        # Anything with an ``sdf`` may be passed (the terrain is); without a bounding box it is evaluated.
        if not getattr(s, "_cheap", True):
            costly.append(s)
        elif hasattr(s, "batch"):
            kinds.setdefault(type(s), []).append(s)
        else:
            singles.append(s)
    batched = []
    for kind, group in kinds.items():
        if len(group) == 1:
            singles.append(group[0])
        else:
            batched.append((len(group), kind.batch(group, dim)))
    groups = (tuple(batched), tuple(singles), tuple(costly))
    if isinstance(shapes, tuple):
        if len(_GROUPS) >= _GROUPS_SIZE:
            _GROUPS.pop(next(iter(_GROUPS)))
        _GROUPS[key] = (shapes, groups)  # holding the tuple keeps its id from being reused while cached
    return groups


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
