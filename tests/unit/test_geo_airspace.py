"""Airspace import: GeoJSON / KML polygons as named no-fly prisms; other geometries in one warning."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pymap3d
import pytest
from conftest import EXAMPLES, run_cli
from shapely.geometry import Point, shape

from skyroute.errors import ScenarioError
from skyroute.geo.airspace import AirspaceWarning
from skyroute.io import load_scenario, scenario_from_dict

ORIGIN = {"lat": 47.0, "lon": 8.0, "alt_amsl": 500.0}


def square(lon, lat, d=0.004):
    return [[lon, lat], [lon + d, lat], [lon + d, lat + d], [lon, lat + d], [lon, lat]]


def feature(name, geom, **props):
    return {"type": "Feature", "properties": {"name": name, **props}, "geometry": geom}


ZONES = {"type": "FeatureCollection", "features": [
    feature("CTR", {"type": "Polygon", "coordinates": [square(8.001, 47.001)]}),
    feature("Reserve", {"type": "MultiPolygon", "coordinates": [[square(7.985, 47.005)], [square(8.010, 46.985)]]},
            alt_ref="agl", floor=0, ceiling=300),
    feature("R-12", {"type": "Polygon", "coordinates": [square(7.990, 46.990, 0.006), square(7.992, 46.992, 0.001)]},
            floor=900, ceiling=2000),
    feature("Heliport", {"type": "Point", "coordinates": [8.0, 47.0]}),
    feature("Power line", {"type": "LineString", "coordinates": [[7.99, 47.0], [8.01, 47.01]]}),
]}


def world(airspace, dim=3, **over):
    lo, hi = ([-2500, -2500, -100], [2500, 2500, 2500]) if dim == 3 else ([-2500, -2500], [2500, 2500])
    d = {"origin": ORIGIN, "bounds": {"min": lo, "max": hi},
         "start": {"position": [-2400, 2400, 200][:dim]}, "goal": {"position": [2400, -2400, 200][:dim]},
         "airspace": airspace}
    d.update(over)
    return d


def enu_xy(lon, lat):
    e, n, _ = pymap3d.geodetic2enu(lat, lon, 500.0, 47.0, 8.0, 500.0)
    return np.column_stack([e, n])


def test_geojson_polygons_become_named_prisms_and_the_rest_one_warning(tmp_path):
    (tmp_path / "zones.geojson").write_text(json.dumps(ZONES))
    hills = {"hills": [{"center": [0, 0], "height": 200.0, "sigma": 3000.0}]}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        s = scenario_from_dict(world([{"file": "zones.geojson"}], terrain=hills), base_dir=tmp_path)
    assert [z.name for z in s.no_fly] == ["CTR", "Reserve (1)", "Reserve (2)", "R-12"]
    assert all(z.type == "prism" for z in s.no_fly)
    msgs = [str(w.message) for w in caught if issubclass(w.category, AirspaceWarning)]
    assert len(msgs) == 1 and "\n" not in msgs[0]
    assert "skipped 2 feature(s)" in msgs[0] and "'Heliport' (Point)" in msgs[0] and "'Power line' (LineString)" in msgs[0]
    assert "holes of 'R-12'" in msgs[0]
    ctr, res1, _, r12 = s.no_fly
    assert ctr.z_min is None and ctr.z_max is None  # no floor or ceiling: the whole height
    # AMSL levels: 900 m AMSL is 400 m above the origin, a little lower in ENU away from it (curvature).
    assert 399.0 < r12.z_min < 400.0 and 1499.0 < r12.z_max < 1500.0
    # AGL levels over the hills: the floor under the lowest ground, the ceiling over the highest.
    ground = s.terrain.height(np.asarray(res1.vertices))
    assert res1.z_min <= ground.min() + 1e-9 and res1.z_max >= ground.max() + 300 - 1e-9
    # Vertices are the ENU images of the lon/lat ring (shapely compares the polygons).
    want = shape({"type": "Polygon", "coordinates": [enu_xy(*np.array(square(8.001, 47.001)).T).tolist()]})
    assert shape({"type": "Polygon", "coordinates": [ctr.vertices]}).symmetric_difference(want).area < 1e-6


def test_prisms_agree_with_shapely_in_lat_lon(tmp_path):
    (tmp_path / "zones.geojson").write_text(json.dumps(ZONES))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", AirspaceWarning)
        s = scenario_from_dict(world([{"file": "zones.geojson"}], dim=2), base_dir=tmp_path)
    rng = np.random.default_rng(4)
    p = rng.uniform(-2500, 2500, (4000, 2))
    lat, lon, _ = pymap3d.enu2geodetic(p[:, 0], p[:, 1], 0.0, 47.0, 8.0, 500.0)
    polys = [shape(f["geometry"]) for f in ZONES["features"][:3]]
    polys[2] = shape({"type": "Polygon", "coordinates": [ZONES["features"][2]["geometry"]["coordinates"][0]]})  # filled hole
    inside = np.array([any(g.contains(Point(b, a)) for g in polys) for a, b in zip(lat, lon, strict=True)])
    d = s.no_fly_sdf(p)
    clear = np.abs(d) > 0.5  # away from the edges, where lat/lon straight lines and ENU ones differ by cm
    assert np.array_equal((d < 0)[clear], inside[clear]) and inside.sum() > 50
    # A 2D world ignores floors and ceilings.
    assert all(z.z_min is None and z.z_max is None for z in s.no_fly)


KML = """<?xml version="1.0" encoding="UTF-8"?>
<kml xmlns="http://www.opengis.net/kml/2.2"><Document><Folder>
<Placemark><name>Field</name><ExtendedData><Data name="floor"><value>600</value></Data></ExtendedData>
<Polygon><outerBoundaryIs><LinearRing><coordinates>8.0,47.0,0 8.005,47.0,0 8.005,47.004,0 8.0,47.0,0</coordinates></LinearRing></outerBoundaryIs></Polygon></Placemark>
<Placemark><name>Mixed</name><MultiGeometry>
<Polygon><outerBoundaryIs><LinearRing><coordinates>7.99,46.99 7.995,46.99 7.995,46.995 7.99,46.99</coordinates></LinearRing></outerBoundaryIs></Polygon>
<Point><coordinates>7.99,46.99</coordinates></Point></MultiGeometry></Placemark>
</Folder></Document></kml>"""


def test_kml_zones_with_extended_data_and_scenario_ceiling(tmp_path):
    (tmp_path / "z.kml").write_text(KML)
    with pytest.warns(AirspaceWarning, match=r"'Mixed' \(Point\)"):
        s = scenario_from_dict(world([{"file": "z.kml", "ceiling": 1000}]), base_dir=tmp_path)
    field, mixed = s.no_fly
    assert (field.name, mixed.name) == ("Field", "Mixed")
    assert 99.0 < field.z_min <= 100.0 and 499.0 < field.z_max <= 500.0 + 1e-6  # ceiling from the [[airspace]] table
    assert mixed.z_min is None and len(mixed.vertices) == 3


@pytest.mark.parametrize("name, text, words", [
    ("z.geojson", json.dumps({"type": "Feature", "geometry": None}), "is not a GeoJSON FeatureCollection"),
    ("z.geojson", "{not json", "malformed JSON"),
    ("z.kml", KML.split("<Placemark>")[0] + "<Placemark><name>Mast</name><Point><coordinates>8.0,47.0</coordinates></Point>"
     "</Placemark></Folder></Document></kml>", "contains no Polygon or MultiPolygon"),
    ("z.kml", "<kml><oops", "cannot be read as KML"),
    ("z.geojson", json.dumps({"type": "FeatureCollection", "features": [
        feature("Bad", {"type": "Polygon", "coordinates": [square(8.0, 47.0)]}, floor=500, ceiling=400)]}), "must be above floor"),
    ("z.shp", "", "unknown airspace type"),
    ("gone.geojson", None, "not found"),
])
def test_bad_airspace_is_one_error_naming_the_file(tmp_path, name, text, words):
    if text is not None:
        (tmp_path / name).write_text(text)
    with pytest.raises(ScenarioError) as exc:
        scenario_from_dict(world([{"file": name}]), source="w.toml", base_dir=tmp_path)
    msg = str(exc.value)
    assert words in msg and exc.value.field == "airspace[0].file" and name.split(".")[0] in msg and "\n" not in msg


def test_airspace_needs_an_origin(tmp_path):
    (tmp_path / "z.geojson").write_text(json.dumps(ZONES))
    data = world([{"file": "z.geojson"}])
    data.pop("origin")
    with pytest.raises(ScenarioError, match=r"\[origin\]") as exc:
        scenario_from_dict(data, base_dir=tmp_path)
    assert exc.value.field == "airspace"


def test_cli_prints_the_warning_as_one_line(tmp_path):
    (tmp_path / "zones.geojson").write_text(json.dumps(ZONES))
    f = tmp_path / "w.toml"
    f.write_text('[origin]\nlat = 47.0\nlon = 8.0\nalt_amsl = 500\n[bounds]\nmin = [-2500, -2500]\nmax = [2500, 2500]\n'
                 '[start]\nposition = [-2400, 2400]\n[goal]\nposition = [2400, -2400]\n[[airspace]]\nfile = "zones.geojson"\n')
    proc = run_cli("validate", f)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("warning: zones.geojson: skipped 2 feature(s)")


def test_bundled_example_zones():
    s = load_scenario(EXAMPLES / "geo_valley.toml")
    assert [z.name for z in s.no_fly] == ["CTR valley heliport", "Nature reserve (1)", "Nature reserve (2)",
                                         "Restricted R-12", "Model airfield"]
