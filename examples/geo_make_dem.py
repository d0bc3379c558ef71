"""Write the synthetic DEM of the geodetic example: ``python examples/geo_make_dem.py``.

A realistic-looking surface without a download: a valley floor near 600 m AMSL rising to ridges of
about 1100 m, made of a few Gaussian massifs, a tilted plane and a low-amplitude ridge pattern. It is a
GeoTIFF in EPSG:4326 (3 arc-second pixels as SRTM-3, about 93 m by 63 m here), float32, deflate-compressed.
``surface(lat, lon)`` is the exact height the tests compare the sampled terrain against.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

WEST, EAST, SOUTH, NORTH = 8.000, 8.090, 46.980, 47.040  # deg; covers the example's bounds with a margin
PIXEL = 3.0 / 3600.0  # deg: the SRTM-3 grid
OUT = Path(__file__).with_name("geo_valley_dem.tif")
MASSIFS = ((47.028, 8.030, 420.0, 0.0045), (46.992, 8.062, 380.0, 0.0060), (47.010, 8.078, 260.0, 0.0035))


def surface(lat, lon):
    """Height (m AMSL) of the synthetic terrain at ``lat``, ``lon`` (deg)."""
    lat, lon = np.asarray(lat, float), np.asarray(lon, float)
    h = 600.0 + 900.0 * (lat - SOUTH) + 600.0 * (lon - WEST)
    for la, lo, height, sigma in MASSIFS:
        h = h + height * np.exp(-0.5 * (((lat - la) / sigma) ** 2 + ((lon - lo) * 0.68 / sigma) ** 2))
    return h + 25.0 * np.sin(2 * np.pi * (lon - WEST) / 0.011) * np.cos(2 * np.pi * (lat - SOUTH) / 0.017)


def write(path: Path = OUT) -> Path:
    """Write the GeoTIFF (pixel centres sampled from ``surface``); returns its path."""
    import rasterio
    from rasterio.transform import from_origin

    nx, ny = round((EAST - WEST) / PIXEL), round((NORTH - SOUTH) / PIXEL)
    lon = WEST + (np.arange(nx) + 0.5) * PIXEL
    lat = NORTH - (np.arange(ny) + 0.5) * PIXEL
    z = surface(lat[:, None], lon[None, :]).astype(np.float32)
    profile = {"driver": "GTiff", "width": nx, "height": ny, "count": 1, "dtype": "float32", "crs": "EPSG:4326",
               "transform": from_origin(WEST, NORTH, PIXEL, PIXEL), "compress": "deflate", "predictor": 3,
               "nodata": -9999.0}
    with rasterio.open(path, "w", **profile) as ds:
        ds.write(z, 1)
    return path


if __name__ == "__main__":
    p = write()
    print(f"wrote {p} ({p.stat().st_size / 1024:.0f} KB)")
