"""Real-world missions: geodetic scenarios, GeoTIFF DEM terrain and airspace files, in the local frame.

``localized(data)`` turns a raw scenario dict (latitude/longitude positions, a geodetic bounds box,
``terrain.dem``, ``[[airspace]]`` files) into the local ENU dict that ``Scenario`` validates, so the
core never sees geodetic coordinates. ``geodetic_waypoints`` gives results their lat/lon/alt.
"""

from __future__ import annotations

import numpy as np

from .frame import GeoOrigin, check_lat_lon
from .localize import localize, localized


def origin_of(scenario) -> GeoOrigin | None:
    """The scenario's ``[origin]`` as a GeoOrigin, or None."""
    o = getattr(scenario, "origin", None)
    return GeoOrigin(o.lat, o.lon, o.alt_amsl) if o is not None else None


def geodetic_waypoints(scenario, waypoints) -> list[list[float]] | None:
    """``[[lat, lon(, alt_amsl)], ...]`` (deg, deg, m) of ENU ``waypoints``; 2D paths get lat/lon only.

    None when the scenario has no origin.
    """
    origin = origin_of(scenario)
    if origin is None:
        return None
    w = np.asarray(waypoints, float)
    flat = w.shape[1] == 2
    geo = origin.to_geodetic(np.column_stack([w, np.zeros(len(w))]) if flat else w)
    return [[float(g[0]), float(g[1])] if flat else [float(g[0]), float(g[1]), float(g[2])] for g in geo]


__all__ = ["GeoOrigin", "check_lat_lon", "localize", "localized", "origin_of", "geodetic_waypoints"]
