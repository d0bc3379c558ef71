"""Local planners of Paper B (APF, Bug2, APF+Bug2), the faulty sensor and ``simulate``.

Paper values quoted in comments; every assertion is on an example world or a hand-built one.
"""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from conftest import example

from skyroute.core.collision import CollisionWorld
from skyroute.core.local import (
    Bug2,
    EventKind,
    Mode,
    PotentialField,
    PotentialFieldBug2,
    Sensor,
    Status,
    Termination,
    simulate,
)
from skyroute.errors import ScenarioError
from skyroute.io import scenario_from_dict

# Reached the goal: SUCCESS, or APPROXIMATE when the path breaks a limit (Bug2's corners break the turn
# limit; statuses are honest, issue 14).
ARRIVED = (Status.SUCCESS, Status.APPROXIMATE)
RHO, RHO_B = 3.0, 4.0  # Paper B Table 5: influence and expanded influence radius (m, surface clearance)


@pytest.fixture(scope="module")
def wall():
    s = example("bug2_wall")
    return s, {pl.name: simulate(s, pl) for pl in (PotentialField(), Bug2(), PotentialFieldBug2())}


@pytest.fixture(scope="module")
def trap():
    s = example("u_trap")
    return s, {pl.name: simulate(s, pl) for pl in (PotentialField(), Bug2(), PotentialFieldBug2())}


def _fault_runs(world: str, body: int) -> dict:
    """Paper B Secs. 5.2-5.3: the sensor fails when the UAV is 4.5 m from obstacle ``body`` and its range
    drops from 6 m to 2 m; flown without the expanded-range rule and with it (Eq. 6)."""
    s = example(world)
    apf = PotentialField(step=0.25)
    healthy = simulate(s, apf, sensor=Sensor())
    t0 = healthy.time_within(body, 4.5)
    assert t0 is not None
    runs = {"healthy": healthy}
    for name, rule in (("no_rule", None), ("rule", "flown")):
        sensor = Sensor(detection_range=6.0, fault_range=2.0, faults=[(t0, t0 + 3.0)], expanded_radius=RHO_B, dead_reckoning=rule)
        runs[name] = simulate(s, apf, sensor=sensor)
    return {"scenario": s, "t0": t0, **runs}


@pytest.fixture(scope="module")
def fault_fixed():
    return _fault_runs("sensor_fault", 1)  # obstacle No. 2


@pytest.fixture(scope="module")
def fault_moving():
    return _fault_runs("sensor_fault_moving", 2)  # obstacle No. 3


# ---- Paper B Sec. 5.1: the large wall ----------------------------------------------------------


def test_wall_apf_alone_ends_in_local_minimum(wall):
    _, sims = wall
    apf = sims["apf"]
    assert apf.status is Status.LOCAL_MINIMUM
    assert not apf
    assert apf.events[-1].kind is EventKind.LOCAL_MINIMUM
    assert np.linalg.norm(apf.path[-1] - apf.targets[-1]) > 40.0  # stuck at the wall, far from the goal


def test_wall_bug2_reaches_the_goal(wall):
    s, sims = wall
    bug = sims["bug2"]
    assert bug.status in ARRIVED
    assert np.allclose(bug.path[-1], s.goal_point)
    assert [e.kind for e in bug.events] == [EventKind.HIT, EventKind.LEAVE, EventKind.GOAL_REACHED]
    following = np.asarray(bug.modes) == Mode.BUG2.value
    assert following.all()
    # Wall following holds the set distance (5 m, Paper B Table 3) to within a step.
    hit, leave = (e.step for e in bug.events[:2])
    assert np.all(np.abs(bug.clearance[hit + 10 : leave] - 5.0) < 0.5)


def test_wall_hybrid_is_shorter_than_bug2(wall):
    # Paper B Table 4: Bug2 191.802, improved APF 184.361 (ratio 0.961).
    _, sims = wall
    hybrid, bug = sims["apf-bug2"], sims["bug2"]
    assert hybrid.status in ARRIVED
    assert hybrid.length <= 0.98 * bug.length
    switches = [e.detail for e in hybrid.events_of(EventKind.SWITCH)]
    assert switches[0].startswith("APF->BUG2") and switches[-1] == "BUG2->APF"
    assert set(hybrid.modes) == {"APF", "BUG2"}


def test_wall_hybrid_is_shorter_even_following_at_bug2s_distance(wall):
    # The same comparison with the hybrid holding Bug2's 5 m: the saving is the earlier leave point.
    s, sims = wall
    hybrid = simulate(s, PotentialFieldBug2(follow_distance=5.0))
    assert hybrid.status in ARRIVED
    assert hybrid.length <= 0.98 * sims["bug2"].length
    following = np.asarray(hybrid.modes) == "BUG2"
    start = hybrid.events_of(EventKind.HIT)[0].step
    assert np.all(hybrid.clearance[start + 10 :][following[start + 10 :]] > 4.0)


