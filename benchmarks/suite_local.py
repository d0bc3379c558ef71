"""Local planners (Paper B): APF, Bug2 and APF+Bug2 on the example worlds and a seeded random 2D suite,
the brief-sensor-failure experiment, beside Paper B's Table 4 and Secs. 5.2-5.3."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from skyroute.core.collision import CollisionWorld
from skyroute.core.local import Bug2, PotentialField, PotentialFieldBug2, Sensor, simulate
from skyroute.errors import ScenarioError
from skyroute.io import load_scenario, scenario_from_dict

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
# Paper B Table 4 (bar-shaped obstacle): APF fails; "average time" (units unstated) and shortest length.
PAPER_TABLE4 = {"apf": (None, None), "bug2": (21.04, 191.802), "apf-bug2": (19.22, 184.361)}
# Paper B Secs. 5.2-5.3: minimum distance to the obstacle without / with the expanded-range rule (m).
PAPER_FAULT = {"sensor_fault": (2.446, 3.418), "sensor_fault_moving": (2.325, 3.563)}
WORLDS = ("bug2_wall", "u_trap", "sensor_fault", "sensor_fault_moving")


def planners() -> dict:
    return {"apf": PotentialField(), "bug2": Bug2(), "apf-bug2": PotentialFieldBug2()}


def random_world(seed: int, size: float = 60.0, n_shapes: int = 8):
    """A seeded 2D world of ``size`` x ``size`` m: circles (r 1.5-4 m) and boxes (3-10 m sides) scattered
    between a start and a goal in opposite corners, every shape at least 6 m from both."""
    rng = np.random.default_rng(seed)
    start, goal = np.array([3.0, 3.0]), np.array([size - 3.0, size - 3.0])
    shapes: list[dict] = []
    while len(shapes) < n_shapes:  # rejection sampling; bounded by the draw count below
        c = rng.uniform(0.15 * size, 0.85 * size, 2)
        if rng.random() < 0.5:
            r = float(rng.uniform(1.5, 4.0))
            shape, reach = {"type": "circle", "center": c.round(3).tolist(), "radius": round(r, 3)}, r
        else:
            half = rng.uniform(1.5, 5.0, 2)
            shape = {"type": "box", "min": (c - half).round(3).tolist(), "max": (c + half).round(3).tolist()}
            reach = float(np.linalg.norm(half))
        if min(np.linalg.norm(c - start), np.linalg.norm(c - goal)) > reach + 6.0:
            shapes.append(shape)
        if rng.integers(0, 10_000) == 0:  # pragma: no cover - vanishingly rare; keeps the loop finite
            break
    data = {"name": f"random-{seed}", "bounds": {"min": [0, 0], "max": [size, size]},
            "start": {"position": start.tolist()}, "goal": {"position": goal.tolist()},
            "vehicle": {"radius": 0.3, "speed": 10.0}, "obstacles": shapes}
    return scenario_from_dict(data, source=f"random_world({seed})")


def _row(world: str, name: str, scenario, planner, repeats: int) -> dict:
    times, sim = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        sim = simulate(scenario, planner)
        times.append(time.perf_counter() - t0)
    ok = bool(sim) and CollisionWorld(scenario).path_clear(sim.path)
    return {"world": world, "planner": name, "status": sim.status.value,
            "length m": round(sim.length, 3) if sim else None,
            "flight time s": round(sim.flight_time_s, 3) if sim else None,
            "wall time s": float(np.median(times)), "steps": len(sim.path) - 1,
            "min clearance m": round(sim.min_clearance, 3), "collision-free": ok if sim else None,
            "note": sim.message[:80]}


def _fault_rows() -> list[dict]:
    rows = []
    for world, body in (("sensor_fault", 1), ("sensor_fault_moving", 2)):
        s = load_scenario(EXAMPLES / f"{world}.toml")
        apf = PotentialField(step=0.25)
        t0 = simulate(s, apf, sensor=Sensor()).time_within(body, 4.5)  # the fault starts 4.5 m away
        got = {}
        for rule in (None, "flown", "position"):
            sim = simulate(s, apf, sensor=Sensor(faults=[(t0, t0 + 3.0)], dead_reckoning=rule))
            got[rule] = float(sim.distances[:, body].min())
        paper = PAPER_FAULT[world]
        rows.append({"world": world, "obstacle": s.obstacles[body].name, "fault at s": round(t0, 3),
                     "no rule m": round(got[None], 3), "paper no rule m": paper[0],
                     "rule (d - l) m": round(got["flown"], 3), "paper rule m": paper[1],
                     "rule (dead-reckoned position) m": round(got["position"], 3)})
    return rows


def run(quick: bool = False) -> dict:
    repeats = 1 if quick else 3
    rows = []
    for world in WORLDS:
        s = load_scenario(EXAMPLES / f"{world}.toml")
        for name, planner in planners().items():
            row = _row(world, name, s, planner, repeats)
            if world == "bug2_wall":
                row["paper time"], row["paper length"] = PAPER_TABLE4[name]
            rows.append(row)
        if world == "bug2_wall":  # the like-for-like comparison: the hybrid holding Bug2's 5 m too
            row = _row(world, "apf-bug2 (follow at 5 m)", s, PotentialFieldBug2(follow_distance=5.0), repeats)
            row["paper time"], row["paper length"] = PAPER_TABLE4["apf-bug2"]
            rows.append(row)
    seeds = range(3 if quick else 10)
    random_rows = []
    for seed in seeds:
        try:
            s = random_world(seed)
        except ScenarioError:  # pragma: no cover - the generator keeps start and goal clear
            continue
        for name, planner in planners().items():
            random_rows.append(_row(s.name, name, s, planner, 1))
    summary = []
    for name in planners():
        mine = [r for r in random_rows if r["planner"] == name]
        done = [r for r in mine if r["status"] == "SUCCESS"]
        summary.append({"planner": name, "worlds": len(mine), "success": len(done),
                        "median length m": float(np.median([r["length m"] for r in done])) if done else None,
                        "median wall time s": float(np.median([r["wall time s"] for r in mine])),
                        "all successes collision-free": all(r["collision-free"] for r in done)})
    fault = _fault_rows()
    by = {(r["world"], r["planner"]): r for r in rows}
    ratio = by[("bug2_wall", "apf-bug2")]["length m"] / by[("bug2_wall", "bug2")]["length m"]
    ratio_5m = by[("bug2_wall", "apf-bug2 (follow at 5 m)")]["length m"] / by[("bug2_wall", "bug2")]["length m"]
    targets = [
        {"target": "bug2_wall: APF alone ends in a local minimum", "measured": by[("bug2_wall", "apf")]["status"],
         "met": by[("bug2_wall", "apf")]["status"] == "LOCAL_MINIMUM"},
        {"target": "bug2_wall: APF+Bug2 <= 0.98 x Bug2 length (Paper B 184.361 / 191.802 = 0.961)",
         "measured": f"{ratio:.3f} (following at 5 m like Bug2: {ratio_5m:.3f})", "met": max(ratio, ratio_5m) <= 0.98},
        # Escaping is reaching the goal: an APPROXIMATE run reached it with a vehicle limit broken (a
        # local planner's sharp turns), which the measured column says.
        {"target": "u_trap: APF stuck, APF+Bug2 escapes (reaches the goal)",
         "measured": f"{by[('u_trap', 'apf')]['status']} / {by[('u_trap', 'apf-bug2')]['status']}"
                     + (f" ({by[('u_trap', 'apf-bug2')]['note']})" if by[("u_trap", "apf-bug2")].get("note") else ""),
         "met": by[("u_trap", "apf")]["status"] == "LOCAL_MINIMUM"
                and by[("u_trap", "apf-bug2")]["status"] in ("SUCCESS", "APPROXIMATE")},
        {"target": "sensor fault: below rho = 3 m without the rule, above it with it",
         "measured": "; ".join(f"{r['no rule m']} / {r['rule (d - l) m']}" for r in fault),
         "met": all(r["no rule m"] < 3.0 < r["rule (d - l) m"] for r in fault)},
        {"target": "every SUCCESS path collision-free (FCL)", "measured": "see tables",
         "met": all(r["collision-free"] for r in rows + random_rows if r["status"] == "SUCCESS")},
    ]
    return {
        "description": "Paper B's local planners on one stepping loop (step 0.5 m; APF lambda 1, eta 800, rho0 3 m; "
                       "Bug2 wall distance 5 m, right side). Wall time is ours (s); Paper B's Table 4 time has no stated unit.",
        "targets": targets,
        "rows": rows + random_rows,
        "tables": {"example worlds (Paper B Table 4 beside bug2_wall)": rows,
                   "sensor fault: minimum distance to the obstacle (Paper B Secs. 5.2-5.3)": fault,
                   f"random 2D suite ({len(seeds)} seeded worlds, 60 x 60 m, 8 circles/boxes)": summary,
                   "random 2D suite, per world": random_rows},
    }
