"""Mission export: QGroundControl ``.plan``, ArduPilot ``.waypoints``, CSV, GeoJSON and KML.

Coordinates go from the scenario's local ENU frame (metres) to WGS-84 through ``pymap3d`` about a
geodetic origin (the scenario's ``[origin]`` or ``--origin LAT,LON,ALT``).

A mission is flyable as written (``skyroute.geo.mission``): a take-off item at the start (fixed wing or
multirotor by ``vehicle.kind``), the trajectory decimated to its turn points plus a maximum spacing,
each waypoint with an acceptance radius from the turn radius, then return-to-launch (fixed wing) or a
landing at the goal (multirotor). Home is the ground point below the start. The RTL leg and the
landing descent are flown by the flight stack and are not part of the verified route.

Altitude frame: items are written in ``MAV_FRAME_GLOBAL_RELATIVE_ALT`` (frame 3, metres above home) by
default, or ``MAV_FRAME_GLOBAL`` (frame 0, metres AMSL) with ``altitude_frame="amsl"``. The chosen frame
is stated in the .plan (``skyrouteAltitudeFrame``) as well as in each item's ``frame``. 2D paths fly at
a constant ``altitude_m`` above home.

No-fly zones (and, with ``fence_obstacles``, obstacles) become exclusion geofences: circles for round
footprints, polygons otherwise; an annulus is fenced by its outer circle (there is no ring fence), which
is conservative.
"""

from __future__ import annotations

import csv
import io
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .core.outline import outline_xy
from .errors import ScenarioError

MAV_CMD_NAV_WAYPOINT = 16
FRAMES = {"relative": 3, "amsl": 0}


@dataclass(frozen=True)
class Origin:
    """Geodetic origin: latitude and longitude (deg), altitude (m AMSL)."""

    lat: float
    lon: float
    alt: float

    @classmethod
    def parse(cls, text: str) -> Origin:
        """From ``"LAT,LON,ALT"`` (deg, deg, m)."""
        try:
            lat, lon, alt = (float(x) for x in text.split(","))
        except ValueError:
            raise ScenarioError(f"expected LAT,LON,ALT (deg, deg, m), got {text!r}", field="origin") from None
        if not (-90 <= lat <= 90 and -180 <= lon <= 180 and np.isfinite(alt)):
            raise ScenarioError(f"lat must be in [-90, 90] and lon in [-180, 180], got {text!r}", field="origin")
        return cls(lat, lon, alt)


def enu_to_geodetic(points: np.ndarray, origin: Origin) -> np.ndarray:
    """(n, 3) ENU metres -> (n, 3) latitude (deg), longitude (deg), altitude (m AMSL)."""
    import pymap3d

    p = np.asarray(points, float)
    lat, lon, alt = pymap3d.enu2geodetic(p[:, 0], p[:, 1], p[:, 2], origin.lat, origin.lon, origin.alt)
    return np.column_stack([lat, lon, alt])


def geodetic_to_enu(geo: np.ndarray, origin: Origin) -> np.ndarray:
    """Inverse of :func:`enu_to_geodetic`."""
    import pymap3d

    g = np.asarray(geo, float)
    e, n, u = pymap3d.geodetic2enu(g[:, 0], g[:, 1], g[:, 2], origin.lat, origin.lon, origin.alt)
    return np.column_stack([e, n, u])


def _lift(waypoints: np.ndarray, altitude_m: float) -> np.ndarray:
    w = np.asarray(waypoints, float)
    if w.ndim != 2 or w.shape[1] not in (2, 3) or len(w) < 2:
        raise ScenarioError("needs at least two waypoints of 2 or 3 coordinates", field="waypoints")
    if not np.all(np.isfinite(w)):
        raise ScenarioError("waypoints contain NaN or inf", field="waypoints")
    return np.column_stack([w, np.full(len(w), altitude_m)]) if w.shape[1] == 2 else w


