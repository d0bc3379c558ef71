"""The ground at its own resolution: exact altitude-above-ground ranges along segments, and bounds over boxes.

A heightmap is bilinear in each cell (``Terrain.height``). Along a straight segment ``p(t) = a + t (b - a)``
the cell changes only where the segment crosses a grid line; between two crossings both cell coordinates
are linear in ``t``, so the height is a quadratic in ``t`` and so is the altitude above ground
``z(t) - h(t)``. Splitting every segment at its grid-line crossings therefore gives the exact minimum and
maximum altitude above ground, with no sampling at all.

Gaussian hills have no such closed form. On a piece ``[t0, t1]`` a function with ``|f''| <= M`` lies within
``M (t - t0)(t1 - t) / 2`` of its chord, which bounds the piece from below (above); the pieces whose bound
could still hold the extreme are bisected until it is known to ``tol`` (branch and bound). ``M`` comes from
each hill's second derivative along the segment's line, bounded over the piece. The bound returned is
conservative: never above the true minimum (below the true maximum), and at most ``tol`` from it.

With a vehicle of radius ``r``, a point whose vertical gap ``g`` above ground satisfies
``g >= r sqrt(1 + L^2)``, ``L`` a bound on the ground's slope within ``r`` horizontally, is at least ``r``
from the ground: :func:`segment_clearance` uses that test, per piece, with the slope bounded per cell.
"""

from __future__ import annotations

import math

import numpy as np

from .identity_cache import IdentityCache
from .terrain import Terrain

_SQRT3 = math.sqrt(3.0)
_MAX_BISECTIONS = 40


_CACHE = IdentityCache()


def cell_size(terrain: Terrain) -> float:
    """Horizontal length (m) below which the ground has no detail: the heightmap's smallest cell, and
    a quarter of the narrowest hill's sigma."""
    sizes = []
    if terrain.grid is not None:
        x, y, _ = terrain.grid
        sizes += [float(np.min(np.diff(x))), float(np.min(np.diff(y)))]
    sizes += [0.25 * h.sigma for h in terrain.hills]
    return min(sizes)


# ---- per-cell data of a heightmap ----------------------------------------------------------------


def _cell_slopes(terrain: Terrain) -> np.ndarray:
    """(ny-1, nx-1) largest gradient norm of each bilinear cell (at a corner: |grad|^2 is convex there)."""
    def build():
        x, y, z = terrain.grid
        hx, hy = np.diff(x)[None, :], np.diff(y)[:, None]
        z00, z10, z01, z11 = z[:-1, :-1], z[:-1, 1:], z[1:, :-1], z[1:, 1:]
        w = z00 - z10 - z01 + z11
        best = np.zeros_like(z00)
        for u in (0.0, 1.0):
            for v in (0.0, 1.0):
                gx = ((z10 - z00) + w * v) / hx
                gy = ((z01 - z00) + w * u) / hy
                best = np.maximum(best, np.hypot(gx, gy))
        return best
    return _CACHE.get(terrain, "slopes", build)


def _dilated_slopes(terrain: Terrain, radius: float) -> np.ndarray:
    """Cell slopes maximised over every cell within ``radius`` (m) horizontally (a conservative square)."""
    def build():
        from scipy.ndimage import maximum_filter

        x, y, _ = terrain.grid
        kx = int(math.ceil(radius / float(np.min(np.diff(x))))) if radius > 0 else 0
        ky = int(math.ceil(radius / float(np.min(np.diff(y))))) if radius > 0 else 0
        return maximum_filter(_cell_slopes(terrain), size=(2 * ky + 1, 2 * kx + 1), mode="nearest")
    return _CACHE.get(terrain, ("dilated", float(radius)), build)


