"""The raw scenario dict with every geodetic entry turned into the local ENU frame, before validation.

Converted entries: ``bounds.geodetic`` (a lat/lon(/alt) box; the largest ENU box inside it),
``geodetic`` in start, goal, threats, events and shapes (centre, cone base, prism vertices, box
corners, mesh offset; a shape given geodetically also has its ``z_min``/``z_max`` as altitudes),
``[[airspace]]`` files (appended to ``no_fly``) and ``terrain.dem`` (sampled into a heightmap grid).
The result has only ENU positions plus the ``origin``, so a saved scenario reloads to the same one.
"""

from __future__ import annotations

import copy
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ScenarioError
from .frame import Localizer, parse_origin

_CENTRE = {"circle": "center", "sphere": "center", "ellipsoid": "center", "cylinder": "center", "annulus": "center",
           "cone": "base", "mesh": "offset"}
_SHAPE_GROUPS = ("obstacles", "no_fly")


def needs_geo(data: dict) -> bool:
    """Whether ``data`` has anything for this package to do (cheap: no imports)."""
    if "airspace" in data or (isinstance(data.get("terrain"), dict) and "dem" in data["terrain"]):
        return True

    def walk(node) -> bool:
        if isinstance(node, dict):
            return "geodetic" in node or any(walk(v) for v in node.values())
        if isinstance(node, list):
            return any(walk(v) for v in node)
        return False

    return walk({k: v for k, v in data.items() if k != "origin"})


def _alt_ref(table: dict, field: str) -> bool:
    ref = table.pop("alt_ref", "amsl")
    if ref not in ("amsl", "agl"):
        raise ScenarioError(f"must be 'amsl' or 'agl', got {ref!r}", field=f"{field}.alt_ref")
    return ref == "agl"


def _point_table(table: Any, field: str, loc: Localizer, key: str = "position") -> None:
    if not isinstance(table, dict) or "geodetic" not in table:
        return
    if key in table:
        raise ScenarioError(f"give either `{key}` or `geodetic`, not both", field=field)
    agl = _alt_ref(table, field)
    table[key] = loc.point(table.pop("geodetic"), f"{field}.geodetic", agl)


def _shape(table: Any, field: str, loc: Localizer) -> None:
    if not isinstance(table, dict) or "geodetic" not in table:
        return
    kind = table.get("type")
    agl = _alt_ref(table, field)
    value = table.pop("geodetic")
    gfield = f"{field}.geodetic"
    if kind == "prism":
        xy = loc.ring(value, gfield)
        table["vertices"] = xy.tolist()
    elif kind == "box":
        table["min"], table["max"] = loc.box(value, gfield, agl, inner=False)
        return
    elif kind in _CENTRE:
        p = loc.point(value, gfield, agl)
        table[_CENTRE[kind]] = p
        xy = np.asarray([p[:2]])
        r = table.get("radius", table.get("r_outer"))
        if kind in ("cylinder", "annulus") and isinstance(r, int | float) and np.isfinite(r):
            # Altitudes of a round footprint: its rim, where a flat AMSL level sits lowest in ENU.
            ang = np.linspace(0, 2 * np.pi, 16, endpoint=False)
            xy = np.vstack([xy, xy + r * np.column_stack([np.cos(ang), np.sin(ang)])])
    else:
        raise ScenarioError(f"a {kind!r} shape cannot be given with `geodetic`", field=gfield)
    for key, low in (("z_min", True), ("z_max", False)):
        if key in table:
            table[key] = loc.height(table[key], xy, f"{field}.{key}", agl, low=low)


def _ground(data: dict):
    """The terrain height function of ``data['terrain']`` (ENU), for AGL altitudes; None without terrain."""
    t = data.get("terrain")
    if not isinstance(t, dict):
        return None
    from pydantic import ValidationError

    from ..core.terrain import Terrain

    try:
        terrain = Terrain.model_validate(t)
    except ValidationError:
        return None  # validation proper reports it, with its field, after conversion
    return terrain.height


