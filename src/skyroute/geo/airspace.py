"""Airspace files (GeoJSON FeatureCollection or KML) as no-fly prisms in the local frame.

Every Polygon and MultiPolygon part becomes a ``prism`` no-fly zone named by the feature's name, with
its floor and ceiling (m) from the feature's properties (KML: ExtendedData) or the ``[[airspace]]``
table, AMSL unless ``alt_ref = "agl"``; without them the zone spans the whole height. Holes are
filled (a prism has none), which is conservative. Other geometry types are listed in one warning and
skipped. Geometry work (validity repair, conservative simplification) is shapely's.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ScenarioError
from .frame import Localizer

MAX_VERTICES = 256  # above this a ring is simplified (after a matching outward offset)
SIMPLIFY_M = 0.5


class AirspaceWarning(UserWarning):
    """Airspace features that were skipped (not polygons) or changed (holes filled)."""


def _features_geojson(path: Path, field: str) -> list[tuple[str | None, dict, Any]]:
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise ScenarioError(f"{path.name}: malformed JSON at line {exc.lineno}, column {exc.colno}: {exc.msg}", field=field) from None
    if not isinstance(doc, dict) or doc.get("type") != "FeatureCollection" or not isinstance(doc.get("features"), list):
        got = doc.get("type") if isinstance(doc, dict) else type(doc).__name__
        raise ScenarioError(f"{path.name} is not a GeoJSON FeatureCollection (type {got!r}); wrap the zones in one", field=field)
    out = []
    for k, feat in enumerate(doc["features"]):
        props = (feat.get("properties") or {}) if isinstance(feat, dict) else {}
        geom = feat.get("geometry") if isinstance(feat, dict) else None
        out.append((props.get("name") or feat.get("id") if isinstance(feat, dict) else None, props, geom))
        if not isinstance(geom, dict | type(None)):
            raise ScenarioError(f"{path.name}: features[{k}].geometry is not a GeoJSON geometry", field=field)
    return out


def _features_kml(path: Path, field: str) -> list[tuple[str | None, dict, Any]]:
    import logging

    import fastkml

    log = logging.getLogger("fastkml")
    level = log.level
    log.setLevel(logging.CRITICAL)  # its validator logs multi-line XML; we raise one line instead
    try:
        doc = fastkml.KML.parse(path, validate=True)
    except Exception as exc:  # lxml/fastkml raise many types for a bad file
        raise ScenarioError(f"{path.name} cannot be read as KML: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}", field=field) from None
    finally:
        log.setLevel(level)
    out = []
    for pm in fastkml.find_all(doc, of_type=fastkml.Placemark):
        props = {}
        if pm.extended_data is not None:
            props = {d.name: d.value for d in pm.extended_data.elements if getattr(d, "name", None)}
        geom = pm.geometry.__geo_interface__ if pm.geometry is not None else None
        out.append((pm.name, props, geom))
    return out


def _parts(geom: dict | None):
    """Polygon parts (shapely, lon/lat) of a GeoJSON-like geometry, and the types of what is not a polygon."""
    from shapely.geometry import shape

    if geom is None:
        return [], ["null"]
    kind = geom.get("type")
    if kind == "GeometryCollection":
        polys, other = [], []
        for g in geom.get("geometries") or ():
            p, o = _parts(g)
            polys += p
            other += o
        return polys, other
    if kind not in ("Polygon", "MultiPolygon"):
        return [], [str(kind)]
    try:
        g = shape(geom)
    except Exception as exc:  # shapely reports malformed coordinates with several types
        raise ValueError(f"malformed {kind} coordinates: {exc}") from None
    return (list(g.geoms) if g.geom_type == "MultiPolygon" else [g]), []


def _level(props: dict, entry: dict, key: str, label: str, field: str) -> float | None:
    value = props.get(key, entry.get(key))
    if value is None:
        return None
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ScenarioError(f"{label}: {key} must be a number of metres, got {value!r}", field=field) from None
    if not np.isfinite(v):
        raise ScenarioError(f"{label}: {key} must be finite, got {value!r}", field=field)
    return v


def _ring_enu(poly, loc: Localizer, field: str) -> np.ndarray:
    from shapely import make_valid
    from shapely.geometry import Polygon

    lonlat = np.asarray(poly.exterior.coords)[:, :2]
    xy = loc.ring([[lat, lon] for lon, lat in lonlat[:-1]], field)
    ring = make_valid(Polygon(xy))
    if ring.geom_type != "Polygon":  # a self-touching ring: its hull is the conservative single prism
        ring = ring.convex_hull
    if len(ring.exterior.coords) - 1 > MAX_VERTICES:
        ring = ring.buffer(SIMPLIFY_M, join_style="mitre").simplify(SIMPLIFY_M, preserve_topology=True)
    ring = ring.normalize()
    return np.asarray(ring.exterior.coords)[:-1]


def load_airspace(entry: Any, index: int, base_dir: Path, loc: Localizer, dim: int) -> list[dict]:
    """The no-fly prism tables (ENU) of one ``[[airspace]]`` entry; warns once about skipped features."""
    field = f"airspace[{index}]"
    if not isinstance(entry, dict) or not isinstance(entry.get("file"), str):
        raise ScenarioError('needs `file = "zones.geojson"` (or .kml)', field=f"{field}.file")
    unknown = set(entry) - {"file", "floor", "ceiling", "alt_ref"}
    if unknown:
        raise ScenarioError(f"unknown keys {sorted(unknown)}; use file, floor, ceiling, alt_ref", field=field)
    name = entry["file"]
    path = Path(name) if Path(name).is_absolute() else base_dir / name
    ffield = f"{field}.file"
    if not path.is_file():
        raise ScenarioError(f"{name!r} not found (paths are relative to the scenario file)", field=ffield)
    suffix = path.suffix.lower()
    if suffix in (".geojson", ".json"):
        features = _features_geojson(path, ffield)
    elif suffix == ".kml":
        features = _features_kml(path, ffield)
    else:
        raise ScenarioError(f"{name!r}: unknown airspace type {suffix!r}; use .geojson or .kml", field=ffield)
    entry_ref = entry.get("alt_ref", "amsl")
    shapes, skipped, holes = [], [], []
    for k, (fname, props, geom) in enumerate(features):
        label = str(fname) if fname else f"{path.stem} #{k}"
        try:
            parts, other = _parts(geom)
        except ValueError as exc:
            raise ScenarioError(f"{path.name}: feature {label!r}: {exc}", field=ffield) from None
        skipped += [f"{label!r} ({t})" for t in other]
        ref = str(props.get("alt_ref", entry_ref)).lower()
        if ref not in ("amsl", "agl"):
            raise ScenarioError(f"{path.name}: feature {label!r}: alt_ref must be 'amsl' or 'agl', got {ref!r}", field=ffield)
        floor = _level(props, entry, "floor", label, ffield)
        ceiling = _level(props, entry, "ceiling", label, ffield)
        if floor is not None and ceiling is not None and ceiling <= floor:
            raise ScenarioError(f"{path.name}: feature {label!r}: ceiling {ceiling} m must be above floor {floor} m", field=ffield)
        for j, poly in enumerate(parts):
            part = label if len(parts) == 1 else f"{label} ({j + 1})"
            holes += [part] if len(poly.interiors) else []
            xy = _ring_enu(poly, loc, ffield)
            prism = {"type": "prism", "vertices": xy.tolist(), "name": part}
            if dim == 3:
                if floor is not None:
                    prism["z_min"] = loc.height(floor, xy, ffield, ref == "agl", low=True)
                if ceiling is not None:
                    prism["z_max"] = loc.height(ceiling, xy, ffield, ref == "agl", low=False)
            shapes.append(prism)
    if not shapes:
        raise ScenarioError(f"{path.name} contains no Polygon or MultiPolygon feature; no-fly zones must be polygons", field=ffield)
    notes = []
    if skipped:
        notes.append(f"skipped {len(skipped)} feature(s) that are not polygons: {', '.join(skipped)}")
    if holes:
        notes.append(f"filled the holes of {', '.join(repr(h) for h in holes)}")
    if notes:
        warnings.warn(f"{name}: {'; '.join(notes)}", AirspaceWarning, stacklevel=2)
    return shapes
