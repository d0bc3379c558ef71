"""Seeded random worlds for the benchmark suites (same seed, same world).

``random_world_2d`` scatters circles and boxes (plus one circular no-fly zone and one radar threat) in
a rectangle, with the start and goal near opposite corners and kept clear; ``random_world_3d`` does the
same with cones, vertical cylinders and spheres under an altitude band, in the manner of Paper A's 3D
set-up. Both return a validated ``Scenario`` built through ``skyroute.io.scenario_from_dict``, so a
generator bug surfaces as the same ``ScenarioError`` a user's file would raise.
"""

from __future__ import annotations

import numpy as np

from skyroute.core.scenario import Scenario
from skyroute.io import scenario_from_dict

_MARGIN = 0.08  # start and goal sit this fraction of the extent in from opposite corners
_KEEP_CLEAR = 0.1  # no shape comes within this fraction of the smaller extent of the start or goal


def _clear_of(points: np.ndarray, center: np.ndarray, reach: float, keep: float) -> bool:
    """True when a shape of radius-like ``reach`` around ``center`` stays ``keep`` away from every point (m)."""
    return bool(np.all(np.linalg.norm(points - center, axis=1) > reach + keep))


def random_world_2d(seed: int, size: tuple[float, float] = (30.0, 30.0), n_obstacles: int | None = None) -> Scenario:
    """A random 2D world of ``size`` (m) with ``n_obstacles`` circles and boxes (default ~ area / 100 m^2).

    The start is near the lower-left corner and the goal near the upper-right one; no shape comes
    within 10% of the smaller extent of either. One circular no-fly zone and one radar threat are added.
    """
    rng = np.random.default_rng(seed)
    w, h = float(size[0]), float(size[1])
    n_obstacles = int(n_obstacles if n_obstacles is not None else max(4, round(w * h / 100.0)))
    ends = np.array([[_MARGIN * w, _MARGIN * h], [(1 - _MARGIN) * w, (1 - _MARGIN) * h]])
    keep = _KEEP_CLEAR * min(w, h)
    scale = min(w, h)
    obstacles: list[dict] = []
    while len(obstacles) < n_obstacles:
        c = rng.uniform([0, 0], [w, h])
        if rng.random() < 0.5:
            r = float(rng.uniform(0.03, 0.08) * scale)
            if _clear_of(ends, c, r, keep):
                obstacles.append({"type": "circle", "center": c.round(3).tolist(), "radius": round(r, 3)})
        else:
            half = rng.uniform(0.02, 0.09, 2) * scale
            if _clear_of(ends, c, float(np.linalg.norm(half)), keep):
                lo, hi = np.maximum(c - half, 0.0), np.minimum(c + half, [w, h])
                obstacles.append({"type": "box", "min": lo.round(3).tolist(), "max": hi.round(3).tolist()})
    no_fly = []
    for _ in range(100):  # a zone that leaves the endpoints clear; rarely needs more than a few draws
        c, r = rng.uniform([0, 0], [w, h]), float(rng.uniform(0.04, 0.08) * scale)
        if _clear_of(ends, c, r, keep):
            no_fly.append({"type": "circle", "center": c.round(3).tolist(), "radius": round(r, 3), "name": "zone"})
            break
    threat = {"kind": "radar", "position": rng.uniform([0, 0], [w, h]).round(3).tolist(),
              "radius": round(0.1 * scale, 3), "intensity": 1.0}
    return scenario_from_dict({
        "name": f"random-2d-{int(w)}x{int(h)}-{seed}",
        "bounds": {"min": [0.0, 0.0], "max": [w, h]},
        "start": {"position": ends[0].tolist()},
        "goal": {"position": ends[1].tolist()},
        "vehicle": {"radius": 0.0, "max_turn_deg": 45.0},
        "obstacles": obstacles, "no_fly": no_fly, "threats": [threat],
    })


