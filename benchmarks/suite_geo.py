"""The bundled real-world mission end to end, as a user meets it, and checked from the source files.

``skyroute plan examples/geo_valley.toml --refine`` runs in a fresh process (wall and CPU time of the
whole command, imports included). The trajectory is then checked without skyroute's terrain or zone
models: against the GeoTIFF's pixels (the highest of the four pixels around each point, at 5 m steps
along the route) and against the GeoJSON / KML polygons in lat/lon (shapely, in a local equirectangular
plane, buffered by the vehicle radius), with each zone's floor and ceiling. Then the trajectory is
exported (QGC .plan and ArduPilot .waypoints) and the .plan imported back.
"""

from __future__ import annotations

import json
import math
import resource
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE = ROOT / "examples" / "geo_valley.toml"
CLI = [sys.executable, "-c", "from skyroute.cli import main; main()"]
STEP_M = 5.0


def _densify(w: np.ndarray, step: float) -> np.ndarray:
    out = [w[:1]]
    for a, b in zip(w[:-1], w[1:], strict=True):
        n = max(int(math.ceil(np.linalg.norm(b - a) / step)), 1)
        out.append(a + (b - a) * (np.arange(1, n + 1) / n)[:, None])
    return np.vstack(out)


def _dem_ceiling(path: Path, lat, lon) -> np.ndarray:
    """The highest of the 2 x 2 pixel centres around each point (m): bilinear sampling never exceeds it."""
    import rasterio

    with rasterio.open(path) as ds:
        z = ds.read(1).astype(float)
        inv = ~ds.transform
        col = inv.a * lon + inv.b * lat + inv.c - 0.5
        row = inv.d * lon + inv.e * lat + inv.f - 0.5
    c0 = np.clip(np.floor(col).astype(int), 0, z.shape[1] - 2)
    r0 = np.clip(np.floor(row).astype(int), 0, z.shape[0] - 2)
    return np.max([z[r0, c0], z[r0 + 1, c0], z[r0, c0 + 1], z[r0 + 1, c0 + 1]], axis=0)


def _zones(scenario_file: Path):
    """(name, lon/lat polygon, floor, ceiling, agl) from the scenario's airspace files, read directly."""
    from shapely.geometry import shape

    doc = tomllib.loads(scenario_file.read_text())
    for entry in doc.get("airspace", []):
        path = scenario_file.parent / entry["file"]
        if path.suffix == ".kml":
            import fastkml

            feats = []
            for pm in fastkml.find_all(fastkml.KML.parse(path), of_type=fastkml.Placemark):
                props = {d.name: d.value for d in pm.extended_data.elements} if pm.extended_data else {}
                feats.append((pm.name, props, pm.geometry.__geo_interface__))
        else:
            feats = [(f["properties"].get("name"), f["properties"], f["geometry"]) for f in json.loads(path.read_text())["features"]]
        for name, props, geom in feats:
            floor, ceiling = props.get("floor", entry.get("floor")), props.get("ceiling", entry.get("ceiling"))
            agl = str(props.get("alt_ref", entry.get("alt_ref", "amsl"))).lower() == "agl"
            yield (name, shape(geom), None if floor is None else float(floor), None if ceiling is None else float(ceiling), agl)


def check_route(trajectory_json: Path, scenario_file: Path) -> dict:
    """Minimum clearance above the DEM pixels (m) and the zones a route enters, from the source files."""
    import pymap3d
    from shapely import prepared
    from shapely.affinity import scale
    from shapely.geometry import Point

    doc = tomllib.loads(scenario_file.read_text())
    o, radius = doc["origin"], float(doc.get("vehicle", {}).get("radius", 0.0))
    w = _densify(np.asarray(json.loads(trajectory_json.read_text())["waypoints"], float), STEP_M)
    lat, lon, alt = pymap3d.enu2geodetic(w[:, 0], w[:, 1], w[:, 2], o["lat"], o["lon"], o["alt_amsl"])
    ground = _dem_ceiling(scenario_file.parent / doc["terrain"]["dem"], lat, lon)
    kx, ky = 111_320.0 * math.cos(math.radians(o["lat"])), 110_574.0  # metres per degree, locally
    entered = []
    for name, poly, floor, ceiling, agl in _zones(scenario_file):
        metric = prepared.prep(scale(poly, kx, ky, origin=(0, 0)).buffer(radius))
        inside = np.array([metric.contains(Point(x * kx, y * ky)) for x, y in zip(lon, lat, strict=True)])
        h = alt - ground if agl else alt
        lo = -np.inf if floor is None else floor - radius
        hi = np.inf if ceiling is None else ceiling + radius
        if np.any(inside & (h >= lo) & (h <= hi)):
            entered.append(name)
    return {"samples": len(w), "min_clearance_above_dem_m": float(np.min(alt - ground)), "zones_entered": entered}


