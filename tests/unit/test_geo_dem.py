"""GeoTIFF DEM terrain: sampled into the local frame, checked against the synthetic surface's exact values."""

from __future__ import annotations

import importlib.util

import numpy as np
import pymap3d
import pytest
from conftest import EXAMPLES

from skyroute.errors import ScenarioError
from skyroute.io import load_scenario, save_scenario, scenario_from_dict

ORIGIN = {"lat": 47.0, "lon": 8.0, "alt_amsl": 500.0}


def plane(lat, lon):
    """A surface linear in lat/lon, which bilinear sampling between pixel centres reproduces exactly."""
    return 500.0 + 4000.0 * (lat - 47.0) - 2500.0 * (lon - 8.0)


def write_dem(path, *, west=7.97, north=47.03, nx=120, ny=100, px=0.0005, crs="EPSG:4326", z=None, nodata=None):
    import rasterio
    from rasterio.transform import from_origin

    lon = west + (np.arange(nx) + 0.5) * px
    lat = north - (np.arange(ny) + 0.5) * px
    data = plane(lat[:, None], lon[None, :]) if z is None else z(lat[:, None], lon[None, :])
    with rasterio.open(path, "w", driver="GTiff", width=nx, height=ny, count=1, dtype="float64", crs=crs,
                       transform=from_origin(west, north, px, px), nodata=nodata) as ds:
        ds.write(data, 1)
    return path


def world(dem="dem.tif", half=1500.0, **terrain):
    return {"origin": ORIGIN, "bounds": {"min": [-half, -half, -400], "max": [half, half, 1500]},
            "start": {"position": [-1000, -1000, 900]}, "goal": {"position": [1000, 1000, 900]},
            "terrain": {"dem": dem, **terrain}}


def expected_enu_height(x, y):
    lat, lon, _ = pymap3d.enu2geodetic(x, y, 0.0, ORIGIN["lat"], ORIGIN["lon"], ORIGIN["alt_amsl"])
    return pymap3d.geodetic2enu(lat, lon, plane(lat, lon), ORIGIN["lat"], ORIGIN["lon"], ORIGIN["alt_amsl"])[2]


def test_grid_nodes_equal_the_analytic_surface(tmp_path):
    write_dem(tmp_path / "dem.tif")
    s = scenario_from_dict(world(), base_dir=tmp_path)
    x, y, z = s.terrain.grid
    # Its own resolution: 0.0005 deg is 38 m of longitude here (55.6 m of latitude); the finer one wins.
    assert np.diff(x)[0] == pytest.approx(0.0005 * 111_320 * np.cos(np.radians(47.0)), rel=0.02)
    X, Y = np.meshgrid(x, y)
    assert np.max(np.abs(z - expected_enu_height(X, Y))) < 1e-6
    # Between nodes the terrain model interpolates the grid; the surface is near-planar in ENU.
    rng = np.random.default_rng(1)
    p = rng.uniform(-1500, 1500, (200, 2))
    assert np.max(np.abs(s.terrain.height(p) - expected_enu_height(p[:, 0], p[:, 1]))) < 0.05


def test_projected_dem_and_spacing(tmp_path):
    import rasterio
    from rasterio.transform import from_origin
    from rasterio.warp import transform

    # A UTM 32N DEM linear in easting/northing, 25 m pixels.
    (e0,), (n0,) = transform("EPSG:4326", "EPSG:32632", [8.0], [47.0])
    west, north, px, n = e0 - 2500, n0 + 2500, 25.0, 200
    e = west + (np.arange(n) + 0.5) * px
    nn = north - (np.arange(n) + 0.5) * px
    with rasterio.open(tmp_path / "utm.tif", "w", driver="GTiff", width=n, height=n, count=1, dtype="float64",
                       crs="EPSG:32632", transform=from_origin(west, north, px, px)) as ds:
        ds.write(600.0 + 0.05 * (e[None, :] - e0) + 0.02 * (nn[:, None] - n0), 1)
    s = scenario_from_dict(world("utm.tif", dem_spacing=50.0), base_dir=tmp_path)
    x, y, z = s.terrain.grid
    assert np.diff(x)[0] == pytest.approx(50.0, rel=0.01)
    X, Y = np.meshgrid(x, y)
    lat, lon, _ = pymap3d.enu2geodetic(X, Y, 0.0, 47.0, 8.0, 500.0)
    ee, nn2 = (np.reshape(v, X.shape) for v in transform("EPSG:4326", "EPSG:32632", lon.ravel(), lat.ravel()))
    amsl = 600.0 + 0.05 * (ee - e0) + 0.02 * (nn2 - n0)
    assert np.max(np.abs(z - pymap3d.geodetic2enu(lat, lon, amsl, 47.0, 8.0, 500.0)[2])) < 1e-6


