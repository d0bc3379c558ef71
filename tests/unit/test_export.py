"""Mission export: QGroundControl structure, geofences, ENU <-> geodetic round trip."""

from __future__ import annotations

import json

import numpy as np
import pytest

import skyroute
from skyroute.errors import ScenarioError
from skyroute.export import Origin, enu_to_geodetic, geodetic_to_enu, to_csv, to_geojson, to_qgc_plan

ORIGIN = Origin(47.397742, 8.545594, 488.0)


def test_enu_round_trip_within_1_cm():
    rng = np.random.default_rng(3)
    enu = rng.uniform([-8000, -8000, 0], [8000, 8000, 2000], (200, 3))
    back = geodetic_to_enu(enu_to_geodetic(enu, ORIGIN), ORIGIN)
    assert np.max(np.abs(back - enu)) < 0.01


def test_qgc_plan_structure_and_frames():
    s = skyroute.load_scenario("examples/shapes_3d.toml")
    w = np.array([[0, 0, 100], [1000, 0, 150], [1000, 1000, 200.0]])
    doc = to_qgc_plan(w, ORIGIN, scenario=s, speed_mps=35)
    assert doc["fileType"] == "Plan" and doc["version"] == 1
    items = doc["mission"]["items"]
    # Take-off (fixed wing by default), the three turn points, return to launch.
    assert [it["command"] for it in items] == [22, 16, 16, 16, 20]
    assert all(len(it["params"]) == 7 for it in items) and [it["frame"] for it in items] == [3, 3, 3, 3, 2]
    # Home is the ground below the start; relative altitudes are geodetic heights above it, which are
    # ENU heights above the ground there up to Earth curvature (8 cm at 1 km).
    ground = float(s.terrain.height(w[:1])[0])
    home = doc["mission"]["plannedHomePosition"]
    assert home[2] == pytest.approx(ORIGIN.alt + ground, abs=0.01)
    wps = items[1:-1]
    assert np.allclose([it["params"][6] for it in wps], w[:, 2] - ground, atol=0.2)
    lat_lon_alt = np.array([[it["params"][4], it["params"][5], home[2] + it["params"][6]] for it in wps])
    assert np.max(np.abs(geodetic_to_enu(lat_lon_alt, ORIGIN) - w)) < 0.01
    amsl = to_qgc_plan(w, ORIGIN, altitude_frame="amsl")["mission"]["items"]
    assert all(it["frame"] == 0 for it in amsl[:-1])
    assert amsl[1]["params"][6] == pytest.approx(ORIGIN.alt + 100, abs=0.01)
    fence = doc["geoFence"]
    assert len(fence["circles"]) == 1 and fence["circles"][0]["circle"]["radius"] == 220 and not fence["circles"][0]["inclusion"]
    json.dumps(doc)


def test_polygon_fence_and_geojson():
    s = skyroute.load_scenario("examples/shapes_2d.toml")
    w = np.array([[2, 20], [58, 20.0]])
    doc = to_qgc_plan(w, ORIGIN, scenario=s)
    poly = doc["geoFence"]["polygons"][0]["polygon"]
    back = geodetic_to_enu(np.column_stack([np.asarray(poly), np.full(len(poly), ORIGIN.alt)]), ORIGIN)
    assert np.allclose(np.sort(np.unique(np.round(back[:, 0], 2))), [48, 56])
    gj = to_geojson(w, ORIGIN, scenario=s, altitude_m=80)
    assert gj["features"][0]["geometry"]["type"] == "LineString"
    assert gj["features"][0]["geometry"]["coordinates"][0][2] == pytest.approx(ORIGIN.alt + 80, abs=0.01)
    assert sum(f["properties"]["kind"] == "no_fly" for f in gj["features"]) == 2


def test_csv_and_bad_input():
    text = to_csv(np.array([[0, 0, 10], [3, 4, 10.0]]), ORIGIN, times=[0, 5])
    rows = text.strip().splitlines()
    assert rows[0].startswith("t_s,x_m,y_m,z_m,lat_deg") and rows[2].startswith("5.000,3.0000,4.0000")
    with pytest.raises(ScenarioError, match="NaN"):
        to_qgc_plan(np.array([[0, 0], [np.nan, 1]]), ORIGIN)
    with pytest.raises(ScenarioError, match="origin"):
        Origin.parse("47,8")