def _mission(waypoints, scenario, vehicle, altitude_m, end, tolerance_m, max_spacing_m):
    from .core.vehicle import Vehicle
    from .geo.mission import build_mission

    flat = np.asarray(waypoints).ndim == 2 and np.asarray(waypoints).shape[1] == 2
    enu = _lift(waypoints, altitude_m)
    vehicle = vehicle or (scenario.vehicle if scenario is not None else Vehicle())
    terrain = getattr(scenario, "terrain", None) if not flat else None
    home_z, land_z = (terrain.height(enu[[0, -1], :2]) if terrain is not None else (0.0, 0.0))
    if tolerance_m is None:
        tolerance_m = max(1.0, 0.002 * float(np.sum(np.linalg.norm(np.diff(enu, axis=0), axis=1))))
    return build_mission(enu, vehicle, home_z=float(home_z), land_z=float(land_z), end=end,
                         tolerance=tolerance_m, max_spacing=max_spacing_m)


def _altitude(g_alt: float, home_alt: float, altitude_frame: str) -> float:
    # Relative altitude is the geodetic height above home, so Earth curvature is accounted for.
    return float(g_alt - home_alt) if altitude_frame == "relative" else float(g_alt)


def _items(mission, origin: Origin, altitude_frame: str):
    """(command, frame, params[7] with NaN) per mission item, and home (lat, lon, alt AMSL)."""
    from .geo.mission import MAV_CMD

    # Home and a landing point are on the ground geodetically below start and goal: their latitude and
    # longitude (the local vertical tilts away from the origin's, by 5 cm per 100 m at 2 km).
    home = enu_to_geodetic(mission.home[None], origin)[0]
    first = enu_to_geodetic(np.asarray(mission.items[0][1], float)[None], origin)[0]
    home[:2] = first[:2]
    frame = FRAMES[altitude_frame]
    out, last = [], first
    for kind, xyz, p in mission.items:
        if xyz is None:  # RTL: no position
            out.append((MAV_CMD[kind], 2, [*p, 0.0, 0.0, 0.0]))
            continue
        g = enu_to_geodetic(np.asarray(xyz, float)[None], origin)[0]
        if kind == "land":
            g[:2] = last[:2]
        last = g
        out.append((MAV_CMD[kind], frame, [*p, float(g[0]), float(g[1]), _altitude(g[2], home[2], altitude_frame)]))
    return out, home


def to_qgc_plan(waypoints, origin: Origin, *, scenario=None, vehicle=None, speed_mps: float | None = None,
                altitude_frame: str = "relative", altitude_m: float = 100.0, end: str | None = None,
                tolerance_m: float | None = None, max_spacing_m: float | None = None,
                fence_obstacles: bool = False) -> dict:
    """A flyable QGroundControl ``.plan``: take-off, decimated waypoints (m, ENU in), RTL/land, geofence.

    ``tolerance_m`` is the decimation's cross-track tolerance (default 0.2 % of the path, at least 1 m),
    ``max_spacing_m`` the longest leg (default twelve trajectory samples); ``end`` rtl | land.
    """
    if altitude_frame not in FRAMES:
        raise ScenarioError(f"must be one of {sorted(FRAMES)}, got {altitude_frame!r}", field="altitude_frame")
    mission = _mission(waypoints, scenario, vehicle, altitude_m, end, tolerance_m, max_spacing_m)
    items, home = _items(mission, origin, altitude_frame)
    mode = 1 if altitude_frame == "relative" else 2  # QGC AltitudeMode: 1 relative, 2 AMSL
    plan_items = []
    for k, (cmd, frame, params) in enumerate(items):
        item = {"type": "SimpleItem", "autoContinue": True, "command": cmd, "doJumpId": k + 1, "frame": frame,
                "params": [None if isinstance(v, float) and np.isnan(v) else v for v in params]}
        if frame != 2:
            item.update({"Altitude": params[6], "AltitudeMode": mode, "AMSLAltAboveTerrain": None})
        plan_items.append(item)
    v = vehicle or (scenario.vehicle if scenario is not None else None)
    speed = float(speed_mps if speed_mps is not None else (v.speed if v is not None else 20.0))
    multirotor = mission.kind == "multirotor"
    return {
        "fileType": "Plan",
        "version": 1,
        "groundStation": "QGroundControl",
        "skyrouteAltitudeFrame": "relative to home (the ground below the start)" if altitude_frame == "relative" else "AMSL",
        "mission": {
            # MAV_TYPE: 1 fixed wing, 2 quadrotor; firmware 12 = PX4.
            "version": 2, "firmwareType": 12, "vehicleType": 2 if multirotor else 1,
            "cruiseSpeed": speed, "hoverSpeed": speed if multirotor else 5.0,
            "globalPlanAltitudeMode": mode,
            "plannedHomePosition": [float(home[0]), float(home[1]), float(home[2])],
            "items": plan_items,
        },
        "geoFence": _geofence(scenario, origin, fence_obstacles) if scenario is not None else {"version": 2, "circles": [], "polygons": []},
        "rallyPoints": {"version": 2, "points": []},
    }


