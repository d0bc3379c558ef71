"""Planning a Scenario object (no files): the core of ``skyroute.plan``, shared with ``online``."""

from __future__ import annotations

from typing import Any

from .plan import Plan, Termination
from .planners import Planner, make_planner
from .problem import Problem
from .scenario import Scenario
from .terms import Weights


def as_planner(planner: str | Planner, params: dict[str, Any]) -> Planner:
    """A planner instance from a registry name and hyperparameters, or the given instance (no params)."""
    if isinstance(planner, Planner):
        if params:
            raise TypeError(f"hyperparameters {sorted(params)} go to the planner's constructor, not beside an instance "
                            f"({type(planner).__name__})")
        return planner
    if not isinstance(planner, str):
        raise TypeError(f"planner must be a registry name or a Planner; got {type(planner).__name__}")
    return make_planner(planner, **params)


def plan_scenario(scenario: Scenario, planner: str | Planner = "lattice", *, weights: Weights | dict | None = None,
                  seed: int | None = None, resolution: float | None = None, termination: Termination | None = None,
                  problem: Problem | None = None, **params: Any) -> Plan:
    """Plan a discrete global path of ``scenario`` (see :func:`skyroute.plan`, which also reads files)."""
    if isinstance(weights, dict):
        weights = Weights.from_dict(weights)
    if problem is None:
        problem = Problem.build(scenario, resolution=resolution, weights=weights)
    elif weights is not None:
        problem = problem.with_weights(weights)
    return as_planner(planner, params).plan(problem, termination=termination, seed=seed)
