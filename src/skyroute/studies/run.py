"""Executing one run of a study: plan (and refine) it, and fill its results row.

A run never raises: an exception inside becomes ``status = "ERROR"`` with its message, so one bad run
cannot stop a study. Workers keep the Problems they built (:func:`cached_problem`).
"""

from __future__ import annotations

import functools
import logging
import math
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from ..core.plan import Termination
from ..core.planners import make_planner
from ..core.polyline import path_length
from ..core.problem import Problem
from ..core.terms import TERMS, Weights
from ..errors import ScenarioError
from .results import COLUMNS, encode_path, resample_path, simplify_path
from .runspec import RunSpec, file_sha256

log = logging.getLogger(__name__)


# Min clearance is sampled (FCL point distances) along the path at this fraction of the lattice
# resolution. Distance is 1-Lipschitz along the path, so the value is within spacing/2 = res/16 of
# the minimum over the continuous path.
CLEARANCE_SPACING = 0.125
_SCREEN_TOL = 1e-6  # m: float noise between the numpy and FCL distances of the same shape
# Problems (lattice, collision world, per-edge raw terms) kept per worker process.
PROBLEM_CACHE_SIZE = 4


# The one module-level mutable state of the library: each worker process keeps the Problems it built
# (a lattice is 10-100x a run's cost) so that every run of the same scenario and resolution reuses it
# through Problem.with_weights. It is keyed by everything the Problem depends on and holds no
# per-run state, so a run's row cannot depend on which runs the worker did before.
@functools.lru_cache(maxsize=PROBLEM_CACHE_SIZE)
def cached_problem(scenario_path: str, sha256: str, resolution: float | None) -> Problem:
    """The Problem of a scenario file at a resolution, built once per process.

    Raises
    ------
    ScenarioError
        The file on this machine is not the one the study was defined with (its digest differs).
    """
    from ..io import load_scenario

    if file_sha256(scenario_path) != sha256:
        raise ScenarioError(
            "changed since the study was loaded (or differs on this worker); rerun the study to define new runs",
            source=scenario_path,
        )
    return Problem.build(load_scenario(scenario_path), resolution=resolution)


def execute_run(spec: RunSpec, problem: Problem | None = None) -> dict[str, Any]:
    """Plan (and refine) one run and return its row (keys :data:`COLUMNS`).

    Never raises for a failing run: an exception inside becomes ``status = "ERROR"`` with the
    message, so one bad run cannot stop a study.

    Parameters
    ----------
    spec : RunSpec
    problem : Problem, optional
        The scenario's Problem at ``spec.resolution`` (any weights); default the per-process cache.
    """
    row: dict[str, Any] = dict.fromkeys(COLUMNS)
    row.update(
        run_id=spec.run_id, scenario=spec.scenario, planner=spec.planner, seed=spec.seed,
        variant=spec.variant, variant_kind=spec.variant_kind, variant_term=spec.variant_term,
        variant_factor=spec.variant_factor, ahp_cr=spec.ahp_cr, refine=spec.refine,
        **{f"w_{t}": w for t, w in zip(TERMS, spec.weights, strict=True)},
    )  # fmt: skip
    try:
        _fill(row, spec, problem)
    except Exception as exc:  # noqa: BLE001 - a study records a broken run and goes on
        log.warning("run %s (%s, %s, seed %s, %s) failed: %s", spec.run_id, spec.scenario, spec.planner,
                    spec.seed, spec.variant, exc)
        row.update(status="ERROR", message=_one_line(f"{type(exc).__name__}: {exc}"))
    return row