def _fenced(scenario, obstacles: bool):
    shapes = list(scenario.no_fly)
    if obstacles:
        shapes += list(scenario.obstacles)
    return shapes


def _geofence(scenario, origin: Origin, obstacles: bool = False) -> dict:
    circles, polygons = [], []
    for shape in _fenced(scenario, obstacles):
        if shape.type in ("circle", "cylinder", "sphere", "annulus"):
            c = np.r_[np.asarray(shape.center, float)[:2], 0.0]
            r = shape.r_outer if shape.type == "annulus" else shape.radius
            g = enu_to_geodetic(c[None], origin)[0]
            circles.append({"circle": {"center": [float(g[0]), float(g[1])], "radius": float(r)}, "inclusion": False, "version": 1})
        else:
            ring = outline_xy(shape)[:-1]
            g = enu_to_geodetic(np.column_stack([ring, np.zeros(len(ring))]), origin)
            polygons.append({"polygon": g[:, :2].tolist(), "inclusion": False, "version": 1})
    return {"version": 2, "circles": circles, "polygons": polygons}


def mavlink_mission(waypoints, origin: Origin, *, scenario=None, vehicle=None, altitude_frame: str = "relative",
                    altitude_m: float = 100.0, end: str | None = None, tolerance_m: float | None = None,
                    max_spacing_m: float | None = None) -> list:
    """The mission as pymavlink ``MISSION_ITEM`` messages (seq 0 = home, AMSL), ready for upload or a file."""
    from pymavlink import mavutil

    if altitude_frame not in FRAMES:
        raise ScenarioError(f"must be one of {sorted(FRAMES)}, got {altitude_frame!r}", field="altitude_frame")
    mission = _mission(waypoints, scenario, vehicle, altitude_m, end, tolerance_m, max_spacing_m)
    items, home = _items(mission, origin, altitude_frame)
    extra = (mavutil.mavlink.MAV_MISSION_TYPE_MISSION,) if mavutil.mavlink20() else ()
    rows = [(MAV_CMD_NAV_WAYPOINT, 0, [0.0, 0.0, 0.0, 0.0, float(home[0]), float(home[1]), float(home[2])])] + items
    msgs = []
    for seq, (cmd, frame, params) in enumerate(rows):
        p = [0.0 if np.isnan(v) else float(v) for v in params]  # ArduPilot files have no NaN: 0 = default
        msgs.append(mavutil.mavlink.MAVLink_mission_item_message(0, 0, seq, frame, cmd, int(seq == 0), 1, *p, *extra))
    return msgs


def to_waypoints(waypoints, origin: Origin, **kwargs) -> str:
    """ArduPilot / Mission Planner ``.waypoints`` text (QGC WPL 110) of :func:`mavlink_mission`'s items.

    Written here rather than by pymavlink's saver, whose ``%f`` keeps 1e-6 deg (11 cm); 8 decimals keep 1 mm.
    """
    lines = ["QGC WPL 110"]
    for m in mavlink_mission(waypoints, origin, **kwargs):
        lines.append("\t".join([f"{m.seq}", f"{m.current}", f"{m.frame}", f"{m.command}",
                                 *(f"{v:.6f}" for v in (m.param1, m.param2, m.param3, m.param4)),
                                 f"{m.x:.8f}", f"{m.y:.8f}", f"{m.z:.4f}", f"{m.autocontinue}"]))
    return "\n".join(lines) + "\n"


def to_csv(waypoints, origin: Origin | None, *, times=None, altitude_m: float = 100.0) -> str:
    """CSV text: t_s, x_m, y_m, z_m (and lat_deg, lon_deg, alt_amsl_m with an origin)."""
    enu = _lift(waypoints, altitude_m)
    buf = io.StringIO()
    w = csv.writer(buf)
    header = ["t_s", "x_m", "y_m", "z_m"] + (["lat_deg", "lon_deg", "alt_amsl_m"] if origin else [])
    w.writerow(header)
    geo = enu_to_geodetic(enu, origin) if origin else None
    t = np.asarray(times, float) if times is not None else np.full(len(enu), np.nan)
    for k, p in enumerate(enu):
        row = [f"{t[k]:.3f}" if np.isfinite(t[k]) else "", *(f"{v:.4f}" for v in p)]
        if geo is not None:
            row += [f"{geo[k, 0]:.9f}", f"{geo[k, 1]:.9f}", f"{geo[k, 2]:.4f}"]
        w.writerow(row)
    return buf.getvalue()


