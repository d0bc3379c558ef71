"""The local ENU frame about a geodetic origin, and geodetic positions in a raw scenario dict.

Every conversion goes through ``pymap3d`` (WGS-84): east, north, up in metres about the origin's
tangent plane. Altitudes are metres above mean sea level unless a table says ``alt_ref = "agl"``
(then metres above the ground: the terrain, else the plane z = 0). Geodetic altitudes are treated as
ellipsoidal heights, the convention of pymap3d and of most DEMs' vertical datum in small areas.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import ScenarioError

Ground = Callable[[np.ndarray], np.ndarray]  # (n, 2) ENU xy -> (n,) ground height z (m)


@dataclass(frozen=True)
class GeoOrigin:
    """Geodetic origin of the local frame: latitude, longitude (deg), altitude (m AMSL)."""

    lat: float
    lon: float
    alt: float

    def to_enu(self, geo) -> np.ndarray:
        """(n, 3) latitude (deg), longitude (deg), altitude (m) -> (n, 3) ENU (m)."""
        import pymap3d

        g = np.asarray(geo, float).reshape(-1, 3)
        e, n, u = pymap3d.geodetic2enu(g[:, 0], g[:, 1], g[:, 2], self.lat, self.lon, self.alt)
        return np.column_stack([e, n, u])

    def to_geodetic(self, enu) -> np.ndarray:
        """(n, 3) ENU (m) -> (n, 3) latitude (deg), longitude (deg), altitude (m)."""
        import pymap3d

        p = np.asarray(enu, float).reshape(-1, 3)
        lat, lon, alt = pymap3d.enu2geodetic(p[:, 0], p[:, 1], p[:, 2], self.lat, self.lon, self.alt)
        return np.column_stack([lat, lon, alt])


def check_lat_lon(lat: Any, lon: Any, field: str, source: str | None = None) -> tuple[float, float]:
    """Latitude and longitude as floats, or a ScenarioError naming ``field`` when out of range."""
    try:
        lat, lon = float(lat), float(lon)
    except (TypeError, ValueError):
        raise ScenarioError(f"latitude and longitude must be numbers (deg), got {lat!r}, {lon!r}", field=field, source=source) from None
    if not -90.0 <= lat <= 90.0:
        raise ScenarioError(f"latitude {lat} is outside [-90, 90] deg", field=field, source=source)
    if not -180.0 <= lon <= 180.0:
        raise ScenarioError(f"longitude {lon} is outside [-180, 180] deg", field=field, source=source)
    return lat, lon


def parse_origin(data: dict) -> GeoOrigin | None:
    """The scenario's ``[origin]`` table as a GeoOrigin (None when absent)."""
    o = data.get("origin")
    if o is None:
        return None
    if not isinstance(o, dict) or "lat" not in o or "lon" not in o:
        raise ScenarioError("needs `lat` and `lon` (deg) and optionally `alt_amsl` (m)", field="origin")
    lat, lon = check_lat_lon(o["lat"], o["lon"], "origin")
    alt = o.get("alt_amsl", 0.0)
    if not isinstance(alt, int | float) or not np.isfinite(alt):
        raise ScenarioError(f"must be a finite number of metres, got {alt!r}", field="origin.alt_amsl")
    return GeoOrigin(lat, lon, float(alt))


def _coords(value: Any, field: str, sizes=(2, 3)) -> list[float]:
    if not isinstance(value, list | tuple) or len(value) not in sizes or not all(isinstance(v, int | float) for v in value):
        shape = " or ".join({2: "[lat, lon]", 3: "[lat, lon, alt]"}[s] for s in sizes)
        raise ScenarioError(f"expected {shape} (deg, deg, m), got {value!r}", field=field)
    if not all(np.isfinite(v) for v in value):
        raise ScenarioError("contains NaN or inf", field=field)
    check_lat_lon(value[0], value[1], field)
    return [float(v) for v in value]


