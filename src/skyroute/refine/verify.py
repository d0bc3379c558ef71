"""Independent verification of a trajectory against every hard constraint of its scenario.

Nothing here uses the optimiser's model: collisions are decided by python-fcl swept-capsule checks of
every segment (continuous, not sampled), the ground by the exact altitude above it along each segment
(:mod:`skyroute.core.ground`: a heightmap at its own cells, hills bounded analytically), the reported
clearance by the exact numpy signed distances, angles by direct geometry. ``refine`` only marks a trajectory SUCCESS when
:func:`verify` says ``ok``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..core import ground
from ..core.collision import CollisionWorld
from ..core.params import Interval, check_option
from ..core.polyline import angle_between
from ..core.polyline import angle_diff_deg as angle_diff_deg
from ..core.polyline import climb_angles_deg as climb_angles_deg
from ..core.polyline import course_deg as course_deg
from ..core.polyline import turn_angles_deg as turn_angles_deg
from ..core.scenario import Scenario

_MAX_CLEARANCE_SAMPLES = 6000  # cap on the analytic samples behind the reported min_clearance


@dataclass(frozen=True)
class Tolerances:
    """How far past a limit a trajectory may go and still pass.

    Attributes
    ----------
    angle_deg : float
        Slack on turn, climb and dive limits and on the start and terminal courses (deg).
    altitude_m : float
        Slack on the altitude band (m).
    endpoint_m : float
        Largest distance of the first/last waypoint from the scenario's start/goal (m).
    radius_rel : float
        Relative slack on the minimum turn radius.

    Collisions have no slack: any contact of a swept capsule (vehicle radius) with a shape fails.
    """

    angle_deg: float = 0.01
    altitude_m: float = 1e-3
    endpoint_m: float = 1e-6
    radius_rel: float = 1e-3

    def __post_init__(self) -> None:
        for name in ("angle_deg", "altitude_m", "endpoint_m", "radius_rel"):
            check_option("Tolerances", name, getattr(self, name), Interval(float, 0, None, "left", finite=True))


@dataclass(frozen=True)
class Verification:
    """Result of :func:`verify`. Angles in degrees, lengths in metres; ``None`` where not applicable.

    Attributes
    ----------
    ok : bool
        True when every check passed (``failures`` is empty).
    failures : tuple of str
        One message per failed check, naming the limit, the measured value and where.
    collision_free : bool
        Every segment's capsule (vehicle radius) is clear of obstacles, no-fly zones and terrain (FCL).
    colliding_segments : tuple of (segment index, shape label)
    min_clearance : float
        Smallest exact signed distance from the vehicle's surface to any obstacle or no-fly zone,
        over waypoints and dense samples of the segments (m; ``inf`` in an empty world); at most 0
        when a segment collides. Reported, not judged: collisions are decided by FCL.
    max_turn_deg : float
        Largest horizontal heading change at an interior waypoint.
    max_climb_deg, max_dive_deg : float
        Steepest climbing and diving segment (0 in 2D).
    terminal_error_deg : float or None
        Deviation of the final course from ``goal.attack_course_deg``.
    start_course_error_deg : float or None
        Deviation of the first course from ``start.course_deg``.
    altitude_min_m, altitude_max_m : float or None
        Exact altitude range (AGL) along the whole path (3D only): between grid lines a heightmap is
        one quadratic along a segment, hills are bounded to 1e-4 m (conservatively).
    min_turn_radius_m : float
        Smallest radius implied by spacing and turn, ``min(l_prev, l_next) / (2 sin(theta / 2))`` (m).
    in_bounds : bool
        Every waypoint lies inside the scenario's bounds.
    turn_radius_limit_m : float
        The vehicle's smallest admissible radius, ``max(min_turn_radius, v^2 / (g tan(max_bank_deg)))`` (m).
    climb_limit_deg : float
        The climb limit checked: ``max_climb_deg``, or ``asin(max_climb_rate / speed)`` when steeper.
    """

    ok: bool
    failures: tuple[str, ...]
    collision_free: bool
    colliding_segments: tuple[tuple[int, str], ...]
    min_clearance: float
    max_turn_deg: float
    max_climb_deg: float
    max_dive_deg: float
    terminal_error_deg: float | None
    start_course_error_deg: float | None
    altitude_min_m: float | None
    altitude_max_m: float | None
    min_turn_radius_m: float
    in_bounds: bool
    tolerances: Tolerances = field(default_factory=Tolerances)
    turn_radius_limit_m: float = 0.0
    climb_limit_deg: float = 90.0

    def __bool__(self) -> bool:
        return self.ok

    def to_dict(self) -> dict:
        """The ``verification`` block of ``trajectory.json`` (non-finite numbers become ``None``)."""

        def num(x):
            return None if x is None or not math.isfinite(x) else float(x)

        return {
            "ok": self.ok,
            "failures": list(self.failures),
            "collision_free": self.collision_free,
            "colliding_segments": [[i, label] for i, label in self.colliding_segments],
            "min_clearance": num(self.min_clearance),
            "max_turn_deg": num(self.max_turn_deg),
            "max_climb_deg": num(self.max_climb_deg),
            "max_dive_deg": num(self.max_dive_deg),
            "terminal_error_deg": num(self.terminal_error_deg),
            "start_course_error_deg": num(self.start_course_error_deg),
            "altitude_min_m": num(self.altitude_min_m),
            "altitude_max_m": num(self.altitude_max_m),
            "min_turn_radius_m": num(self.min_turn_radius_m),
            "in_bounds": self.in_bounds,
            "turn_radius_limit_m": num(self.turn_radius_limit_m),
            "climb_limit_deg": num(self.climb_limit_deg),
        }


def dense_samples(path: np.ndarray, spacing: float, cap: int = _MAX_CLEARANCE_SAMPLES) -> np.ndarray:
    """Waypoints plus points every ``spacing`` (m) along each segment (at most about ``cap`` in all)."""
    p = np.asarray(path, float)
    seg = np.diff(p, axis=0)
    L = np.linalg.norm(seg, axis=1)
    total = float(L.sum())
    if len(p) < 2 or total == 0.0:
        return p
    spacing = max(spacing, total / cap)
    m = np.maximum(1, np.ceil(L / spacing).astype(int))
    seg_id = np.repeat(np.arange(len(seg)), m)
    starts = np.concatenate([[0], np.cumsum(m)[:-1]])
    t = (np.arange(seg_id.size) - np.repeat(starts, m)) / np.repeat(m, m)
    return np.vstack([p[seg_id] + t[:, None] * seg[seg_id], p[-1:]])


def verify(scenario: Scenario, path: np.ndarray, world: CollisionWorld | None = None,
           tolerances: Tolerances | None = None) -> Verification:
    """Check ``path`` (N, dim) (m, ENU) against the scenario's hard constraints.

    Parameters
    ----------
    scenario : Scenario
    path : (N, dim) float array
        Waypoints; the first must be the start and the last the goal.
    world : CollisionWorld, optional
        Reused when given (building FCL objects is the expensive part), else built here.
    tolerances : Tolerances, optional

    Returns
    -------
    Verification
        Never raises for a violating path; every failure is listed in ``failures``.
    """
    tol = tolerances or Tolerances()
    world = world or CollisionWorld(scenario)
    p = np.asarray(path, float)
    if p.ndim != 2 or p.shape[1] != scenario.dim or len(p) < 2:
        raise ValueError(f"path must be an (N >= 2, {scenario.dim}) array of waypoints, got shape {p.shape}")
    failures: list[str] = []

    if not np.all(np.isfinite(p)):
        failures.append("path has non-finite coordinates")
        p = np.nan_to_num(p)
    outside = _check_endpoints_and_bounds(scenario, p, tol, failures)
    colliding, min_clearance = _check_collisions(scenario, world, p, failures)
    max_turn, max_climb, max_dive, climb_limit = _check_angles(scenario, p, tol, failures)
    terminal, start_err = _check_courses(scenario, p, tol, failures)
    alt_min, alt_max = _check_altitude(scenario, p, tol, failures)
    radius, r_limit = _check_turn_radius(scenario, p, tol, failures)

    return Verification(
        ok=not failures, failures=tuple(failures), collision_free=not colliding, colliding_segments=tuple(colliding),
        min_clearance=min_clearance, max_turn_deg=max_turn, max_climb_deg=max_climb, max_dive_deg=max_dive,
        terminal_error_deg=terminal, start_course_error_deg=start_err, altitude_min_m=alt_min, altitude_max_m=alt_max,
        min_turn_radius_m=radius, in_bounds=outside.size == 0, tolerances=tol, turn_radius_limit_m=r_limit,
        climb_limit_deg=climb_limit if scenario.dim == 3 else 90.0,
    )


# ---- the checks of verify, in the order their failures are listed ---------------------------------


def _check_endpoints_and_bounds(scenario: Scenario, p: np.ndarray, tol: Tolerances, failures: list[str]) -> np.ndarray:
    """The path starts and ends at the scenario's start and goal, inside the bounds; the waypoints outside."""
    for name, idx, ref in (("start", 0, scenario.start_point), ("goal", -1, scenario.goal_point)):
        gap = float(np.linalg.norm(p[idx] - ref))
        if gap > tol.endpoint_m:
            failures.append(f"the path does not {name} at the scenario's {name} (off by {gap:.3g} m)")

    lo, hi = scenario.bounds.lo, scenario.bounds.hi
    slack = tol.endpoint_m + 1e-9 * float(np.max(hi - lo))
    outside = np.flatnonzero(np.any((p < lo - slack) | (p > hi + slack), axis=1))
    if outside.size:
        failures.append(f"waypoint {int(outside[0])} at {np.round(p[outside[0]], 3).tolist()} lies outside the bounds")
    return outside