def _zones_lonlat(scenario, origin: Origin, obstacles: bool):
    for shape in _fenced(scenario, obstacles) if scenario is not None else ():
        ring = outline_xy(shape)
        g = enu_to_geodetic(np.column_stack([ring, np.zeros(len(ring))]), origin)
        kind = "no_fly" if any(shape is z for z in scenario.no_fly) else "obstacle"
        yield kind, shape.name, [(float(x[1]), float(x[0])) for x in g]


def to_geojson(waypoints, origin: Origin, *, scenario=None, altitude_m: float = 100.0, fence_obstacles: bool = False,
               times=None) -> dict:
    """GeoJSON FeatureCollection: the route as a LineString [lon, lat, alt AMSL], no-fly zones as Polygons.

    With ``times`` (s per waypoint) the route's properties carry ``times_s`` and ``flight_time_s``.
    """
    geo = enu_to_geodetic(_lift(waypoints, altitude_m), origin)
    route = {"kind": "route"}
    if times is not None:
        route["times_s"] = [float(t) for t in times]
        route["flight_time_s"] = float(times[-1])
    features = [{"type": "Feature", "properties": route,
                 "geometry": {"type": "LineString", "coordinates": [[float(g[1]), float(g[0]), float(g[2])] for g in geo]}}]
    for kind, name, ring in _zones_lonlat(scenario, origin, fence_obstacles):
        features.append({"type": "Feature", "properties": {"kind": kind, "name": name},
                         "geometry": {"type": "Polygon", "coordinates": [[list(p) for p in ring]]}})
    return {"type": "FeatureCollection", "features": features}


def to_kml(waypoints, origin: Origin, *, scenario=None, altitude_m: float = 100.0, fence_obstacles: bool = False) -> str:
    """KML text (fastkml): the route as an absolute-altitude LineString, no-fly zones as Polygons."""
    import pygeoif
    from fastkml import KML, Document, Placemark
    from fastkml.enums import AltitudeMode
    from fastkml.geometry import LineString

    geo = enu_to_geodetic(_lift(waypoints, altitude_m), origin)
    route = LineString(geometry=pygeoif.LineString([(float(g[1]), float(g[0]), float(g[2])) for g in geo]),
                       altitude_mode=AltitudeMode.absolute)
    marks = [Placemark(name="route", kml_geometry=route)]
    for kind, name, ring in _zones_lonlat(scenario, origin, fence_obstacles):
        marks.append(Placemark(name=name or kind, description=kind, geometry=pygeoif.Polygon(ring)))
    name = getattr(scenario, "name", "skyroute route")
    return KML(features=[Document(name=name, features=marks)]).to_string(prettyprint=True)


FORMATS = {"qgc": ".plan", "ardupilot": ".waypoints", "csv": ".csv", "geojson": ".geojson", "kml": ".kml"}


USABLE = ("SUCCESS", "APPROXIMATE", "FALLBACK_SMOOTH", "FALLBACK_RESAMPLED", "FALLBACK_DISCRETE")
"""Result statuses that carry a usable path (``bool(Status)`` / ``bool(RefineStatus)``)."""


def unusable_reason(data: dict) -> str | None:
    """Why a result document must not reach a flight stack (its status and first failure), or None."""
    status = data.get("status")
    verification = data.get("verification") if isinstance(data.get("verification"), dict) else {}
    failures = verification.get("failures") or []
    first = f"; first failure: {failures[0]}" if failures and isinstance(failures[0], str) else ""
    if status not in USABLE:
        message = data.get("message") if isinstance(data.get("message"), str) else ""
        return f"status is {status!r}{first or (f' ({message})' if message else '')}"
    if verification and verification.get("ok") is not True:
        return f"status is {status!r} but verification failed{first}"
    return None


