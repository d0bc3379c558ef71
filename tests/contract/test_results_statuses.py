"""Honest statuses (issue 14): no result is SUCCESS with a broken limit, whatever its type.

Each result type is judged here by an independent path: the limits are re-evaluated from the result's
own waypoints with ``judging_cost`` (the vehicle's limits, turns from the lattice allowance) or, for
refinement, by ``verify``.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import EXAMPLES, run_cli

import skyroute
from skyroute.core.local import Bug2, PotentialFieldBug2, simulate
from skyroute.core.plan import Status
from skyroute.core.problem import judging_cost
from skyroute.core.status import USABLE, ResultStatus, honest, is_usable
from skyroute.online import FlightStatus, fly
from skyroute.refine import RefineStatus
from skyroute.refine.verify import verify


def _broken(scenario, path) -> dict[str, float]:
    return {k: v for k, v in judging_cost(scenario).evaluate(np.asarray(path, float)).violations.items() if v > 1e-9}


def test_one_truth_rule_for_every_status_enum():
    for enum_cls in (Status, RefineStatus, FlightStatus):
        assert issubclass(enum_cls, ResultStatus)
        for member in enum_cls:
            assert bool(member) is (member.value in USABLE) is is_usable(member) is is_usable(member.value)
    assert [m.value for m in RefineStatus if m] == ["SUCCESS", "FALLBACK_SMOOTH", "FALLBACK_RESAMPLED",
                                                    "FALLBACK_DISCRETE"]
    assert [m.value for m in FlightStatus if m] == ["SUCCESS", "APPROXIMATE"]
    assert not is_usable(None) and not is_usable("ERROR")


def test_honest_demotes_only_a_success_that_breaks_a_limit():
    assert honest(Status.SUCCESS, {"turn": 0.0, "climb": 1e-12}, "m") == (Status.SUCCESS, "m")
    assert honest(Status.SUCCESS, {"turn": 0.25, "climb": 0.5}) == (Status.APPROXIMATE,
                                                                   "violates turn (0.25), climb (0.5)")
    assert honest(Status.NO_PATH, {"turn": 1.0}, "m") == (Status.NO_PATH, "m")
    assert honest(FlightStatus.SUCCESS, {"attack": 0.1}, "goal reached")[0] is FlightStatus.APPROXIMATE


@pytest.fixture(scope="module")
def shapes_3d_plan():
    return skyroute.plan(EXAMPLES / "shapes_3d.toml")


def test_plan_with_a_climb_violation_is_approximate_and_names_it(shapes_3d_plan):
    # Issue 14: shapes_3d's default plan breaks the climb limit (penalty 11.5) and used to say SUCCESS.
    plan = shapes_3d_plan
    assert plan.status is Status.APPROXIMATE and bool(plan)
    assert "climb" in plan.message and plan.cost.penalty > 1.0
    assert set(_broken(plan.problem.scenario, plan.waypoints)) == {"climb"}
    clean = skyroute.plan(EXAMPLES / "paper_2d.toml")
    assert clean.status is Status.SUCCESS and _broken(clean.problem.scenario, clean.waypoints) == {}


@pytest.mark.parametrize("planner", ["lattice", "aco", "aca"])
def test_no_plan_is_success_with_a_broken_limit(planner):
    for name in ("paper_2d", "shapes_2d", "u_trap"):
        scenario = skyroute.load_scenario(EXAMPLES / f"{name}.toml")
        plan = skyroute.plan(scenario, planner, seed=0, resolution=2.0 if scenario.dim == 2 else None)
        broken = _broken(scenario, plan.waypoints) if len(plan.waypoints) > 1 else {}
        if plan.status is Status.SUCCESS:
            assert broken == {}, (name, planner)
        elif plan.status is Status.APPROXIMATE:
            assert broken and all(k in plan.message for k in broken), (name, planner, plan.message)


def test_trajectory_is_usable_only_when_verified():
    plan = skyroute.plan(EXAMPLES / "paper_2d.toml", resolution=1.0)
    traj = skyroute.refine(plan)
    assert bool(traj) and traj.verification.ok
    assert verify(plan.problem.scenario, traj.waypoints).ok  # an independent verification agrees
    # The same trajectory with a failing verification cannot keep a usable status.
    bad = verify(plan.problem.scenario, np.array([plan.problem.scenario.start_point, [5.5, 13.5],
                                                  plan.problem.scenario.goal_point]))
    assert not bad.ok
    forged = dataclasses.replace(traj, verification=bad)
    assert forged.status is RefineStatus.FAILED and "unverified" in forged.report.message and not forged


def test_simulation_that_arrives_with_sharp_corners_is_approximate():
    scenario = skyroute.load_scenario(EXAMPLES / "bug2_wall.toml")
    bug = simulate(scenario, Bug2())
    assert np.allclose(bug.path[-1], scenario.goal_point)  # it arrives...
    assert set(_broken(scenario, bug.path)) == {"turn"}  # ...around corners sharper than the allowance
    assert bug.status is Status.APPROXIMATE and "turn" in bug.message and bool(bug)
    fault = skyroute.load_scenario(EXAMPLES / "sensor_fault.toml")
    hybrid = simulate(fault, PotentialFieldBug2())
    assert (hybrid.status is Status.SUCCESS) == (not _broken(fault, hybrid.path))


def test_flight_success_means_the_flown_path_keeps_every_limit():
    scenario = skyroute.load_scenario(EXAMPLES / "popup_threat.toml")
    flight = fly(scenario, strategy="none", resolution=1.0, seed=0)
    assert flight.status in (FlightStatus.SUCCESS, FlightStatus.APPROXIMATE)
    broken = _broken(scenario, flight.path)
    assert (flight.status is FlightStatus.SUCCESS) == (not broken)
    if broken:
        assert all(k in flight.message for k in broken)


STEEP = """
name = "steep"
[bounds]
min = [0, 0, 0]
max = [10, 10, 10]
[start]
position = [1, 1, 1]
[goal]
position = [3, 3, 9]
[vehicle]
max_climb_deg = 20.0
"""


def test_cli_plan_table_shows_violations_and_penalty(tmp_path):
    # 8 m up over 2.8 m across: every lattice climb (45 deg and steeper) breaks the 20 deg limit.
    (tmp_path / "steep.toml").write_text(STEEP)
    proc = run_cli("plan", "steep.toml", "--resolution", "1", "--out", "out", cwd=tmp_path, env={"COLUMNS": "200"})
    assert proc.returncode == 0, proc.stderr
    assert "APPROXIMATE" in proc.stdout and "violates climb" in proc.stdout
    rows = {line.split("│")[1].strip(): line for line in proc.stdout.splitlines() if line.count("│") >= 4}
    assert "broken" in rows["violation: climb"] and "ok" in rows["violation: turn"]
    plan = skyroute.plan(tmp_path / "steep.toml", resolution=1.0)
    assert f"{plan.cost.penalty:.4g}" in rows["penalty"] and plan.cost.penalty > 0
