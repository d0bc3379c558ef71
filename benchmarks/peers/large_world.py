"""The peers suite's large world: 200 x 200 m, 120 seeded obstacles, a 0.5 m vehicle, three radars.

It is large enough that grid and colony planners feel the size (40,401 lattice points at resolution
1) and cluttered enough that sampling planners must thread gaps; the non-zero vehicle radius makes the
swept-capsule checks matter. Start (2, 2) and goal (198, 198) sit on integer lattice points, so pmp
can plan on it too. Generation is deterministic in ``seed``: the same seed gives the same dict.
"""

from __future__ import annotations

import numpy as np

from skyroute.core.scenario import Scenario
from skyroute.io import scenario_from_dict

SIZE = 200.0
N_OBSTACLES = 120
START, GOAL = (2.0, 2.0), (198.0, 198.0)
_MARGIN = 3.0  # free space (m) kept around start and goal beyond the vehicle radius


def large_world_dict(seed: int = 7) -> dict:
    """The scenario as plain data (what ``scenario_from_dict`` validates)."""
    rng = np.random.default_rng([seed, 200])
    obstacles = []
    while len(obstacles) < N_OBSTACLES:
        c = rng.uniform(8.0, SIZE - 8.0, 2)
        if rng.random() < 0.55:
            r = float(rng.uniform(2.0, 6.0))
            reach = r
            shape = {"type": "circle", "center": c.round(2).tolist(), "radius": round(r, 2)}
        else:
            half = rng.uniform(1.5, 5.0, 2)
            reach = float(np.linalg.norm(half))
            shape = {"type": "box", "min": (c - half).round(2).tolist(), "max": (c + half).round(2).tolist()}
        if all(np.linalg.norm(c - np.asarray(p)) > reach + _MARGIN + 0.5 for p in (START, GOAL)):
            shape["name"] = f"o{len(obstacles)}"
            obstacles.append(shape)
    threats = [{"kind": "radar", "position": rng.uniform(40, 160, 2).round(2).tolist(),
                "radius": round(float(rng.uniform(15, 30)), 2), "intensity": 1.0, "name": f"radar{k}"} for k in range(3)]
    return {
        "name": f"large-200-{seed}",
        "bounds": {"min": [0.0, 0.0], "max": [SIZE, SIZE]},
        "start": {"position": list(START)},
        "goal": {"position": list(GOAL)},
        "vehicle": {"radius": 0.5, "max_turn_deg": 45.0},
        "obstacles": obstacles,
        "threats": threats,
    }


def large_world(seed: int = 7) -> Scenario:
    """The large world as a validated Scenario."""
    return scenario_from_dict(large_world_dict(seed), source=f"benchmarks.peers.large_world(seed={seed})")
