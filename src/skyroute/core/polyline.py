"""Measures of polylines and directions: arc length, course, turn and climb angles.

The one place these are computed, for the cost model, the planners, verification, flight and figures.
Courses are clockwise from north (+y) towards east (+x), as in a scenario's ``course_deg`` fields;
turns are horizontal heading changes; climbs are flight-path angles, positive up. Points and
vectors are (n, d) arrays in metres, d = 2 or 3.
"""

from __future__ import annotations

import math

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


def dedupe(path) -> np.ndarray:
    """Drop consecutive repeated waypoints (zero-length segments carry no heading)."""
    p = np.asarray(path, float)
    if len(p) < 2:
        return p
    keep = np.r_[True, np.linalg.norm(np.diff(p, axis=0), axis=1) > 1e-12]
    return p[keep]


# ---- courses ---------------------------------------------------------------------------------------


def course_of(u: np.ndarray) -> float:
    """Course (rad, clockwise from north) of one direction's horizontal part."""
    return math.atan2(float(u[0]), float(u[1]))


def course_deg_of(u: np.ndarray) -> float:
    """Course (deg clockwise from north, in [0, 360)) of one direction."""
    return math.degrees(course_of(u)) % 360.0


def course_rad(vectors: np.ndarray) -> np.ndarray:
    """Course (rad clockwise from north, in (-pi, pi]) of horizontal vectors (n, >=2)."""
    v = np.atleast_2d(vectors)
    return np.arctan2(v[:, 0], v[:, 1])


def course_deg(vectors: np.ndarray) -> np.ndarray:
    """Course (deg clockwise from north, in [0, 360)) of horizontal vectors (n, >=2)."""
    return np.degrees(course_rad(vectors)) % 360.0


def direction_of(course: float, climb: float, dim: int) -> np.ndarray:
    """Unit direction (dim,) of a course and a climb angle (rad); the climb is ignored in 2D."""
    if dim == 2:
        return np.array([math.sin(course), math.cos(course)])
    return np.array([math.cos(climb) * math.sin(course), math.cos(climb) * math.cos(course), math.sin(climb)])


def wrap_angle(a: float) -> float:
    """An angle (rad) wrapped into [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def angle_diff_deg(a, b) -> np.ndarray:
    """Unsigned difference of two courses (deg), in [0, 180]."""
    return np.abs((np.asarray(a, float) - np.asarray(b, float) + 180.0) % 360.0 - 180.0)


# ---- turns -----------------------------------------------------------------------------------------


def turn_between(u: np.ndarray, v: np.ndarray) -> float:
    """Horizontal heading change (rad) from one direction ``u`` to another ``v``."""
    return abs(wrap_angle(course_of(v) - course_of(u)))


def angle_between(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Unsigned angle (rad) between rows of 2D vectors u and v; 0 where either is (near) zero."""
    nu = np.sqrt(u[:, 0] * u[:, 0] + u[:, 1] * u[:, 1])
    nv = np.sqrt(v[:, 0] * v[:, 0] + v[:, 1] * v[:, 1])
    ok = (nu > 1e-12) & (nv > 1e-12)
    cross = u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]
    dot = u[:, 0] * v[:, 0] + u[:, 1] * v[:, 1]
    ang = np.abs(np.arctan2(cross, dot))
    return np.where(ok, ang, 0.0)


def turn_angles_deg(path: np.ndarray) -> np.ndarray:
    """Horizontal heading change (deg) at each interior waypoint, skipping zero-length horizontal segments."""
    h = np.diff(np.asarray(path, float)[:, :2], axis=0)
    h = h[np.linalg.norm(h, axis=1) > 1e-12]
    if len(h) < 2:
        return np.zeros(0)
    return np.degrees(angle_between(h[:-1], h[1:]))


# ---- climbs ----------------------------------------------------------------------------------------


def climb_of(u: np.ndarray) -> float:
    """Flight-path angle (rad, positive up) of one 3D direction."""
    return math.atan2(float(u[2]), float(np.linalg.norm(u[:2])))


def climb_angles(segments: np.ndarray) -> np.ndarray:
    """Flight-path angle (rad, positive up) of 3D segment vectors (m, 3)."""
    return np.arctan2(segments[:, 2], np.sqrt(segments[:, 0] * segments[:, 0] + segments[:, 1] * segments[:, 1]))


def climb_angles_deg(path: np.ndarray) -> np.ndarray:
    """Flight-path angle (deg, positive up) of each segment of a polyline; zeros in 2D."""
    d = np.diff(np.asarray(path, float), axis=0)
    if d.shape[1] < 3:
        return np.zeros(len(d))
    return np.degrees(climb_angles(d))
