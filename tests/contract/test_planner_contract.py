"""The contract every registered planner keeps (lattice search and the colonies alike): verified paths
in bounds, reproducible seeds, NO_PATH and TIMEOUT statuses, untouched inputs."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import plan_with

import skyroute.core.planners.aca  # noqa: F401  (registers "aca")
import skyroute.core.planners.aco  # noqa: F401  (registers "aco")
from skyroute.core.plan import Status, Termination
from skyroute.core.planners import REGISTRY, make_planner
from skyroute.core.problem import Problem
from skyroute.io import scenario_from_dict

PLANNERS = sorted(REGISTRY)


def _box_ring_world() -> dict:
    """A 20 x 20 m world whose goal sits inside a closed ring of four boxes."""
    walls = [([11, 11], [19, 12]), ([11, 18], [19, 19]), ([11, 11], [12, 19]), ([18, 11], [19, 19])]
    return {"name": "enclosed-goal", "bounds": {"min": [0, 0], "max": [20, 20]},
            "start": {"position": [2, 2]}, "goal": {"position": [15, 15]},
            "obstacles": [{"type": "box", "min": lo, "max": hi} for lo, hi in walls]}


# ---- for every registered planner --------------------------------------------------

@pytest.mark.parametrize("name", PLANNERS)
def test_success_path_is_in_bounds_and_collision_free(name, paper_2d):
    plan = plan_with(name, paper_2d)
    assert plan.status is Status.SUCCESS and plan
    path = plan.waypoints
    s = paper_2d.scenario
    assert np.allclose(path[0], s.start_point) and np.allclose(path[-1], s.goal_point)
    assert np.all(path >= s.bounds.lo - 1e-9) and np.all(path <= s.bounds.hi + 1e-9)
    assert paper_2d.world.path_clear(path)  # FCL capsules
    t = np.linspace(0.0, 1.0, 41)[:, None, None]
    dense = (path[:-1] + t * (path[1:] - path[:-1])).reshape(-1, path.shape[1])
    assert s.clearance(dense).min() >= -1e-9  # analytic signed distances


@pytest.mark.parametrize("name", PLANNERS)
def test_same_seed_gives_the_same_plan(name, paper_2d):
    a, b = plan_with(name, paper_2d, seed=7), plan_with(name, paper_2d, seed=7)
    np.testing.assert_array_equal(a.waypoints, b.waypoints)
    np.testing.assert_array_equal(a.history_best, b.history_best)
    assert a.cost.objective == b.cost.objective


@pytest.mark.parametrize("name", PLANNERS)
def test_unreachable_goal_returns_no_path_quickly(name):
    problem = Problem.build(scenario_from_dict(_box_ring_world()), resolution=1.0)
    plan = plan_with(name, problem, termination=Termination(max_iterations=50))
    assert plan.status is Status.NO_PATH and not plan
    assert len(plan.waypoints) == 0 and plan.cost is None
    # Quick because the disconnection is found before any colony iteration.
    assert plan.iterations == 0 and ("not connected" in plan.message or "not reachable" in plan.message)


@pytest.mark.parametrize("name", PLANNERS)
@pytest.mark.parametrize("budget", [Termination(max_iterations=0), Termination(time_limit_s=0.0)])
def test_zero_budget_returns_timeout(name, budget, paper_2d):
    plan = plan_with(name, paper_2d, termination=budget)
    assert plan.status is Status.TIMEOUT and not plan


@pytest.mark.parametrize("name", PLANNERS)
def test_inputs_are_not_mutated(name, paper_2d):
    lat = paper_2d.lattice
    before = [a.copy() for a in (lat.points, lat.neighbors, lat.mask, lat.edge_length, paper_2d.edge_objective)]
    weights = paper_2d.cost.weights
    planner = make_planner(name)
    params = planner.get_params()
    plan_with(name, paper_2d, seed=3)
    after = (lat.points, lat.neighbors, lat.mask, lat.edge_length, paper_2d.edge_objective)
    for x, y in zip(before, after, strict=True):
        np.testing.assert_array_equal(x, y)
    assert paper_2d.cost.weights == weights and planner.get_params() == params
