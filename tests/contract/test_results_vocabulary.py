"""One result vocabulary (issue 17): status, waypoints, stats and to_dict on every result; one JSON
encoding; one objective; the public API's conventions."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from conftest import EXAMPLES

import skyroute
from skyroute.core.local import Bug2
from skyroute.core.planners import LatticeSearch
from skyroute.core.status import ResultStatus, SolverStats
from skyroute.encoding import dumps, to_jsonable


@pytest.fixture(scope="module")
def results():
    plan = skyroute.plan(EXAMPLES / "paper_2d.toml", resolution=1.0)
    return {
        "plan": plan,
        "trajectory": skyroute.refine(plan),
        "simulation": skyroute.simulate(EXAMPLES / "bug2_wall.toml", "bug2"),
        "flight": skyroute.fly(EXAMPLES / "popup_threat.toml", "lattice", strategy="none", resolution=1.0, seed=0),
    }


@pytest.mark.parametrize("kind", ["plan", "trajectory", "simulation", "flight"])
def test_every_result_speaks_the_same_words(results, kind):
    r = results[kind]
    assert isinstance(r.status, ResultStatus)
    wp = np.asarray(r.waypoints)
    assert wp.ndim == 2 and wp.shape[1] == 2 and len(wp) > 1
    stats = r.stats
    assert isinstance(stats, SolverStats) and stats.solver and stats.solve_s >= 0 and stats.setup_s >= 0
    assert isinstance(stats.iterations, int) and stats.iterations >= 0
    d = json.loads(json.dumps(r.to_dict(), allow_nan=False))
    assert d["status"] == r.status.value
    assert json.loads(dumps(stats))["solver"] == stats.solver


def test_old_path_names_are_aliases_of_waypoints(results):
    for kind in ("simulation", "flight"):
        r = results[kind]
        assert r.path is r.waypoints
    assert results["simulation"].stats.iterations == len(results["simulation"].waypoints) - 1
    assert results["trajectory"].stats.iterations == results["trajectory"].report.iterations


def test_to_jsonable_handles_every_value_kind():
    class Kind(ResultStatus):
        SUCCESS = "SUCCESS"

    data = {1: np.array([[1.0, np.nan], [np.inf, 2.0]]), "f": -math.inf, "i": np.int64(3), "b": np.bool_(True),
            "t": (Kind.SUCCESS, Path("a/b")), "s": SolverStats("x", 1.0, 2.0, 3, {"k": np.float32(0.5)})}
    assert to_jsonable(data) == {"1": [[1.0, None], [None, 2.0]], "f": None, "i": 3, "b": True,
                                 "t": ["SUCCESS", "a/b"],
                                 "s": {"solver": "x", "setup_s": 1.0, "solve_s": 2.0, "iterations": 3,
                                       "extra": {"k": 0.5}}}
    json.loads(dumps(data))  # strict: no NaN literal survives


def test_objective_is_the_planners_objective(results):
    plan = results["plan"]
    cost = plan.problem.cost
    assert cost.objective(plan.waypoints) == pytest.approx(plan.cost.objective, rel=1e-12)
    assert cost.objective(plan.waypoints, clip=False) == pytest.approx(plan.extra["search_objective"], rel=1e-9)
    assert cost.objective(plan.waypoints, clip=False) >= cost.objective(plan.waypoints) - 1e-12


def test_planner_by_name_or_object_gives_the_same_result():
    scenario = skyroute.load_scenario(EXAMPLES / "paper_2d.toml")
    a = skyroute.plan(scenario, "lattice", resolution=1.0)
    b = skyroute.plan(scenario, LatticeSearch(), resolution=1.0)
    np.testing.assert_array_equal(a.waypoints, b.waypoints)
    with pytest.raises(TypeError, match="constructor"):
        skyroute.plan(scenario, LatticeSearch(), resolution=1.0, max_transitions=10)
    wall = EXAMPLES / "bug2_wall.toml"
    np.testing.assert_array_equal(skyroute.simulate(wall, "bug2", wall_distance=4.0).waypoints,
                                  skyroute.simulate(wall, Bug2(wall_distance=4.0)).waypoints)
    with pytest.raises(ValueError, match="'planner' parameter of simulate"):
        skyroute.simulate(wall, "nope")


def test_seed_none_draws_fresh_entropy_and_records_it():
    scenario = skyroute.load_scenario(EXAMPLES / "paper_2d.toml")
    runs = [skyroute.plan(scenario, "aco", resolution=2.0, seed=None, termination=skyroute.Termination(3))
            for _ in range(3)]
    assert None not in {r.seed for r in runs} and len({r.seed for r in runs}) == 3  # drawn, recorded
    again = skyroute.plan(scenario, "aco", resolution=2.0, seed=runs[0].seed, termination=skyroute.Termination(3))
    np.testing.assert_array_equal(again.waypoints, runs[0].waypoints)
    seeded = [skyroute.plan(scenario, "aco", resolution=2.0, seed=7, termination=skyroute.Termination(3)) for _ in range(2)]
    np.testing.assert_array_equal(seeded[0].waypoints, seeded[1].waypoints)
