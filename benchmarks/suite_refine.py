"""Refinement as a user meets it: first call in a fresh process and re-solve, on example and random worlds.

Per world: status, first-call and re-solve wall/CPU time, IPOPT iterations, corridor rounds, weighted
cost before and after; for 2D worlds with length-only weights, the ratio of the refined length to the exact visibility-graph
shortest path (shapely, obstacles and no-fly zones inflated by the vehicle radius; round shapes
bracketed by inscribed and circumscribed polygons, so the true optimum lies in [lower, upper] and the
ratio is taken against the lower bound, the conservative side).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

import skyroute
from skyroute.core.geometry import Annulus, Box, Circle, Ellipsoid, Prism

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


EXAMPLE_WORLDS = ("paper_2d", "bug2_wall", "shapes_2d", "paper_3d", "shapes_3d", "mesh_box")


def _specs(quick: bool) -> list[dict]:
    # Twice the minimum counts: on seeds 10-29 alone, 3D SUCCESS was once 16/20 while seeds 0-9
    # (the ones tuned against) showed 10/10.
    n2, n3, n_len, n_p2, n_p3 = (4, 2, 3, 2, 1) if quick else (60, 40, 12, 20, 8)
    specs = [{"world": w, "weights": "paper"} for w in EXAMPLE_WORLDS]
    specs += [{"world": w, "weights": "length"} for w in ("paper_2d", "bug2_wall")]
    specs += [{"world": f"random_2d_{k}", "weights": "paper"} for k in range(n2)]
    specs += [{"world": f"random_2d_{k}", "weights": "length"} for k in range(n_len)]
    specs += [{"world": f"random_3d_{k}", "weights": "paper"} for k in range(n3)]
    # Extruded polygons and an annulus (the corridor's convex pieces): outside the populations,
    # so the timing targets below keep the worlds they were set on; the safety targets cover them.
    specs += [{"world": f"prisms_2d_{k}", "weights": "paper"} for k in range(n_p2)]
    specs += [{"world": f"prisms_3d_{k}", "weights": "paper"} for k in range(n_p3)]
    return specs


def _fresh(spec: dict) -> dict:
    """Run one spec in a fresh interpreter with an empty kernel cache (what a new user meets), then the
    first call once more in another fresh interpreter on the cache the first one filled (a returning
    user); returns the first run's row with the second's first call as ``first call, kernels cached s``."""
    import json
    import os
    import subprocess
    import sys
    import tempfile

    root = Path(__file__).resolve().parent.parent

    def worker(spec: dict, cache: str) -> dict:
        env = {**os.environ, "SKYROUTE_CACHE_DIR": cache}
        env.pop("SKYROUTE_KERNELS", None)
        proc = subprocess.run([sys.executable, "-m", "benchmarks.refine_worker", json.dumps(spec)], cwd=root,
                              capture_output=True, text=True, timeout=600, env=env)
        if proc.returncode != 0:
            tail = (proc.stderr.strip().splitlines() or ["?"])[-1]
            return {"world": spec["world"], "weights": spec["weights"], "status": "ERROR", "message": tail[:160]}
        return json.loads(proc.stdout.strip().splitlines()[-1])

    with tempfile.TemporaryDirectory(prefix="skyroute-kernels-") as cache:
        row = worker(spec, cache)
        if row.get("status") not in ("ERROR", "NO_PLAN"):
            again = worker({**spec, "first_only": True}, cache)
            row["first call, kernels cached s"] = again.get("first call s")
            row["kernels cached compiled"] = again.get("compiled")
    return row


def _median(values):
    return float(np.median(values)) if values else float("nan")


def run(quick: bool = False) -> dict:
    rows = [_fresh(spec) for spec in _specs(quick)]
    lengths = []
    for r in rows:
        if r.get("weights") != "length" or r.get("dim") != 2 or "length" not in r:
            continue
        from benchmarks.refine_worker import _world

        scenario = _world(r["world"])
        lower = visibility_shortest(scenario, upper=False)
        lengths.append({"world": r["world"], "visibility lower": round(lower, 4),
                        "reference": REFERENCE_VISIBILITY.get(r["world"]), "refined length": r["length"],
                        "ratio": round(r["length"] / lower, 6), "status": r["status"]})
    ex = [r for r in rows if r["world"] in EXAMPLE_WORLDS]
    rnd2 = [r for r in rows if r["world"].startswith("random_2d") and r["weights"] == "paper"]
    rnd3 = [r for r in rows if r["world"].startswith("random_3d")]
    prisms = [r for r in rows if r["world"].startswith("prisms_")]
    ok = [r for r in rows if "first call s" in r and not r["world"].startswith("prisms_")]

    def rate(rs):
        return sum(bool(r.get("success")) for r in rs) / max(len(rs), 1)

    f2 = [r["first call s"] for r in ok if r["dim"] == 2]
    f3 = [r["first call s"] for r in ok if r["dim"] == 3]
    r2 = [r["re-solve s"] for r in ok if r["dim"] == 2]
    r3 = [r["re-solve s"] for r in ok if r["dim"] == 3]
    s2 = [r["switch call s"] for r in ok if r["dim"] == 2 and "switch call s" in r]
    s3 = [r["switch call s"] for r in ok if r["dim"] == 3 and "switch call s" in r]
    c2 = [r["first call, kernels cached s"] for r in ok if r["dim"] == 2 and r.get("first call, kernels cached s")]
    c3 = [r["first call, kernels cached s"] for r in ok if r["dim"] == 3 and r.get("first call, kernels cached s")]
    worse = [r["world"] for r in rows if "first call s" in r and r["status"] == "SUCCESS" and r.get("plan verified")
             and r["cost after"] > r["cost before"] * (1 + 1e-9)]
    unsafe = [r["world"] for r in rows if r.get("usable") is False and r.get("status") in ("SUCCESS",)]
    rnd_len = [x for x in lengths if x["world"].startswith("random")]
    within = sum(x["ratio"] <= 1.005 for x in rnd_len) / max(len(rnd_len), 1)
    paper_len = {x["world"]: x["ratio"] for x in lengths if not x["world"].startswith("random")}
    p3 = next((r for r in ok if r["world"] == "paper_3d"), None)
    targets = [
        {"target": "SUCCESS on every example world (Paper A weights)",
         "measured": ", ".join(f"{r['world']} {r['status']}" for r in ex), "met": rate(ex) == 1.0},
        {"target": "SUCCESS on >= 98% of random 2D worlds (100 m, 20-40 circles and boxes)",
         "measured": f"{rate(rnd2):.0%} of {len(rnd2)}", "met": rate(rnd2) >= 0.98},
        {"target": "SUCCESS on >= 98% of random 3D worlds (cones, cylinders, spheres)",
         "measured": f"{rate(rnd3):.0%} of {len(rnd3)}", "met": rate(rnd3) >= 0.98},
        {"target": "no output marked SUCCESS that fails verification", "measured": f"{len(unsafe)} such",
         "met": not unsafe},
        {"target": "first call (fresh process, build included), 2D: median <= 0.5 s, worst <= 3 s",
         "measured": f"median {_median(f2):.2f} s, worst {max(f2, default=float('nan')):.2f} s over {len(f2)}",
         "met": bool(f2) and _median(f2) <= 0.5 and max(f2) <= 3.0},
        {"target": "first call, 3D: median <= 1.5 s (paper_3d), worst <= 5 s",
         "measured": f"median {_median(f3):.2f} s, worst {max(f3, default=float('nan')):.2f} s over {len(f3)}; "
                     f"paper_3d {p3['first call s'] if p3 else float('nan'):.2f} s",
         "met": bool(f3) and _median(f3) <= 1.5 and max(f3) <= 5.0},
        {"target": "prism and annulus worlds (not an issue target): SUCCESS reported",
         "measured": f"2D {rate([r for r in prisms if r.get('dim') == 2]):.0%} of {sum(r.get('dim') == 2 for r in prisms)}, "
                     f"3D {rate([r for r in prisms if r.get('dim') == 3]):.0%} of {sum(r.get('dim') == 3 for r in prisms)}; "
                     f"first call median {_median([r['first call s'] for r in prisms if 'first call s' in r]):.2f} s",
         "met": rate(prisms) >= 0.98},
        {"target": "re-solve in a warm process: median <= 0.1 s 2D, <= 0.3 s 3D",
         "measured": f"2D {_median(r2):.2f} s, 3D {_median(r3):.2f} s (compiled kernels in "
                     f"{sum(bool(r.get('re-solve compiled')) for r in ok)} of {len(ok)}); the call before it, which "
                     f"moves the model to those kernels once a process: 2D {_median(s2):.2f} s, 3D {_median(s3):.2f} s",
         "met": _median(r2) <= 0.1 and _median(r3) <= 0.3},
        {"target": "first call, kernels cached (a second fresh process; not an issue target): reported",
         "measured": f"2D median {_median(c2):.2f} s, worst {max(c2, default=float('nan')):.2f} s; "
                     f"3D median {_median(c3):.2f} s, worst {max(c3, default=float('nan')):.2f} s",
         "met": bool(c2) and bool(c3)},
        {"target": "refined weighted cost <= the discrete plan's whenever SUCCESS and the plan verifies (else a labelled fallback)",
         "measured": f"{len(worse)} SUCCESS above the plan", "met": not worse},
        {"target": "length-only: refined <= 1.005 x visibility optimum on >= 90% of random 2D worlds",
         "measured": f"{within:.0%} of {len(rnd_len)}", "met": within >= 0.9},
        {"target": "length-only: <= 1.002 x on paper_2d and bug2_wall",
         "measured": ", ".join(f"{k} {v:.5f}" for k, v in paper_len.items()),
         "met": bool(paper_len) and all(v <= 1.002 for v in paper_len.values())},
    ]
    return {"description": __doc__.strip().splitlines()[0] + " Every row is a fresh process with an empty kernel "
            "cache: `first call` is the first refine() (CasADi/OSQP import, model build, corridor rounds, "
            "verification; the compiled kernels are built in the background meanwhile); `re-solve` repeats it with "
            "the model cached and on the compiled kernels (the call before it, `switch call`, is the one that moved it onto them); `first call, kernels cached` is the first call in a "
            "second fresh process on the same cache.", "targets": targets,
            "tables": {"refinement per world": rows, "length vs visibility optimum (2D, length-only)": lengths}}