def _cell_index(axis: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Cell of coordinate ``v``, clamped to the edge cells (beyond the grid the edge cell extends linearly)."""
    return np.clip(np.searchsorted(axis, v, side="right") - 1, 0, len(axis) - 2)


# ---- pieces: segments split at grid lines (and, with hills, at a spacing below their sigma) -------


def _crossings(axis: np.ndarray, pa: np.ndarray, pb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(segment index, t) of every crossing of an interior grid line ``axis[1:-1]`` by pa[k] -> pb[k]."""
    inner = axis[1:-1]
    ia, ib = np.searchsorted(inner, pa), np.searchsorted(inner, pb)
    lo, hi = np.minimum(ia, ib), np.maximum(ia, ib)
    count = hi - lo
    seg = np.repeat(np.arange(len(pa)), count)
    if seg.size == 0:
        return seg, np.zeros(0)
    offset = np.arange(seg.size) - np.repeat(np.cumsum(count) - count, count)
    line = inner[lo[seg] + offset]
    t = (line - pa[seg]) / (pb[seg] - pa[seg])
    return seg, np.clip(t, 0.0, 1.0)


def _pieces(terrain: Terrain, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(segment, t0, t1) of the pieces of every segment a[k]-b[k] on which the ground is one quadratic."""
    n = len(a)
    segs, ts = [np.arange(n), np.arange(n)], [np.zeros(n), np.ones(n)]
    if terrain.grid is not None:
        x, y, _ = terrain.grid
        for axis, k in ((x, 0), (y, 1)):
            s, t = _crossings(axis, a[:, k], b[:, k])
            segs.append(s)
            ts.append(t)
    if terrain.hills:  # start the branch and bound from pieces no longer than a quarter sigma
        length = np.linalg.norm(b[:, :2] - a[:, :2], axis=1)
        m = np.ceil(length / (0.25 * min(h.sigma for h in terrain.hills))).astype(int)
        m = np.minimum(m, 10_000)
        s = np.repeat(np.arange(n), np.maximum(m - 1, 0))
        if s.size:
            j = np.arange(s.size) - np.repeat(np.cumsum(np.maximum(m - 1, 0)) - np.maximum(m - 1, 0), np.maximum(m - 1, 0))
            segs.append(s)
            ts.append((j + 1) / m[s])
    seg, t = np.concatenate(segs), np.concatenate(ts)
    order = np.lexsort((t, seg))
    seg, t = seg[order], t[order]
    same = seg[1:] == seg[:-1]
    keep = same & (t[1:] > t[:-1])
    seg_p, t0, t1 = seg[:-1][keep], t[:-1][keep], t[1:][keep]
    degenerate = np.setdiff1d(np.arange(n), seg_p)  # zero-length segments: one point piece
    if degenerate.size:
        seg_p, t0, t1 = np.r_[seg_p, degenerate], np.r_[t0, np.zeros(degenerate.size)], np.r_[t1, np.zeros(degenerate.size)]
    return seg_p, t0, t1


def _gap_quadratic(terrain: Terrain, a, b, seg, t0, t1) -> np.ndarray:
    """(P, 3) coefficients ``c0 + c1 t + c2 t^2`` of ``z(t) - base - heightmap(t)`` on each piece."""
    da = a[seg]
    d = b[seg] - da
    c = np.zeros((len(seg), 3))
    c[:, 0] = da[:, 2] - terrain.base
    c[:, 1] = d[:, 2]
    if terrain.grid is None:
        return c
    x, y, z = terrain.grid
    tm = 0.5 * (t0 + t1)
    ix = _cell_index(x, da[:, 0] + tm * d[:, 0])
    iy = _cell_index(y, da[:, 1] + tm * d[:, 1])
    hx, hy = x[ix + 1] - x[ix], y[iy + 1] - y[iy]
    u0, u1 = (da[:, 0] - x[ix]) / hx, d[:, 0] / hx
    v0, v1 = (da[:, 1] - y[iy]) / hy, d[:, 1] / hy
    z00, z10, z01, z11 = z[iy, ix], z[iy, ix + 1], z[iy + 1, ix], z[iy + 1, ix + 1]
    w = z00 - z10 - z01 + z11
    ex, ey = z10 - z00, z01 - z00
    c[:, 0] -= z00 + ex * u0 + ey * v0 + w * u0 * v0
    c[:, 1] -= ex * u1 + ey * v1 + w * (u0 * v1 + u1 * v0)
    c[:, 2] -= w * u1 * v1
    return c


def _hill_values(terrain: Terrain, p: np.ndarray) -> np.ndarray:
    h = np.zeros(len(p))
    for hill in terrain.hills:
        r2 = np.sum((p[:, :2] - np.asarray(hill.center)) ** 2, axis=1)
        h += hill.height * np.exp(-0.5 * r2 / hill.sigma**2)
    return h


def _psi_sup(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """sup of ``|y^2 - 1| exp(-y^2 / 2)`` over ``[lo, hi]`` (y >= 0): ends, and its critical point sqrt(3)."""
    def psi(y):
        return np.abs(y * y - 1.0) * np.exp(-0.5 * y * y)
    out = np.maximum(psi(lo), psi(hi))
    return np.where((lo <= _SQRT3) & (hi >= _SQRT3), np.maximum(out, psi(_SQRT3)), out)


def _hill_curvature(terrain: Terrain, a, b, seg, t0, t1) -> np.ndarray:
    """Bound on ``|d^2/dt^2|`` of the hills' height over each piece (t the segment parameter)."""
    da = a[seg][:, :2]
    d = b[seg][:, :2] - da
    lh = np.linalg.norm(d, axis=1)
    e = d / np.maximum(lh, 1e-300)[:, None]
    out = np.zeros(len(seg))
    for hill in terrain.hills:
        rel = np.asarray(hill.center) - da
        s0 = np.einsum("ij,ij->i", rel, e)
        off2 = np.maximum(np.einsum("ij,ij->i", rel, rel) - s0**2, 0.0)
        s_lo, s_hi = t0 * lh - s0, t1 * lh - s0
        y_lo = np.where((s_lo <= 0) & (s_hi >= 0), 0.0, np.minimum(np.abs(s_lo), np.abs(s_hi))) / hill.sigma
        y_hi = np.maximum(np.abs(s_lo), np.abs(s_hi)) / hill.sigma
        out += abs(hill.height) / hill.sigma**2 * np.exp(-0.5 * off2 / hill.sigma**2) * _psi_sup(y_lo, y_hi)
    return out * lh**2


def _hill_slope(terrain: Terrain, a, b, seg, t0, t1, radius: float) -> np.ndarray:
    """Bound on the hills' horizontal slope within ``radius`` (m) of each piece."""
    pa = a[seg][:, :2] + t0[:, None] * (b[seg][:, :2] - a[seg][:, :2])
    pb = a[seg][:, :2] + t1[:, None] * (b[seg][:, :2] - a[seg][:, :2])
    out = np.zeros(len(seg))
    for hill in terrain.hills:
        c = np.asarray(hill.center)
        ab = pb - pa
        w = np.clip(np.einsum("ij,ij->i", c - pa, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300), 0.0, 1.0)
        near = np.linalg.norm(pa + w[:, None] * ab - c, axis=1)
        far = np.maximum(np.linalg.norm(pa - c, axis=1), np.linalg.norm(pb - c, axis=1))
        lo, hi = np.maximum(near - radius, 0.0) / hill.sigma, (far + radius) / hill.sigma

        def phi(x):
            return x * np.exp(-0.5 * x * x)
        sup = np.where((lo <= 1.0) & (hi >= 1.0), math.exp(-0.5), np.maximum(phi(lo), phi(hi)))
        out += abs(hill.height) / hill.sigma * sup
    return out


def _minimise(terrain: Terrain, a, b, sign: float, offset_fn, tol: float) -> np.ndarray:
    """Lower bound, within ``tol``, of ``min_t sign * (z - h)(t) - offset`` per segment (branch and bound)."""
    seg, t0, t1 = _pieces(terrain, a, b)
    off = offset_fn(seg, t0, t1)
    result = np.full(len(a), np.inf)
    best = np.full(len(a), np.inf)
    for it in range(_MAX_BISECTIONS):
        q = sign * _gap_quadratic(terrain, a, b, seg, t0, t1)
        f0, f1 = _evaluate(terrain, a, b, seg, t0, q, sign), _evaluate(terrain, a, b, seg, t1, q, sign)
        lower, t_at = _piece_lower(terrain, a, b, seg, t0, t1, q, f0, f1, sign)
        f_at = _evaluate(terrain, a, b, seg, t_at, q, sign)
        np.minimum.at(best, seg, np.minimum(np.minimum(f0, f1), f_at) - off)
        lower = lower - off
        # A piece whose bound cannot beat the best value found by more than tol is settled.
        done = (lower >= best[seg] - tol) | (it == _MAX_BISECTIONS - 1)
        np.minimum.at(result, seg[done], lower[done])
        if done.all():
            break
        seg, t0, t1, off = seg[~done], t0[~done], t1[~done], off[~done]
        mid = 0.5 * (t0 + t1)
        seg, t0, t1, off = np.r_[seg, seg], np.r_[t0, mid], np.r_[mid, t1], np.r_[off, off]
    return result


def _evaluate(terrain, a, b, seg, t, q, sign):
    """``sign * (z - h)`` at parameter ``t`` of each piece (quadratic part plus the hills)."""
    v = q[:, 0] + q[:, 1] * t + q[:, 2] * t * t
    if terrain.hills:
        p = a[seg] + t[:, None] * (b[seg] - a[seg])
        v = v - sign * _hill_values(terrain, p)
    return v


def _piece_lower(terrain, a, b, seg, t0, t1, q, f0, f1, sign):
    """Lower bound of ``sign * (z - h)`` on each piece, and where the bounding quadratic is least."""
    c0, c1, c2 = q[:, 0].copy(), q[:, 1].copy(), q[:, 2].copy()
    if terrain.hills:
        # f = q - sign * g; sign * g <= chord + M (t - t0)(t1 - t) / 2, so f >= q - chord - M (t - t0)(t1 - t) / 2.
        m = _hill_curvature(terrain, a, b, seg, t0, t1)
        dt = np.maximum(t1 - t0, 1e-300)
        g0 = q[:, 0] + q[:, 1] * t0 + q[:, 2] * t0**2 - f0
        g1 = q[:, 0] + q[:, 1] * t1 + q[:, 2] * t1**2 - f1
        slope = (g1 - g0) / dt
        c0 -= g0 - slope * t0 - 0.5 * m * t0 * t1
        c1 -= slope + 0.5 * m * (t0 + t1)
        c2 += 0.5 * m
    convex = c2 > 0
    vertex = t0.copy()
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        vertex[convex] = -c1[convex] / (2.0 * c2[convex])
    vertex = np.where(np.isfinite(vertex), vertex, t0)  # a vanishing c2: the ends decide
    cand = np.stack([t0, t1, np.clip(vertex, t0, t1)])
    vals = c0 + c1 * cand + c2 * cand**2
    k = np.argmin(vals, axis=0)
    return vals[k, np.arange(len(seg))], cand[k, np.arange(len(seg))]


def _points(a, b):
    a, b = np.atleast_2d(np.asarray(a, float)), np.atleast_2d(np.asarray(b, float))
    if a.shape[1] != 3 or b.shape != a.shape:
        raise ValueError(f"segments need matching (n, 3) endpoints, got {a.shape} and {b.shape}")
    return a, b


def segment_agl_range(terrain: Terrain, a: np.ndarray, b: np.ndarray, tol: float = 1e-4) -> tuple[np.ndarray, np.ndarray]:
    """Exact minimum and maximum altitude above ground (m) along each segment a[k]-b[k] (n, 3).

    Heightmaps are exact; hills are bounded to ``tol`` m, conservatively (the minimum is never
    overstated, the maximum never understated).
    """
    a, b = _points(a, b)
    zero = lambda seg, t0, t1: np.zeros(len(seg))  # noqa: E731
    return _minimise(terrain, a, b, 1.0, zero, tol), -_minimise(terrain, a, b, -1.0, zero, tol)


def segment_clearance(terrain: Terrain, a: np.ndarray, b: np.ndarray, radius: float, tol: float = 1e-4) -> np.ndarray:
    """Lower bound (m) of ``gap - radius sqrt(1 + L^2)`` along each segment: >= 0 means a ball of
    ``radius`` (m) moving along it stays off the ground (``L`` bounds the slope within ``radius``)."""
    a, b = _points(a, b)
    if radius <= 0:
        return _minimise(terrain, a, b, 1.0, lambda seg, t0, t1: np.zeros(len(seg)), tol)

    def offset(seg, t0, t1):
        slope = np.zeros(len(seg))
        if terrain.grid is not None:
            x, y, _ = terrain.grid
            tm = 0.5 * (t0 + t1)
            p = a[seg] + tm[:, None] * (b[seg] - a[seg])
            slope += _dilated_slopes(terrain, radius)[_cell_index(y, p[:, 1]), _cell_index(x, p[:, 0])]
        if terrain.hills:
            slope += _hill_slope(terrain, a, b, seg, t0, t1, radius)
        return radius * np.sqrt(1.0 + slope**2)
    return _minimise(terrain, a, b, 1.0, offset, tol)


def box_height_range(terrain: Terrain, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Lowest and highest ground (m) over each horizontal box ``lo[k]..hi[k]`` (n, 2), conservatively.

    Boxes must lie over the heightmap (the scenario's bounds do): beyond it the edge cells extend
    linearly, past their corner values.

    A bilinear cell's extremes are at its corners, a hill's at the box point nearest to (farthest from)
    its centre; the hills' bounds add up.
    """
    lo, hi = np.atleast_2d(np.asarray(lo, float)), np.atleast_2d(np.asarray(hi, float))
    hmin = np.full(len(lo), terrain.base)
    hmax = hmin.copy()
    if terrain.grid is not None:
        x, y, z = terrain.grid
        ix0, ix1 = _cell_index(x, lo[:, 0]), _cell_index(x, hi[:, 0]) + 1
        iy0, iy1 = _cell_index(y, lo[:, 1]), _cell_index(y, hi[:, 1]) + 1
        for k in range(len(lo)):
            block = z[iy0[k] : iy1[k] + 1, ix0[k] : ix1[k] + 1]
            hmin[k] += block.min()
            hmax[k] += block.max()
    for hill in terrain.hills:
        c = np.asarray(hill.center)
        near = np.linalg.norm(np.clip(c, lo, hi) - c, axis=1)
        far = np.linalg.norm(np.maximum(np.abs(lo - c), np.abs(hi - c)), axis=1)
        top, bottom = (hill.height * np.exp(-0.5 * (r / hill.sigma) ** 2) for r in (near, far))
        hmax += np.maximum(top, bottom)
        hmin += np.minimum(top, bottom)
    return hmin, hmax


def box_slope(terrain: Terrain, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Bound on the ground's slope (rise per metre) over each horizontal box (n, 2)."""
    lo, hi = np.atleast_2d(np.asarray(lo, float)), np.atleast_2d(np.asarray(hi, float))
    out = np.zeros(len(lo))
    if terrain.grid is not None:
        x, y, _ = terrain.grid
        g = _cell_slopes(terrain)
        ix0, ix1 = _cell_index(x, lo[:, 0]), _cell_index(x, hi[:, 0])
        iy0, iy1 = _cell_index(y, lo[:, 1]), _cell_index(y, hi[:, 1])
        for k in range(len(lo)):
            out[k] += g[iy0[k] : iy1[k] + 1, ix0[k] : ix1[k] + 1].max()
    for hill in terrain.hills:
        c = np.asarray(hill.center)
        near = np.linalg.norm(np.clip(c, lo, hi) - c, axis=1) / hill.sigma
        far = np.linalg.norm(np.maximum(np.abs(lo - c), np.abs(hi - c)), axis=1) / hill.sigma

        def phi(v):
            return v * np.exp(-0.5 * v * v)
        out += abs(hill.height) / hill.sigma * np.where((near <= 1) & (far >= 1), math.exp(-0.5), np.maximum(phi(near), phi(far)))
    return out


def profile(terrain: Terrain, path: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Ground under ``path`` (N, >=2) at every grid-line crossing and every half :func:`cell_size`:
    returns ``(distance along the path (m), points on the path (M, dim), ground height (m) below them)``."""
    p = np.asarray(path, float)
    seg = np.diff(p, axis=0)
    ls = np.linalg.norm(seg, axis=1)
    step = cell_size(terrain)
    pts, along = [p[:1]], [np.zeros(1)]
    s0 = 0.0
    for k in range(len(seg)):
        m = max(1, int(math.ceil(np.linalg.norm(seg[k, :2]) / (0.5 * step))))
        t = np.arange(1, m + 1) / m
        if terrain.grid is not None:
            x, y, _ = terrain.grid
            for axis, j in ((x, 0), (y, 1)):
                _, tc = _crossings(axis, p[k : k + 1, j], p[k + 1 : k + 2, j])
                t = np.r_[t, tc]
        t = np.unique(t)
        pts.append(p[k] + t[:, None] * seg[k])
        along.append(s0 + t * ls[k])
        s0 += ls[k]
    q = np.vstack(pts)
    return np.concatenate(along), q, terrain.height(q)
