"""Online execution (``skyroute.online.fly``): pop-up obstacles, a moving obstacle and a pop-up threat.

Every world is an example file; the blind flights (``strategy="none"``) prove the examples are real traps.
"""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
from conftest import EXAMPLES, example

from skyroute.core.collision import CollisionWorld
from skyroute.core.local import PotentialField, Sensor
from skyroute.core.plan import Termination
from skyroute.core.polyline import turn_angles_deg, turn_between
from skyroute.errors import ScenarioError
from skyroute.io import scenario_from_dict
from skyroute.online import FlightEventKind, FlightStatus, fly
from skyroute.online.follow import Polyline, pursue
from skyroute.online.knowledge import derive

RES = 1.0  # global lattice spacing (m): coarse, the worlds are 60 x 30 m


_FLIGHTS: dict = {}


def flight(world: str, strategy: str, **kw):
    """One flight per (world, strategy), shared by the tests (each takes about a second)."""
    key = (world, strategy, tuple(sorted(kw.items())))
    if key not in _FLIGHTS:
        _FLIGHTS[key] = fly(example(world), strategy=strategy, resolution=RES, seed=0, **kw)
    return _FLIGHTS[key]


def _reached_safely(f) -> None:
    s = f.scenario
    assert f.status is FlightStatus.SUCCESS, f.message
    assert np.allclose(f.path[-1], s.goal_point)
    assert np.all(f.clearance > 0.0), f"min clearance {f.min_clearance}"
    assert f.events_of(FlightEventKind.GOAL)
    # Every accepted piece was verified: turn limit per waypoint, start course = the vehicle's course.
    for r in f.pieces:
        assert r.verification["ok"] and r.verification["collision_free"]
        assert r.verification["max_turn_deg"] <= s.vehicle.max_turn_deg + 0.01
        assert r.verification["start_course_error_deg"] <= 0.01


def _joined_turns_ok(f) -> None:
    """The route the vehicle actually flew turns by at most max_turn_deg at every corner (control steps add
    collinear points, so the turn angles of the flown polyline are the route's)."""
    assert turn_angles_deg(f.path).max() <= f.scenario.vehicle.max_turn_deg + 0.05


# ---- the hidden wall: a real trap, and both strategies get round it -------------------------------


def test_popup_wall_global_trajectory_runs_into_the_hidden_wall():
    s = example("popup_wall")
    wall = s.events[0].shape
    known = derive(s, obstacles=s.obstacles + (wall,), events=())
    f = flight("popup_wall", "none")
    assert not CollisionWorld(known).path_clear(f.global_path)  # the global trajectory crosses the wall
    assert CollisionWorld(s).path_clear(f.global_path)  # but not anything known before take-off


def test_popup_wall_blind_flight_collides():
    f = flight("popup_wall", "none")
    assert f.status is FlightStatus.COLLISION
    assert f.min_clearance < 0.0
    assert not f.replans
    (hit,) = f.events_of(FlightEventKind.COLLISION)
    wall = f.scenario.events[0].shape
    assert float(wall.sdf(np.asarray(hit.position)[None, :])[0]) < f.scenario.vehicle.radius


@pytest.mark.parametrize("strategy", ["local", "window"])
def test_popup_wall_replanning_reaches_goal_clear_of_everything(strategy):
    f = flight("popup_wall", strategy)
    _reached_safely(f)
    _joined_turns_ok(f)
    assert f.pieces and all(r.trigger == "hazard" for r in f.pieces)
    assert f.events_of(FlightEventKind.REJOIN)
    # A detour, not a different mission: longer than the global trajectory, but not absurdly.
    assert f.global_length < f.length < 1.5 * f.global_length
    assert f.planner in ("aca", "lattice")


def test_hidden_wall_is_seen_only_within_sensor_range():
    f = flight("popup_wall", "local")
    (seen,) = f.events_of(FlightEventKind.DETECTION)
    assert seen.event == 0
    wall, r = f.scenario.events[0].shape, f.scenario.vehicle.radius
    gap = float(wall.sdf(np.asarray(seen.position)[None, :])[0]) - r
    step = f.step_m
    assert Sensor().detection_range - step <= gap <= Sensor().detection_range  # the first step within 6 m
    # the replan starts at the very step the wall is seen
    (start,) = f.events_of(FlightEventKind.REPLAN_START)
    assert start.index == seen.index