def _check_collisions(scenario: Scenario, world: CollisionWorld, p: np.ndarray,
                      failures: list[str]) -> tuple[list[tuple[int, str]], float]:
    """Capsule sweeps of every segment; returns the colliding (segment, label) pairs and the least clearance (m)."""
    hi, lo = scenario.bounds.hi, scenario.bounds.lo
    # Collisions: continuous capsule sweeps; the analytic clearance below is reported, not judged.
    clear = world.segments_clear(p[:-1], p[1:])
    colliding = []
    for k in np.flatnonzero(~clear):
        hits = world.segment_hits(p[k], p[k + 1])
        label = world.tag(hits[0])[2] if hits else "?"
        colliding.append((int(k), label))
    if colliding:
        shown = ", ".join(f"segment {k} touches {label}" for k, label in colliding[:3])
        more = f" (and {len(colliding) - 3} more)" if len(colliding) > 3 else ""
        failures.append(f"collision: {shown}{more}")
    spacing = scenario.feature_size / 16.0
    if scenario.terrain is not None:  # the clearance samples see the ground at its own resolution
        spacing = min(spacing, ground.cell_size(scenario.terrain))
    spacing = max(spacing, 1e-6 * float(np.max(hi - lo)))
    samples = dense_samples(p, spacing)
    min_clearance = float(np.min(scenario.clearance(samples))) if len(world) else math.inf
    for k, _ in colliding[:8]:  # a collision between samples: look closer, and never report it as clear
        t = np.linspace(0.0, 1.0, 257)[:, None]
        min_clearance = min(min_clearance, float(np.min(scenario.clearance(p[k] + t * (p[k + 1] - p[k])))), 0.0)
    return colliding, min_clearance


