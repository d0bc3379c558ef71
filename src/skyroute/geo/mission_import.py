"""An existing mission (QGroundControl ``.plan`` or ``.waypoints``) as a scenario to replan.

The mission's home becomes the ``[origin]``; its first positioned take-off or waypoint item the start
and its last waypoint the goal (both written ``geodetic``, AMSL); exclusion fences become no-fly zones
(polygons as prisms, circles as cylinders in 3D). The bounds are the ENU box around all of them with a
margin. The data stays geodetic, so the written file reads like the mission it came from.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np

from ..errors import ScenarioError
from .frame import GeoOrigin, check_lat_lon

NAV_WAYPOINT, NAV_TAKEOFF = 16, 22
FRAME_AMSL, FRAME_RELATIVE, FRAME_MISSION, FRAME_TERRAIN = 0, 3, 2, 10
MULTIROTORS = {2, 3, 4, 13, 14, 15}  # MAV_TYPE quad, coax, heli, hexa, octo, tri


class MissionImportWarning(UserWarning):
    """Parts of a mission that have no scenario counterpart (inclusion fences, terrain-frame items)."""


def _item_amsl(cmd, frame, params, home_alt, source):
    """(lat, lon, alt AMSL) of a positioned mission item, or None."""
    lat, lon, alt = (params[4], params[5], params[6]) if len(params) >= 7 else (None, None, None)
    if cmd not in (NAV_WAYPOINT, NAV_TAKEOFF) or lat is None or lon is None or (lat == 0 and lon == 0):
        return None
    if frame not in (FRAME_AMSL, FRAME_RELATIVE, 5, 6):  # 5, 6: the *_INT variants
        raise ScenarioError(f"item frame {frame} is not supported; use global (0) or relative (3) altitudes", source=source)
    lat, lon = check_lat_lon(lat, lon, "mission.items", source)
    return lat, lon, float(alt or 0.0) + (home_alt if frame in (FRAME_RELATIVE, 6) else 0.0)


def _read_plan(path: Path):
    source = str(path)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise ScenarioError(f"malformed JSON at line {exc.lineno}, column {exc.colno}: {exc.msg}", source=source) from None
    if not isinstance(doc, dict) or doc.get("fileType") != "Plan" or not isinstance(doc.get("mission"), dict):
        raise ScenarioError('not a QGroundControl plan (needs "fileType": "Plan" and a "mission")', field="fileType", source=source)
    m = doc["mission"]
    home = m.get("plannedHomePosition")
    if not isinstance(home, list) or len(home) < 3:
        raise ScenarioError("needs [lat, lon, alt AMSL]", field="mission.plannedHomePosition", source=source)
    lat, lon = check_lat_lon(home[0], home[1], "mission.plannedHomePosition", source)
    origin = GeoOrigin(lat, lon, float(home[2]))
    points = []
    for item in m.get("items") or ():
        if isinstance(item, dict) and item.get("type") == "SimpleItem":
            p = _item_amsl(item.get("command"), item.get("frame"), item.get("params") or [], origin.alt, source)
            if p is not None:
                points.append((item.get("command"), p))
    fence = doc.get("geoFence") or {}
    polys = [(p.get("polygon"), p.get("inclusion", False)) for p in fence.get("polygons") or ()]
    circles = [(c.get("circle") or {}, c.get("inclusion", False)) for c in fence.get("circles") or ()]
    kind = "multirotor" if m.get("vehicleType") in MULTIROTORS else "fixed_wing"
    speed = m.get("hoverSpeed" if kind == "multirotor" else "cruiseSpeed")
    return origin, points, polys, circles, kind, speed


def _read_waypoints(path: Path):
    from pymavlink import mavwp

    source = str(path)
    loader = mavwp.MAVWPLoader()
    try:
        loader.load(str(path))
    except Exception as exc:  # pymavlink raises MAVWPError, ValueError, IndexError for a bad file
        raise ScenarioError(f"not a QGC WPL 110 waypoint file: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}", source=source) from None
    if loader.count() < 2:
        raise ScenarioError("needs a home item and at least one waypoint", source=source)
    h = loader.wp(0)
    lat, lon = check_lat_lon(h.x, h.y, "home (item 0)", source)
    origin = GeoOrigin(lat, lon, float(h.z))
    points = []
    for k in range(1, loader.count()):
        w = loader.wp(k)
        p = _item_amsl(w.command, w.frame, [w.param1, w.param2, w.param3, w.param4, w.x, w.y, w.z], origin.alt, source)
        if p is not None:
            points.append((w.command, p))
    return origin, points, [], [], None, None


def import_mission(path: Path | str) -> dict:
    """Raw scenario data (geodetic, with an origin) from a ``.plan`` or ``.waypoints`` mission."""
    path = Path(path)
    if not path.is_file():
        raise ScenarioError("file not found", source=str(path))
    suffix = path.suffix.lower()
    if suffix == ".plan":
        origin, points, polys, circles, kind, speed = _read_plan(path)
    elif suffix in (".waypoints", ".txt"):
        origin, points, polys, circles, kind, speed = _read_waypoints(path)
    else:
        raise ScenarioError(f"unknown mission type {suffix!r}; use .plan or .waypoints", source=str(path))
    wps = [p for cmd, p in points if cmd == NAV_WAYPOINT]
    if not points or not wps:
        raise ScenarioError("has no positioned waypoint to take start and goal from", field="mission.items", source=str(path))
    start, goal = points[0][1], wps[-1]
    skipped = sum(inc for _, inc in polys) + sum(inc for _, inc in circles)
    zones = []
    for k, (ring, inclusion) in enumerate(polys):
        if not inclusion:
            if not isinstance(ring, list) or len(ring) < 3:
                raise ScenarioError("needs at least three [lat, lon] vertices", field=f"geoFence.polygons[{k}]", source=str(path))
            zones.append({"type": "prism", "geodetic": [[float(a), float(b)] for a, b, *_ in ring], "name": f"fence polygon {k + 1}"})
    for k, (c, inclusion) in enumerate(circles):
        if not inclusion:
            centre, radius = c.get("center"), c.get("radius")
            if not isinstance(centre, list) or len(centre) < 2 or not isinstance(radius, int | float) or radius <= 0:
                raise ScenarioError("needs center [lat, lon] and radius > 0 (m)", field=f"geoFence.circles[{k}]", source=str(path))
            zones.append({"type": "cylinder", "geodetic": [float(centre[0]), float(centre[1])], "radius": float(radius),
                          "name": f"fence circle {k + 1}"})
    if skipped:
        warnings.warn(f"{path}: skipped {skipped} inclusion fence(s); the scenario bounds stand for them", MissionImportWarning, stacklevel=2)
    return _scenario(path.stem, origin, start, goal, zones, kind, speed)


def _scenario(name, origin: GeoOrigin, start, goal, zones, kind, speed) -> dict:
    pts = [start, goal]
    for z in zones:
        if z["type"] == "prism":
            pts += [(a, b, origin.alt) for a, b in z["geodetic"]]
        else:
            c = origin.to_enu([[*z["geodetic"], origin.alt]])[0]
            r = z["radius"]
            pts += [tuple(g) for g in origin.to_geodetic([c + [r, r, 0], c - [r, r, 0]])]
    enu = origin.to_enu(np.asarray(pts, float))
    lo, hi = enu.min(axis=0), enu.max(axis=0)
    margin = max(200.0, 0.2 * float(np.max(hi[:2] - lo[:2])))
    z_lo = min(0.0, float(lo[2]) - 50.0)
    z_hi = float(hi[2]) + max(100.0, 0.5 * float(hi[2] - z_lo))
    for z in zones:
        if z["type"] == "cylinder":
            z["z_min"] = origin.alt + z_lo  # an altitude (AMSL), as the centre is geodetic
    vehicle = {"kind": kind} if kind else {}  # a .waypoints file does not say
    if isinstance(speed, int | float) and speed > 0:
        vehicle["speed"] = float(speed)
    data = {
        "name": name,
        "origin": {"lat": origin.lat, "lon": origin.lon, "alt_amsl": origin.alt},
        "bounds": {"min": [float(lo[0] - margin), float(lo[1] - margin), z_lo],
                   "max": [float(hi[0] + margin), float(hi[1] + margin), z_hi]},
        "start": {"geodetic": list(start)},
        "goal": {"geodetic": list(goal)},
        "vehicle": vehicle,
    }
    if zones:
        data["no_fly"] = zones
    return data


def save_scenario_data(data: dict, path: Path | str) -> Path:
    """Write raw (geodetic) scenario data as TOML, JSON or YAML by suffix, after checking that it loads."""
    from ..io import FORMATS, scenario_from_dict

    path = Path(path)
    fmt = FORMATS.get(path.suffix.lower())
    if fmt is None:
        raise ScenarioError(f"unknown file type {path.suffix!r}; use .toml, .json or .yaml", field="out", source=str(path))
    scenario_from_dict(data, source=str(path), base_dir=path.parent)
    path.parent.mkdir(parents=True, exist_ok=True)
    if fmt == "toml":
        import tomli_w

        path.write_text(tomli_w.dumps(data))
    elif fmt == "json":
        path.write_text(json.dumps(data, indent=2))
    else:
        import yaml

        path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path