def export_file(result_json: Path, fmt: str, *, origin: Origin | None = None, scenario=None, out: Path | None = None,
                altitude_frame: str = "relative", altitude_m: float = 100.0, end: str | None = None,
                tolerance_m: float | None = None, max_spacing_m: float | None = None,
                fence_obstacles: bool = False, force: bool = False) -> Path:
    """Export a ``plan.json``/``trajectory.json`` to ``fmt`` (qgc | ardupilot | csv | geojson | kml); returns the path.

    A result whose status is not usable (see ``USABLE``) or whose verification failed raises
    ``ScenarioError`` unless ``force``; a forced file is marked unverified (``skyrouteUnverified`` in QGC
    and GeoJSON, a ``# UNVERIFIED`` first line in CSV, a leading XML comment in KML, and an ArduPilot file
    named ``*.UNVERIFIED.waypoints`` unless ``out`` is given, since its format has no place for a note).
    """
    from .io import read_text
    from .limits import one_line

    if fmt not in FORMATS:
        raise ScenarioError(f"unknown format {fmt!r}; use {', '.join(FORMATS)}", field="format")
    try:
        data = json.loads(read_text(result_json, what="plan or trajectory JSON"))
    except json.JSONDecodeError as exc:
        raise ScenarioError(f"malformed JSON at line {exc.lineno}, column {exc.colno}: {exc.msg}", source=str(result_json)) from None
    except RecursionError:
        raise ScenarioError("JSON document is nested too deeply", source=str(result_json)) from None
    if not isinstance(data, dict) or "waypoints" not in data:
        raise ScenarioError("not a skyroute plan or trajectory (no 'waypoints')", source=str(result_json))
    reason = unusable_reason(data)
    if reason is not None and not force:
        raise ScenarioError(one_line(f"{reason}; refusing to export an unverified path (--force exports it, marked unverified)", 260),
                            source=str(result_json))
    if scenario is None and data.get("scenario_file"):
        from .io import load_scenario

        path = Path(data["scenario_file"])
        if path.is_file():
            scenario = load_scenario(path)
    if origin is None and scenario is not None and scenario.origin is not None:
        origin = Origin(scenario.origin.lat, scenario.origin.lon, scenario.origin.alt_amsl)
    if origin is None and fmt != "csv":
        raise ScenarioError("no geodetic origin: give --origin LAT,LON,ALT or add an [origin] table to the scenario", field="origin")
    try:
        waypoints = np.asarray(data["waypoints"], float)
    except (TypeError, ValueError):
        raise ScenarioError("must be a list of [x, y(, z)] numbers", field="waypoints", source=str(result_json)) from None
    path = out or Path(result_json).with_suffix(FORMATS[fmt])
    mark = {"skyrouteUnverified": reason} if reason is not None else {}
    mission = {"altitude_m": altitude_m, "end": end, "tolerance_m": tolerance_m, "max_spacing_m": max_spacing_m}
    if fmt == "qgc":
        doc = to_qgc_plan(waypoints, origin, scenario=scenario, altitude_frame=altitude_frame,
                          fence_obstacles=fence_obstacles, **mission)
        text = json.dumps({**mark, **doc}, indent=2)
    elif fmt == "ardupilot":
        # QGC WPL 110 readers stop at a line that is not a mission item, so the mark is the file's name only.
        text = to_waypoints(waypoints, origin, scenario=scenario, altitude_frame=altitude_frame, **mission)
    elif fmt == "csv":
        text = (f"# UNVERIFIED: {reason}\n" if reason else "") + to_csv(waypoints, origin, times=data.get("times"), altitude_m=altitude_m)
    elif fmt == "geojson":
        doc = to_geojson(waypoints, origin, scenario=scenario, altitude_m=altitude_m, fence_obstacles=fence_obstacles,
                         times=data.get("times"))
        text = json.dumps({**mark, **doc}, indent=2)
    else:
        text = to_kml(waypoints, origin, scenario=scenario, altitude_m=altitude_m, fence_obstacles=fence_obstacles)
        if reason is not None:
            text = f"<!-- UNVERIFIED: {reason.replace('--', '- -')} -->\n" + text
    if reason is not None and fmt == "ardupilot" and out is None:
        path = path.with_name(path.stem + ".UNVERIFIED" + path.suffix)
    try:
        Path(path).write_text(text)
    except OSError as exc:
        raise ScenarioError(f"cannot write {path}: {exc.strerror or exc}", field="out") from None
    return path