def random_world_3d(seed: int, size: tuple[float, float, float] = (6000.0, 6000.0, 1600.0),
                    n_obstacles: int = 10) -> Scenario:
    """A random 3D world of ``size`` (m): cones, vertical cylinders and spheres; start and goal at 200 m.

    Vehicle limits follow Paper A's 3D set-up (30 deg turn, 45 deg climb and dive, cruise 200 m,
    band 50-1500 m).
    """
    rng = np.random.default_rng(seed)
    w, d, top = (float(v) for v in size)
    alt = 200.0
    ends = np.array([[_MARGIN * w, _MARGIN * d, alt], [(1 - _MARGIN) * w, (1 - _MARGIN) * d, alt]])
    keep = _KEEP_CLEAR * min(w, d)
    scale = min(w, d)
    obstacles: list[dict] = []
    while len(obstacles) < n_obstacles:
        kind = ("cone", "cylinder", "sphere")[int(rng.integers(3))]
        c = rng.uniform([0, 0], [w, d])
        r = float(rng.uniform(0.05, 0.12) * scale)
        if not _clear_of(ends[:, :2], c, r, keep):
            continue
        if kind == "cone":
            obstacles.append({"type": "cone", "base": [*c.round(1).tolist(), 0.0], "radius": round(r, 1),
                              "height": round(float(rng.uniform(0.3, 0.9) * top), 1)})
        elif kind == "cylinder":
            obstacles.append({"type": "cylinder", "center": c.round(1).tolist(), "radius": round(r, 1),
                              "z_min": 0.0, "z_max": round(float(rng.uniform(0.3, 0.8) * top), 1)})
        else:
            obstacles.append({"type": "sphere", "center": [*c.round(1).tolist(), round(float(rng.uniform(0.1, 0.5) * top), 1)],
                              "radius": round(r, 1)})
    return scenario_from_dict({
        "name": f"random-3d-{seed}",
        "bounds": {"min": [0.0, 0.0, 0.0], "max": [w, d, top]},
        "start": {"position": ends[0].tolist()},
        "goal": {"position": ends[1].tolist()},
        "vehicle": {"radius": 0.0, "speed": 35.0, "max_turn_deg": 30.0, "max_climb_deg": 45.0, "max_dive_deg": 45.0,
                    "altitude": {"min": 50.0, "max": 1500.0, "cruise": alt}},
        "obstacles": obstacles,
    })


def random_world_prisms(dim: int, seed: int) -> Scenario:
    """A random world of extruded polygons and an annulus no-fly zone, for the corridor's convex pieces.

    2D: ``random_world_2d`` (100 m, 20-40 shapes) with about 70% of its boxes turned into rotated
    quadrilateral prisms. 3D: ``random_world_3d`` with four pentagonal prisms rising from the ground
    (20-60% of the world's height). Both get one annulus no-fly zone (3D: up to half the height) in
    the middle half of the world; start and goal stay clear by 10-12% of the smaller extent.
    """
    rng = np.random.default_rng(1000 + seed)
    base = random_world_2d(seed, size=(100.0, 100.0), n_obstacles=20 + seed % 21) if dim == 2 else random_world_3d(seed)
    d = base.model_dump(mode="json", exclude_none=True)
    lo, hi = np.array(d["bounds"]["min"][:2]), np.array(d["bounds"]["max"][:2])
    ext = hi - lo
    ends = np.array([d["start"]["position"][:2], d["goal"]["position"][:2]])
    keep = 0.1 * ext.min()
    obstacles = []
    for o in d["obstacles"]:
        if o["type"] == "box" and dim == 2 and rng.random() < 0.7:
            a, b = np.array(o["min"][:2]), np.array(o["max"][:2])
            th = rng.uniform(0.0, np.pi)
            rot = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
            v = (np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * (b - a) / 2) @ rot.T + (a + b) / 2
            if all(np.linalg.norm(v - e, axis=1).min() > keep for e in ends) and np.all((v > lo) & (v < hi)):
                obstacles.append({"type": "prism", "vertices": v.round(3).tolist()})
                continue
        obstacles.append(o)
    if dim == 3:
        top = d["bounds"]["max"][2]
        for _ in range(4):
            c, r = lo + rng.uniform(0.2, 0.8, 2) * ext, rng.uniform(0.03, 0.07) * ext.min()
            ang = np.sort(rng.uniform(0.0, 2 * np.pi, 5))
            if np.linalg.norm(ends - c, axis=1).min() > r + 0.12 * ext.min():
                obstacles.append({"type": "prism", "vertices": (c + r * np.c_[np.cos(ang), np.sin(ang)]).round(2).tolist(),
                                  "z_min": 0.0, "z_max": float(rng.uniform(0.2, 0.6) * top)})
    d["obstacles"] = obstacles
    for _ in range(50):
        c, ro = lo + rng.uniform(0.25, 0.75, 2) * ext, rng.uniform(0.06, 0.1) * ext.min()
        if np.linalg.norm(ends - c, axis=1).min() > ro + 0.12 * ext.min():
            ring = {"type": "annulus", "center": c.round(3).tolist(), "r_inner": round(0.5 * ro, 3),
                    "r_outer": round(ro, 3), "name": "ring"}
            if dim == 3:
                ring.update({"z_min": 0.0, "z_max": float(0.5 * d["bounds"]["max"][2])})
            d.setdefault("no_fly", []).append(ring)
            break
    d["name"] = f"prisms-{dim}d-{seed}"
    return scenario_from_dict(d)
