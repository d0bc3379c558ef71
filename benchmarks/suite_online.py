"""Online execution (``skyroute.online.fly``): a seeded suite of 2D worlds with random pop-up obstacles, flown
with each replanning strategy and blind, beside the issue's targets (100% safe flights where a safe path
exists; median replanning time under 0.2 s for ``local`` and under 1 s for ``window`` in 2D)."""

from __future__ import annotations

import math

import numpy as np

import skyroute
from skyroute.core.collision import CollisionWorld
from skyroute.core.local import Sensor
from skyroute.errors import ScenarioError
from skyroute.io import scenario_from_dict
from skyroute.online import fly
from skyroute.online.knowledge import derive
from skyroute.online.replan import resolve_planner

SIZE = (60.0, 40.0)  # world extent (m)
SPEED = 5.0  # m/s
RADIUS = 0.5  # vehicle radius (m)
RESOLUTION = 1.0  # lattice spacing of the global plan (m)
STRATEGIES = ("local", "window", "none")


def popup_world(seed: int, n_map: int = 4, n_popups: int = 2):
    """A seeded 2D world: start on the west edge, goal on the east edge, ``n_map`` known circles and boxes,
    and ``n_popups`` unknown obstacles across the straight start-goal line (walls of 5-12 m across it,
    or discs of radius 1.5-3.5 m), at 30-75% of the way. Most pop-ups are hidden (seen within sensor
    range); one in three appears at a random time instead (known wherever it is from then on).
    """
    rng = np.random.default_rng(seed)
    w, h = SIZE
    start = np.array([3.0, h / 2 + rng.uniform(-8, 8)])
    goal = np.array([w - 3.0, h / 2 + rng.uniform(-8, 8)])
    line = goal - start
    shapes: list[dict] = []
    for _ in range(200):  # rejection sampling, bounded
        if len(shapes) == n_map:
            break
        c = np.array([rng.uniform(0.15 * w, 0.85 * w), rng.uniform(0.1 * h, 0.9 * h)])
        if rng.random() < 0.5:
            r = float(rng.uniform(1.5, 3.5))
            shape, reach = {"type": "circle", "center": c.round(3).tolist(), "radius": round(r, 3)}, r
        else:
            half = rng.uniform(1.5, 4.0, 2)
            shape = {"type": "box", "min": (c - half).round(3).tolist(), "max": (c + half).round(3).tolist()}
            reach = float(np.linalg.norm(half))
        if min(np.linalg.norm(c - start), np.linalg.norm(c - goal)) > reach + 6.0:
            shapes.append(shape)
    events = []
    fractions = np.sort(rng.uniform(0.3, 0.75, n_popups))
    for k, f in enumerate(fractions):
        c = start + f * line + np.array([0.0, rng.uniform(-2.0, 2.0)])
        if rng.random() < 0.5:
            half = np.array([rng.uniform(0.5, 1.0), rng.uniform(2.5, 6.0)])  # a wall across the west-east line
            shape = {"type": "box", "min": (c - half).round(3).tolist(), "max": (c + half).round(3).tolist()}
        else:
            shape = {"type": "circle", "center": c.round(3).tolist(), "radius": round(float(rng.uniform(1.5, 3.5)), 3)}
        ev = {"kind": "obstacle", "name": f"popup-{k}", "shape": shape}
        if k % 3 == 2:
            ev["appear_s"] = round(float(rng.uniform(0.2, 0.6) * f * np.linalg.norm(line) / SPEED), 2)
        else:
            ev["hidden"] = True
        events.append(ev)
    data = {"name": f"popup-{seed}", "bounds": {"min": [0, 0], "max": list(SIZE)},
            "start": {"position": start.round(3).tolist(), "course_deg": 90.0},
            "goal": {"position": goal.round(3).tolist()},
            "vehicle": {"radius": RADIUS, "speed": SPEED, "max_turn_deg": 45.0},
            "obstacles": shapes, "events": events}
    return scenario_from_dict(data, source=f"popup_world({seed})")


def safe_path_exists(scenario, margin: float) -> bool:
    """Whether a path exists with every event known from the start (a lattice path keeping ``margin``)."""
    extra = tuple(ev.shape for ev in scenario.events if ev.shape is not None)
    vehicle = scenario.vehicle.model_copy(update={"radius": scenario.vehicle.radius + margin})
    known = derive(scenario, obstacles=scenario.obstacles + extra, events=(), vehicle=vehicle)
    try:
        return bool(skyroute.plan(known, "lattice", resolution=RESOLUTION))
    except ScenarioError:  # the start or goal itself is blocked once every event is known
        return False


def popups_on_path(scenario, path) -> int:
    """How many pop-ups the global trajectory runs into (the generator aims them at the straight line; the
    global plan may pass clear of some)."""
    r = scenario.vehicle.radius
    hits = 0
    for ev in scenario.events:
        world = CollisionWorld(derive(scenario, obstacles=(ev.shape,), no_fly=(), events=()))
        hits += not world.path_clear(path, r)
    return hits


