"""Geodetic scenarios: positions, shapes and bounds given in lat/lon/alt, converted to the local ENU frame."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import run_cli
from hypothesis import given, settings
from hypothesis import strategies as st

from skyroute.errors import ScenarioError
from skyroute.geo import geodetic_waypoints
from skyroute.io import scenario_from_dict

ORIGIN = {"lat": 47.397742, "lon": 8.545594, "alt_amsl": 488.0}
A, F = 6378137.0, 1 / 298.257223563  # WGS-84


def ecef(lat, lon, h):
    """Closed-form WGS-84 geodetic -> ECEF, independent of pymap3d."""
    la, lo = np.radians(lat), np.radians(lon)
    e2 = F * (2 - F)
    n = A / np.sqrt(1 - e2 * np.sin(la) ** 2)
    return np.array([(n + h) * np.cos(la) * np.cos(lo), (n + h) * np.cos(la) * np.sin(lo), (n * (1 - e2) + h) * np.sin(la)])


def enu_reference(lat, lon, h, o=ORIGIN):
    la, lo = np.radians(o["lat"]), np.radians(o["lon"])
    d = ecef(lat, lon, h) - ecef(o["lat"], o["lon"], o["alt_amsl"])
    rot = np.array([[-np.sin(lo), np.cos(lo), 0],
                    [-np.sin(la) * np.cos(lo), -np.sin(la) * np.sin(lo), np.cos(la)],
                    [np.cos(la) * np.cos(lo), np.cos(la) * np.sin(lo), np.sin(la)]])
    return rot @ d


def world(**over):
    d = {"origin": dict(ORIGIN), "bounds": {"min": [-6000, -6000, -100], "max": [6000, 6000, 2000]},
         "start": {"geodetic": [47.38, 8.52, 650.0]}, "goal": {"geodetic": [47.42, 8.58, 700.0]}}
    d.update(over)
    return d


def test_positions_match_an_independent_ecef_conversion():
    s = scenario_from_dict(world(threats=[{"kind": "radar", "geodetic": [47.40, 8.55, 900.0], "radius": 500}]))
    for got, geo in ((s.start.position, (47.38, 8.52, 650.0)), (s.goal.position, (47.42, 8.58, 700.0)),
                     (s.threats[0].position, (47.40, 8.55, 900.0))):
        assert np.allclose(got, enu_reference(*geo), atol=1e-6)


@settings(deadline=None)
@given(st.floats(-0.04, 0.04), st.floats(-0.05, 0.05), st.floats(400, 2400))
def test_geodetic_enu_geodetic_round_trip_within_1_mm(dlat, dlon, alt):
    geo = [ORIGIN["lat"] + dlat, ORIGIN["lon"] + dlon, alt]
    s = scenario_from_dict(world(start={"geodetic": geo}))
    back = np.array(geodetic_waypoints(s, [s.start.position, s.goal.position])[0])
    metres = np.array([(back[0] - geo[0]) * 111_132.0, (back[1] - geo[1]) * 111_320.0 * np.cos(np.radians(geo[0])), back[2] - geo[2]])
    assert np.max(np.abs(metres)) < 1e-3


def test_shapes_and_agl_positions():
    hills = {"hills": [{"center": [0, 0], "height": 300.0, "sigma": 800.0}]}
    s = scenario_from_dict(world(
        terrain=hills,
        start={"geodetic": [ORIGIN["lat"], ORIGIN["lon"], 100.0], "alt_ref": "agl"},
        obstacles=[{"type": "cylinder", "geodetic": [47.40, 8.53], "radius": 200, "z_min": 488.0, "z_max": 1000.0, "name": "mast"},
                   {"type": "prism", "geodetic": [[47.39, 8.56], [47.39, 8.57], [47.395, 8.565]]},
                   {"type": "sphere", "geodetic": [47.405, 8.545, 1200.0], "radius": 100}],
        no_fly=[{"type": "box", "geodetic": {"min": [47.41, 8.50, 488.0], "max": [47.415, 8.51, 1500.0]}}],
    ))
    # AGL over the hill at the origin: 300 m of terrain plus 100 m.
    assert s.start.position == pytest.approx((0.0, 0.0, 400.0), abs=1e-6)
    cyl, prism, sphere = s.obstacles
    assert np.allclose(cyl.center, enu_reference(47.40, 8.53, 488.0)[:2], atol=1e-6)
    # A flat AMSL level sits lower in ENU away from the origin (Earth curvature); the cylinder's floor
    # takes the lowest point of its rim and its top the highest, i.e. it covers the level.
    assert -0.5 < cyl.z_min <= enu_reference(47.40, 8.53, 488.0)[2] and cyl.z_max >= enu_reference(47.40, 8.53, 1000.0)[2] - 1e-6
    assert np.allclose(prism.vertices[0], enu_reference(47.39, 8.56, 488.0)[:2], atol=1e-6)
    assert np.allclose(sphere.center, enu_reference(47.405, 8.545, 1200.0), atol=1e-6)
    box = s.no_fly[0]
    corners = np.array([enu_reference(la, lo, 488.0)[:2] for la in (47.41, 47.415) for lo in (8.50, 8.51)])
    assert np.all(np.asarray(box.min[:2]) <= corners.min(axis=0) + 1e-6) and np.all(np.asarray(box.max[:2]) >= corners.max(axis=0) - 1e-6)


def test_geodetic_bounds_box_is_the_largest_enu_box_inside():
    s = scenario_from_dict(world(bounds={"geodetic": {"min": [47.35, 8.48, 400.0], "max": [47.45, 8.62, 2500.0]}}))
    lo, hi = s.bounds.lo, s.bounds.hi
    # Its corners lie inside the lat/lon box: converting them back stays within it.
    corners = np.array([[x, y, 0.0] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])])
    back = np.array(geodetic_waypoints(s, corners))
    assert np.all(back[:, 0] >= 47.35 - 1e-9) and np.all(back[:, 0] <= 47.45 + 1e-9)
    assert np.all(back[:, 1] >= 8.48 - 1e-9) and np.all(back[:, 1] <= 8.62 + 1e-9)
    # ... and touch it: the box spans the lat/lon extent to within a metre at the origin's meridian.
    assert hi[1] - lo[1] == pytest.approx(enu_reference(47.45, ORIGIN["lon"], 488)[1] - enu_reference(47.35, ORIGIN["lon"], 488)[1], abs=5.0)
    assert lo[2] == pytest.approx(400 - 488, abs=5) and hi[2] <= 2500 - 488


def test_two_d_positions_and_result_coordinates():
    s = scenario_from_dict({"origin": ORIGIN, "bounds": {"min": [-3000, -3000], "max": [3000, 3000]},
                            "start": {"geodetic": [47.39, 8.54]}, "goal": {"geodetic": [47.40, 8.55]}})
    assert len(s.start.position) == 2
    g = geodetic_waypoints(s, [s.start.position, s.goal.position])
    assert np.allclose(g, [[47.39, 8.54], [47.40, 8.55]], atol=1e-9)


@pytest.mark.parametrize("over, field, words", [
    ({"start": {"geodetic": [95.0, 8.5, 500]}}, "start.geodetic", "latitude 95.0"),
    ({"goal": {"geodetic": [47.4, 181.0, 500]}}, "goal.geodetic", "longitude 181.0"),
    ({"origin": {"lat": -91, "lon": 8}}, "origin", "latitude -91"),
    ({"origin": None}, "start.geodetic", "[origin]"),
    ({"start": {"geodetic": [47.4, 8.5, 500], "position": [0, 0, 0]}}, "start", "not both"),
    ({"start": {"geodetic": [47.4, 8.5, 500], "alt_ref": "msl"}}, "start.alt_ref", "'amsl' or 'agl'"),
    ({"start": {"geodetic": [47.4, "8.5", 500]}}, "start.geodetic", "expected [lat, lon]"),
])
def test_bad_geodetic_input_names_the_field(over, field, words):
    data = world(**over)
    if data.get("origin") is None:
        data.pop("origin")
    with pytest.raises(ScenarioError) as exc:
        scenario_from_dict(data, source="w.toml")
    assert exc.value.field == field and words in str(exc.value) and str(exc.value).startswith("w.toml: ")


def test_cli_one_line_for_a_geodetic_position_without_origin(tmp_path):
    f = tmp_path / "w.toml"
    f.write_text('[bounds]\nmin = [0, 0, 0]\nmax = [100, 100, 100]\n[start]\ngeodetic = [47.4, 8.5, 10]\n'
                 '[goal]\nposition = [90, 90, 10]\n')
    proc = run_cli("validate", f)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1
    assert "w.toml" in proc.stderr and "start.geodetic" in proc.stderr and "[origin]" in proc.stderr