class Localizer:
    """Converts the geodetic entries of one scenario dict to ENU about ``origin``."""

    def __init__(self, origin: GeoOrigin | None, ground: Ground | None = None):
        self.origin = origin
        self.ground = ground

    def _need_origin(self, field: str) -> GeoOrigin:
        if self.origin is None:
            raise ScenarioError("a geodetic position needs an [origin] table (lat, lon, alt_amsl); add one", field=field)
        return self.origin

    def ground_z(self, xy: np.ndarray) -> np.ndarray:
        """Ground height (m ENU) under ``xy`` (n, 2): the terrain, else 0."""
        return self.ground(xy) if self.ground is not None else np.zeros(len(xy))

    def point(self, value: Any, field: str, agl: bool) -> list[float]:
        """``[lat, lon(, alt)]`` -> ``[x, y(, z)]`` (m)."""
        c = _coords(value, field)
        origin = self._need_origin(field)
        alt = c[2] if len(c) == 3 else origin.alt
        enu = origin.to_enu([[c[0], c[1], origin.alt if agl else alt]])[0]
        if len(c) == 2:
            return [float(enu[0]), float(enu[1])]
        z = float(self.ground_z(enu[None, :2])[0] + alt) if agl else float(enu[2])
        return [float(enu[0]), float(enu[1]), z]

    def ring(self, value: Any, field: str) -> np.ndarray:
        """A list of ``[lat, lon]`` -> (n, 2) ENU xy (m)."""
        if not isinstance(value, list | tuple) or len(value) < 3:
            raise ScenarioError("expected at least three [lat, lon] vertices", field=field)
        origin = self._need_origin(field)
        pts = np.array([_coords(v, f"{field}[{i}]")[:2] for i, v in enumerate(value)])
        return origin.to_enu(np.column_stack([pts, np.full(len(pts), origin.alt)]))[:, :2]

    def height(self, alt: Any, xy: np.ndarray, field: str, agl: bool, *, low: bool) -> float:
        """An altitude over the footprint ``xy`` (n, 2) as ENU z; AGL uses the lowest (``low``) or highest ground."""
        if not isinstance(alt, int | float) or not np.isfinite(alt):
            raise ScenarioError(f"must be a finite altitude (m), got {alt!r}", field=field)
        origin = self._need_origin(field)
        if agl:
            g = self.ground_z(xy)
            return float((g.min() if low else g.max()) + alt)
        # A flat AMSL level seen in the tangent plane drops with distance; take the footprint's extreme.
        geo = origin.to_geodetic(np.column_stack([xy, np.zeros(len(xy))]))
        u = origin.to_enu(np.column_stack([geo[:, :2], np.full(len(xy), float(alt))]))[:, 2]
        return float(u.min() if low else u.max())

    def box(self, value: Any, field: str, agl: bool, *, inner: bool) -> tuple[list[float], list[float]]:
        """``{min = [lat, lon(, alt)], max = [...]}`` (or two corners) -> the largest ENU box inside the
        geodetic one (``inner``, for bounds) or the smallest around it (for an obstacle)."""
        if isinstance(value, dict) and set(value) == {"min", "max"}:
            lo, hi = value["min"], value["max"]
        elif isinstance(value, list | tuple) and len(value) == 2:
            lo, hi = value
        else:
            raise ScenarioError("expected { min = [lat, lon(, alt)], max = [lat, lon(, alt)] }", field=field)
        a, b = _coords(lo, f"{field}.min"), _coords(hi, f"{field}.max")
        if len(a) != len(b):
            raise ScenarioError("min and max need the same number of coordinates", field=field)
        if a[0] >= b[0] or a[1] >= b[1]:
            raise ScenarioError(f"min {a[:2]} must be south-west of max {b[:2]} (lat, lon)", field=field)
        origin = self._need_origin(field)
        # The edges of a lat/lon box are curves in ENU. Bounds keep the largest axis-aligned box inside
        # them, so that a DEM covering the geodetic box covers the local one.
        t = np.linspace(0.0, 1.0, 65)
        lat_t, lon_t = a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])

        def edge(lat, lon):
            lat, lon = np.broadcast_arrays(np.asarray(lat, float), np.asarray(lon, float))
            return origin.to_enu(np.column_stack([lat, lon, np.full(lat.shape, origin.alt)]))

        pick_lo, pick_hi = (np.max, np.min) if inner else (np.min, np.max)
        x_lo, x_hi = pick_lo(edge(lat_t, a[1])[:, 0]), pick_hi(edge(lat_t, b[1])[:, 0])
        y_lo, y_hi = pick_lo(edge(a[0], lon_t)[:, 1]), pick_hi(edge(b[0], lon_t)[:, 1])
        lo_xy, hi_xy = [float(x_lo), float(y_lo)], [float(x_hi), float(y_hi)]
        if len(a) == 2:
            return lo_xy, hi_xy
        corners = np.array([[x_lo, y_lo], [x_hi, y_lo], [x_hi, y_hi], [x_lo, y_hi]])
        z_lo = self.height(a[2], corners, f"{field}.min", agl, low=not inner)
        z_hi = self.height(b[2], corners, f"{field}.max", agl, low=inner)
        if z_lo >= z_hi:
            raise ScenarioError(f"the altitude range [{a[2]}, {b[2]}] m is empty over the box", field=field)
        return lo_xy + [z_lo], hi_xy + [z_hi]