def localize(data: dict, *, base_dir: Path | str = ".") -> tuple[dict, tuple | None]:
    """A copy of ``data`` in ENU and the DEM heightmap grid (or None). Raises ScenarioError naming the field."""
    if not needs_geo(data):
        return data, None
    data = copy.deepcopy(data)
    origin = parse_origin(data)
    loc = Localizer(origin)
    base = Path(base_dir)
    bounds = data.get("bounds")
    box, box_agl = None, False
    if isinstance(bounds, dict) and "geodetic" in bounds:
        if "min" in bounds or "max" in bounds:
            raise ScenarioError("give either `min`/`max` or `geodetic`, not both", field="bounds")
        box_agl = _alt_ref(bounds, "bounds")
        box = bounds.pop("geodetic")
        # AGL altitudes need the terrain, which is sampled over the horizontal box: two passes.
        bounds["min"], bounds["max"] = loc.box(box, "bounds.geodetic", False, inner=True)
    grid = _dem(data, loc, base)
    from ..core.terrain import DEM_GRID

    token = DEM_GRID.set(grid)
    try:
        loc.ground = _ground(data)
        if box is not None and box_agl:
            bounds["min"], bounds["max"] = loc.box(box, "bounds.geodetic", True, inner=True)
        _positions(data, loc)
        _airspace(data, loc, base)
    finally:
        DEM_GRID.reset(token)
    return data, grid


def _dem(data: dict, loc: Localizer, base: Path):
    t = data.get("terrain")
    if not isinstance(t, dict) or "dem" not in t:
        return None
    from .dem import sample_dem

    name = t["dem"]
    if not isinstance(name, str):
        raise ScenarioError(f'must be a GeoTIFF file name, got {name!r}', field="terrain.dem")
    if loc.origin is None:
        raise ScenarioError("a DEM needs an [origin] table (lat, lon, alt_amsl) to place it; add one", field="terrain.dem")
    b = data.get("bounds") or {}
    lo, hi = b.get("min"), b.get("max")
    if not (isinstance(lo, list | tuple) and isinstance(hi, list | tuple) and len(lo) == len(hi) == 3):
        raise ScenarioError("a DEM needs 3D bounds (min and max with 3 coordinates) to sample it over", field="bounds")
    path = Path(name) if Path(name).is_absolute() else base / name
    spacing = t.get("dem_spacing")
    spacing = float(spacing) if isinstance(spacing, int | float) and spacing > 0 else None
    return sample_dem(path, name, loc.origin, lo[:2], hi[:2], spacing)


def _positions(data: dict, loc: Localizer) -> None:
    for key in ("start", "goal"):
        _point_table(data.get(key), key, loc)
    for i, threat in enumerate(data.get("threats") or ()):
        _point_table(threat, f"threats[{i}]", loc)
    for group in _SHAPE_GROUPS:
        for i, shape in enumerate(data.get(group) or ()):
            _shape(shape, f"{group}[{i}]", loc)
    for i, ev in enumerate(data.get("events") or ()):
        if isinstance(ev, dict):
            _shape(ev.get("shape"), f"events[{i}].shape", loc)
            _point_table(ev.get("threat"), f"events[{i}].threat", loc)


def _airspace(data: dict, loc: Localizer, base: Path) -> None:
    entries = data.pop("airspace", None)
    if entries is None:
        return
    if isinstance(entries, dict):
        entries = [entries]
    if not isinstance(entries, list):
        raise ScenarioError('must be a list of tables: [[airspace]] file = "zones.geojson"', field="airspace")
    if loc.origin is None:
        raise ScenarioError("airspace files are geodetic and need an [origin] table (lat, lon, alt_amsl); add one", field="airspace")
    from .airspace import load_airspace

    b = data.get("bounds") or {}
    dim = len(b.get("min") or ()) or 3
    zones = list(data.get("no_fly") or ())
    for i, entry in enumerate(entries):
        zones += load_airspace(entry, i, base, loc, dim)
    data["no_fly"] = zones


@contextmanager
def localized(data: Any, *, base_dir: Path | str = "."):
    """Yield ``data`` converted to ENU, with its DEM grid available to the Terrain model meanwhile."""
    if not isinstance(data, dict):
        yield data
        return
    data, grid = localize(data, base_dir=base_dir)
    if grid is None:
        yield data
        return
    from ..core.terrain import DEM_GRID

    token = DEM_GRID.set(grid)
    try:
        yield data
    finally:
        DEM_GRID.reset(token)