def test_saved_scenario_reloads_the_same_terrain(tmp_path):
    write_dem(tmp_path / "dem.tif")
    s = scenario_from_dict(world(), base_dir=tmp_path)
    save_scenario(s, tmp_path / "again.toml")
    again = load_scenario(tmp_path / "again.toml")
    assert again == s and np.array_equal(again.terrain.grid[2], s.terrain.grid[2])


@pytest.mark.parametrize("case, words", [
    ("missing", "not found"),
    ("small", "does not cover the scenario bounds"),
    ("nodata", "has nodata under the scenario bounds"),
    ("garbage", "cannot be read as a GeoTIFF"),
    ("no_origin", "needs an [origin]"),
])
def test_bad_dem_is_one_error_naming_the_file(tmp_path, case, words):
    data = world()
    if case == "small":
        write_dem(tmp_path / "dem.tif", west=7.99, north=47.01, nx=30, ny=30)
    elif case == "nodata":
        write_dem(tmp_path / "dem.tif", nodata=-9999.0, z=lambda la, lo: np.where((np.abs(la - 47.0) < 0.001) & (lo > 8.0) & (lo < 8.002), -9999.0, plane(la, lo)))
    elif case == "garbage":
        (tmp_path / "dem.tif").write_text("not a tiff")
    elif case == "no_origin":
        write_dem(tmp_path / "dem.tif")
        data.pop("origin")
    with pytest.raises(ScenarioError) as exc:
        scenario_from_dict(data, source="w.toml", base_dir=tmp_path)
    msg = str(exc.value)
    assert words in msg and exc.value.field == "terrain.dem" and "\n" not in msg
    if case != "no_origin":
        assert "'dem.tif'" in msg


def test_bundled_example_dem_matches_its_generator():
    spec = importlib.util.spec_from_file_location("geo_make_dem", EXAMPLES / "geo_make_dem.py")
    gen = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(gen)
    assert (EXAMPLES / "geo_valley_dem.tif").stat().st_size < 200_000
    s = load_scenario(EXAMPLES / "geo_valley.toml")
    o = s.origin
    rng = np.random.default_rng(2)
    p = rng.uniform(s.bounds.lo[:2] + 50, s.bounds.hi[:2] - 50, (300, 2))
    lat, lon, _ = pymap3d.enu2geodetic(p[:, 0], p[:, 1], 0.0, o.lat, o.lon, o.alt_amsl)
    truth = pymap3d.geodetic2enu(lat, lon, gen.surface(lat, lon), o.lat, o.lon, o.alt_amsl)[2]
    # Two bilinear stages (DEM pixels, then the local grid) over 63 m x 93 m cells of a smooth surface
    # whose curvature reaches ~1e-3 /m: h'' d^2 / 8 is a few metres at worst, well under a metre typically.
    err = np.abs(s.terrain.height(p) - truth)
    assert err.max() < 5.0 and np.median(err) < 1.0
    # Start and goal were given 120 m AGL.
    for point in (s.start_point, s.goal_point):
        assert s.altitude_agl(point[None])[0] == pytest.approx(120.0, abs=0.01)
