"""``fly``: plan and refine before take-off, then fly step by step, sense, replan, rejoin.

One control step flies ``step_m`` metres along the current route at the vehicle's constant speed (the
control period is ``step_m / speed``), passing the route's corners exactly. At each step the vehicle
senses (``Knowledge.observe``); whenever what it knows changes it judges the rest of its route:

- unsafe: a swept capsule of radius ``vehicle.radius + margin_m`` along the remaining route, timed at
  the vehicle's speed, touches a known event (``HazardChecker``; moving ones in their own frame);
- costlier: a newly known threat raises the cost model's threat term of the remaining route,
  normalised by the global plan's threat scale, by more than ``replan_threshold``.

Then it replans with the chosen strategy (``skyroute.online.replan``) and splices the verified piece into
its route. A cost-triggered replan is kept only if it lowers the route's objective (``window``), or if a
piece round the threat as a no-go disc passes (``local``); otherwise the vehicle accepts the exposure.
When a hazard stays and no piece passes, the vehicle tries again every few steps while it flies on, and
when the hazard is one step away it holds there: status LOITER. ``strategy="none"`` senses but never
replans: it flies the global trajectory blind.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from ..core.local import PotentialFieldBug2, Sensor, jsonable_params
from ..core.params import Interval, Options, check_option
from ..core.plan import Termination
from ..core.scenario import Scenario
from ..core.terms import Weights
from ..errors import ScenarioError
from .flight import Flight, FlightStatus
from .flight_loop import Flyer
from .follow import Polyline
from .knowledge import Knowledge
from .mission import Mission
from .replan import default_local_planner, resolve_planner

STRATEGIES = ("local", "window", "none")


def _check(strategy, sensor, step_m, margin_m, replan_threshold, termination, weights, local_planner, scenario):
    if not isinstance(scenario, Scenario):
        raise TypeError(f"scenario must be a Scenario (see skyroute.io.load_scenario); got {type(scenario).__name__}")
    check_option("fly", "strategy", strategy, Options(STRATEGIES))
    if sensor is not None and not isinstance(sensor, Sensor):
        raise TypeError(f"sensor must be a skyroute.core.local.Sensor or None; got {type(sensor).__name__}")
    for name, v in (("step_m", step_m), ("margin_m", margin_m)):
        check_option("fly", name, v, Interval(float, 0, None, allow_none=True, finite=True))
    check_option("fly", "replan_threshold", replan_threshold, Interval(float, 0, None, "left", finite=True))
    if termination is not None and not isinstance(termination, Termination):
        raise TypeError(f"termination must be a Termination or None; got {type(termination).__name__}")
    if weights is not None and not isinstance(weights, Weights | dict):
        raise TypeError(f"weights must be Weights, a {{term: weight}} dict or None; got {type(weights).__name__}")
    if local_planner is not None and not isinstance(local_planner, PotentialFieldBug2):
        raise TypeError(f"local_planner must be a PotentialFieldBug2 or None; got {type(local_planner).__name__}")
    if scenario.goal.velocity is not None:
        raise ScenarioError("fly needs a fixed goal (the global trajectory ends there); remove goal.velocity",
                            field="goal.velocity")
    if strategy == "local" and scenario.dim != 2:
        raise ScenarioError("strategy 'local' follows walls in the plane (Bug2) and needs a 2D world; "
                            "use strategy='window' in 3D", field="bounds")


def default_step(scenario: Scenario, sensor: Sensor) -> float:
    """Control step (m): 1/300 of the world's diagonal, at most a tenth of the sensor's range."""
    diag = float(np.linalg.norm(scenario.bounds.hi - scenario.bounds.lo))
    return min(diag / 300.0, 0.1 * sensor.detection_range) if math.isfinite(sensor.detection_range) else diag / 300.0


def fly(
    scenario: Scenario,
    *,
    strategy: str = "local",
    sensor: Sensor | None = None,
    planner: str = "aca",
    weights: Weights | dict | None = None,
    seed: int = 0,
    resolution: float | None = None,
    replan_threshold: float = 0.01,
    step_m: float | None = None,
    margin_m: float | None = None,
    termination: Termination | None = None,
    refine_options: dict[str, Any] | None = None,
    local_planner: PotentialFieldBug2 | None = None,
    window_resolution: float | None = None,
    trajectory: Any = None,
) -> Flight:
    """Rehearse a mission: plan and refine the global trajectory, then fly it through the scenario's events.

    Parameters
    ----------
    scenario : Scenario
        Its ``events`` are unknown before take-off (the global planner ignores them).
    strategy : {"local", "window", "none"}
        How to replan (see ``skyroute.online.replan``); ``none`` flies blind.
    sensor : Sensor or None
        Detection and fault ranges (m) and fault intervals (s); default ``Sensor()`` (6 m, 2 m, no faults).
    planner : str
        Global planner, also used by ``window`` (``aca`` falls back to ``lattice`` when not registered).
    weights : Weights or {term: weight} or None
        Cost weights; default ``Weights.paper_default()``.
    seed : int
        Seeds the global planner and every replan: same seed, same flight.
    resolution : float or None
        Lattice spacing (m) of the global plan; default the library's.
    replan_threshold : float
        Rise of the remaining route's normalised threat term that triggers a replan (dimensionless).
    step_m : float or None
        Distance flown per control step (m); default ``default_step``.
    margin_m : float or None
        Clearance (m) kept from perceived events beyond the vehicle radius; default ``2 * step_m``.
    termination : Termination or None
        Caps control steps (``max_iterations``) and wall time; default 20 global-trajectory lengths of steps.
    refine_options : dict or None
        Keyword arguments of ``skyroute.refine`` for the global trajectory and the window pieces.
    local_planner : PotentialFieldBug2 or None
        The ``local`` strategy's planner; default ``default_local_planner(step_m, margin_m)``.
    window_resolution : float or None
        Lattice spacing (m) of window replans; default about 1500 nodes per window.
    trajectory : Trajectory or None
        A verified trajectory of this scenario (``skyroute.refine(skyroute.plan(scenario))``) to fly instead
        of planning one; ``planner``, ``resolution`` and ``seed`` then only affect replans, and the cost model
        (weights, normaliser) is the trajectory's plan's.

    Returns
    -------
    Flight
        Expected failures are its status: NO_PLAN, COLLISION, LOITER, TIMEOUT.

    Raises
    ------
    TypeError, ValueError
        A parameter of the wrong type or out of range.
    ScenarioError
        A moving goal, or ``local`` in a 3D world.
    ValueError
        Also: a ``trajectory`` that is not verified or does not run from this scenario's start to its goal.
    """
    _check(strategy, sensor, step_m, margin_m, replan_threshold, termination, weights, local_planner, scenario)
    t_wall = time.perf_counter()
    sensor = sensor if sensor is not None else Sensor()
    step = float(step_m) if step_m is not None else default_step(scenario, sensor)
    margin = float(margin_m) if margin_m is not None else 2.0 * step
    if isinstance(weights, dict):
        weights = Weights.from_dict(weights)
    name = resolve_planner(planner)
    refine_options = dict(refine_options or {})
    common = {"strategy": strategy, "planner": name, "seed": seed, "step_m": step, "margin_m": margin,
              "sensor": jsonable_params(sensor), "scenario_name": scenario.name, "scenario": scenario, "notes": ()}

    if trajectory is not None:
        _check_trajectory(trajectory, scenario)
        traj, gplan = trajectory, trajectory.plan
        common["planner"] = gplan.planner
    else:
        gplan, traj = _global_trajectory(scenario, name, weights, seed, resolution, refine_options, common)
        if not gplan:
            return _no_plan(common, gplan, None, f"global plan {gplan.status.value}: {gplan.message}", t_wall)
        if not traj:
            return _no_plan(common, gplan, traj, f"refinement {traj.status.value}: {traj.report.message}", t_wall)
    glob = Polyline.of(traj.waypoints)
    knowledge = Knowledge(scenario, sensor)
    ms = Mission(scenario, glob, knowledge, gplan.problem.cost, margin, step,
                 chord=max(_min_spacing(scenario), 2.0 * step), seed=seed, planner=name,
                 local_planner=local_planner or default_local_planner(step, margin),
                 window_resolution=window_resolution, refine_options=refine_options)
    return Flyer(ms, strategy, replan_threshold, termination, common, gplan, traj, t_wall).run()


def _global_trajectory(scenario: Scenario, name: str, weights, seed: int, resolution: float | None,
                       refine_options: dict, common: dict):
    """The global plan and its refined trajectory before take-off: ``(plan, trajectory or None)``.

    Falls back to the lattice search (noted in ``common``) when a colony's plan or its refinement fails.
    """
    from ..core.solve import plan_scenario as global_plan
    from ..refine import refine

    gplan = global_plan(scenario, name, weights=weights, seed=seed, resolution=resolution)
    traj = refine(gplan, **refine_options) if gplan else None
    if not traj and name != "lattice":
        # A colony can miss a path, or find one refinement cannot make flyable, where the exact lattice
        # search on the same lattice succeeds: take that, and say so, rather than not fly at all.
        why = f"{name} plan {gplan.status.value}" if not gplan else f"refinement of the {name} plan {traj.status.value}"
        common["notes"] = (f"{why}; the global trajectory comes from the lattice search instead",)
        gplan = global_plan(scenario, "lattice", weights=weights, resolution=resolution, problem=gplan.problem)
        traj = refine(gplan, **refine_options) if gplan else None
        common["planner"] = "lattice"
    return gplan, traj


def _check_trajectory(traj: Any, scenario: Scenario) -> None:
    from ..refine.result import Trajectory

    if not isinstance(traj, Trajectory):
        raise TypeError(f"trajectory must be a skyroute.refine Trajectory or None; got {type(traj).__name__}")
    if not traj or traj.plan is None or traj.plan.problem is None:
        raise ValueError(f"The 'trajectory' parameter of fly must be a verified trajectory with its plan attached. "
                         f"Got one with status {traj.status.value} instead.")
    w = traj.waypoints
    if (w.shape[1] != scenario.dim or np.linalg.norm(w[0] - scenario.start_point) > 1e-6
            or np.linalg.norm(w[-1] - scenario.goal_point) > 1e-6):
        raise ValueError(f"The 'trajectory' parameter of fly must run from this scenario's start to its goal "
                         f"({scenario.name!r}); refine a plan of this scenario.")


def _min_spacing(scenario: Scenario) -> float:
    from ..refine.resample import min_spacing

    return min_spacing(scenario)


def _no_plan(common: dict, gplan, traj, message: str, t_wall: float) -> Flight:
    s = common["scenario"]
    return Flight(status=FlightStatus.NO_PLAN, message=message, waypoints=np.zeros((0, s.dim)), times=np.zeros(0),
                  clearance=np.zeros(0), exposure=0.0, exposure_normalized=0.0, events=(), replans=(),
                  global_plan=gplan, global_path=np.zeros((0, s.dim)), global_trajectory=traj,
                  wall_time_s=time.perf_counter() - t_wall, **common)