def _check_angles(scenario: Scenario, p: np.ndarray, tol: Tolerances,
                  failures: list[str]) -> tuple[float, float, float, float]:
    """Turn, climb and dive limits; returns the largest turn, climb, dive and the climb limit (deg)."""
    veh = scenario.vehicle
    turns = turn_angles_deg(p)
    max_turn = float(turns.max(initial=0.0))
    if max_turn > veh.max_turn_deg + tol.angle_deg:
        i = int(np.argmax(turns)) + 1
        failures.append(f"turn: {max_turn:.3f} deg at waypoint {i} exceeds max_turn_deg {veh.max_turn_deg:g}")

    climb = climb_angles_deg(p)
    max_climb = float(max(climb.max(initial=0.0), 0.0))
    max_dive = float(max((-climb).max(initial=0.0), 0.0))
    climb_limit = veh.climb_limit_deg
    if scenario.dim == 3:
        if max_climb > climb_limit + tol.angle_deg:
            which = (f"max_climb_deg {veh.max_climb_deg:g}" if climb_limit == veh.max_climb_deg else
                     f"max_climb_rate {veh.max_climb_rate:g} m/s at speed {veh.speed:g} m/s ({climb_limit:.3f} deg)")
            failures.append(f"climb: {max_climb:.3f} deg on segment {int(np.argmax(climb))} exceeds {which}")
        if max_dive > veh.max_dive_deg + tol.angle_deg:
            failures.append(f"dive: {max_dive:.3f} deg on segment {int(np.argmin(climb))} exceeds max_dive_deg {veh.max_dive_deg:g}")
    return max_turn, max_climb, max_dive, climb_limit