# ---- Paper B Secs. 5.2-5.3: brief sensor failure -----------------------------------------------


@pytest.mark.parametrize("case, body", [("fault_fixed", 1), ("fault_moving", 2)])
def test_fault_without_rule_is_unsafe_and_with_rule_safe(case, body, request):
    # Paper B: fixed target 2.446 m without the rule vs 3.418 m with it; moving target 2.325 vs 3.563.
    runs = request.getfixturevalue(case)
    no_rule, rule = runs["no_rule"], runs["rule"]
    assert no_rule.status in ARRIVED and rule.status in ARRIVED
    d_no = no_rule.distances[:, body].min()
    d_rule = rule.distances[:, body].min()
    assert d_no < RHO < d_rule
    assert 2.0 < d_no  # beyond the faulty range: the obstacle was never seen again during the fault
    assert d_rule < RHO_B + 0.5  # the rule keeps the UAV near the expanded radius, not far away


def test_fault_matches_paper_geometry(fault_fixed):
    # The fault starts 4.5 m from No. 2 and the straight line passes it at 2.446 m (Paper B Sec. 5.2).
    no_rule = fault_fixed["no_rule"]
    starts = no_rule.events_of(EventKind.FAULT_START)
    assert len(starts) == 1 and abs(starts[0].time_s - fault_fixed["t0"]) < 1e-9
    assert 4.0 < no_rule.distances[starts[0].step, 1] <= 4.5
    assert no_rule.distances[:, 1].min() == pytest.approx(2.446, abs=0.01)
    assert len(no_rule.events_of(EventKind.FAULT_END)) == 1
    assert no_rule.fault.sum() > 0 and not no_rule.fault[0]


def test_fault_rule_repels_while_inside_expanded_range(fault_fixed):
    rule = fault_fixed["rule"]
    inside = rule.fault & (rule.distances[:, 1] <= RHO_B)
    assert inside.any()
    assert np.all(rule.repulsion[inside] > 0)
    # Without the rule nothing repels the UAV during the fault.
    assert np.all(fault_fixed["no_rule"].repulsion[fault_fixed["no_rule"].fault] == 0)


def test_moving_target_moves(fault_moving):
    s, sim = fault_moving["scenario"], fault_moving["rule"]
    v = np.asarray(s.goal.velocity)
    assert np.allclose(sim.targets, s.goal_point + np.outer(sim.times, v))
    assert np.linalg.norm(sim.path[-1] - sim.targets[-1]) < 1e-9


# ---- the U-shaped trap -------------------------------------------------------------------------


def test_u_trap_apf_stuck_hybrid_escapes(trap):
    s, sims = trap
    assert sims["apf"].status is Status.LOCAL_MINIMUM
    assert sims["apf-bug2"].status in ARRIVED
    assert np.allclose(sims["apf-bug2"].path[-1], s.goal_point)
    assert sims["bug2"].status in ARRIVED


def test_u_trap_counts_the_vehicle_radius(trap):
    # Clearance is surface to surface: the 0.5 m vehicle radius is already subtracted.
    s, sims = trap
    sim = sims["apf-bug2"]
    sdf = s.obstacle_sdf(sim.path)
    assert np.allclose(sim.clearance, sdf - s.vehicle.radius)
    assert sim.min_clearance > 0


# ---- contract tests ----------------------------------------------------------------------------


def test_every_success_is_collision_free(wall, trap, fault_fixed, fault_moving):
    checked = 0
    for s, sims in (wall, trap, (fault_fixed["scenario"], fault_fixed), (fault_moving["scenario"], fault_moving)):
        world = CollisionWorld(s)
        for sim in sims.values():
            if getattr(sim, "status", None) in ARRIVED:
                assert world.path_clear(sim.path), f"{s.name}: {sim.planner}"
                assert np.all(sim.path >= s.bounds.lo - 1e-9) and np.all(sim.path <= s.bounds.hi + 1e-9)
                assert np.allclose(sim.path[0], s.start_point)
                checked += 1
    assert checked >= 9


