"""Fuzz: >= 1,000 random worlds planned and judged by checks independent of the planner's collision code.

Each world draws its scale (1 m to 10 km), dimension, vehicle radius and a mix of every shape type
(circles, boxes, prisms, ellipses and annulus zones in 2D; spheres, boxes, cylinders, cones,
ellipsoids and closed meshes in 3D). Every world is planned by the exact lattice search, every fifth
also by ACA and ACO on a small budget, and a subset is refined. A result that says it is usable
(``bool(plan)`` / ``bool(trajectory)``) is then checked without ``CollisionWorld``:

- endpoints at the start and goal, every waypoint inside the bounds (and the altitude band in 3D);
- python-fcl capsules swept along each segment against FCL objects built here from the shapes that
  FCL represents exactly (boxes, spheres, cylinders, 2D circles as slabs), counting contacts deeper
  than ``1e-6`` of the world's extent;
- the exact analytic signed distance of every shape sampled every 1/64 of the lattice spacing along
  the path (``Shape.sdf``; meshes by their winding number);
- for trajectories, the turn limit measured from the waypoints.

The target is 0 usable-but-invalid outputs.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import fcl
import numpy as np

import skyroute
from skyroute.core.meshio import icosphere, write_obj
from skyroute.core.plan import Termination
from skyroute.io import scenario_from_dict

N_WORLDS, N_QUICK = 1000, 60
REFINE_EVERY = 50  # one world in REFINE_EVERY is refined (2D, where refinement takes about a second)
# Shape odds: ellipsoids (an iterative distance) and meshes (an FCL query per point) cost 10-50x more
# per world than the rest, so they are rarer, to keep 1,000 worlds within minutes.
_P2 = [0.37, 0.35, 0.25, 0.03]
_P3 = [0.26, 0.26, 0.23, 0.21, 0.03, 0.01]
COLONY_EVERY = 20  # one world in COLONY_EVERY is also planned by ACA and ACO (10 iterations)


def _shape_2d(rng, w: float, h: float, scale: float) -> dict:
    c = rng.uniform([0, 0], [w, h])
    r = float(rng.uniform(0.03, 0.09) * scale)
    kind = rng.choice(["circle", "box", "prism", "ellipsoid"], p=_P2)
    if kind == "circle":
        return {"type": "circle", "center": c.tolist(), "radius": r}
    if kind == "box":
        return {"type": "box", "min": (c - r).tolist(), "max": (c + rng.uniform(0.5, 1.5, 2) * r).tolist()}
    if kind == "ellipsoid":
        return {"type": "ellipsoid", "center": c.tolist(), "radii": (r * rng.uniform(0.4, 1.2, 2)).tolist()}
    ang = np.sort(rng.uniform(0, 2 * np.pi, 5))
    pts = c + r * np.column_stack([np.cos(ang), np.sin(ang)]) * rng.uniform(0.6, 1.2, (5, 1))
    return {"type": "prism", "vertices": pts.tolist()}


def _shape_3d(rng, size: np.ndarray, scale: float, mesh_file: str) -> dict:
    c = rng.uniform([0, 0], size[:2])
    r = float(rng.uniform(0.04, 0.11) * scale)
    top = float(size[2])
    kind = rng.choice(["sphere", "box", "cylinder", "cone", "ellipsoid", "mesh"], p=_P3)
    z = float(rng.uniform(0.2, 0.7) * top)
    if kind == "sphere":
        return {"type": "sphere", "center": [*c.tolist(), z], "radius": r}
    if kind == "box":
        return {"type": "box", "min": [*(c - r).tolist(), 0.0], "max": [*(c + r).tolist(), z]}
    if kind == "cylinder":
        return {"type": "cylinder", "center": c.tolist(), "radius": r, "z_min": 0.0, "z_max": z}
    if kind == "cone":
        return {"type": "cone", "base": [*c.tolist(), 0.0], "radius": r, "height": z}
    if kind == "ellipsoid":
        return {"type": "ellipsoid", "center": [*c.tolist(), z], "radii": (r * rng.uniform(0.5, 1.2, 3)).tolist()}
    return {"type": "mesh", "file": mesh_file, "scale": r, "offset": [*c.tolist(), z]}


def random_world(seed: int, base_dir: Path):
    """A random valid scenario (2D or 3D) and its lattice resolution; None when the draw is invalid."""
    rng = np.random.default_rng(seed)
    dim = 2 if rng.random() < 0.6 else 3
    unit = float(10 ** rng.uniform(0, 4))  # 1 m .. 10 km worlds
    size = np.array([unit, unit * rng.uniform(0.5, 1.5)] + ([unit * rng.uniform(0.2, 0.5)] if dim == 3 else []))
    scale = float(size[:2].min())
    ends = np.array([0.08, 0.92])[:, None] * size
    if dim == 3:
        ends[:, 2] = 0.5 * size[2]
    n = int(rng.integers(2, 12))
    shapes = [_shape_2d(rng, *size, scale) if dim == 2 else _shape_3d(rng, size, scale, "ball.obj") for _ in range(n)]
    n_fly = int(rng.integers(0, 3))
    no_fly = [_shape_2d(rng, *size[:2], scale) if dim == 2 else _shape_3d(rng, size, scale, "ball.obj") for _ in range(n_fly)]
    if dim == 2 and rng.random() < 0.3:
        c = rng.uniform([0, 0], size)
        no_fly.append({"type": "annulus", "center": c.tolist(), "r_inner": 0.04 * scale, "r_outer": 0.08 * scale})
    data = {
        "name": f"fuzz-{seed}", "bounds": {"min": [0.0] * dim, "max": size.tolist()},
        "start": {"position": ends[0].tolist()}, "goal": {"position": ends[1].tolist()},
        "vehicle": {"radius": float(rng.choice([0.0, 0.005, 0.01]) * scale), "max_turn_deg": float(rng.choice([45.0, 90.0, 180.0]))},
        "obstacles": shapes, "no_fly": no_fly,
    }
    if dim == 3:
        data["vehicle"].update(max_climb_deg=45.0, max_dive_deg=45.0)
    try:
        scenario = scenario_from_dict(data, base_dir=base_dir)
    except skyroute.ScenarioError:
        return None, None  # e.g. a shape drawn over the start: a valid refusal, not a fuzz case
    res = float(scale / rng.uniform(10, 16)) if dim == 2 else float(scale / rng.uniform(5, 8))
    return scenario, res


# ---- the independent judge ----------------------------------------------------------------------


def _fcl_objects(scenario) -> list:
    """FCL objects for the shapes FCL represents exactly, built here (not by skyroute's CollisionWorld)."""
    out = []
    slab = 1.0
    for s in (*scenario.obstacles, *scenario.no_fly):
        if s.type == "circle":
            out.append(fcl.CollisionObject(fcl.Cylinder(s.radius, 2 * slab), fcl.Transform(np.r_[s.center, 0.0])))
        elif s.type == "sphere":
            out.append(fcl.CollisionObject(fcl.Sphere(s.radius), fcl.Transform(np.asarray(s.center, float))))
        elif s.type == "box":
            lo, hi = np.asarray(s.min, float), np.asarray(s.max, float)
            if scenario.dim == 2:
                lo, hi = np.r_[lo, -slab], np.r_[hi, slab]
            elif len(lo) == 2:
                lo, hi = np.r_[lo, scenario.bounds.min[2]], np.r_[hi, scenario.bounds.max[2]]
            out.append(fcl.CollisionObject(fcl.Box(*(hi - lo)), fcl.Transform((lo + hi) / 2)))
        elif s.type == "cylinder":
            z0 = s.z_min if s.z_min is not None else scenario.bounds.min[2]
            z1 = s.z_max if s.z_max is not None else scenario.bounds.max[2]
            out.append(fcl.CollisionObject(fcl.Cylinder(s.radius, z1 - z0), fcl.Transform(np.r_[s.center, (z0 + z1) / 2])))
    return out


def _capsule(a, b, r):
    a, b = (np.r_[v, 0.0] if len(v) == 2 else np.asarray(v, float) for v in (a, b))
    axis = b - a
    length = float(np.linalg.norm(axis))
    if length < 1e-12:
        return fcl.CollisionObject(fcl.Sphere(max(r, 1e-12)), fcl.Transform(a))
    z = axis / length
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return fcl.CollisionObject(fcl.Capsule(max(r, 1e-12), length), fcl.Transform(np.column_stack([x, np.cross(z, x), z]), (a + b) / 2))


def judge(scenario, path: np.ndarray, spacing: float, *, turn_limit: bool = False) -> list[str]:
    """Why ``path`` is invalid (empty when it is valid), by checks independent of CollisionWorld."""
    p = np.asarray(path, float)
    ext = float(np.max(scenario.bounds.hi - scenario.bounds.lo))
    tol = 1e-6 * ext
    bad = []
    if len(p) < 2 or not np.all(np.isfinite(p)):
        return ["degenerate path"]
    if np.linalg.norm(p[0] - scenario.start_point) > tol or np.linalg.norm(p[-1] - scenario.goal_point) > tol:
        bad.append("endpoints")
    if np.any(p < scenario.bounds.lo - tol) or np.any(p > scenario.bounds.hi + tol):
        bad.append("bounds")
    band = scenario.vehicle.altitude
    if band is not None and scenario.dim == 3:
        agl = scenario.altitude_agl(p)
        if np.any(agl < band.min - tol) or np.any(agl > band.max + tol):
            bad.append("altitude band")
    r = scenario.vehicle.radius
    req = fcl.CollisionRequest(num_max_contacts=4, enable_contact=True)
    objects = _fcl_objects(scenario)
    for a, b in zip(p[:-1], p[1:], strict=True):
        cap = _capsule(a, b, r)
        for obj in objects:
            res = fcl.CollisionResult()
            if fcl.collide(cap, obj, req, res) and max((c.penetration_depth for c in res.contacts), default=0.0) > tol:
                bad.append("fcl contact")
                break
    seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
    k = np.maximum(2, np.ceil(seg / (spacing / 64)).astype(int))
    pts = np.vstack([a + np.linspace(0, 1, n)[:, None] * (b - a) for a, b, n in zip(p[:-1], p[1:], k, strict=True)])
    d = min((float(s.sdf(pts).min()) for s in (*scenario.obstacles, *scenario.no_fly)), default=np.inf)
    if d - r < -max(tol, 1e-3 * spacing):
        bad.append(f"sdf {d - r:.3g}")
    if turn_limit:
        v = np.diff(p[:, :2], axis=0)
        v = v[np.linalg.norm(v, axis=1) > tol]
        if len(v) > 1:
            cos = np.einsum("ij,ij->i", v[:-1], v[1:]) / np.linalg.norm(v[:-1], axis=1) / np.linalg.norm(v[1:], axis=1)
            if np.degrees(np.arccos(np.clip(cos, -1, 1))).max() > scenario.vehicle.max_turn_deg + 0.5:
                bad.append("turn limit")
    return bad


def _fuzz_one(seed: int, base_dir: str) -> tuple[dict, list[dict]]:
    """Plan (and maybe refine) world ``seed``; counters and the usable-but-invalid outputs."""
    counts = dict.fromkeys(("worlds", "refused draws", "plans", "usable", "refined", "usable refined"), 0)
    invalid: list[dict] = []
    scenario, res = random_world(seed, Path(base_dir))
    if scenario is None:
        counts["refused draws"] = 1
        return counts, invalid
    counts["worlds"] = 1
    planners = ["lattice"] + (["aca", "aco"] if seed % COLONY_EVERY == 0 else [])
    for name in planners:
        term = Termination(max_iterations=10) if name != "lattice" else None
        plan = skyroute.plan(scenario, name, resolution=res, seed=seed, termination=term)
        counts["plans"] += 1
        if not plan:
            continue
        counts["usable"] += 1
        why = judge(scenario, plan.waypoints, res)
        if why:
            invalid.append({"seed": seed, "planner": name, "output": "plan", "why": ", ".join(why)})
        if name == "lattice" and scenario.dim == 2 and seed % REFINE_EVERY == 1:
            from skyroute.refine import refine

            traj = refine(plan, time_limit=10.0)
            counts["refined"] += 1
            if traj:
                counts["usable refined"] += 1
                why = judge(scenario, traj.waypoints, res, turn_limit=True)
                if why:
                    invalid.append({"seed": seed, "planner": name, "output": "trajectory", "why": ", ".join(why)})
    return counts, invalid


def run(quick: bool = False) -> dict:
    import os
    from concurrent.futures import ProcessPoolExecutor

    n_worlds = N_QUICK if quick else N_WORLDS
    total = dict.fromkeys(("worlds", "refused draws", "plans", "usable", "refined", "usable refined"), 0)
    invalid: list[dict] = []
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        v, t = icosphere(2)
        write_obj(Path(tmp) / "ball.obj", v, t)
        # Draws are refused now and then (a shape over the start), so seeds are drawn in rounds until enough worlds.
        next_seed = 1
        with ProcessPoolExecutor(max_workers=os.cpu_count() or 1) as pool:
            while total["worlds"] < n_worlds:
                batch = range(next_seed, next_seed + int(1.25 * (n_worlds - total["worlds"])) + 1)
                next_seed = batch.stop
                for counts, bad in pool.map(_fuzz_one, batch, [tmp] * len(batch), chunksize=4):
                    for k, v in counts.items():
                        total[k] += v
                    invalid += bad
    elapsed = time.perf_counter() - t0
    rows = [{**total, "usable but invalid": len(invalid), "wall s": elapsed, "workers": os.cpu_count()}]
    targets = [
        {"target": ">= 1,000 random worlds per run", "measured": f"{total['worlds']:,}", "met": total["worlds"] >= 1000},
        {"target": "0 usable-but-invalid outputs (independent FCL + analytic SDF judge)", "measured": str(len(invalid)),
         "met": not invalid},
    ]
    return {"description": __doc__.strip().split("\n\n")[0], "targets": targets,
            "tables": {"fuzz": rows, "usable but invalid": invalid[:50]}}