def straight_leg_items(waypoints, plan: dict, origin: dict, turn_deg: float = 0.5) -> tuple[int, int]:
    """(waypoint items, samples) on the straight legs: samples whose heading changes by < ``turn_deg``."""
    import pymap3d

    w = np.asarray(waypoints, float)
    d = np.diff(w, axis=0)
    u = d / np.linalg.norm(d, axis=1, keepdims=True)
    ang = np.degrees(np.arccos(np.clip(np.sum(u[1:] * u[:-1], axis=1), -1, 1)))
    straight = np.r_[False, ang < turn_deg, False]
    home = plan["mission"]["plannedHomePosition"]
    items = [it for it in plan["mission"]["items"] if it["command"] == 16]
    idx = []
    for it in items:
        lat, lon, rel = it["params"][4:7]
        e, n, z = pymap3d.geodetic2enu(lat, lon, home[2] + rel, origin["lat"], origin["lon"], origin["alt_amsl"])
        idx.append(int(np.argmin(np.linalg.norm(w - [e, n, z], axis=1))))
    return int(sum(straight[i] for i in idx)), int(straight.sum())


def _timed(args: list[str]) -> tuple[subprocess.CompletedProcess, float, float]:
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    proc = subprocess.run(args, cwd=ROOT, capture_output=True, text=True, timeout=900)
    wall = time.perf_counter() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return proc, wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def run(quick: bool = False) -> dict:
    rows, targets = [], []
    runs = 1 if quick else 3
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        for k in range(runs):
            proc, wall, cpu = _timed([*CLI, "plan", str(EXAMPLE), "--refine", "--out", str(out)])
            traj = json.loads((out / "trajectory.json").read_text()) if (out / "trajectory.json").is_file() else {}
            rows.append({"run": k + 1, "exit": proc.returncode, "status": traj.get("status"), "wall s": round(wall, 3),
                         "cpu s": round(cpu, 3), "length m": round(traj.get("length", float("nan")), 1),
                         "samples": len(traj.get("waypoints", []))})
        check = check_route(out / "trajectory.json", EXAMPLE)
        subprocess.run([*CLI, "export", str(out / "trajectory.json"), "--format", "qgc"], cwd=ROOT, check=True, capture_output=True)
        subprocess.run([*CLI, "export", str(out / "trajectory.json"), "--format", "ardupilot"], cwd=ROOT, check=True, capture_output=True)
        plan = json.loads((out / "trajectory.plan").read_text())
        subprocess.run([*CLI, "import", str(out / "trajectory.plan"), "--out", str(out / "again.toml")], cwd=ROOT, check=True, capture_output=True)
        from pymavlink import mavwp

        loader = mavwp.MAVWPLoader()
        n_wp = loader.load(str(out / "trajectory.waypoints"))
        on_straight, straight = straight_leg_items(json.loads((out / "trajectory.json").read_text())["waypoints"], plan,
                                                   tomllib.loads(EXAMPLE.read_text())["origin"])
    items = plan["mission"]["items"]
    cmds = [it["command"] for it in items]
    n = rows[-1]["samples"]
    walls = [r["wall s"] for r in rows]
    targets.append({"target": "bundled geodetic example plans and refines end to end in a fresh process in <= 10 s",
                    "measured": f"median wall {np.median(walls):.1f} s (CPU {np.median([r['cpu s'] for r in rows]):.1f} s) over {len(rows)} run(s); "
                                f"status {rows[-1]['status']}", "met": bool(np.median(walls) <= 10.0 and rows[-1]["exit"] == 0)})
    targets.append({"target": "verified against the DEM pixels and the airspace polygons (shapely, lat/lon)",
                    "measured": f"min clearance above DEM {check['min_clearance_above_dem_m']:.1f} m over {check['samples']} points; "
                                f"zones entered: {', '.join(check['zones_entered']) or 'none'}",
                    "met": check["min_clearance_above_dem_m"] > 0 and not check["zones_entered"]})
    targets.append({"target": "<= 1 mission item per 10 trajectory samples on straight legs; take-off first, RTL or landing last",
                    "measured": f"{on_straight} waypoint items on {straight} straight-leg samples (heading change < 0.5 deg); "
                                f"{len(items)} items for {n} samples in all; first {cmds[0]}, last {cmds[-1]}; "
                                f".waypoints read back by pymavlink: {n_wp} items",
                    "met": on_straight <= max(straight, 1) / 10 and cmds[0] == 22 and cmds[-1] in (20, 21) and n_wp == len(items) + 1})
    return {"description": __doc__.split("\n\n")[0], "targets": targets, "tables": {"runs": rows, "route check": [check]}}
