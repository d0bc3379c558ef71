"""Seeded random worlds, used only while ``benchmarks/worlds.py`` (the colony suite's generator) is absent.

The 2D worlds are 100x100 m with start and goal on integer lattice points, so that they are also
lattice worlds for python-motion-planning at resolution 1; the 3D worlds are 1 km x 1 km x 300 m
with vertical cylinders and floating spheres. Both carry radar threats, so the threat term is not
always zero. A draw whose goal cannot be reached on a coarse lattice is redrawn (deterministically),
so every world has a path.
"""

from __future__ import annotations

import numpy as np

from skyroute.core.lattice import Lattice
from skyroute.core.scenario import Scenario
from skyroute.io import scenario_from_dict

_MAX_DRAWS = 50


def _reachable(scenario: Scenario, resolution: float) -> bool:
    from scipy.sparse.csgraph import breadth_first_order

    lat = Lattice.build(scenario, resolution)
    order = breadth_first_order(lat.to_csgraph(), lat.start, directed=False, return_predecessors=False)
    return bool(np.isin(lat.goal, order))


def _keep_clear(center, size, points, margin) -> bool:
    return all(np.linalg.norm(np.asarray(center) - np.asarray(p)) > size + margin for p in points)


def random_world_2d(seed: int, size: tuple[float, float] = (100.0, 100.0), n_obstacles: int = 20,
                    n_threats: int = 2) -> Scenario:
    """A world of boxes and circles (default 100x100 m) between start (5, 5) and goal (w - 5, h - 5)."""
    wx, wy = (float(v) for v in size)
    size = min(wx, wy)
    start, goal = (5.0, 5.0), (wx - 5.0, wy - 5.0)
    for draw in range(_MAX_DRAWS):
        rng = np.random.default_rng([seed, draw])
        obstacles = []
        while len(obstacles) < n_obstacles:
            c = rng.uniform(0.1, 0.9, 2) * (wx, wy)
            if rng.random() < 0.5:
                r = float(rng.uniform(0.03, 0.08) * size)
                if _keep_clear(c, r, (start, goal), 3.0):
                    obstacles.append({"type": "circle", "center": c.round(2).tolist(), "radius": round(r, 2)})
            else:
                half = rng.uniform(0.02, 0.06, 2) * size
                if _keep_clear(c, float(np.linalg.norm(half)), (start, goal), 3.0):
                    obstacles.append({"type": "box", "min": (c - half).round(2).tolist(), "max": (c + half).round(2).tolist()})
        threats = [{"kind": "radar", "position": (rng.uniform(0.2, 0.8, 2) * (wx, wy)).round(2).tolist(),
                    "radius": round(float(rng.uniform(0.08, 0.15) * size), 2), "intensity": 1.0} for _ in range(n_threats)]
        data = {"name": f"random-2d-{seed}", "bounds": {"min": [0, 0], "max": [wx, wy]},
                "start": {"position": list(start)}, "goal": {"position": list(goal)},
                "vehicle": {"radius": 0.0, "max_turn_deg": 45.0}, "obstacles": obstacles, "threats": threats}
        s = scenario_from_dict(data)
        if _reachable(s, size / 50.0):
            return s
    raise RuntimeError(f"no reachable 2D world in {_MAX_DRAWS} draws for seed {seed}")


def random_world_3d(seed: int, *, n_cylinders: int = 14, n_spheres: int = 5) -> Scenario:
    """A 1000 x 1000 x 300 m world of cylinders and spheres, start (50, 50, 100) to goal (950, 950, 100)."""
    start, goal = (50.0, 50.0, 100.0), (950.0, 950.0, 100.0)
    for draw in range(_MAX_DRAWS):
        rng = np.random.default_rng([seed, 3, draw])
        obstacles = []
        while len(obstacles) < n_cylinders:
            c = rng.uniform(100, 900, 2)
            r = float(rng.uniform(40, 110))
            if _keep_clear(c, r, (start[:2], goal[:2]), 20.0):
                obstacles.append({"type": "cylinder", "center": c.round(1).tolist(), "radius": round(r, 1),
                                  "z_max": round(float(rng.uniform(150, 300)), 1)})
        spheres = 0
        while spheres < n_spheres:
            c = np.r_[rng.uniform(100, 900, 2), rng.uniform(60, 240)]
            r = float(rng.uniform(40, 90))
            if _keep_clear(c, r, (start, goal), 20.0):
                obstacles.append({"type": "sphere", "center": c.round(1).tolist(), "radius": round(r, 1)})
                spheres += 1
        threats = [{"kind": "sam", "position": np.r_[rng.uniform(200, 800, 2), 0.0].round(1).tolist(),
                    "radius": round(float(rng.uniform(100, 180)), 1), "intensity": 1.0}]
        data = {"name": f"random-3d-{seed}", "bounds": {"min": [0, 0, 0], "max": [1000, 1000, 300]},
                "start": {"position": list(start)}, "goal": {"position": list(goal)},
                "vehicle": {"radius": 2.0, "max_turn_deg": 30.0, "max_climb_deg": 30.0, "max_dive_deg": 30.0,
                            "altitude": {"min": 20.0, "max": 280.0, "cruise": 100.0}},
                "obstacles": obstacles, "threats": threats}
        s = scenario_from_dict(data)
        if _reachable(s, 50.0):
            return s
    raise RuntimeError(f"no reachable 3D world in {_MAX_DRAWS} draws for seed {seed}")
