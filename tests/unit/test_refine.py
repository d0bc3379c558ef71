"""Refinement (issue 5): resample, QP smoothing, NLP with FCL cuts, verification, fallbacks."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
from conftest import EXAMPLES
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import skyroute
from skyroute import Weights
from skyroute.errors import InfeasibleError
from skyroute.io import scenario_from_dict
from skyroute.refine.resample import min_spacing, prune, resample
from skyroute.refine.result import RefineStatus
from skyroute.refine.smooth import smooth
from skyroute.refine.verify import dense_samples, verify

LENGTH_ONLY = Weights(length=1)


def _scenario(**overrides) -> skyroute.Scenario:
    data = {
        "name": "one-circle",
        "bounds": {"min": [0, 0], "max": [20, 10]},
        "start": {"position": [2, 5]},
        "goal": {"position": [18, 5]},
        "vehicle": {"radius": 0.0, "max_turn_deg": 45},
        "obstacles": [{"type": "circle", "center": [10, 5], "radius": 2.0, "name": "c"}],
    }
    for key, value in overrides.items():
        data[key] = value
    return scenario_from_dict(data, base_dir=EXAMPLES)


def _plan(scenario, weights=LENGTH_ONLY, resolution=None):
    plan = skyroute.plan(scenario, weights=weights, resolution=resolution)
    assert plan, plan.message
    return plan


def _assert_clear_analytic(scenario, path):
    """Independent of FCL and of the NLP: exact signed distances on dense samples."""
    spacing = max(scenario.feature_size / 64.0, 1e-4)
    assert float(scenario.clearance(dense_samples(path, spacing, cap=20000)).min()) >= -1e-6


def _assert_meets_limits(scenario, traj):
    v = verify(scenario, traj.waypoints, traj.plan.problem.world)
    assert v.ok, v.failures
    veh = scenario.vehicle
    assert v.max_turn_deg <= veh.max_turn_deg + 0.01
    if scenario.dim == 3:
        assert v.max_climb_deg <= veh.max_climb_deg + 0.01
        assert v.max_dive_deg <= veh.max_dive_deg + 0.01
    np.testing.assert_allclose(traj.waypoints[0], scenario.start_point, atol=1e-9)
    np.testing.assert_allclose(traj.waypoints[-1], scenario.goal_point, atol=1e-9)
    _assert_clear_analytic(scenario, traj.waypoints)


# ------------------------------------------------------------------------------------------------


def test_import_skyroute_does_not_load_casadi_or_cvxpy():
    code = ("import sys, skyroute, skyroute.core, skyroute.refine; "
            "bad = [m for m in ('casadi', 'cvxpy', 'matplotlib') if m in sys.modules]; "
            "assert not bad, bad")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_one_circle_matches_tangent_arc_tangent_length():
    scenario = _scenario()
    traj = skyroute.refine(_plan(scenario))
    assert traj.status is RefineStatus.SUCCESS, traj.report.message
    d, r = 8.0, 2.0
    exact = 2 * math.sqrt(d * d - r * r) + r * (math.pi - 2 * math.acos(r / d))
    assert traj.length == pytest.approx(exact, rel=0.01)
    assert traj.length >= exact - 1e-9  # no shortcut through the circle
    _assert_meets_limits(scenario, traj)


def test_trajectory_fields_and_json():
    scenario = _scenario()
    traj = skyroute.refine(_plan(scenario))
    n = len(traj.waypoints)
    assert traj.times.shape == (n,) and traj.courses_deg.shape == (n - 1,) and traj.climb_deg.shape == (n - 1,)
    assert np.all(np.diff(traj.times) > 0)
    assert traj.times[-1] == pytest.approx(traj.length / scenario.vehicle.speed)
    assert np.all(traj.climb_deg == 0.0)
    d = json.loads(json.dumps(traj.to_dict()))
    for key in ("times", "courses_deg", "climb_deg", "solve", "verification", "waypoints", "cost", "planner"):
        assert key in d
    assert d["solve"]["status"] == "SUCCESS" and d["solve"]["iterations"] > 0 and d["solve"]["time"] > 0
    for key in ("collision_free", "min_clearance", "max_turn_deg", "max_climb_deg", "max_dive_deg", "terminal_error_deg"):
        assert key in d["verification"]
    rep = traj.report
    assert rep.backend == "ipopt" and isinstance(rep.extra["ipopt"], dict)
    assert rep.cost_after.raw["length"] == pytest.approx(traj.length)
    assert rep.cost_after.raw["length"] < rep.cost_before.raw["length"]
    assert isinstance(traj.waypoints, np.ndarray) and traj.waypoints.dtype == float


def test_resample_keeps_corners_and_spacing_bound():
    path = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 1.0], [20.0, 1.0]])
    out = resample(path, 25, min_spacing=0.8)
    assert len(out) == 25
    for corner in path:
        assert np.min(np.linalg.norm(out - corner, axis=1)) < 1e-12
    seg = np.linalg.norm(np.diff(out, axis=0), axis=1)
    assert seg.min() >= 0.8 - 1e-12 or np.isclose(seg.min(), 1.0)  # the 1 m piece cannot be split
    s = _scenario(vehicle={"radius": 0.0, "max_turn_deg": 30, "min_turn_radius": 2.0})
    assert min_spacing(s) == pytest.approx(2 * 2.0 * math.sin(math.radians(15)))


def test_prune_and_smooth_keep_the_margin():
    scenario = skyroute.load_scenario(EXAMPLES / "paper_2d.toml")
    plan = _plan(scenario, resolution=0.5)
    world = plan.problem.world
    margin = 0.01
    pruned = prune(plan.waypoints, world, margin=margin)
    assert len(pruned) < len(plan.waypoints)
    assert world.path_clear(pruned)
    # Shortcuts keep the margin; only original lattice edges (which may run along a face) may not.
    edges = {(tuple(a), tuple(b)) for a, b in zip(plan.waypoints[:-1], plan.waypoints[1:], strict=True)}
    for a, b in zip(pruned[:-1], pruned[1:], strict=True):
        if (tuple(a), tuple(b)) not in edges:
            assert world.segments_clear(a[None], b[None], margin)[0]
    sm = smooth(scenario, resample(pruned, 40), margin=margin)
    assert sm.ok
    assert world.path_clear(sm.waypoints)


@pytest.mark.parametrize("name", ["paper_2d", "shapes_2d", "mesh_box"])
def test_batched_shortcut_decisions_equal_one_at_a_time(name):
    """Pruning decides candidate shortcuts in batches; each decision is the one a lone evaluation of
    that candidate gives (cost test, analytic clearance or FCL), so batching never changes a path."""
    from skyroute.refine.resample import _additive_coefficients, _Shortcuts

    plan = _plan(skyroute.load_scenario(EXAMPLES / f"{name}.toml"))
    problem = plan.problem
    p = np.asarray(plan.waypoints, float)
    coef = _additive_coefficients(problem.cost)
    rng = np.random.default_rng(0)
    batched = _Shortcuts(p, problem.world, 0.05, problem.cost, coef)
    for i in rng.choice(len(p) - 1, size=min(6, len(p) - 1), replace=False):
        js = list(range(int(i) + 1, len(p)))
        batched.prefetch(int(i), js)
        for j in rng.choice(js, size=min(8, len(js)), replace=False):
            alone = _Shortcuts(p, problem.world, 0.05, problem.cost, coef)
            assert batched.known[int(i), int(j)] == alone.clear(int(i), int(j))


def test_mesh_obstacle_uses_fcl_half_space_cuts():
    scenario = skyroute.load_scenario(EXAMPLES / "mesh_box.toml")
    plan = _plan(scenario, resolution=10.0)
    traj = skyroute.refine(plan)
    assert traj.status is RefineStatus.SUCCESS, traj.report.message
    assert traj.report.extra["planes"] > 0  # the mesh's separating planes
    _assert_meets_limits(scenario, traj)
    # From the straight line, which crosses the mesh, the loop has to re-linearise (or report failure).
    cold = skyroute.refine(plan, cold_start=True)
    if cold.status is RefineStatus.SUCCESS:
        _assert_meets_limits(scenario, cold)
    else:
        assert cold.status is not RefineStatus.SUCCESS and (cold.verification.ok or not cold)


def test_start_course_is_honoured():
    scenario = _scenario(start={"position": [2, 5], "course_deg": 45.0})
    traj = skyroute.refine(_plan(scenario))
    assert traj.status is RefineStatus.SUCCESS, traj.report.message
    assert traj.verification.start_course_error_deg <= 0.01
    assert traj.courses_deg[0] == pytest.approx(45.0, abs=0.01)
    _assert_meets_limits(scenario, traj)


def test_attack_course_within_tolerance():
    scenario = _scenario(goal={"position": [18, 5], "attack_course_deg": 150.0, "attack_tolerance_deg": 5.0})
    traj = skyroute.refine(_plan(scenario))
    assert traj.status is RefineStatus.SUCCESS, traj.report.message
    assert traj.verification.terminal_error_deg <= 5.0 + 0.01
    _assert_meets_limits(scenario, traj)


def test_climb_limits_honoured_in_3d():
    data = {
        "bounds": {"min": [0, 0, 0], "max": [1000, 400, 500]},
        "start": {"position": [50, 200, 60]}, "goal": {"position": [950, 200, 300]},
        "vehicle": {"radius": 2.0, "max_turn_deg": 30, "max_climb_deg": 12, "max_dive_deg": 8,
                    "altitude": {"min": 40, "max": 450, "cruise": 150}},
        "obstacles": [{"type": "sphere", "center": [500, 200, 180], "radius": 90}],
    }
    scenario = scenario_from_dict(data)
    traj = skyroute.refine(_plan(scenario, resolution=50.0))
    assert traj.status is RefineStatus.SUCCESS, traj.report.message
    assert traj.verification.max_climb_deg <= 12.01 and traj.verification.max_dive_deg <= 8.01
    assert traj.verification.altitude_min_m >= 40 - 1e-3
    _assert_meets_limits(scenario, traj)


def test_pruned_constraints_come_back_when_the_path_goes_there(monkeypatch):
    from skyroute.refine import pipeline

    # No shape is within reach of the initial path, so the first solution cuts through the circle;
    # verification finds it, the circle is pinned to the segments that entered it, and the loop goes on.
    monkeypatch.setattr(pipeline, "REACH_SPACINGS", -10.0)
    scenario = _scenario()
    traj = skyroute.refine(_plan(scenario))
    assert traj.status is RefineStatus.SUCCESS, traj.report.message
    assert traj.report.extra["pinned"] >= 1
    _assert_meets_limits(scenario, traj)


# ---- failure paths --------------------------------------------------------------------------


def test_ipopt_failure_falls_back_to_a_verified_stage():
    scenario = _scenario()
    traj = skyroute.refine(_plan(scenario), ipopt_options={"max_iter": 1})
    assert traj.status in (RefineStatus.FALLBACK_SMOOTH, RefineStatus.FALLBACK_RESAMPLED, RefineStatus.FALLBACK_DISCRETE)
    assert "Maximum_Iterations_Exceeded" in traj.report.message
    assert traj.verification.ok and bool(traj)
    assert traj.stage in ("smooth", "resample", "discrete")
    _assert_clear_analytic(scenario, traj.waypoints)


def test_verification_failure_falls_back(monkeypatch):
    from skyroute.refine import loop as nlp

    real = nlp.verify

    def failing(scenario, path, world=None, tolerances=None):
        v = real(scenario, path, world, tolerances)
        from dataclasses import replace

        return replace(v, ok=False, failures=("turn: injected failure",))

    monkeypatch.setattr(nlp, "verify", failing)
    scenario = _scenario()
    traj = skyroute.refine(_plan(scenario))
    assert traj.status in (RefineStatus.FALLBACK_SMOOTH, RefineStatus.FALLBACK_RESAMPLED, RefineStatus.FALLBACK_DISCRETE)
    assert "did not verify" in traj.report.message and "injected" in traj.report.message
    assert traj.verification.ok  # the fallback itself passed the real verifier


def test_unreachable_attack_course_is_infeasible_and_named():
    # The goal sits on the east edge; arriving westbound means the last segment starts outside the world.
    scenario = _scenario(goal={"position": [20, 5], "attack_course_deg": 270.0, "attack_tolerance_deg": 10.0})
    traj = skyroute.refine(_plan(scenario))
    assert traj.status is RefineStatus.INFEASIBLE and not traj
    assert "attack" in traj.report.binding and "attack_course_deg" in traj.report.message
    assert not traj.verification.ok


def test_no_stage_marked_success_when_it_violates(monkeypatch):
    # Every stage's path violates an (injected) limit: the result must not be usable.
    from skyroute.refine import loop as nlp
    from skyroute.refine import pipeline

    def failing(scenario, path, world=None, tolerances=None):
        v = verify(scenario, path, world, tolerances)
        from dataclasses import replace

        return replace(v, ok=False, failures=("injected",))

    monkeypatch.setattr(nlp, "verify", failing)
    monkeypatch.setattr(pipeline, "verify", failing)
    traj = skyroute.refine(_plan(_scenario()))
    assert traj.status is RefineStatus.FAILED and not traj


@pytest.mark.parametrize("options, reason", [({"no_such_option": 1}, "No such IPOPT option: no_such_option"),
                                             ({"tol": -1.0}, "Invalid options"),
                                             ({"linear_solver": "ma27"}, "Invalid_Option")])
def test_ipopt_options_ipopt_rejects_are_a_value_error_naming_them(options, reason):
    # Before, an unknown name crashed as SolverError and an unavailable solver ended in a quiet fallback.
    with pytest.raises(ValueError, match="ipopt_options") as err:
        skyroute.refine(_plan(_scenario()), ipopt_options=options)
    assert reason in str(err.value) and "\n" not in str(err.value)


def test_misuse_raises():
    scenario = _scenario()
    plan = _plan(scenario)
    with pytest.raises(ValueError, match="n_waypoints"):
        skyroute.refine(plan, n_waypoints=2)
    with pytest.raises(ValueError, match="stages"):
        skyroute.refine(plan, stages=("nlp",))
    from dataclasses import replace

    empty = replace(plan, waypoints=np.zeros((0, 2)), status=skyroute.Status.NO_PATH)
    with pytest.raises(InfeasibleError):
        skyroute.refine(empty)


# ---- property suite -------------------------------------------------------------------------


@st.composite
def worlds_2d(draw):
    n = draw(st.integers(2, 4))
    obstacles = []
    for _ in range(n):
        cx, cy = draw(st.floats(5, 15)), draw(st.floats(2, 18))
        if draw(st.booleans()):
            obstacles.append({"type": "circle", "center": [cx, cy], "radius": draw(st.floats(0.6, 2.0))})
        else:
            hx, hy = draw(st.floats(0.5, 2.0)), draw(st.floats(0.5, 2.0))
            obstacles.append({"type": "box", "min": [cx - hx, cy - hy], "max": [cx + hx, cy + hy]})
    return {"bounds": {"min": [0, 0], "max": [20, 20]}, "start": {"position": [1, 1]},
            "goal": {"position": [19, 19]},
            "vehicle": {"radius": draw(st.sampled_from([0.0, 0.2])), "max_turn_deg": draw(st.sampled_from([30.0, 45.0]))},
            "obstacles": obstacles}


@st.composite
def worlds_3d(draw):
    n = draw(st.integers(1, 3))
    obstacles = []
    for _ in range(n):
        cx, cy = draw(st.floats(300, 700)), draw(st.floats(150, 650))
        kind = draw(st.sampled_from(["sphere", "cylinder", "cone"]))
        r = draw(st.floats(60, 140))
        if kind == "sphere":
            obstacles.append({"type": "sphere", "center": [cx, cy, draw(st.floats(100, 250))], "radius": r})
        elif kind == "cylinder":
            obstacles.append({"type": "cylinder", "center": [cx, cy], "radius": r, "z_max": draw(st.floats(150, 350))})
        else:
            obstacles.append({"type": "cone", "base": [cx, cy, 0.0], "radius": r, "height": draw(st.floats(200, 380))})
    return {"bounds": {"min": [0, 0, 0], "max": [1000, 800, 400]}, "start": {"position": [50, 50, 150]},
            "goal": {"position": [950, 750, 150]},
            "vehicle": {"radius": 2.0, "max_turn_deg": 30, "max_climb_deg": 25, "max_dive_deg": 25,
                        "altitude": {"min": 30, "max": 380, "cruise": 150}},
            "obstacles": obstacles}


def _check_world(data, resolution, weights):
    try:
        scenario = scenario_from_dict(data)
    except skyroute.ScenarioError:
        return  # a drawn shape covers an endpoint
    plan = skyroute.plan(scenario, weights=weights, resolution=resolution)
    if not plan:
        return
    traj = skyroute.refine(plan)
    if traj.status is RefineStatus.SUCCESS:
        _assert_meets_limits(scenario, traj)
    if traj:  # SUCCESS or a fallback: always verified
        assert traj.verification.ok
        assert verify(scenario, traj.waypoints, plan.problem.world).ok
    else:
        assert not traj.verification.ok


@settings(max_examples=5, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(worlds_2d(), st.sampled_from([LENGTH_ONLY, None]))
def test_random_2d_worlds_success_is_verified(data, weights):
    _check_world(data, 0.5, weights)


@settings(max_examples=3, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(worlds_3d())
def test_random_3d_worlds_success_is_verified(data):
    _check_world(data, 50.0, LENGTH_ONLY)


def test_a_straight_plan_that_stops_early_above_its_cost_ends_below_it():
    """Random 3D world 7: the plan is a straight line, a saddle of the objective. IPOPT's acceptable-level
    stop once left the NLP above the plan's cost (0.0378 against 0.0332, a fallback); the polish to
    IPOPT's tolerance, then the trust box rescued it, and since the ramps read every slot and the ground
    the first round descends at once."""
    from benchmarks.worlds import random_world_3d

    plan = skyroute.plan(random_world_3d(7), "lattice", seed=0)
    traj = skyroute.refine(plan)
    rep = traj.report
    assert rep.status is RefineStatus.SUCCESS
    assert traj.verification.ok
    assert rep.cost_after.objective < plan.cost.objective - 1e-3


@pytest.mark.parametrize("seed", [22, 29])
def test_a_first_round_above_its_start_is_solved_again_in_a_trust_box(seed):
    """Random 3D worlds 22 and 29 (of 60, also 25, 35, 59; world 10 until IPOPT's KKT solves lost their
    mandatory refinement step): the planes linearised at the smoothed start let round 1 step to a path
    the cost model rates above that start (on world 20 every start once ended above the plan, a
    FALLBACK_DISCRETE; worlds 1 and 20 showed it until the turn epigraph lost its redundant bound).
    Halving the step until the weighted cost drops gives SUCCESS, below the plan."""
    from benchmarks.worlds import random_world_3d

    plan = skyroute.plan(random_world_3d(seed), "lattice", seed=0)
    traj = skyroute.refine(plan)
    rep = traj.report
    assert rep.status is RefineStatus.SUCCESS, rep.message
    assert traj.verification.ok
    assert rep.cost_after.objective < plan.cost.objective - 1e-3
    assert "trust box" in rep.message


def test_a_warm_round_that_stopped_early_above_the_best_is_solved_to_tolerance():
    """Random 3D world 0: round 2 stopped at IPOPT's acceptable level 6% above round 1 (0.0596 against
    0.0564) and the loop ended there at 0.056; solved again to IPOPT's tolerance, the rounds go on to
    0.030, and the message says so."""
    from benchmarks.worlds import random_world_3d

    plan = skyroute.plan(random_world_3d(0), "lattice", seed=0)
    traj = skyroute.refine(plan)
    rep = traj.report
    assert rep.status is RefineStatus.SUCCESS, rep.message
    assert traj.verification.ok
    assert rep.cost_after.objective < 0.035
    assert "solved again to IPOPT's tolerance" in rep.message


def test_a_result_the_regulariser_left_above_a_straight_plan_is_solved_again_with_it_faint():
    """Colony-suite world 9 (30 m, lattice at 1 m): the plan is the start-goal line and the regularised
    NLP ended 0.006% above it (0.0255857 against 0.0255842), a FALLBACK_DISCRETE; solved again from that
    result with the spacing regulariser faint it ends below the plan, verified."""
    from benchmarks.worlds import random_world_2d
    from skyroute.core.planners import LatticeSearch
    from skyroute.core.problem import Problem

    plan = LatticeSearch().plan(Problem.build(random_world_2d(9), resolution=1.0))
    traj = skyroute.refine(plan)
    assert traj.status is RefineStatus.SUCCESS, traj.report.message
    assert traj.verification.ok
    assert traj.report.cost_after.objective < plan.cost.objective
    assert "regulariser faint" in traj.report.message