def _fly_world(scenario) -> list[dict]:
    rows = []
    exists, traj = None, None
    for strategy in STRATEGIES:  # the first flight plans; the others fly its global trajectory
        f = fly(scenario, strategy=strategy, sensor=Sensor(), seed=0, resolution=RESOLUTION, trajectory=traj)
        if not f.global_trajectory:  # no global trajectory to fly: listed, and left out of every rate
            return [{"world": scenario.name, "strategy": s, "status": "NO_PLAN", "note": f.message} for s in STRATEGIES]
        traj = f.global_trajectory
        if exists is None:
            exists = safe_path_exists(scenario, f.margin_m)
            on_path = popups_on_path(scenario, f.global_path)
        times = f.replan_times()
        rows.append({
            "world": scenario.name, "strategy": strategy, "planner": f.planner, "status": f.status.value,
            "safe path exists": exists, "pop-ups on the global path": on_path,
            "safe": bool(f.min_clearance > 0.0), "flown / global": round(f.length / f.global_length, 3),
            "replans": len(f.replans), "accepted": len(f.pieces),
            "median replan s": round(float(np.median(times)), 4) if times.size else None,
            "max replan s": round(float(times.max()), 4) if times.size else None,
            "min clearance m": round(f.min_clearance, 3), "_times": times.tolist(),
        })
    return rows


def run(quick: bool = False) -> dict:
    seeds = range(4 if quick else 24)
    rows: list[dict] = []
    for seed in seeds:
        rows += _fly_world(popup_world(seed))
    summary, targets = [], []
    for strategy in STRATEGIES:
        mine = [r for r in rows if r["strategy"] == strategy and r["status"] != "NO_PLAN"]
        feasible = [r for r in mine if r["safe path exists"]]
        done = [r for r in mine if r["status"] == "SUCCESS"]
        times = np.array([t for r in mine for t in r["_times"]], float)
        summary.append({
            "strategy": strategy, "flights": len(mine),
            "flights meeting a pop-up": sum(r["pop-ups on the global path"] > 0 for r in mine),
            "safe path exists": len(feasible),
            "safe where a path exists": sum(r["safe"] for r in feasible),
            "success rate": round(len(done) / len(mine), 3) if mine else None,
            "median flown / global (successes)": float(np.median([r["flown / global"] for r in done])) if done else None,
            "replans": int(times.size),
            "median replan s": float(np.median(times)) if times.size else None,
            "max replan s": float(times.max()) if times.size else None,
            "min clearance m": min((r["min clearance m"] for r in mine), default=None),
        })
        if strategy != "none":
            s = summary[-1]
            targets.append({"target": f"{strategy}: 100% safe flights where a safe path exists",
                            "measured": f"{s['safe where a path exists']}/{s['safe path exists']}",
                            "met": s["safe where a path exists"] == s["safe path exists"]})
            limit = 0.2 if strategy == "local" else 1.0
            med = s["median replan s"]
            targets.append({"target": f"{strategy}: median replanning time < {limit:g} s (2D)",
                            "measured": "no replans" if med is None else f"{med:.3f} s (max {s['max replan s']:.3f} s)",
                            "met": med is not None and med < limit})
    blind = [r for r in rows if r["strategy"] == "none" and r["status"] != "NO_PLAN"]
    crashed = sum(not r["safe"] for r in blind)
    targets.append({"target": "the pop-ups are real traps: blind flights collide",
                    "measured": f"{crashed}/{len(blind)} collide", "met": crashed > 0})
    for r in rows:
        r.pop("_times", None)
    return {
        "description": (f"skyroute.online.fly on {len(seeds)} seeded {SIZE[0]:g} x {SIZE[1]:g} m worlds (4 known "
                        f"circles/boxes, 2 pop-up walls or discs across the start-goal line; 2 of 3 hidden, seen "
                        f"within the default 6 m sensor range, the rest appearing at a random time). Vehicle "
                        f"radius {RADIUS} m, {SPEED:g} m/s, 45 deg per waypoint; global plan {resolve_planner('aca')} "
                        f"at {RESOLUTION:g} m + refine, flown by every strategy. 'Safe' means the true clearance "
                        f"stayed above 0 at every step; a safe path exists when LatticeSearch finds one with every "
                        f"pop-up known and the flight's margin. Replan time is the wall time of one attempt."),
        "targets": targets,
        "tables": {"per strategy": summary, "per world": rows},
    }


if __name__ == "__main__":  # pragma: no cover - manual run: python -m benchmarks.suite_online
    import json

    out = run(quick=True)
    json.dump(out, open("/dev/stdout", "w"), indent=1, default=lambda x: None if isinstance(x, float) and not math.isfinite(x) else str(x))
