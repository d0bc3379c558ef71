"""skyroute's side of the comparison: registered planners, with and without refinement, timed like the peers.

The lattice of a world (at a given resolution) is built once and reused, as OMPL reuses its space
information; every run builds a fresh ``Problem`` and ``CostModel``, so the per-edge costs the planner
needs are paid inside each timed run. Colonies get the budget as a wall-time ``Termination`` (or an
iteration count for the pmp comparison); ``LatticeSearch`` is exact and takes what it takes.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

from skyroute import CostModel, Weights
from skyroute.core.lattice import Lattice
from skyroute.core.plan import Termination
from skyroute.core.planners import REGISTRY, make_planner
from skyroute.core.problem import Problem

from .scoring import Run, World

PLANNERS = ("lattice", "aco", "aca")
COLONIES = ("aco", "aca")
WEIGHTS = {"paper": Weights.paper_default, "length": lambda: Weights(length=1)}


def registered(name: str) -> bool:
    return name in REGISTRY


def refine_available() -> tuple[bool, str]:
    """Whether ``skyroute.refine(plan)`` can run (its pipeline imports), or why not."""
    try:
        import skyroute.refine.pipeline  # noqa: F401
    except Exception as exc:  # not written yet, or a backend missing: say so and skip refined rows
        return False, f"skyroute.refine unavailable: {type(exc).__name__}: {exc}"
    return True, "skyroute.refine"


def colony_params(name: str, n_ants: int | None) -> tuple[dict, str]:
    """Hyperparameters to pass for an ant budget, and a note when the planner declares no ant count."""
    if n_ants is None:
        return {}, ""
    params = REGISTRY[name].PARAMS
    for key in ("n_ants", "ants"):
        if key in params:
            return {key: n_ants}, ""
    return {}, f"{name} declares no ant count; its default was used"


@dataclass(eq=False)
class SkyrouteWorld:
    world: World
    _lattices: dict = field(default_factory=dict)
    build_s: dict = field(default_factory=dict)

    def lattice(self, resolution: float | None = None) -> Lattice:
        key = resolution
        if key not in self._lattices:
            t0 = time.perf_counter()
            self._lattices[key] = Lattice.build(self.world.scenario, resolution, world=self.world.world)
            self.build_s[key] = time.perf_counter() - t0
        return self._lattices[key]

    def run(self, planner: str, weights: str, *, seed: int, budget_s: float | None = None,
            iterations: int | None = None, n_ants: int | None = None, resolution: float | None = None) -> Run:
        """One plan, timed from problem set-up (fresh Problem and CostModel) to the path."""
        w = self.world
        lat = self.lattice(resolution)
        params, note = colony_params(planner, n_ants) if planner in COLONIES else ({}, "")
        term = None
        if planner in COLONIES and (iterations is not None or budget_s is not None):
            # Spend the whole budget, as OMPL's anytime planners do: no stall rule cuts a run short.
            term = Termination(max_iterations=iterations, stall_iterations=None, time_limit_s=budget_s)
        t0 = time.perf_counter()
        problem = Problem(w.scenario, lat, w.world, CostModel(w.scenario, weights=WEIGHTS[weights]()))
        plan = make_planner(planner, **params).plan(problem, termination=term, seed=seed)
        dt = time.perf_counter() - t0
        path = plan.waypoints if plan else None
        return Run(path, dt, dt, status=plan.status.value, note=note, iterations=plan.iterations or None, plan=plan)


def refine_run(planned: Run) -> Run:
    """Refine the plan of a finished run; its wall time is that run's search plus the refinement."""
    if not planned.found or planned.plan is None:
        return Run(None, planned.search_s, planned.wall_s, status=planned.status, note=planned.note)
    import skyroute

    t0 = time.perf_counter()
    try:
        traj = skyroute.refine(planned.plan)
    except Exception as exc:  # one failed refinement is a failed run of its row, never of the suite
        return Run(None, planned.search_s, planned.wall_s + time.perf_counter() - t0, status="REFINE_ERROR",
                   note=f"refine raised {type(exc).__name__}: {exc}")
    dt = time.perf_counter() - t0
    from skyroute.refine import kernels

    # Untimed: a kernel build this refinement started (refine/kernels.py) would otherwise share the
    # host with the next timed run, OMPL's or ours.
    kernels.wait()
    status = getattr(getattr(traj, "report", None), "status", "")
    status = getattr(status, "value", status)  # an enum's value, or whatever string the report holds
    return Run(traj.waypoints, planned.search_s, planned.wall_s + dt, status=str(status), note=planned.note)
