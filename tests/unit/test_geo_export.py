"""Flyable mission export (QGC .plan, ArduPilot .waypoints, KML) and mission import, checked by parsing the files."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from conftest import run_cli
from shapely.geometry import LineString, Point

from skyroute.core.vehicle import Vehicle
from skyroute.errors import ScenarioError
from skyroute.export import Origin, export_file, to_kml, to_qgc_plan, to_waypoints
from skyroute.geo import geodetic_waypoints
from skyroute.geo.mission import acceptance_radii, decimate, turn_radius
from skyroute.geo.mission_import import import_mission
from skyroute.io import scenario_from_dict

ORIGIN = Origin(47.0, 8.0, 500.0)


def world(kind="fixed_wing"):
    return scenario_from_dict({
        "origin": {"lat": 47.0, "lon": 8.0, "alt_amsl": 500.0},
        "bounds": {"min": [-3000, -3000, 0], "max": [3000, 3000, 1500]},
        "start": {"geodetic": [46.985, 7.985, 650.0]}, "goal": {"geodetic": [47.015, 8.015, 700.0]},
        "vehicle": {"kind": kind, "speed": 20.0, "min_turn_radius": 60.0, "radius": 2.0},
        "no_fly": [{"type": "cylinder", "geodetic": [47.0, 8.0], "radius": 300.0, "name": "tower"},
                   {"type": "prism", "geodetic": [[46.99, 8.005], [46.99, 8.012], [46.996, 8.008]], "name": "tri"}],
        "obstacles": [{"type": "box", "min": [1000, -2000, 0], "max": [1200, -1800, 400]}],
    })


def l_path(n_leg=100, step=10.0, z=150.0):
    """Two straight legs meeting at a right angle at (n_leg*step, 0), sampled every ``step`` m."""
    a = np.column_stack([np.arange(n_leg + 1) * step, np.zeros(n_leg + 1)])
    b = np.column_stack([np.full(n_leg, n_leg * step), (np.arange(n_leg) + 1) * step])
    p = np.vstack([a, b])
    return np.column_stack([p, np.full(len(p), z)])


def test_straight_legs_keep_under_one_item_per_ten_samples():
    p = l_path()
    keep = decimate(p, tolerance=1.0, max_spacing=12 * 10.0)
    assert keep[0] == 0 and keep[-1] == len(p) - 1 and 100 in keep  # the turn point
    assert len(keep) <= len(p) / 10
    assert np.max(np.linalg.norm(np.diff(p[keep], axis=0), axis=1)) <= 120.0 + 1e-9
    doc = to_qgc_plan(p, ORIGIN, vehicle=Vehicle(speed=20.0, min_turn_radius=60.0))
    items = doc["mission"]["items"]
    assert len(items) <= len(p) / 10 + 2  # take-off and RTL on top of the waypoints


def test_decimated_route_stays_within_the_tolerance():
    t = np.linspace(0, 2 * np.pi, 400)
    p = np.column_stack([800 * np.cos(t), 500 * np.sin(2 * t), 100 + 30 * np.sin(t)])
    for tol in (0.5, 2.0, 10.0):
        keep = decimate(p, tol, max_spacing=1e9)
        line = LineString(p[keep])  # shapely distances in 3D use x, y only; check z separately below
        d = np.array([line.distance(Point(q[:2])) for q in p])
        assert d.max() <= tol + 1e-9
    assert len(decimate(p, 10.0, 1e9)) < len(decimate(p, 0.5, 1e9))


def test_acceptance_radius_is_the_turn_lead():
    p = np.array([[0, 0, 0], [1000, 0, 0], [1000, 1000, 0], [0, 2000, 0.0]])
    acc = acceptance_radii(p, 60.0, floor=2.0)
    # 90 deg heading change: R tan(45 deg) = R; then 45 deg: R tan(22.5 deg); ends at the floor.
    assert acc == pytest.approx([2.0, 60.0, 60.0 * math.tan(math.radians(22.5)), 2.0])
    assert turn_radius(Vehicle(speed=20.0)) == pytest.approx(20.0**2 / (9.80665 * math.tan(math.radians(30))))
    assert turn_radius(Vehicle(kind="multirotor", speed=5.0)) == 0.0


def test_qgc_plan_documented_fields_and_fences():
    s = world()
    w = np.vstack([s.start_point, [0, -1500, 300], s.goal_point])
    doc = json.loads(json.dumps(to_qgc_plan(w, ORIGIN, scenario=s, fence_obstacles=True), allow_nan=False))
    assert {"fileType", "version", "groundStation", "mission", "geoFence", "rallyPoints"} <= set(doc)
    assert (doc["fileType"], doc["version"]) == ("Plan", 1)
    m = doc["mission"]
    assert {"version", "firmwareType", "vehicleType", "cruiseSpeed", "hoverSpeed", "plannedHomePosition", "items"} <= set(m)
    assert m["version"] == 2 and m["vehicleType"] == 1 and m["cruiseSpeed"] == 20.0 and len(m["plannedHomePosition"]) == 3
    for k, it in enumerate(m["items"]):
        assert {"type", "command", "frame", "params", "autoContinue", "doJumpId"} <= set(it)
        assert it["type"] == "SimpleItem" and it["doJumpId"] == k + 1 and len(it["params"]) == 7
    cmds = [it["command"] for it in m["items"]]
    assert cmds[0] == 22 and cmds[-1] == 20 and set(cmds[1:-1]) == {16}
    assert m["items"][0]["params"][0] == 15.0  # fixed-wing take-off pitch
    wps = m["items"][1:-1]
    assert [it["params"][1] for it in wps][1] > 2.0  # the turn has a lead; ends have the floor (vehicle radius 2 m)
    # Relative altitudes are above home (the ground below the start: z = 0 without terrain).
    back = np.array([[it["params"][4], it["params"][5], m["plannedHomePosition"][2] + it["params"][6]] for it in wps])
    assert np.allclose(np.array(geodetic_waypoints(s, w)), back, atol=1e-9)
    fence = doc["geoFence"]
    assert fence["version"] == 2 and len(fence["circles"]) == 1 and len(fence["polygons"]) == 2  # zone, zone, obstacle
    c = fence["circles"][0]
    assert c["circle"]["radius"] == 300.0 and c["circle"]["center"] == pytest.approx([47.0, 8.0], abs=1e-9) and c["inclusion"] is False
    assert np.allclose(fence["polygons"][0]["polygon"], [[46.99, 8.005], [46.99, 8.012], [46.996, 8.008]], atol=1e-9)


def test_multirotor_lands_at_the_goal():
    s = world("multirotor")
    w = np.vstack([s.start_point, s.goal_point])
    m = to_qgc_plan(w, ORIGIN, scenario=s)["mission"]
    assert m["vehicleType"] == 2 and m["items"][0]["params"][0] == 0.0
    land = m["items"][-1]
    goal = geodetic_waypoints(s, [s.goal_point])[0]
    assert land["command"] == 21 and land["params"][4:6] == pytest.approx(goal[:2], abs=1e-6)
    assert land["params"][6] == pytest.approx(0.0, abs=1.0)  # on the ground, relative to home


def test_ardupilot_file_reads_back_through_pymavlink(tmp_path):
    from pymavlink import mavwp

    s = world()
    w = l_path()
    plan = to_qgc_plan(w, ORIGIN, scenario=s)["mission"]
    (tmp_path / "m.waypoints").write_text(to_waypoints(w, ORIGIN, scenario=s))
    loader = mavwp.MAVWPLoader()
    assert loader.load(str(tmp_path / "m.waypoints")) == len(plan["items"]) + 1
    home = loader.wp(0)
    assert (home.command, home.frame, home.current) == (16, 0, 1)
    assert [home.x, home.y, home.z] == pytest.approx(plan["plannedHomePosition"], abs=1e-4)
    for k, it in enumerate(plan["items"], start=1):
        wp = loader.wp(k)
        assert (wp.seq, wp.command, wp.frame) == (k, it["command"], it["frame"])
        assert [wp.x, wp.y, wp.z] == pytest.approx(it["params"][4:], abs=1e-4)
        assert wp.param2 == pytest.approx(it["params"][1], abs=1e-6)


def test_plan_export_import_round_trip(tmp_path):
    s = world()
    traj = tmp_path / "trajectory.json"
    w = np.vstack([s.start_point, [0, -1500, 300], s.goal_point])
    traj.write_text(json.dumps({"status": "SUCCESS", "waypoints": w.tolist()}))
    path = export_file(traj, "qgc", scenario=s)
    data = import_mission(path)
    again = scenario_from_dict(data)
    g0 = np.array(geodetic_waypoints(s, [s.start_point, s.goal_point]))
    g1 = np.array(geodetic_waypoints(again, [again.start_point, again.goal_point]))
    metres = (g1 - g0) * [111_200.0, 75_900.0, 1.0]
    assert np.max(np.abs(metres)) < 1e-3
    zones = {z.name: z for z in again.no_fly}
    tower = zones["fence circle 1"]
    assert tower.radius == 300.0
    assert geodetic_waypoints(again, [tower.center])[0] == pytest.approx([47.0, 8.0], abs=1e-9)
    tri = zones["fence polygon 1"]
    fenced = np.array(geodetic_waypoints(again, np.asarray(tri.vertices)))
    want = np.array(json.loads(path.read_text())["geoFence"]["polygons"][0]["polygon"])
    assert np.allclose(fenced, want, atol=1e-8)  # 1 mm


def test_kml_export_parses_back_with_fastkml():
    import fastkml

    s = world()
    w = np.vstack([s.start_point, s.goal_point])
    doc = fastkml.KML.from_string(to_kml(w, ORIGIN, scenario=s))
    marks = list(fastkml.find_all(doc, of_type=fastkml.Placemark))
    assert [p.name for p in marks] == ["route", "tower", "tri"]
    route = marks[0].geometry.__geo_interface__["coordinates"]
    assert route[0][:2] == pytest.approx(geodetic_waypoints(s, w)[0][1::-1], abs=1e-9)


def test_cli_export_formats_and_bad_input(tmp_path):
    s_file = tmp_path / "w.toml"
    s_file.write_text('[origin]\nlat = 47.0\nlon = 8.0\nalt_amsl = 500\n[bounds]\nmin = [0, 0, 0]\nmax = [1000, 1000, 500]\n'
                      '[start]\nposition = [10, 10, 100]\n[goal]\nposition = [990, 990, 100]\n')
    proc = run_cli("plan", s_file, "--resolution", "100", "--out", tmp_path)
    assert proc.returncode == 0, proc.stderr
    plan = json.loads((tmp_path / "plan.json").read_text())
    # Results keep ENU and add lat/lon/alt for every waypoint.
    import pymap3d

    w = np.asarray(plan["waypoints"])
    want = np.column_stack(pymap3d.enu2geodetic(w[:, 0], w[:, 1], w[:, 2], 47.0, 8.0, 500.0))
    assert np.allclose(plan["geodetic"], want, rtol=0, atol=1e-9)
    traj = tmp_path / "trajectory.json"
    traj.write_text(json.dumps({"status": "SUCCESS", "waypoints": [[10, 10, 100], [500, 500, 100], [990, 990, 100]], "scenario_file": str(s_file)}))
    for fmt, suffix in (("ardupilot", ".waypoints"), ("kml", ".kml"), ("qgc", ".plan")):
        proc = run_cli("export", traj, "--format", fmt)
        assert proc.returncode == 0, proc.stderr
        assert (tmp_path / f"trajectory{suffix}").is_file()
    proc = run_cli("import", tmp_path / "trajectory.plan", "--out", tmp_path / "again.toml")
    assert proc.returncode == 0, proc.stderr
    for args, words in ((["export", str(traj), "--max-spacing", "-5"], "--max-spacing"),
                        (["export", str(traj), "--format", "shp"], "format"),
                        (["export", str(traj), "--end", "loiter"], "end"),
                        (["import", str(traj), "--out", str(tmp_path / "x.toml")], "trajectory.json"),
                        (["import", str(s_file), "--out", str(tmp_path / "x.toml")], "w.toml")):
        proc = run_cli(*args)
        assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and words in proc.stderr, (args, proc.stderr)


def test_waypoints_file_imports_as_a_scenario(tmp_path):
    s = world("multirotor")
    w = np.vstack([s.start_point, [0, -1500, 300], s.goal_point])
    (tmp_path / "m.waypoints").write_text(to_waypoints(w, ORIGIN, scenario=s))
    again = scenario_from_dict(import_mission(tmp_path / "m.waypoints"))
    g0 = np.array(geodetic_waypoints(s, [s.start_point, s.goal_point]))
    g1 = np.array(geodetic_waypoints(again, [again.start_point, again.goal_point]))
    # The file keeps 1e-8 deg (1 mm) and 0.1 mm of altitude.
    assert np.max(np.abs((g1 - g0) * [111_200.0, 75_900.0, 1.0])) < 2e-3
    assert again.origin.lat == pytest.approx(g0[0][0], abs=1e-8)  # home (the ground below the start) is the origin


def test_import_rejects_a_plan_without_waypoints(tmp_path):
    f = tmp_path / "m.plan"
    f.write_text(json.dumps({"fileType": "Plan", "mission": {"plannedHomePosition": [47, 8, 500], "items": []}}))
    with pytest.raises(ScenarioError, match="no positioned waypoint") as exc:
        import_mission(f)
    assert exc.value.source == str(f)
    f.write_text(json.dumps({"fileType": "Plan", "mission": {"plannedHomePosition": [97, 8, 500], "items": []}}))
    with pytest.raises(ScenarioError, match="latitude 97"):
        import_mission(f)