def _random_world(seed: int):
    """60 x 60 m, eight circles and boxes (seeded), start and goal in opposite corners kept 6 m clear."""
    rng = np.random.default_rng(seed)
    start, goal = np.array([3.0, 3.0]), np.array([57.0, 57.0])
    shapes = []
    for _ in range(200):
        c = rng.uniform(9.0, 51.0, 2)
        if rng.random() < 0.5:
            r = rng.uniform(1.5, 4.0)
            shape, reach = {"type": "circle", "center": c.tolist(), "radius": r}, r
        else:
            half = rng.uniform(1.5, 5.0, 2)
            shape, reach = {"type": "box", "min": (c - half).tolist(), "max": (c + half).tolist()}, float(np.linalg.norm(half))
        if min(np.linalg.norm(c - start), np.linalg.norm(c - goal)) > reach + 6.0:
            shapes.append(shape)
        if len(shapes) == 8:
            break
    return scenario_from_dict({"bounds": {"min": [0, 0], "max": [60, 60]}, "start": {"position": start.tolist()},
                               "goal": {"position": goal.tolist()}, "vehicle": {"radius": 0.3, "speed": 10.0}, "obstacles": shapes})


@pytest.mark.parametrize("seed", range(6))
def test_random_worlds_end_cleanly(seed):
    # Clutter: no run may end by the step cap (an endless loop), and every success is collision-free.
    s = _random_world(seed)
    world = CollisionWorld(s)
    sims = {pl.name: simulate(s, pl) for pl in (PotentialField(), Bug2(), PotentialFieldBug2())}
    for sim in sims.values():
        assert sim.status in (*ARRIVED, Status.LOCAL_MINIMUM), sim.message
        if sim:
            assert world.path_clear(sim.path)
    assert sims["bug2"] and sims["apf-bug2"]


def test_same_seed_same_path():
    s = example("bug2_wall")
    apf = PotentialField(disturbance=0.3)
    a = simulate(s, apf, seed=7, termination=Termination(max_iterations=150))
    b = simulate(s, apf, seed=7, termination=Termination(max_iterations=150))
    c = simulate(s, apf, seed=8, termination=Termination(max_iterations=150))
    assert np.array_equal(a.path, b.path) and a.status is b.status
    assert not np.array_equal(a.path, c.path)


def test_apf_with_lateral_disturbance_still_fails_at_the_wall():
    # Paper B: pure APF cannot get past the wall "even if a lateral disturbance is applied".
    sim = simulate(example("bug2_wall"), PotentialField(disturbance=0.3), seed=1)
    assert sim.status is Status.LOCAL_MINIMUM


@pytest.mark.parametrize("planner", [PotentialField(), Bug2(), PotentialFieldBug2()], ids=lambda p: p.name)
def test_termination_bounds_the_run(planner):
    s = example("u_trap")
    sim = simulate(s, planner, termination=Termination(max_iterations=30))
    assert sim.status is Status.TIMEOUT
    assert len(sim.path) <= 31
    assert simulate(s, planner, termination=Termination(time_limit_s=0.0)).status is Status.TIMEOUT


def test_stall_limit_reports_local_minimum():
    sim = simulate(example("u_trap"), PotentialField(window=10_000), termination=Termination(max_iterations=None, stall_iterations=15))
    assert sim.status is Status.LOCAL_MINIMUM
    assert "no progress" in sim.message


def test_traps_end_quickly_with_default_termination(trap):
    _, sims = trap
    assert len(sims["apf"].path) < 200  # a bounded number of steps (the benchmarks time them)


def test_inputs_not_mutated():
    s = example("sensor_fault")
    before = s.model_dump()
    planner = PotentialFieldBug2(apf=PotentialField(step=0.25))
    sensor = Sensor(faults=[(4.0, 6.0)])
    p_before, s_before = planner.get_params(), sensor.get_params()
    simulate(s, planner, sensor=sensor, seed=3)
    assert s.model_dump() == before
    assert planner.get_params() == p_before and sensor.get_params() == s_before


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda: PotentialField(eta=-1), "The 'eta' parameter of PotentialField must be a float in the range (0, inf). Got -1 instead."),
        (lambda: PotentialField(window=1), "The 'window' parameter of PotentialField must be an int in the range [2, inf). Got 1 instead."),
        (lambda: PotentialField(escape_radius=0.0), "The 'escape_radius' parameter of PotentialField must be a float in the range (0, inf) or None. Got 0.0 instead."),
        (lambda: Bug2(side="up"), "The 'side' parameter of Bug2 must be one of {'right', 'left'}. Got 'up' instead."),
        (lambda: Bug2(wall_distance=float("nan")), "The 'wall_distance' parameter of Bug2 must be a float in the range (0, inf). Got nan instead."),
        (lambda: PotentialFieldBug2(apf=Bug2()), "The 'apf' parameter of PotentialFieldBug2 must be an instance of PotentialField. Got Bug2("),
        (lambda: PotentialFieldBug2(timeout_s=-0.5), "The 'timeout_s' parameter of PotentialFieldBug2 must be a float in the range [0, inf) or None. Got -0.5 instead."),
        (lambda: Sensor(fault_range=-2), "The 'fault_range' parameter of Sensor must be a float in the range [0, inf). Got -2 instead."),
        (lambda: Sensor(faults=[(5, 2)]), "The 'faults' parameter of Sensor must be a sequence of (start_s, end_s) pairs with 0 <= start_s < end_s. Got ((5.0, 2.0),) instead."),
        (lambda: Sensor(dead_reckoning="gps"), "The 'dead_reckoning' parameter of Sensor must be one of {'flown', 'position', None}. Got 'gps' instead."),
    ],
)
def test_bad_parameters_raise_with_the_message(make, message):
    with pytest.raises(ValueError, match="^" + re.escape(message)):
        make()


