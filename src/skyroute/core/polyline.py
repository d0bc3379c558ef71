"""Measures of polylines (n, d) in metres: arc length and length."""

from __future__ import annotations

import numpy as np


def arc_length(path) -> np.ndarray:
    """Cumulative length (m) along a polyline (n, d): 0 at the first point, (n,)."""
    p = np.asarray(path, float)
    if len(p) < 2:
        return np.zeros(len(p))
    return np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))]


def path_length(path) -> float:
    """Length (m) of a polyline (n, d); 0 for fewer than two points."""
    return float(arc_length(path)[-1]) if len(path) > 1 else 0.0
