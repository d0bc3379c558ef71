"""The public entry points: ``plan``, ``simulate``, ``fly``, ``run_study`` (and ``skyroute.refine``).

One convention for all: the scenario (a ``Scenario`` or a file path) first, then the planner by
registry name or as an object, then keyword-only options; ``seed=None`` means fresh entropy (the
seed drawn is recorded on the result where the result has a seed). This module sits above ``core``
(it reads scenario files through ``io``), so ``core`` never imports file formats.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from .core.plan import Plan, Termination
from .core.planners import REGISTRY
from .core.problem import Problem
from .core.scenario import Scenario
from .core.terms import Weights


def _scenario(scenario: Scenario | str | os.PathLike) -> Scenario:
    if isinstance(scenario, Scenario):
        return scenario
    from .io import load_scenario

    return load_scenario(scenario)


def plan(
    scenario: Scenario | str | Path,
    planner: Any = "lattice",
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
    planner : registry name (``lattice`` (exact), ``aco``, ``aca``; see ``skyroute.planners()``) or a
        Planner instance
    weights : Weights or {term: weight}; default ``Weights.paper_default()``
    seed : seed of stochastic planners (same seed, same plan); None for fresh entropy
    resolution : lattice spacing (m); default chosen from the world's extent and clutter
    termination : stopping condition; default the planner's own
    problem : a prebuilt Problem to reuse (its lattice and geometry), instead of building one
    **params : planner hyperparameters (with a planner name)
    """
    from .core.solve import plan_scenario

    return plan_scenario(_scenario(scenario), planner, weights=weights, seed=seed, resolution=resolution,
                         termination=termination, problem=problem, **params)


def simulate(scenario: Scenario | str | Path, planner: Any = "apf-bug2", *, sensor=None, target=None,
             termination: Termination | None = None, seed: int | None = None, **params: Any):
    """Fly a local planner (``apf``, ``bug2``, ``apf-bug2``, or an instance) through a scenario.

    ``params`` are the planner's hyperparameters when it is given by name; see
    :func:`skyroute.core.local.simulate` for the rest. Returns a ``Simulation``.
    """
    from .core.local import LocalPlanner, local_planner
    from .core.local import simulate as run

    if isinstance(planner, LocalPlanner):
        if params:
            raise TypeError(f"hyperparameters {sorted(params)} go to the planner's constructor, not beside an "
                            f"instance ({type(planner).__name__})")
    else:
        planner = local_planner(planner, **params)
    return run(_scenario(scenario), planner, sensor=sensor, target=target, termination=termination, seed=seed)


def fly(scenario: Scenario | str | Path, planner: Any = "aca", *, seed: int | None = None, **options: Any):
    """Rehearse a mission (see :func:`skyroute.online.fly` for ``options``); returns a ``Flight``.

    ``planner`` is the global planner's registry name or an instance of a registered planner class
    with default hyperparameters (replans make their own). ``seed=None`` draws a fresh seed, recorded
    as ``flight.seed``.
    """
    import numpy as np

    from .core.planners import Planner
    from .online import fly as rehearse

    if isinstance(planner, Planner):
        if planner.get_params() != type(planner)().get_params():
            raise TypeError("fly replans with its own planner instances: give the planner by name (hyperparameters "
                            "are not carried into replans)")
        planner = planner.name
    if seed is None:
        seed = int(np.random.SeedSequence().generate_state(1)[0])
    return rehearse(_scenario(scenario), planner=planner, seed=seed, **options)


def run_study(study: Any, out_path: str | os.PathLike, **options: Any):
    """Run a study (a ``Study`` or a study file) into a resumable results CSV; returns a ``StudyRun``.

    ``options``: see :func:`skyroute.studies.run_study` (``executor``, ``workers``, ``progress``, ...).
    """
    from .studies import Study, load_study
    from .studies import run_study as execute

    if not isinstance(study, Study) and isinstance(study, str | os.PathLike):
        study = load_study(study)
    return execute(study, out_path, **options)


def planners() -> list[str]:
    """Names of the registered global planners."""
    return sorted(REGISTRY)
