"""python-motion-planning 1.1.1 (``pmp``): its ACO and A* on the lattice worlds.

pmp plans on an integer ``Grid`` of cells (8-connected). A skyroute world at resolution ``res``
becomes that grid as ``shared/worlds/README.md`` defines it: the lattice point ``lo + idx * res`` is an
obstacle cell iff the vehicle centred there is inside or touching an obstacle or no-fly zone
(clearance <= 0). Two facts of pmp's ``Grid`` shape the conversion:

- ``Grid.init`` marks the outermost ring of cells as walls, so the world is shifted by one cell
  inside a grid two cells wider and taller; the ring then lies outside the world's bounds;
- pmp refuses a diagonal move next to an obstacle cell (its own corner-cutting rule), so its graph
  is a subgraph of skyroute's lattice and its optimum is a little longer (paper_2d: 32.97 vs 31.21).

Its ACO draws from Python's global ``random``; each run seeds it and restores the previous state.
Only ACO exists in the 1.x line (2.x dropped it), hence the pinned version.
"""

from __future__ import annotations

import os
import random
import time
from dataclasses import dataclass

import numpy as np

from skyroute.core.scenario import Scenario

from .scoring import Run

_TOUCH = 1e-9  # clearance within this of 0 counts as touching: "on an obstacle" is an obstacle cell


def available() -> tuple[bool, str]:
    """Whether python-motion-planning imports and has its ACO, with its version or the reason."""
    # pmp builds a matplotlib figure in every planner's constructor; never open a window for it.
    os.environ.setdefault("MPLBACKEND", "Agg")
    try:
        from importlib.metadata import version

        import python_motion_planning as pmp
    except Exception as exc:
        return False, f"python-motion-planning unavailable: {type(exc).__name__}: {exc}"
    ver = version("python-motion-planning")
    if not hasattr(pmp, "ACO"):
        return False, f"python-motion-planning {ver} has no ACO (only the 1.x line has it; pin 1.1.1)"
    return True, f"python-motion-planning {ver}"


@dataclass(frozen=True)
class GridSpec:
    """A world rasterised for pmp: ``blocked[i, j]`` for lattice point ``lo + (i, j) * res``."""

    lo: np.ndarray
    resolution: float
    blocked: np.ndarray  # (nx, ny) bool
    start: tuple[int, int]
    goal: tuple[int, int]

    @property
    def shape(self) -> tuple[int, int]:
        return tuple(self.blocked.shape)

    def to_world(self, cells) -> np.ndarray:
        """World coordinates (m) of pmp cells (which are shifted by the one-cell margin)."""
        c = np.asarray(cells, float).reshape(-1, 2) - 1.0
        return self.lo + c * self.resolution


def lattice_grid(scenario: Scenario, resolution: float = 1.0) -> GridSpec:
    """Rasterise a 2D scenario onto its lattice points; raises ValueError where pmp cannot represent it."""
    if scenario.dim != 2:
        raise ValueError("pmp plans on 2D grids only")
    lo, hi = scenario.bounds.lo, scenario.bounds.hi
    res = float(resolution)
    shape = tuple(int(np.floor((b - a) / res + 1e-9)) + 1 for a, b in zip(lo, hi, strict=True))
    idx = np.indices(shape).reshape(2, -1).T
    pts = lo + idx * res
    blocked = (scenario.clearance(pts) <= _TOUCH).reshape(shape)

    def cell(point, what: str) -> tuple[int, int]:
        f = (np.asarray(point, float) - lo) / res
        r = np.rint(f)
        if np.any(np.abs(f - r) > 1e-9):
            raise ValueError(f"{what} {list(point)} is not a lattice point at resolution {res}")
        ij = (int(r[0]), int(r[1]))
        if blocked[ij]:
            raise ValueError(f"{what} {list(point)} is an obstacle cell")
        return ij

    return GridSpec(lo, res, blocked, cell(scenario.start_point, "start"), cell(scenario.goal_point, "goal"))


def make_env(spec: GridSpec):
    """A pmp ``Grid`` holding the world shifted by the one-cell margin, plus its border ring."""
    import python_motion_planning as pmp

    nx, ny = spec.shape
    env = pmp.Grid(nx + 2, ny + 2)
    obstacles = set(env.obstacles)  # the border ring Grid.init made
    bi, bj = np.nonzero(spec.blocked)
    obstacles.update(zip((bi + 1).tolist(), (bj + 1).tolist(), strict=True))
    env.update(obstacles)
    return env


def _shift(cell: tuple[int, int]) -> tuple[int, int]:
    return (cell[0] + 1, cell[1] + 1)


def run_aco(spec: GridSpec, *, seed: int, n_ants: int = 30, max_iter: int = 50, env=None) -> Run:
    """One pmp ACO run; the timed part is ``plan()`` (pheromone set-up included, the figure excluded)."""
    import python_motion_planning as pmp

    env = env if env is not None else make_env(spec)
    planner = pmp.ACO(_shift(spec.start), _shift(spec.goal), env, n_ants=n_ants, max_iter=max_iter)
    saved = random.getstate()
    random.seed(seed)
    try:
        t0 = time.perf_counter()
        _, path, _ = planner.plan()
        dt = time.perf_counter() - t0
    finally:
        random.setstate(saved)
    if not path:
        return Run(None, dt, dt, status="NO_PATH", iterations=max_iter)
    return Run(spec.to_world(path), dt, dt, status="SUCCESS", iterations=max_iter)


def run_astar(spec: GridSpec, *, env=None) -> Run:
    """pmp's A* (its graph's shortest path); it returns the path goal-first, so it is reversed."""
    import python_motion_planning as pmp

    env = env if env is not None else make_env(spec)
    planner = pmp.AStar(_shift(spec.start), _shift(spec.goal), env)
    t0 = time.perf_counter()
    _, path, _ = planner.plan()
    dt = time.perf_counter() - t0
    if not path:
        return Run(None, dt, dt, status="NO_PATH")
    return Run(spec.to_world(path[::-1]), dt, dt, status="SUCCESS")
