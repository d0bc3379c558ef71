"""Every bundled scenario plans with the default planner as the CLI runs it, and what comes back keeps the
contract: a path that FCL finds collision-free, and SUCCESS only with no violation (the shared code the
plan goes through, lattice edges, SDF unions over every shape kind, terrain, meshes, is exercised on
each example, not only on the paper worlds)."""

from __future__ import annotations

import pytest
from conftest import EXAMPLES

import skyroute
from skyroute.errors import SkyrouteError


def _scenarios() -> list[str]:
    names = []
    for path in sorted(EXAMPLES.glob("*.toml")):
        try:
            skyroute.load_scenario(path)
        except SkyrouteError:  # judgment and study files sit beside the scenarios
            continue
        names.append(path.stem)
    return names


@pytest.mark.parametrize("name", _scenarios())
def test_every_example_plans_collision_free_with_an_honest_status(name):
    scenario = skyroute.load_scenario(EXAMPLES / f"{name}.toml")
    plan = skyroute.plan(scenario, planner="aca", seed=0)
    assert plan, f"{name}: {plan.status.value} {plan.message}"
    assert plan.problem.world.path_clear(plan.waypoints), name
    violated = {k: v for k, v in plan.cost.violations.items() if v > 0}
    assert (plan.status.value == "SUCCESS") == (not violated), (name, plan.status.value, violated)