def _check_courses(scenario: Scenario, p: np.ndarray, tol: Tolerances,
                   failures: list[str]) -> tuple[float | None, float | None]:
    """Terminal attack course and start course; returns their errors (deg), None where not asked for."""
    horiz = np.diff(p[:, :2], axis=0)
    moving = np.flatnonzero(np.linalg.norm(horiz, axis=1) > 1e-12)
    terminal = None
    if scenario.goal.attack_course_deg is not None:
        if moving.size == 0:
            terminal = 180.0
        else:
            terminal = float(angle_diff_deg(course_deg(horiz[moving[-1]])[0], scenario.goal.attack_course_deg))
        limit = scenario.goal.attack_tolerance_deg
        if terminal > limit + tol.angle_deg:
            failures.append(f"attack: final course is {terminal:.3f} deg off attack_course_deg "
                            f"{scenario.goal.attack_course_deg:g} (tolerance {limit:g})")
    start_err = None
    if scenario.start.course_deg is not None:
        start_err = 180.0 if moving.size == 0 else float(angle_diff_deg(course_deg(horiz[moving[0]])[0], scenario.start.course_deg))
        if start_err > tol.angle_deg:
            failures.append(f"start course: first course is {start_err:.3f} deg off start.course_deg {scenario.start.course_deg:g}")
    return terminal, start_err


def _check_altitude(scenario: Scenario, p: np.ndarray, tol: Tolerances,
                    failures: list[str]) -> tuple[float | None, float | None]:
    """The altitude band (3D); returns the lowest and highest altitude above ground (m), None in 2D."""
    veh = scenario.vehicle
    alt_min = alt_max = None
    if scenario.dim == 3:
        if scenario.terrain is not None:
            seg_min, seg_max = ground.segment_agl_range(scenario.terrain, p[:-1], p[1:])
            alt_min, alt_max = float(seg_min.min()), float(seg_max.max())
        else:  # above z = 0 the altitude is linear along a segment: the waypoints hold its extremes
            alt_min, alt_max = float(p[:, 2].min()), float(p[:, 2].max())
        band = veh.altitude
        if band is not None:
            if alt_min < band.min - tol.altitude_m:
                failures.append(f"altitude: {alt_min:.2f} m AGL is below altitude.min {band.min:g}")
            if alt_max > band.max + tol.altitude_m:
                failures.append(f"altitude: {alt_max:.2f} m AGL is above altitude.max {band.max:g}")
    return alt_min, alt_max


def _check_turn_radius(scenario: Scenario, p: np.ndarray, tol: Tolerances, failures: list[str]) -> tuple[float, float]:
    """The smallest turn radius the spacing and turns give against the limit; returns both (m)."""
    veh = scenario.vehicle
    radius = _min_turn_radius(p)
    r_limit = veh.turn_radius_limit
    if r_limit > 0 and radius < r_limit * (1.0 - tol.radius_rel):
        why = (f"min_turn_radius {veh.min_turn_radius:g}" if r_limit == veh.min_turn_radius else
               f"the bank limit's radius {r_limit:.4g} m (v^2 / (g tan {veh.max_bank_deg:g} deg))")
        failures.append(f"turn radius: spacing and turn give {radius:.4g} m < {why}")
    return radius, r_limit


def _min_turn_radius(path: np.ndarray) -> float:
    """Smallest ``min(l_prev, l_next) / (2 sin(theta / 2))`` over interior waypoints (horizontal lengths)."""
    h = np.diff(path[:, :2], axis=0)
    L = np.linalg.norm(h, axis=1)
    if len(h) < 2:
        return math.inf
    u, v = h[:-1], h[1:]
    theta = angle_between(u, v)
    s = 2.0 * np.sin(theta / 2.0)
    ok = s > 1e-12
    if not ok.any():
        return math.inf
    return float(np.min(np.minimum(L[:-1], L[1:])[ok] / s[ok]))