def test_tunables_are_declared_as_data():
    t = PotentialFieldBug2.tunables()
    assert t["apf__eta"] == PotentialField.tunables()["eta"]
    assert "bug2__wall_distance" in t and all(lo < hi for lo, hi in t.values())
    assert PotentialFieldBug2().get_params()["bug2__side"] == "right"


def test_bug2_needs_2d_and_apf_flies_3d():
    s3 = scenario_from_dict({
        "bounds": {"min": [0, 0, 0], "max": [40, 20, 20]}, "start": {"position": [2, 10, 10]},
        "goal": {"position": [38, 10, 10]}, "obstacles": [{"type": "sphere", "center": [20, 11.5, 10], "radius": 3}],
    })
    for planner in (Bug2(), PotentialFieldBug2()):
        with pytest.raises(ScenarioError, match="needs a 2D world"):
            simulate(s3, planner)
    sim = simulate(s3, PotentialField())
    assert sim.status in ARRIVED and sim.path.shape[1] == 3
    assert CollisionWorld(s3).path_clear(sim.path) and sim.min_clearance > 0.5


def _goal_by_obstacle():
    # The goal lies 1.2 m from an obstacle, inside its 3 m influence: Paper A's GNRON situation.
    return scenario_from_dict({
        "bounds": {"min": [0, -10], "max": [30, 10]}, "start": {"position": [0, 0]}, "goal": {"position": [20, 0]},
        "obstacles": [{"type": "circle", "center": [20, 2.2], "radius": 1.0}],
    })


def test_escape_rule_reaches_a_goal_next_to_an_obstacle():
    s = _goal_by_obstacle()
    assert simulate(s, PotentialField()).status is Status.LOCAL_MINIMUM
    sim = simulate(s, PotentialField(escape_radius=5.0))
    assert sim.status in ARRIVED and CollisionWorld(s).path_clear(sim.path)


def test_bug2_reports_no_path_around_an_enclosed_goal():
    # The goal sits inside a ring: following the ring comes back round, so Bug2 gives up.
    s = scenario_from_dict({
        "bounds": {"min": [0, 0], "max": [40, 40]}, "start": {"position": [2, 20]}, "goal": {"position": [25, 20]},
        "obstacles": [{"type": "annulus", "center": [25, 20], "r_inner": 3.0, "r_outer": 5.0}],
    })
    sim = simulate(s, Bug2(wall_distance=2.0))
    assert sim.status is Status.NO_PATH
    assert sim.events[-1].kind is EventKind.NO_PATH
    assert sim.length < 2 * np.pi * 8 + 30  # one lap of the 7 m contour plus the approach


def test_simulation_json_round_trip(fault_fixed):
    sim = fault_fixed["rule"]
    d = json.loads(json.dumps(sim.to_dict()))
    assert d["status"] == sim.status.value and sim.status in ARRIVED and d["planner"] == "apf"
    assert len(d["path"]) == len(d["times"]) == len(d["repulsion"]) == len(d["modes"]) == len(sim.path)
    assert set(d["distances"]) == set(sim.labels)
    assert d["sensor"]["dead_reckoning"] == "flown" and d["params"]["step"] == 0.25
    assert {e["kind"] for e in d["events"]} >= {"fault_start", "fault_end", "goal_reached"}
    with pytest.raises(ValueError):
        sim.path[0, 0] = 1.0  # a Simulation is frozen, its arrays included


def test_figures_are_written(tmp_path, wall, fault_fixed):
    from skyroute.viz.local import plot_paths, plot_repulsion_distance

    s, sims = wall
    plot_paths(s, sims, tmp_path / "paths.png")
    plot_repulsion_distance(fault_fixed["rule"], tmp_path / "fault.png", body=1, rho=RHO, rho_b=RHO_B,
                            others={"no rule": fault_fixed["no_rule"]})
    for name in ("paths.png", "fault.png"):
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
