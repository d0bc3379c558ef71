"""Foundation: lattice build time, exact search time, evaluate_batch throughput; lattice optima vs references."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

import skyroute
from skyroute.core.cost import CostModel
from skyroute.core.lattice import Lattice, offsets
from skyroute.core.planners import LatticeSearch
from skyroute.core.problem import Problem

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
# Independently measured (shared/worlds/README.md): exact lattice optimum, length only.
REFERENCE = {("paper_2d", 1.0): 31.2132, ("paper_2d", 0.5): 30.9203, ("paper_2d", 0.1): 30.8032,
             ("bug2_wall", 1.0): 138.9533, ("bug2_wall", 0.5): 138.6604, ("paper_3d", 100.0): 7779.61}


def _median_time(fn, repeats: int) -> tuple[float, object]:
    times, out = [], None
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return float(np.median(times)), out


def run(quick: bool = False) -> dict:
    repeats = 1 if quick else 3
    rows = []
    cases = [("paper_2d", 1.0), ("paper_2d", 0.5), ("bug2_wall", 1.0), ("paper_3d", 100.0)]
    if not quick:
        cases += [("paper_2d", 0.1), ("bug2_wall", 0.5)]
    build_3d = None
    for world, res in cases:
        s = skyroute.load_scenario(EXAMPLES / f"{world}.toml")
        t_build, lat = _median_time(lambda s=s, res=res: Lattice.build(s, res), repeats)
        if world == "paper_3d":
            build_3d = t_build
        problem = Problem(s, lat, skyroute.core.collision.CollisionWorld(s), CostModel(s, weights=skyroute.Weights(length=1)))
        t_edges, _ = _median_time(lambda problem=problem: problem.edge_objective, 1)
        t_search, plan = _median_time(lambda problem=problem: LatticeSearch().plan(problem), repeats)
        rows.append({"world": world, "resolution": res, "grid points": lat.n_grid, "edges": lat.n_edges,
                     "optimum length": round(plan.length, 4), "reference": REFERENCE.get((world, res)),
                     "build s": t_build, "edge costs s": t_edges, "exact search s": t_search,
                     "exact": plan.extra.get("exact")})
    # evaluate_batch throughput: 1,000 random lattice walks of 40 waypoints on paper_2d.
    s = skyroute.load_scenario(EXAMPLES / "paper_2d.toml")
    cm = CostModel(s)
    rng = np.random.default_rng(0)
    off = offsets(2).astype(float)
    paths = [s.start_point + np.cumsum(np.vstack([np.zeros(2), off[rng.integers(0, 8, 39)]]), axis=0) for _ in range(1000)]
    cm.objective_batch(paths[:10])
    t_batch, _ = _median_time(lambda: cm.objective_batch(paths), 3 if quick else 7)
    matches = all(r["reference"] is None or abs(r["optimum length"] - r["reference"]) < 1e-3 * max(1, r["reference"] / 1000)
                  for r in rows)
    targets = [
        {"target": "paper_3d lattice at 100 m builds in < 3 s", "measured": f"{build_3d:.2f} s", "met": build_3d is not None and build_3d < 3.0},
        {"target": "1,000 paths x 40 waypoints scored in < 50 ms", "measured": f"{t_batch * 1e3:.1f} ms", "met": t_batch < 0.05},
        {"target": "length-only lattice optima equal the independent references", "measured": "see table", "met": matches},
    ]
    return {"description": "Lattice construction, exact search (LatticeSearch) and batch scoring.",
            "targets": targets, "tables": {"lattice and exact search": rows,
                                           "evaluate_batch": [{"paths": 1000, "waypoints": 40, "median s": t_batch}]}}