def test_window_replans_in_3d_within_climb_limits():
    s = scenario_from_dict({
        "name": "popup-3d", "bounds": {"min": [0, 0, 0], "max": [60, 30, 40]},
        "start": {"position": [3, 15, 20]}, "goal": {"position": [57, 15, 20]},
        "vehicle": {"radius": 0.5, "speed": 5.0, "max_turn_deg": 45, "max_climb_deg": 30, "max_dive_deg": 30,
                    "altitude": {"min": 2, "max": 38, "cruise": 20}},
        "events": [{"kind": "obstacle", "hidden": True,
                    "shape": {"type": "box", "min": [29, 8, 0], "max": [30.5, 22, 40]}}]})
    assert fly(s, strategy="none", resolution=2.0).status is FlightStatus.COLLISION
    f = fly(s, strategy="window", resolution=2.0)
    _reached_safely(f)
    (piece,) = f.pieces
    assert piece.verification["max_climb_deg"] <= 30.01 and piece.verification["max_dive_deg"] <= 30.01
    assert 2.0 - 1e-3 <= piece.verification["altitude_min_m"] <= piece.verification["altitude_max_m"] <= 38.0 + 1e-3


def test_sensor_fault_delays_detection_and_is_recorded():
    f = flight("popup_wall", "local", sensor=Sensor(faults=[(3.0, 8.0)]))
    kinds = [e.kind for e in f.events]
    assert FlightEventKind.FAULT_START in kinds and FlightEventKind.FAULT_END in kinds
    (seen,) = f.events_of(FlightEventKind.DETECTION)
    wall, r = f.scenario.events[0].shape, f.scenario.vehicle.radius
    gap = float(wall.sdf(np.asarray(seen.position)[None, :])[0]) - r
    assert gap <= 2.0  # the fault range, not the normal 6 m
    _reached_safely(f)


# ---- a moving obstacle crossing the path ---------------------------------------------------------------


def test_moving_obstacle_blind_flight_collides():
    f = flight("moving_obstacle", "none")
    assert f.status is FlightStatus.COLLISION and f.min_clearance < 0.0


@pytest.mark.parametrize("strategy", ["local", "window"])
def test_moving_obstacle_is_avoided_in_time(strategy):
    f = flight("moving_obstacle", strategy)
    _reached_safely(f)
    ev = f.scenario.events[0]
    # true clearance to the drone where it was at each flown time, recomputed here from the event itself
    d = np.array([float(ev.shape_at(t).sdf(p[None, :])[0]) for p, t in zip(f.path, f.times, strict=True)])
    assert np.all(d - f.scenario.vehicle.radius > 0.0)
    assert np.all(d - f.scenario.vehicle.radius >= f.clearance - 1e-9)


# ---- a pop-up threat ------------------------------------------------------------------------------------


def test_popup_threat_blind_flight_is_exposed():
    f = flight("popup_threat", "none")
    assert f.status is FlightStatus.SUCCESS  # a threat is no body: blind flight arrives, exposed
    assert f.exposure > 50.0


@pytest.mark.parametrize("strategy", ["local", "window"])
def test_popup_threat_replan_lowers_exposure(strategy):
    f = flight("popup_threat", strategy)
    blind = flight("popup_threat", "none")
    _reached_safely(f)
    assert f.pieces and f.pieces[0].trigger == "cost"
    (seen,) = f.events_of(FlightEventKind.DETECTION)
    assert seen.time_s >= f.scenario.events[0].appear_s  # reported at its appearance, not before
    assert f.exposure < 0.1 * blind.exposure


def test_replan_threshold_decides_whether_a_threat_is_worth_it():
    f = flight("popup_threat", "local", replan_threshold=1e6)
    assert not f.replans
    assert f.exposure == pytest.approx(flight("popup_threat", "none").exposure, rel=1e-9)


# ---- statuses, determinism, records ----------------------------------------------------------------------


def _barrier():
    d = example("popup_wall").model_dump(mode="json", exclude_none=True)
    d["events"] = [{"kind": "obstacle", "hidden": True, "name": "barrier",
                    "shape": {"type": "box", "min": [29, 0], "max": [30.5, 30]}}]
    return scenario_from_dict(d)


def test_no_safe_piece_loiters_before_the_barrier():
    f = fly(_barrier(), strategy="local", resolution=RES)
    assert f.status is FlightStatus.LOITER
    assert "no verified safe piece" in f.message
    assert np.all(f.clearance > 0.0)
    assert f.replans and not any(r.accepted for r in f.replans)
    assert f.path[-1][0] < 29.0 - f.scenario.vehicle.radius


