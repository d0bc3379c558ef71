"""The vehicle model (bank -> turn radius, climb rate -> climb angle), trajectory times, and bad input."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from conftest import EXAMPLES, run_cli

import skyroute
from skyroute import ScenarioError
from skyroute.core.vehicle import GRAVITY
from skyroute.export import Origin, to_geojson
from skyroute.io import scenario_from_dict
from skyroute.refine.result import timestamps
from skyroute.refine.verify import verify

BASE3 = {"bounds": {"min": [0, 0, 0], "max": [1000, 1000, 500]}, "start": {"position": [10, 10, 100]},
         "goal": {"position": [990, 990, 100]}}


def _with_vehicle(**vehicle):
    return {**BASE3, "vehicle": {"speed": 35.0, **vehicle}}


def test_bank_limit_sets_the_coordinated_turn_radius():
    v = scenario_from_dict(_with_vehicle(max_bank_deg=30.0)).vehicle
    assert v.turn_radius_limit == pytest.approx(35.0**2 / (9.80665 * math.tan(math.radians(30.0))))
    assert scenario_from_dict(_with_vehicle(max_bank_deg=30.0, min_turn_radius=500.0)).vehicle.turn_radius_limit == 500.0
    assert scenario_from_dict(_with_vehicle(min_turn_radius=20.0)).vehicle.turn_radius_limit == 20.0
    assert scenario_from_dict(_with_vehicle(max_climb_rate=7.0, max_climb_deg=45)).vehicle.climb_limit_deg == \
        pytest.approx(math.degrees(math.asin(7.0 / 35.0)))
    assert scenario_from_dict(_with_vehicle(max_climb_rate=70.0, max_climb_deg=45)).vehicle.climb_limit_deg == 45


def test_verify_reports_the_smallest_radius_against_the_bank_limit():
    s = scenario_from_dict(_with_vehicle(max_bank_deg=45.0, max_turn_deg=90))
    r_limit = 35.0**2 / GRAVITY
    # a 90 deg corner with legs of l: radius l / (2 sin 45 deg)
    for leg, ok in ((0.9 * r_limit * math.sqrt(2), False), (1.1 * r_limit * math.sqrt(2), True)):
        path = np.array([s.start_point, [10.0, 10.0 + leg, 100.0], [10.0 + leg, 10.0 + leg, 100.0]])
        s2 = scenario_from_dict({**_with_vehicle(max_bank_deg=45.0, max_turn_deg=90), "goal": {"position": path[-1].tolist()}})
        v = verify(s2, path)
        assert v.turn_radius_limit_m == pytest.approx(r_limit)
        assert v.min_turn_radius_m == pytest.approx(leg / math.sqrt(2))
        assert v.ok is ok, v.failures
        assert ok or any("bank limit" in f for f in v.failures)


def test_verify_checks_the_climb_rate():
    s = scenario_from_dict({**_with_vehicle(max_climb_rate=5.0, max_climb_deg=45), "goal": {"position": [990, 10, 200]}})
    path = np.array([s.start_point, s.goal_point])  # climbs 100 m over 980 m: 5.83 deg, 3.55 m/s at 35 m/s
    assert verify(s, path).ok
    s = scenario_from_dict({**_with_vehicle(max_climb_rate=3.0, max_climb_deg=45), "goal": {"position": [990, 10, 200]}})
    v = verify(s, path)
    assert not v.ok and any("max_climb_rate 3" in f for f in v.failures)


def test_timestamps_are_constant_airspeed():
    p = np.array([[0.0, 0.0, 0.0], [30.0, 40.0, 0.0], [30.0, 40.0, 70.0]])
    assert timestamps(p, 10.0).tolist() == [0.0, 5.0, 12.0]


BAD_VEHICLES = [
    ({"max_bank_deg": 0.0}, "vehicle.max_bank_deg", "greater than 0"),
    ({"max_bank_deg": 90.0}, "vehicle.max_bank_deg", "less than 90"),
    ({"max_bank_deg": -10.0}, "vehicle.max_bank_deg", "greater than 0"),
    ({"max_climb_rate": -1.0}, "vehicle.max_climb_rate", "greater than 0"),
    ({"max_climb_rate": 0.0}, "vehicle.max_climb_rate", "greater than 0"),
]


@pytest.mark.parametrize("vehicle, field, text", BAD_VEHICLES)
def test_bad_vehicle_limits_name_the_field(vehicle, field, text):
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(_with_vehicle(**vehicle))
    assert info.value.field == field and text in str(info.value)


def _heightmap_world(tmp_path, x, y, z, name="hm.npz"):
    np.savez(tmp_path / name, x=x, y=y, z=z)
    return {**BASE3, "terrain": {"file": name}}


@pytest.mark.parametrize("case, text", [
    ("x_unsorted", "x is not strictly monotonic"),
    ("y_repeated", "y is not strictly monotonic"),
    ("z_nan", "z has NaN or inf (first at row 1, column 2)"),
    ("x_nan", "x contains NaN"),
    ("too_small", "does not cover"),
])
def test_bad_heightmap_names_terrain_file(tmp_path, case, text):
    x, y = np.linspace(0, 1000, 5), np.linspace(0, 1000, 4)
    z = np.zeros((4, 5))
    if case == "x_unsorted":
        x = x[[0, 2, 1, 3, 4]]
    elif case == "y_repeated":
        y = np.array([0.0, 400.0, 400.0, 1000.0])
    elif case == "z_nan":
        z[1, 2] = np.nan
    elif case == "x_nan":
        x = np.array([0.0, np.nan, 500.0, 700.0, 1000.0])
    elif case == "too_small":
        x = np.linspace(0, 500, 5)
    text = text if case != "too_small" else "covers x 0..500"
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(_heightmap_world(tmp_path, x, y, z), base_dir=tmp_path)
    assert info.value.field == "terrain.file" and text in str(info.value), str(info.value)


def test_descending_heightmap_axes_are_flipped(tmp_path):
    x, y = np.linspace(1000, 0, 5), np.linspace(1000, 0, 4)
    z = np.add.outer(y, 2 * x) * 0.01
    s = scenario_from_dict(_heightmap_world(tmp_path, x, y, z), base_dir=tmp_path)
    assert s.terrain.height(np.array([[250.0, 500.0]]))[0] == pytest.approx((500 + 2 * 250) * 0.01)


def test_cli_bad_bank_and_bad_heightmap_are_one_line_exit_2(tmp_path):
    import tomli_w

    (tmp_path / "bank.toml").write_text(tomli_w.dumps(_with_vehicle(max_bank_deg=95.0)))
    x, y = np.linspace(0, 1000, 5), np.linspace(0, 1000, 4)
    z = np.zeros((4, 5))
    z[0, 0] = np.nan
    (tmp_path / "hm.toml").write_text(tomli_w.dumps(_heightmap_world(tmp_path, x, y, z)))
    for name, needle in (("bank.toml", "vehicle.max_bank_deg"), ("hm.toml", "terrain.file")):
        proc = run_cli("validate", tmp_path / name)
        lines = [ln for ln in proc.stderr.strip().splitlines() if ln.strip()]
        assert proc.returncode == 2 and len(lines) == 1 and needle in lines[0] and "Traceback" not in proc.stderr, proc.stderr


def test_geojson_route_carries_times():
    doc = to_geojson(np.array([[0.0, 0.0, 10.0], [100.0, 0.0, 10.0]]), Origin(47.0, 8.0, 400.0), times=[0.0, 2.5])
    props = doc["features"][0]["properties"]
    assert props["times_s"] == [0.0, 2.5] and props["flight_time_s"] == 2.5


def _refined(name: str):
    s = skyroute.load_scenario(EXAMPLES / f"{name}.toml")
    plan = skyroute.plan(s, "lattice", seed=0)
    return s, skyroute.refine(plan, time_limit=60.0)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["paper_3d", "shapes_3d", "hills_3d", "narrow_peaks"])
def test_refined_3d_examples_meet_the_bank_radius_and_carry_times(name):
    """Every refined 3D example: verified, turn radius >= v^2 / (g tan bank), times at vehicle.speed (1%),
    and over terrain an altitude floor that holds between the waypoints (dense check)."""
    s, tr = _refined(name)
    veh = s.vehicle
    assert tr and tr.verification.ok, tr.report.message
    r_bank = veh.speed**2 / (GRAVITY * math.tan(math.radians(veh.max_bank_deg)))
    assert tr.verification.min_turn_radius_m >= r_bank * (1 - 1e-3)
    w, t = tr.waypoints, tr.times
    seg = np.linalg.norm(np.diff(w, axis=0), axis=1)
    speed = seg / np.diff(t)
    assert np.all(np.abs(speed / veh.speed - 1.0) <= 0.01)
    assert tr.flight_time_s == pytest.approx(tr.length / veh.speed)
    d = tr.to_dict()
    assert d["flight_time_s"] == pytest.approx(tr.flight_time_s) and len(d["times"]) == len(w)
    json.dumps(d)
    if veh.max_climb_rate is not None:
        climb = np.diff(w[:, 2]) / np.diff(t)
        assert climb.max() <= veh.max_climb_rate * (1 + 1e-3)
    if s.terrain is not None:
        tt = np.linspace(0, 1, 4001)[:, None]
        pts = np.vstack([w[k] + tt * (w[k + 1] - w[k]) for k in range(len(w) - 1)])
        assert np.min(pts[:, 2] - s.terrain.height(pts)) >= veh.altitude.min - 1e-3


def _hill_world(start_z: float, goal_z: float) -> skyroute.Scenario:
    """2 x 1 km over one hill, the altitude band 18-540 m above ground; start and goal at the given z."""
    return scenario_from_dict({
        "bounds": {"min": [0, 0, 0], "max": [2000, 1000, 600]},
        "start": {"position": [100, 500, start_z]}, "goal": {"position": [1900, 400, goal_z]},
        "vehicle": {"radius": 2.0, "speed": 35.0, "max_turn_deg": 45, "max_climb_deg": 20, "max_dive_deg": 20,
                    "altitude": {"min": 18, "max": 540, "cruise": 90}},
        "terrain": {"hills": [{"center": [1000, 500], "height": 120, "sigma": 250}]},
    })


def test_a_goal_just_above_the_altitude_floor_is_refined():
    """A goal 0.05 m above the altitude floor sat under its last segment's floor (the floor adds the margin
    and the box's higher ground), so IPOPT reported a feasible request infeasible."""
    ground = 18.05 - float(_hill_world(60.0, 18.05).altitude_agl(np.array([[1900, 400, 18.05]]))[0])
    s = _hill_world(60.0, ground + 18.05)
    traj = skyroute.refine(skyroute.plan(s, "lattice"))
    assert traj.report.status.value == "SUCCESS", traj.report.message
    v = verify(s, traj.waypoints)
    assert v.ok and v.altitude_min_m >= 18.0 - 1e-3
    assert float(s.altitude_agl(s.goal_point[None])[0]) == pytest.approx(18.05)


@pytest.mark.parametrize("start_z, goal_z, field", [(8.0, 60.0, "start.position"), (60.0, 560.0, "goal.position")])
def test_an_end_outside_the_altitude_band_is_an_infeasible_request_named(start_z, goal_z, field):
    traj = skyroute.refine(skyroute.plan(_hill_world(start_z, goal_z), "lattice"))
    assert traj.report.status.value == "INFEASIBLE"
    assert field in traj.report.message and "vehicle.altitude" in traj.report.message
    assert traj.report.iterations == 0  # found before any solve
