"""The ground as figures sample it: at the terrain's own resolution, never coarser.

A heightmap is sampled at its grid spacing; analytic hills at a tenth of the narrowest hill's sigma
(a Gaussian sampled that finely is within 0.2 % of its peak), so a 129 m peak is drawn at 129 m.
"""

from __future__ import annotations

import numpy as np

from ..core.polyline import arc_length


def ground_spacing(terrain, extent: float) -> float:
    """Sampling step (m) that resolves ``terrain``: its grid spacing, or sigma/10 of the narrowest hill.

    ``extent`` (m, the world's size) caps the step so that flat worlds still get a few samples.
    """
    steps = [extent / 8.0]
    grid = terrain.grid
    if grid is not None:
        x, y, _ = grid
        for axis in (x, y):
            if len(axis) > 1:
                steps.append(float(np.min(np.diff(axis))))
    steps += [hill.sigma / 10.0 for hill in terrain.hills]
    return max(min(steps), 1e-6)


def ground_grid(scenario, max_cells: int = 400) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Terrain heights on a regular grid over the bounds: ``(x (nx,), y (ny,), z (ny, nx))`` m, or None.

    The grid is the terrain's own resolution, coarsened only when it would exceed ``max_cells`` a side.
    """
    terrain = scenario.terrain
    if terrain is None:
        return None
    lo, hi = scenario.bounds.lo, scenario.bounds.hi
    step = ground_spacing(terrain, float(np.max(hi[:2] - lo[:2])))
    n = [int(min(max_cells, np.ceil((hi[k] - lo[k]) / step))) + 1 for k in (0, 1)]
    x, y = np.linspace(lo[0], hi[0], n[0]), np.linspace(lo[1], hi[1], n[1])
    gx, gy = np.meshgrid(x, y)
    z = terrain.height(np.column_stack([gx.ravel(), gy.ravel()])).reshape(gx.shape)
    return x, y, z


def along_path(scenario, waypoints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Points densified along the polyline ``waypoints`` at the terrain's resolution.

    Returns ``(s (n,), xyz (n, d))``: horizontal distance along the path (m), so that a slope drawn
    against it is the tangent of a climb angle, and the points; every waypoint is kept.
    """
    w = np.asarray(waypoints, float)
    if len(w) < 2:
        return arc_length(w[:, :2]), w
    s_w = arc_length(w[:, :2])
    lo, hi = scenario.bounds.lo, scenario.bounds.hi
    extent = float(np.max(hi[:2] - lo[:2]))
    step = ground_spacing(scenario.terrain, extent) if scenario.terrain is not None else extent / 200.0
    flat = np.linalg.norm(np.diff(w[:, :2], axis=0), axis=1)
    pieces_s, pieces_p = [], []
    for k in range(len(w) - 1):
        m = max(1, int(np.ceil(flat[k] / step)))
        t = np.linspace(0.0, 1.0, m, endpoint=False)
        pieces_p.append(w[k] + t[:, None] * (w[k + 1] - w[k]))
        pieces_s.append(s_w[k] + t * (s_w[k + 1] - s_w[k]))
    pieces_p.append(w[-1:])
    pieces_s.append(s_w[-1:])
    return np.concatenate(pieces_s), np.vstack(pieces_p)
