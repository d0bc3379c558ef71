"""The public entry points: ``plan(scenario)`` (then ``skyroute.refine(plan)``).

This module sits above ``core`` (it reads scenario files through ``io``), so ``core`` never imports
file formats.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .core.plan import Plan, Termination
from .core.planners import REGISTRY, make_planner
from .core.problem import Problem
from .core.scenario import Scenario
from .core.terms import Weights


def plan(
    scenario: Scenario | str | Path,
    planner: str = "lattice",
    *,
    weights: Weights | dict | None = None,
    seed: int | None = None,
    resolution: float | None = None,
    termination: Termination | None = None,
    problem: Problem | None = None,
    **params: Any,
) -> Plan:
    """Plan a discrete global path.

    Parameters
    ----------
    scenario : Scenario or path to a scenario file
    planner : registry name: ``lattice`` (exact), ``aco``, ``aca`` (see ``skyroute.planners()``)
    weights : Weights or {term: weight}; default ``Weights.paper_default()``
    seed : seed of stochastic planners (same seed, same plan)
    resolution : lattice spacing (m); default chosen from the world's extent and clutter
    termination : stopping condition; default the planner's own
    problem : a prebuilt Problem to reuse (its lattice and geometry), instead of building one
    **params : planner hyperparameters
    """
    if not isinstance(scenario, Scenario):
        from .io import load_scenario

        scenario = load_scenario(scenario)
    if isinstance(weights, dict):
        weights = Weights.from_dict(weights)
    if problem is None:
        problem = Problem.build(scenario, resolution=resolution, weights=weights)
    elif weights is not None:
        problem = problem.with_weights(weights)
    return make_planner(planner, **params).plan(problem, termination=termination, seed=seed)


def planners() -> list[str]:
    """Names of the registered global planners."""
    return sorted(REGISTRY)
