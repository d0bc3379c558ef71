"""A GeoTIFF DEM sampled into the local ENU frame as the heightmap grid the terrain model uses.

Each node of a regular (x, y) grid over the scenario bounds goes ENU -> lat/lon (pymap3d) -> the DEM's
CRS (rasterio.warp) -> fractional pixel (the raster's affine transform), where the band is read
bilinearly between pixel centres. The sampled AMSL height becomes ENU up through pymap3d, so the
Earth's curvature over the area is in the terrain, as it is in every converted position.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..errors import ScenarioError
from .frame import GeoOrigin

MAX_NODES = 1001  # per axis: beyond this the DEM is sampled coarser than its pixels
FIELD = "terrain.dem"


def _fail(name: str, message: str) -> ScenarioError:
    return ScenarioError(f"DEM {name!r} {message}", field=FIELD)


def _pixel_size_m(ds, lat: float) -> float:
    a, b, d, e = ds.transform.a, ds.transform.b, ds.transform.d, ds.transform.e
    sx, sy = math.hypot(a, d), math.hypot(b, e)
    if ds.crs.is_geographic:
        return min(sy * 110_574.0, sx * 111_320.0 * max(math.cos(math.radians(lat)), 1e-6))
    return min(sx, sy) * float(ds.crs.linear_units_factor[1])


def bilinear(a: np.ndarray, r: np.ndarray, c: np.ndarray) -> np.ndarray:
    """``a`` (rows, cols) at fractional indices ``r``, ``c`` (pixel centres at integers), edges held."""
    r = np.clip(r, 0.0, a.shape[0] - 1.0)
    c = np.clip(c, 0.0, a.shape[1] - 1.0)
    r0 = np.minimum(np.floor(r).astype(int), max(a.shape[0] - 2, 0))
    c0 = np.minimum(np.floor(c).astype(int), max(a.shape[1] - 2, 0))
    r1, c1 = np.minimum(r0 + 1, a.shape[0] - 1), np.minimum(c0 + 1, a.shape[1] - 1)
    fr, fc = r - r0, c - c0
    top = a[r0, c0] * (1 - fc) + a[r0, c1] * fc
    bottom = a[r1, c0] * (1 - fc) + a[r1, c1] * fc
    return top * (1 - fr) + bottom * fr


def sample_dem(path: Path, name: str, origin: GeoOrigin, lo_xy, hi_xy, spacing: float | None = None):
    """Heightmap ``(x (nx,), y (ny,), z (ny, nx))`` in ENU metres over the box ``lo_xy``..``hi_xy``.

    ``spacing`` (m) defaults to the DEM's pixel size. A missing or unreadable file, a DEM that does not
    cover the box, or nodata under it raise a ScenarioError naming the file.
    """
    import rasterio
    from rasterio.errors import RasterioError
    from rasterio.warp import transform as warp
    from rasterio.windows import Window

    if not path.is_file():
        raise _fail(name, "not found (paths are relative to the scenario file)")
    lo, hi = np.asarray(lo_xy, float)[:2], np.asarray(hi_xy, float)[:2]
    try:
        with rasterio.open(path) as ds:
            if ds.crs is None:
                raise _fail(name, "has no coordinate reference system; write one (e.g. EPSG:4326) into the GeoTIFF")
            step = spacing or _pixel_size_m(ds, origin.lat)
            step = max(step, float(np.max(hi - lo)) / (MAX_NODES - 1))
            nx, ny = (int(math.ceil((hi[k] - lo[k]) / step)) + 1 for k in (0, 1))
            x, y = np.linspace(lo[0], hi[0], nx), np.linspace(lo[1], hi[1], ny)
            X, Y = np.meshgrid(x, y)
            geo = origin.to_geodetic(np.column_stack([X.ravel(), Y.ravel(), np.zeros(X.size)]))
            if ds.crs.to_epsg() == 4326:
                cx, cy = geo[:, 1], geo[:, 0]
            else:
                cx, cy = (np.asarray(v) for v in warp("EPSG:4326", ds.crs, geo[:, 1], geo[:, 0]))
            inv = ~ds.transform
            # Pixel centres sit at +0.5 of the affine transform's pixel-corner coordinates.
            col = inv.a * cx + inv.b * cy + inv.c - 0.5
            row = inv.d * cx + inv.e * cy + inv.f - 0.5
            if (col.min() < -0.5 or row.min() < -0.5 or col.max() > ds.width - 0.5 or row.max() > ds.height - 0.5):
                b = ds.bounds
                raise _fail(name, f"does not cover the scenario bounds (they span lat {geo[:, 0].min():.6f}..{geo[:, 0].max():.6f}, "
                                  f"lon {geo[:, 1].min():.6f}..{geo[:, 1].max():.6f}; the DEM spans {b.left:.6f}..{b.right:.6f}, "
                                  f"{b.bottom:.6f}..{b.top:.6f} in {ds.crs}); give a larger DEM or smaller bounds")
            c0, r0 = max(int(np.floor(col.min())), 0), max(int(np.floor(row.min())), 0)
            c1, r1 = min(int(np.ceil(col.max())) + 1, ds.width), min(int(np.ceil(row.max())) + 1, ds.height)
            band = ds.read(1, window=Window(c0, r0, c1 - c0, r1 - r0)).astype(float)
            band = band * ds.scales[0] + ds.offsets[0]
            nodata = ds.nodata
    except RasterioError as exc:
        raise _fail(name, f"cannot be read as a GeoTIFF: {str(exc).splitlines()[0]}") from None
    bad = ~np.isfinite(band) if nodata is None else (~np.isfinite(band) | (band == nodata * 1.0))
    r, c = row - r0, col - c0
    if bad.any():
        touched = bilinear(bad.astype(float), r, c) > 0
        if touched.any():
            k = int(np.argmax(touched))
            raise _fail(name, f"has nodata under the scenario bounds ({int(touched.sum())} of {touched.size} samples, "
                              f"e.g. at lat {geo[k, 0]:.6f}, lon {geo[k, 1]:.6f}); fill it or shrink the bounds")
    amsl = bilinear(np.where(bad, 0.0, band), r, c)
    z = origin.to_enu(np.column_stack([geo[:, :2], amsl]))[:, 2]
    return x, y, z.reshape(ny, nx)
