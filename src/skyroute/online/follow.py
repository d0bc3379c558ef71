"""Making a replanned reference flyable: turn-limited pure pursuit, then a merge onto the global trajectory.

A local planner's detour (APF+Bug2 steps) or a coarse window plan turns as sharply as it likes. The
vehicle may not: its heading changes by at most ``max_turn_deg`` per waypoint (and, in 3D, its climb
and dive angles are bounded). ``pursue`` flies the reference as a vehicle would: it leaves the current
position along the current course, then each chord turns towards a point ``lookahead`` metres ahead
on the reference by at most the turn limit (pure pursuit, Coulter 1992). Once it runs along the global
trajectory part of the reference (within a small lateral error and heading error) it takes one chord
straight onto it and stops: that point is the rejoin point. Pursuit cuts corners by about a chord, which
is why the callers verify the result and retry with shorter chords.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core.polyline import climb_of, direction_of, wrap_angle
from ..core.polyline import course_of as course_of
from ..core.polyline import turn_between as turn_between


@dataclass(frozen=True)
class Polyline:
    """A polyline (n, dim) m with its cumulative arc length (n,) m."""

    points: np.ndarray
    arc: np.ndarray

    @classmethod
    def of(cls, points: np.ndarray) -> Polyline:
        p = np.asarray(points, float)
        keep = np.r_[True, np.linalg.norm(np.diff(p, axis=0), axis=1) > 1e-12] if len(p) > 1 else np.ones(len(p), bool)
        p = p[keep]
        return cls(p, np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])

    @property
    def length(self) -> float:
        return float(self.arc[-1])

    def _segment(self, s: float) -> int:
        """Index of the segment holding arc length ``s`` (the next one at a vertex)."""
        return int(np.clip(np.searchsorted(self.arc, s, side="right") - 1, 0, max(len(self.points) - 2, 0)))

    def at(self, s: float) -> np.ndarray:
        """Point (m) at arc length ``s`` (clamped to the ends)."""
        if len(self.points) == 1:
            return self.points[0].copy()
        s = float(np.clip(s, 0.0, self.length))
        j = self._segment(s)
        L = self.arc[j + 1] - self.arc[j]
        f = 0.0 if L <= 0 else (s - self.arc[j]) / L
        return self.points[j] + f * (self.points[j + 1] - self.points[j])

    def direction(self, s: float) -> np.ndarray:
        """Unit direction of the segment at arc length ``s`` (the next segment at a vertex)."""
        j = self._segment(min(max(s, 0.0), self.length))
        d = self.points[j + 1] - self.points[j]
        return d / np.linalg.norm(d)

    def project(self, p: np.ndarray, lo: float, hi: float) -> float:
        """Arc length (m) of the point nearest ``p`` among the points with arc length in [lo, hi]."""
        j0, j1 = self._segment(lo), self._segment(hi)
        idx = np.arange(j0, j1 + 1)
        a = self.points[idx]
        d = self.points[idx + 1] - a
        L = np.linalg.norm(d, axis=1)  # > 0: ``of`` drops repeated points
        f = np.clip(np.einsum("ij,ij->i", p - a, d) / L**2, 0.0, 1.0)
        f = np.clip(f, np.clip((lo - self.arc[idx]) / L, 0.0, 1.0), np.clip((hi - self.arc[idx]) / L, 0.0, 1.0))
        k = int(np.argmin(np.linalg.norm(a + f[:, None] * d - p, axis=1)))
        return float(self.arc[idx[k]] + f[k] * L[k])

    def after(self, s: float) -> np.ndarray:
        """The point at ``s`` followed by the vertices beyond it: the polyline's remainder from ``s``."""
        rest = self.points[self.arc > s + 1e-9]
        return np.vstack([self.at(s)[None, :], rest])


def pursue(reference: Polyline, start: np.ndarray, heading: np.ndarray, *, merge_from: float, chord: float,
           lookahead: float, max_turn_rad: float, max_climb_rad: float = math.pi / 2,
           max_dive_rad: float = math.pi / 2, max_steps: int = 10_000) -> tuple[np.ndarray, float] | None:
    """Fly ``reference`` from ``start`` along unit ``heading`` with a bounded turn per waypoint.

    Parameters
    ----------
    reference : Polyline
        From ``start``; from arc length ``merge_from`` (m) on it is the global trajectory.
    start : (dim,) m
    heading : (dim,) unit vector, the current direction of flight (the first chord follows it exactly).
    chord : float
        Waypoint spacing (m).
    lookahead : float
        Pursuit distance (m) ahead of the nearest reference point.
    max_turn_rad : float
        Largest heading change per waypoint.
    max_climb_rad, max_dive_rad : float
        Flight-path angle limits (3D).
    max_steps : int
        Cap on waypoints.

    Returns
    -------
    (waypoints (k, dim) m, arc length on ``reference`` of the last waypoint) or None
        None when the pursuit did not merge within ``max_steps`` or could not end at the reference's end
        within the turn limit.
    """
    dim = len(start)
    p = np.asarray(start, float).copy()
    u = np.asarray(heading, float) / np.linalg.norm(heading)
    course = course_of(u)
    climb = math.asin(float(np.clip(u[2], -1, 1))) if dim == 3 else 0.0
    pts = [p.copy()]
    p = p + chord * u  # the first chord continues the current course: no turn where the piece starts
    pts.append(p.copy())
    s = 0.0
    tol_d = chord * math.tan(max_turn_rad / 4.0)
    end = reference.length
    for _ in range(max_steps):
        s = reference.project(p, max(0.0, s - chord), min(end, s + 2.0 * lookahead + 2.0 * chord))
        if end - s <= 1.5 * chord:  # the reference's end (the goal): one last chord onto it, if the turn allows
            v = reference.points[-1] - p
            n = float(np.linalg.norm(v))
            if n < 1e-9 or turn_between(u, v / n) <= max_turn_rad:
                if n >= 1e-9:
                    pts.append(reference.points[-1].copy())
                return np.asarray(pts), end
        if s >= merge_from:
            near = reference.at(s)
            d_ref = reference.direction(s)
            if np.linalg.norm(p - near) <= tol_d and turn_between(u, d_ref) <= 0.5 * max_turn_rad:
                s_m = min(s + chord, end)
                m = reference.at(s_m)
                v = m - p
                n = float(np.linalg.norm(v))
                if n > 1e-9 and turn_between(u, v / n) <= max_turn_rad and (
                        s_m >= end or turn_between(v / n, reference.direction(s_m)) <= max_turn_rad):
                    pts.append(m)
                    return np.asarray(pts), s_m
        target = reference.at(min(s + lookahead, end))
        d = target - p
        want = course_of(d) if np.linalg.norm(d[:2]) > 1e-12 else course
        course = course + float(np.clip(wrap_angle(want - course), -max_turn_rad, max_turn_rad))
        if dim == 3:
            climb = float(np.clip(climb_of(d), -max_dive_rad, max_climb_rad))
        u = direction_of(course, climb, dim)
        p = p + chord * u
        pts.append(p.copy())
    return None
