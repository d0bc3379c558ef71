"""Mission export: QGroundControl ``.plan``, CSV and GeoJSON from a plan or trajectory JSON.

Coordinates go from the scenario's local ENU frame (metres) to WGS-84 through ``pymap3d`` about a
geodetic origin (the scenario's ``[origin]`` or ``--origin LAT,LON,ALT``).

Altitude frame: QGroundControl items are written in ``MAV_FRAME_GLOBAL_RELATIVE_ALT`` (frame 3, metres
above the home position, which is the origin) by default, or ``MAV_FRAME_GLOBAL`` (frame 0, metres
AMSL = origin altitude + ENU z) with ``altitude_frame="amsl"``. The chosen frame is stated in the
file (``skyrouteAltitudeFrame``) as well as in each item's ``frame``. 2D paths fly at a constant
``altitude_m``.

No-fly zones become exclusion geofences: circles for round footprints, polygons otherwise; an annulus is
fenced by its outer circle (QGroundControl has no ring fence), which is conservative.
"""

from __future__ import annotations

import csv
import io
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .core.geometry import outline_xy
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


def to_qgc_plan(waypoints, origin: Origin, *, scenario=None, speed_mps: float = 20.0,
                altitude_frame: str = "relative", altitude_m: float = 100.0) -> dict:
    """A QGroundControl ``.plan`` document (mission items with MAV_CMD_NAV_WAYPOINT, geofence, rally)."""
    if altitude_frame not in FRAMES:
        raise ScenarioError(f"must be one of {sorted(FRAMES)}, got {altitude_frame!r}", field="altitude_frame")
    enu = _lift(waypoints, altitude_m)
    geo = enu_to_geodetic(enu, origin)
    frame = FRAMES[altitude_frame]
    items = []
    for k, g in enumerate(geo):
        # Relative altitude is the geodetic height above home, so Earth curvature is accounted for.
        alt = float(g[2] - origin.alt) if altitude_frame == "relative" else float(g[2])
        items.append({
            "type": "SimpleItem", "autoContinue": True, "command": MAV_CMD_NAV_WAYPOINT, "doJumpId": k + 1,
            "frame": frame, "params": [0, 0, 0, None, float(g[0]), float(g[1]), alt],
            "Altitude": alt, "AltitudeMode": 1 if altitude_frame == "relative" else 2, "AMSLAltAboveTerrain": None,
        })
    return {
        "fileType": "Plan",
        "version": 1,
        "groundStation": "QGroundControl",
        "skyrouteAltitudeFrame": "relative to home (the origin)" if altitude_frame == "relative" else "AMSL",
        "mission": {
            "version": 2, "firmwareType": 12, "vehicleType": 1, "cruiseSpeed": float(speed_mps), "hoverSpeed": 5,
            "globalPlanAltitudeMode": 1 if altitude_frame == "relative" else 2,
            "plannedHomePosition": [origin.lat, origin.lon, origin.alt],
            "items": items,
        },
        "geoFence": _geofence(scenario, origin) if scenario is not None else {"version": 2, "circles": [], "polygons": []},
        "rallyPoints": {"version": 2, "points": []},
    }


def _geofence(scenario, origin: Origin) -> dict:
    circles, polygons = [], []
    for shape in scenario.no_fly:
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


def to_geojson(waypoints, origin: Origin, *, scenario=None, altitude_m: float = 100.0, times=None) -> dict:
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
    for shape in getattr(scenario, "no_fly", ()):
        ring = outline_xy(shape)
        g = enu_to_geodetic(np.column_stack([ring, np.zeros(len(ring))]), origin)
        features.append({"type": "Feature", "properties": {"kind": "no_fly", "name": shape.name},
                         "geometry": {"type": "Polygon", "coordinates": [[[float(x[1]), float(x[0])] for x in g]]}})
    return {"type": "FeatureCollection", "features": features}


def export_file(result_json: Path, fmt: str, *, origin: Origin | None = None, scenario=None, out: Path | None = None,
                altitude_frame: str = "relative", altitude_m: float = 100.0) -> Path:
    """Export a ``plan.json``/``trajectory.json`` to ``fmt`` (qgc | csv | geojson); returns the written path."""
    try:
        data = json.loads(Path(result_json).read_text())
    except FileNotFoundError:
        raise ScenarioError("file not found", source=str(result_json)) from None
    except json.JSONDecodeError as exc:
        raise ScenarioError(f"malformed JSON at line {exc.lineno}, column {exc.colno}: {exc.msg}", source=str(result_json)) from None
    if not isinstance(data, dict) or "waypoints" not in data:
        raise ScenarioError("not a skyroute plan or trajectory (no 'waypoints')", source=str(result_json))
    if scenario is None and data.get("scenario_file"):
        from .io import load_scenario

        path = Path(data["scenario_file"])
        if path.is_file():
            scenario = load_scenario(path)
    if origin is None and scenario is not None and scenario.origin is not None:
        origin = Origin(scenario.origin.lat, scenario.origin.lon, scenario.origin.alt_amsl)
    if origin is None and fmt != "csv":
        raise ScenarioError("no geodetic origin: give --origin LAT,LON,ALT or add an [origin] table to the scenario", field="origin")
    waypoints = np.asarray(data["waypoints"], float)
    speed = scenario.vehicle.speed if scenario is not None else 20.0
    stem = Path(result_json).with_suffix("")
    if fmt == "qgc":
        path = out or stem.with_suffix(".plan")
        doc = to_qgc_plan(waypoints, origin, scenario=scenario, speed_mps=speed, altitude_frame=altitude_frame, altitude_m=altitude_m)
        path.write_text(json.dumps(doc, indent=2))
    elif fmt == "csv":
        path = out or stem.with_suffix(".csv")
        path.write_text(to_csv(waypoints, origin, times=data.get("times"), altitude_m=altitude_m))
    elif fmt == "geojson":
        path = out or stem.with_suffix(".geojson")
        doc = to_geojson(waypoints, origin, scenario=scenario, altitude_m=altitude_m, times=data.get("times"))
        path.write_text(json.dumps(doc, indent=2))
    else:
        raise ScenarioError(f"unknown format {fmt!r}; use qgc, csv or geojson", field="format")
    return path
