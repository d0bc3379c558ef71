"""Refinement: warm start (ACA plan, else the lattice optimum) vs cold start (straight line), same NLP.

Per world: verified success, IPOPT iterations, solve and wall time, final cost and length; for 2D
worlds with length-only weights, the ratio of the refined length to the exact visibility-graph
shortest path (shapely, obstacles and no-fly zones inflated by the vehicle radius; round shapes
bracketed by inscribed and circumscribed polygons, so the true optimum lies in [lower, upper] and the
ratio is taken against the lower bound, the conservative side).
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

import skyroute
from skyroute.core.geometry import Annulus, Box, Circle, Ellipsoid, Prism
from skyroute.refine.pipeline import RefineStatus

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
LENGTH_ONLY = skyroute.Weights(length=1)
# Independently measured (shared/worlds/README.md): continuous shortest lengths, OMPL, naive NLP.
REFERENCE_VISIBILITY = {"paper_2d": 29.2928, "bug2_wall": 129.6080}
OMPL_PAPER_3D = 7474.0
CIRCLE_SIDES = 48
BUFFER_SEGMENTS = 16  # per quarter circle when inflating polygons by the vehicle radius


# ---- exact 2D reference: visibility graph ------------------------------------------------------


def _ring(center, radius: float, circumscribed: bool) -> np.ndarray:
    t = np.linspace(0.0, 2 * np.pi, CIRCLE_SIDES, endpoint=False)
    r = radius / math.cos(math.pi / CIRCLE_SIDES) if circumscribed else radius
    return np.asarray(center, float) + r * np.column_stack([np.cos(t), np.sin(t)])


def _inflate(geom, r: float, upper: bool):
    """Minkowski sum with a disc of radius r: buffer chords lie inside the arc; for the upper bound the
    distance is raised so the chords are tangent to it (the polygon then contains the exact sum)."""
    if r <= 0:
        return geom
    d = r / math.cos(math.pi / (4 * BUFFER_SEGMENTS)) if upper else r
    return geom.buffer(d, quad_segs=BUFFER_SEGMENTS)


def _shape_geometry(shape, r: float, upper: bool):
    from shapely.geometry import Polygon, box

    if isinstance(shape, Circle):
        return Polygon(_ring(shape.center, shape.radius + r, circumscribed=upper))
    if isinstance(shape, Annulus):
        outer = _ring(shape.center, shape.r_outer + r, circumscribed=upper)
        inner_r = shape.r_inner - r
        if inner_r <= 0:
            return Polygon(outer)
        return Polygon(outer, [_ring(shape.center, inner_r, circumscribed=not upper)[::-1]])
    if isinstance(shape, Ellipsoid) and len(shape.radii) == 2:
        t = np.linspace(0.0, 2 * np.pi, CIRCLE_SIDES, endpoint=False)
        k = 1.0 / math.cos(math.pi / CIRCLE_SIDES) if upper else 1.0
        pts = np.asarray(shape.center) + k * np.column_stack([shape.radii[0] * np.cos(t), shape.radii[1] * np.sin(t)])
        return _inflate(Polygon(pts), r, upper)
    if isinstance(shape, Box):
        return _inflate(box(*shape.min[:2], *shape.max[:2]), r, upper)
    if isinstance(shape, Prism):
        return _inflate(Polygon(shape.vertices), r, upper)
    raise TypeError(f"no 2D reference geometry for {shape.type}")


def visibility_shortest(scenario: skyroute.Scenario, *, upper: bool) -> float:
    """Shortest start-goal length (m) in the bounds minus the inflated shapes, by visibility graph."""
    import shapely
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import dijkstra
    from shapely.geometry import Point, box
    from shapely.ops import unary_union

    r = scenario.vehicle.radius
    shapes = [s for _, _, s in scenario.all_shapes()]
    blocked = unary_union([_shape_geometry(s, r, upper) for s in shapes]) if shapes else None
    world = box(*scenario.bounds.min, *scenario.bounds.max)
    free = world.difference(blocked) if blocked is not None else world
    polys = list(getattr(free, "geoms", [free]))
    start, goal = scenario.start_point, scenario.goal_point
    nodes = [start, goal]
    for poly in polys:
        for ring in (poly.exterior, *poly.interiors):
            nodes.extend(np.asarray(ring.coords)[:-1])
    nodes = np.unique(np.round(np.asarray(nodes, float), 12), axis=0)
    i_s = int(np.argmin(np.linalg.norm(nodes - start, axis=1)))
    i_g = int(np.argmin(np.linalg.norm(nodes - goal, axis=1)))
    ii, jj = np.triu_indices(len(nodes), 1)
    lines = shapely.linestrings(np.stack([nodes[ii], nodes[jj]], axis=1))
    ok = shapely.covers(free.buffer(1e-9 * max(1.0, float(np.max(scenario.bounds.hi)))), lines)
    length = np.linalg.norm(nodes[ii] - nodes[jj], axis=1)
    g = csr_matrix((length[ok], (ii[ok], jj[ok])), shape=(len(nodes), len(nodes)))
    dist = dijkstra(g, directed=False, indices=i_s)
    if not free.covers(Point(start)):
        return float("nan")
    return float(dist[i_g])


# ---- runs -------------------------------------------------------------------------------------


def _worlds(quick: bool) -> list[tuple[str, skyroute.Scenario]]:
    out = [(name, skyroute.load_scenario(EXAMPLES / f"{name}.toml")) for name in ("paper_2d", "bug2_wall", "paper_3d")]
    try:
        from benchmarks.worlds import random_world_2d, random_world_3d
    except ImportError:  # pragma: no cover - the generators ship with the benchmarks
        random_world_2d = random_world_3d = None
    if random_world_2d is not None:
        out += [(f"random_2d_{k}", random_world_2d(k)) for k in range(2 if quick else 6)]
        out += [(f"random_3d_{k}", random_world_3d(k)) for k in range(1 if quick else 3)]
    return out


def _timed(fn, repeats: int):
    walls, cpus, out = [], [], None
    for _ in range(repeats):
        t, c = time.perf_counter(), time.process_time()
        out = fn()
        walls.append(time.perf_counter() - t)
        cpus.append(time.process_time() - c)
    return float(np.median(walls)), float(np.median(cpus)), out


def _row(name, scenario, mode, traj, wall, cpu, plan):
    ok = traj.status is RefineStatus.SUCCESS and traj.verification.ok
    return {"world": name, "dim": scenario.dim, "start": mode, "planner": plan.planner, "N": len(traj.waypoints),
            "status": traj.status.value, "verified success": ok, "iterations": traj.report.iterations,
            "rounds": traj.report.rounds, "ipopt s": round(traj.report.solve_time_s, 4),
            "wall s": round(wall, 4), "cpu s": round(cpu, 4), "length": round(traj.length, 4),
            "cost": round(traj.report.cost_after.total, 6), "plan length": round(plan.length, 4),
            "max turn deg": round(traj.verification.max_turn_deg, 3),
            "max climb deg": round(traj.verification.max_climb_deg, 3)}


def run(quick: bool = False) -> dict:
    repeats = 1 if quick else 3
    planner = "aca" if "aca" in skyroute.planners() else "lattice"
    rows, lengths = [], []
    for name, scenario in _worlds(quick):
        plan = skyroute.plan(scenario, planner, weights=LENGTH_ONLY, seed=0)
        if not plan:
            plan = skyroute.plan(scenario, "lattice", weights=LENGTH_ONLY)
        skyroute.refine(plan)  # build and cache the structure: the timings are of re-solves
        wall, cpu, warm = _timed(lambda plan=plan: skyroute.refine(plan), repeats)
        rows.append(_row(name, scenario, "warm", warm, wall, cpu, plan))
        skyroute.refine(plan, cold_start=True)
        wall, cpu, cold = _timed(lambda plan=plan: skyroute.refine(plan, cold_start=True), 1)
        rows.append(_row(name, scenario, "cold", cold, wall, cpu, plan))
        if scenario.dim == 2:
            lower = visibility_shortest(scenario, upper=False)
            upper = visibility_shortest(scenario, upper=True)
            lengths.append({"world": name, "visibility lower": round(lower, 4), "visibility upper": round(upper, 4),
                            "reference": REFERENCE_VISIBILITY.get(name), "plan length": round(plan.length, 4),
                            "refined length": round(warm.length, 4), "ratio (refined / lower)": round(warm.length / lower, 6),
                            "verified": warm.verification.ok})
    warm = [r for r in rows if r["start"] == "warm"]
    cold = [r for r in rows if r["start"] == "cold"]
    both = [(w, c) for w, c in zip(warm, cold, strict=True) if w["verified success"] and c["verified success"]]
    med_w = float(np.median([w["iterations"] for w, _ in both])) if both else float("nan")
    med_c = float(np.median([c["iterations"] for _, c in both])) if both else float("nan")
    ratio_max = max((r["ratio (refined / lower)"] for r in lengths), default=float("nan"))
    p3 = next((r for r in warm if r["world"] == "paper_3d"), None)
    t2 = [r["wall s"] for r in warm if r["dim"] == 2 and r["N"] == 40]
    t3 = [r["wall s"] for r in warm if r["dim"] == 3 and r["N"] == 60]
    c2 = [r["cpu s"] for r in warm if r["dim"] == 2 and r["N"] == 40]
    c3 = [r["cpu s"] for r in warm if r["dim"] == 3 and r["N"] == 60]
    ref_ok = all(r["reference"] is None or abs(r["visibility lower"] - r["reference"]) < 2e-3 * r["reference"]
                 or abs(r["visibility upper"] - r["reference"]) < 2e-3 * r["reference"] for r in lengths)
    warm_rate = sum(r["verified success"] for r in warm) / max(len(warm), 1)
    cold_rate = sum(r["verified success"] for r in cold) / max(len(cold), 1)
    p3_ok = p3 is not None and p3["verified success"] and p3["length"] <= OMPL_PAPER_3D
    targets = [
        {"target": "warm start: 100% verified success", "measured": f"{warm_rate:.0%} (cold start {cold_rate:.0%})",
         "met": warm_rate == 1.0},
        {"target": "warm IPOPT iterations <= 0.5 x cold (median where both succeed)",
         "measured": f"{med_w:.0f} vs {med_c:.0f} over {len(both)} worlds", "met": bool(both) and med_w <= 0.5 * med_c},
        {"target": "length-only 2D: refined <= 1.002 x visibility optimum (vs its lower bound)",
         "measured": f"max ratio {ratio_max:.5f}", "met": ratio_max <= 1.002},
        {"target": f"paper_3d <= {OMPL_PAPER_3D:.0f} m meeting turn/climb limits",
         "measured": f"{p3['length']:.1f} m, turn {p3['max turn deg']:.1f} deg, climb {p3['max climb deg']:.1f} deg" if p3 else "n/a",
         "met": p3_ok},
        {"target": "refinement time median, 2D / 40 waypoints <= 0.2 s",
         "measured": f"{np.median(t2):.3f} s wall ({np.median(c2):.3f} s CPU)" if t2 else "n/a",
         "met": bool(t2) and float(np.median(t2)) <= 0.2},
        {"target": "refinement time median, 3D / 60 waypoints <= 0.5 s",
         "measured": f"{np.median(t3):.3f} s wall ({np.median(c3):.3f} s CPU)" if t3 else "n/a",
         "met": bool(t3) and float(np.median(t3)) <= 0.5},
        {"target": "visibility-graph reference reproduces paper_2d 29.2928 / bug2_wall 129.6080",
         "measured": ", ".join(f"{r['world']} [{r['visibility lower']}, {r['visibility upper']}]" for r in lengths
                               if r["reference"] is not None), "met": ref_ok},
    ]
    return {"description": __doc__.strip().splitlines()[0] + f" Planner: {planner} (seed 0), weights: length only; "
            "times are medians of re-solves with the structure cached (first build excluded).",
            "targets": targets, "tables": {"warm vs cold": rows, "length vs visibility optimum (2D)": lengths}}
