"""How much of a path runs along the map edge: the measure behind the boundary fence's target.

The fence itself is part of the obstacle term (:meth:`skyroute.core.cost.CostModel.boundary_ramp`) and
of the NLP objective (:mod:`skyroute.refine.model`); this module only measures its effect.
"""

from __future__ import annotations

import numpy as np

from .scenario import Scenario


def length_near_boundary(scenario: Scenario, path: np.ndarray, within: float) -> tuple[float, float]:
    """``(metres of path within `within` m of a side wall, total length m)``, exactly.

    Along a segment the distance to each side wall is linear in the arc length, so the part closer than
    ``within`` to some wall is a union of at most four intervals, measured in closed form (3D segments
    count their full length, climb included; the floor and ceiling are not walls).
    """
    p = np.atleast_2d(np.asarray(path, float))
    if len(p) < 2:
        return 0.0, 0.0
    a, b = p[:-1], p[1:]
    length = np.linalg.norm(b - a, axis=1)
    lo, hi = scenario.bounds.lo[:2], scenario.bounds.hi[:2]
    # Distances to the walls x_lo, y_lo, x_hi, y_hi at both ends: (m, 4) each.
    da = np.hstack([a[:, :2] - lo, hi - a[:, :2]])
    db = np.hstack([b[:, :2] - lo, hi - b[:, :2]])
    slope = db - da
    with np.errstate(divide="ignore", invalid="ignore"):
        cross = np.where(slope != 0, (within - da) / slope, np.nan)  # where d_w(t) = within
    # Interval of t in [0, 1] with d_w(t) < within, per wall.
    t0 = np.where(slope > 0, 0.0, np.where(slope < 0, cross, 0.0))
    t1 = np.where(slope > 0, cross, np.where(slope < 0, 1.0, 1.0))
    flat_in = (slope == 0) & (da < within)
    flat_out = (slope == 0) & ~(da < within)
    t0 = np.where(flat_in, 0.0, np.where(flat_out, 1.0, t0))
    t1 = np.where(flat_in, 1.0, np.where(flat_out, 0.0, t1))
    t0, t1 = np.clip(t0, 0.0, 1.0), np.clip(t1, 0.0, 1.0)
    near = np.array([_union_length(s, e) for s, e in zip(t0, t1, strict=True)])
    return float(np.sum(near * length)), float(np.sum(length))


def share_near_boundary(scenario: Scenario, path: np.ndarray, within: float = 0.5) -> float:
    """Fraction (0..1) of the path's length within ``within`` m of a side wall of the bounds."""
    near, total = length_near_boundary(scenario, path, within)
    return near / total if total > 0 else 0.0


def _union_length(starts: np.ndarray, ends: np.ndarray) -> float:
    """Total length of the union of intervals [starts_k, ends_k] (empty where end <= start)."""
    keep = ends > starts
    s, e = starts[keep], ends[keep]
    if s.size == 0:
        return 0.0
    order = np.argsort(s)
    total, cur_s, cur_e = 0.0, s[order[0]], e[order[0]]
    for k in order[1:]:
        if s[k] > cur_e:
            total += cur_e - cur_s
            cur_s, cur_e = s[k], e[k]
        else:
            cur_e = max(cur_e, e[k])
    return float(total + cur_e - cur_s)