def _fill(row: dict[str, Any], spec: RunSpec, problem: Problem | None) -> None:
    base = problem if problem is not None else cached_problem(*spec.problem_key)
    prob = base.with_weights(Weights.from_array(spec.weights))
    termination = Termination(max_iterations=spec.max_iterations) if spec.max_iterations is not None else None
    plan = make_planner(spec.planner, **dict(spec.planner_params)).plan(prob, termination=termination, seed=spec.seed)
    row.update(
        resolution=float(prob.lattice.resolution), status=plan.status.value, message=_one_line(plan.message),
        plan_time_s=float(plan.wall_time_s), iterations=int(plan.iterations),
        iterations_to_converge=plan.iterations_to_converge,
    )  # fmt: skip
    if plan.cost is not None:
        c = plan.cost
        row.update({f"raw_{t}": float(c.raw[t]) for t in TERMS})
        row.update({f"norm_{t}": float(c.normalized[t]) for t in TERMS})
        row.update(total=float(c.total), penalty=float(c.penalty), objective=float(c.objective))
    if len(plan.waypoints) > 1:
        wp = np.asarray(plan.waypoints, float)
        row.update(
            length=plan.length, n_waypoints=len(wp), inflection_points=plan.inflection_points,
            max_turn_deg=_max_turn_deg(prob, wp), min_clearance=_min_clearance(prob, wp), path=encode_path(wp),
        )  # fmt: skip
    if spec.refine:
        refined = _refine_columns(plan, prob, spec.refine_options)
        note = refined.pop("message", None)
        if note:
            row["message"] = f"{row['message']}; {note}" if row["message"] else note
        row.update(refined)


def run_chunk(chunk: Sequence[RunSpec]) -> list[dict[str, Any]]:
    """Rows of a chunk of runs (one scenario and resolution): the unit of work sent to a worker."""
    return [execute_run(spec) for spec in chunk]


def _refine_columns(plan, problem: Problem, spec_options: tuple[tuple[str, Any], ...]) -> dict[str, Any]:
    # Refinement is optional and may be absent or fail: that is a status in the row, never a crash.
    if not plan:
        return {"refine_status": "SKIPPED"}
    try:
        from ..refine.pipeline import refine as refine_plan
    except ImportError as exc:
        return {"refine_status": "UNAVAILABLE", "message": _one_line(f"refine unavailable: {exc}")}
    t0 = time.perf_counter()
    try:
        traj = refine_plan(plan, **dict(spec_options))
    except Exception as exc:  # noqa: BLE001
        return {"refine_status": "FAILED", "refine_time_s": time.perf_counter() - t0,
                "message": _one_line(f"refine failed: {type(exc).__name__}: {exc}")}
    elapsed = time.perf_counter() - t0
    status = getattr(traj.report, "status", "UNKNOWN")
    out: dict[str, Any] = {"refine_status": str(getattr(status, "value", status)), "refine_time_s": elapsed}
    wp = np.asarray(getattr(traj, "waypoints", np.zeros((0, problem.scenario.dim))), float)
    if len(wp) > 1:
        # One cost model scores every path: the refined path is scored by the plan's own model.
        out.update(
            refined_total=float(problem.cost.evaluate(wp).total),
            refined_length=path_length(wp),
            refined_max_turn_deg=_max_turn_deg(problem, wp), refined_min_clearance=_min_clearance(problem, wp),
            refined_path=encode_path(wp),
        )  # fmt: skip
    return out


def _max_turn_deg(problem: Problem, wp: np.ndarray) -> float:
    theta = problem.cost.turn_angles(wp)
    return float(np.degrees(theta.max())) if len(theta) else 0.0


def _min_clearance(problem: Problem, wp: np.ndarray) -> float:
    """FCL min clearance (m) over points at most ``CLEARANCE_SPACING`` cells apart along the path.

    FCL point queries cost ~0.2 ms each against meshes, so the exact numpy SDF screens the points
    first. FCL's shapes contain the exact ones and reach at most ``tessellation_error`` beyond them,
    so ``d_exact - e <= d_fcl <= d_exact``, and the FCL minimiser lies among the points with
    ``d_exact <= min d_exact + e``: the result equals FCL on every point, at a fraction of the cost.
    """
    world, scenario = problem.world, problem.scenario
    pts = resample_path(simplify_path(wp), CLEARANCE_SPACING * problem.lattice.resolution)
    if len(world) == 0:
        return math.inf
    tess = getattr(world, "tessellation_error", None)
    if scenario.terrain is None and tess is not None:  # terrain is in FCL but not in the scenario's SDF
        exact = scenario.clearance(pts)
        pts = pts[exact <= exact.min() + tess + _SCREEN_TOL]
    d, _, _ = world.distance(pts)
    return float(d.min() - scenario.vehicle.radius)


def _one_line(text: str | None) -> str | None:
    # Rows are lines: a newline inside a field would break the partial-line recovery. "" is None, as
    # it reads back from the file.
    return " ".join(str(text or "").split()) or None