def test_same_seed_same_flight():
    a = flight("popup_wall", "local")
    b = fly(example("popup_wall"), strategy="local", resolution=RES, seed=0)
    assert np.array_equal(a.path, b.path) and np.array_equal(a.times, b.times)
    assert [(e.kind, e.index, e.detail.split(" in ")[0]) for e in a.events] == \
        [(e.kind, e.index, e.detail.split(" in ")[0]) for e in b.events]


def test_flight_json_is_complete_and_strict():
    f = flight("popup_wall", "window")
    d = json.loads(json.dumps(f.to_dict(), allow_nan=False))
    assert d["status"] == "SUCCESS" and d["strategy"] == "window"
    assert len(d["path"]) == len(d["times"]) == len(d["clearance"]) == len(f.path)
    assert {e["kind"] for e in d["events"]} >= {"detection", "hazard", "replan_start", "replan_end", "rejoin", "goal"}
    assert d["replans"][0]["accepted"] and len(d["replans"][0]["waypoints"]) >= 2
    assert d["min_clearance"] == pytest.approx(f.min_clearance)
    assert d["trajectory"]["verification"]["ok"]
    assert np.all(np.diff(d["times"]) > 0)


def test_termination_caps_control_steps():
    f = fly(example("popup_wall"), strategy="none", resolution=RES, termination=Termination(max_iterations=10))
    assert f.status is FlightStatus.TIMEOUT
    assert f.length == pytest.approx(10 * f.step_m)


# ---- pursuit ---------------------------------------------------------------------------------------------


def test_pursuit_limits_every_turn_and_merges_onto_the_reference():
    ref = Polyline.of(np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [30.0, 10.0]]))
    limit = np.radians(30.0)
    piece, s_end = pursue(ref, np.zeros(2), np.array([0.0, 1.0]), merge_from=20.0, chord=0.5, lookahead=1.5,
                          max_turn_rad=limit)
    assert np.allclose(piece[1] - piece[0], [0.0, 0.5])  # leaves along the given heading
    assert turn_angles_deg(piece).max() <= 30.0 + 1e-9
    assert 20.0 <= s_end < ref.length
    assert np.linalg.norm(piece[-1] - ref.at(s_end)) < 1e-9  # ends on the reference
    assert turn_between(piece[-1] - piece[-2], ref.direction(s_end)) <= limit


# ---- misuse ----------------------------------------------------------------------------------------------


@pytest.mark.parametrize("kwargs, error", [
    ({"strategy": "teleport"}, ValueError),
    ({"step_m": -1.0}, ValueError),
    ({"margin_m": float("nan")}, ValueError),
    ({"replan_threshold": -0.1}, ValueError),
    ({"sensor": "lidar"}, TypeError),
    ({"termination": 10}, TypeError),
    ({"local_planner": PotentialField()}, TypeError),
    ({"planner": "dijkstra"}, ValueError),
])
def test_bad_parameters_raise_typed_errors(kwargs, error):
    with pytest.raises(error):
        fly(example("popup_wall"), **kwargs)


def test_bad_scenarios_raise_typed_errors():
    with pytest.raises(TypeError):
        fly(str(EXAMPLES / "popup_wall.toml"))
    s = example("popup_wall")
    moving_goal = derive(s, goal=s.goal.model_copy(update={"velocity": (0.0, 1.0)}))
    with pytest.raises(ScenarioError, match="goal.velocity"):
        fly(moving_goal)
    with pytest.raises(ScenarioError, match="window"):
        fly(example("paper_3d"), strategy="local")
    traj = flight("popup_threat", "none").global_trajectory
    with pytest.raises(ValueError, match="start to its goal"):
        fly(s, trajectory=replace(traj, waypoints=traj.waypoints[::-1].copy()))
    with pytest.raises(TypeError):
        fly(s, trajectory=traj.waypoints)


# ---- figures ---------------------------------------------------------------------------------------------


def test_figures_and_animation_are_written(tmp_path):
    from PIL import Image

    from skyroute.viz.online import animate, write_figures

    f = flight("moving_obstacle", "local")
    written = write_figures(f, tmp_path)
    assert [p.name for p in written] == ["flight.png", "pieces.png", "clearance.png"]
    assert all(p.stat().st_size > 10_000 for p in written)
    n = animate(f, tmp_path / "flight.gif", max_frames=12)
    with Image.open(tmp_path / "flight.gif") as gif:
        assert gif.n_frames == n == 12
