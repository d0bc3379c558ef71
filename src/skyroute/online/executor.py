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
from ..core.plan import Termination
from ..core.polyline import arc_length
from ..core.problem import judging_cost
from ..core.scenario import Scenario
from ..core.status import honest
from ..core.terms import Weights
from ..errors import ScenarioError
from .flight import Flight, FlightEvent, FlightEventKind, FlightStatus, Replan
from .follow import Polyline
from .knowledge import HazardChecker, Knowledge, exposure, threat_integral, true_clearance
from .replan import (
    Mission,
    default_local_planner,
    local,
    rejoin_candidates,
    resolve_planner,
    route_objective,
    window,
)

STRATEGIES = ("local", "window", "none")
_RETRY_STEPS = 4  # control steps between replanning attempts while a hazard stays unsolved


class _Route:
    """The route ahead: ``points[0]`` is the vehicle; ``arc_g`` the arc length (m) on the global trajectory
    of on-trajectory vertices (NaN on a piece); ``piece`` the accepted-replan number of piece vertices (-1 else)."""

    def __init__(self, points: np.ndarray, arc_g: np.ndarray, piece: np.ndarray):
        self.points, self.arc_g, self.piece = points, arc_g, piece

    @property
    def q(self) -> np.ndarray:
        return self.points[0]

    @property
    def done(self) -> bool:
        return len(self.points) == 1

    def times(self, t: float, speed: float) -> np.ndarray:
        return t + arc_length(self.points) / speed

    def next_global_arc(self) -> float:
        """Arc length (m) of the first global-trajectory vertex ahead (the vehicle's own when on it)."""
        finite = np.flatnonzero(np.isfinite(self.arc_g))
        return float(self.arc_g[finite[0]])

    def advance(self, d: float) -> list[tuple[np.ndarray, float, int]]:
        """Fly ``d`` m; returns (point, distance from the old position m, merged piece number or -1) for each
        corner passed and the new position, in order."""
        out = []
        flown = 0.0
        while len(self.points) > 1:
            seg = self.points[1] - self.points[0]
            L = float(np.linalg.norm(seg))
            if flown + L <= d + 1e-12:  # reach the next vertex
                flown += L
                merged = int(self.piece[1]) if self.piece[1] >= 0 and np.isfinite(self.arc_g[1]) else -1
                self.points, self.arc_g, self.piece = self.points[1:], self.arc_g[1:], self.piece[1:]
                out.append((self.points[0].copy(), flown, merged))
                if flown >= d - 1e-12:
                    return out
                continue
            f = (d - flown) / L
            q = self.points[0] + f * seg
            a0, a1 = self.arc_g[0], self.arc_g[1]
            self.points = np.vstack([q[None, :], self.points[1:]])
            # between two trajectory vertices the vehicle is on the trajectory: interpolate its arc length
            self.arc_g = np.r_[a0 + f * (a1 - a0) if np.isfinite(a0) and np.isfinite(a1) else np.nan, self.arc_g[1:]]
            self.piece = np.r_[self.piece[1], self.piece[1:]]  # q lies on the segment leading to vertex 1
            out.append((q.copy(), d, -1))
            return out
        return out

    def splice(self, route: np.ndarray, s_merge: float, glob: Polyline, number: int, n_piece: int) -> None:
        """Replace the route by ``route`` (``n_piece`` piece vertices, the last at ``s_merge`` on the trajectory)."""
        rest = glob.arc[glob.arc > s_merge + 1e-9]  # the vertices ``Polyline.after`` keeps
        self.points = route
        self.arc_g = np.r_[np.full(n_piece - 1, np.nan), s_merge, rest]
        self.piece = np.r_[np.full(n_piece, number), np.full(len(route) - n_piece, -1)]


def _check(strategy, sensor, step_m, margin_m, replan_threshold, termination, weights, local_planner, scenario):
    if not isinstance(scenario, Scenario):
        raise TypeError(f"scenario must be a Scenario (see skyroute.io.load_scenario); got {type(scenario).__name__}")
    if strategy not in STRATEGIES:
        raise ValueError(f"The 'strategy' parameter of fly must be one of {STRATEGIES}. Got {strategy!r} instead.")
    if sensor is not None and not isinstance(sensor, Sensor):
        raise TypeError(f"sensor must be a skyroute.core.local.Sensor or None; got {type(sensor).__name__}")
    for name, v in (("step_m", step_m), ("margin_m", margin_m)):
        if v is not None and not (isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) and v > 0):
            raise ValueError(f"The {name!r} parameter of fly must be a float in the range (0, inf) or None. Got {v!r} instead.")
    if not (isinstance(replan_threshold, int | float) and not isinstance(replan_threshold, bool)
            and math.isfinite(replan_threshold) and replan_threshold >= 0):
        raise ValueError(f"The 'replan_threshold' parameter of fly must be a float in the range [0, inf). "
                         f"Got {replan_threshold!r} instead.")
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
    from ..core.solve import plan_scenario as global_plan
    from ..refine import refine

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
    return _Flyer(ms, strategy, replan_threshold, termination, common, gplan, traj, t_wall).run()


def _check_trajectory(traj: Any, scenario: Scenario) -> None:
    from ..refine.pipeline import Trajectory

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


class _Flyer:
    """One flight's loop state (the records grow as the vehicle flies)."""

    def __init__(self, ms: Mission, strategy: str, threshold: float, termination: Termination | None,
                 common: dict, gplan, traj, t_wall: float):
        self.ms, self.strategy, self.threshold = ms, strategy, threshold
        self.common, self.gplan, self.traj, self.t_wall = common, gplan, traj, t_wall
        g = ms.glob
        self.route = _Route(g.points.copy(), g.arc.copy(), np.full(len(g.points), -1))
        cap = int(math.ceil(20.0 * g.length / ms.step)) + 100
        self.termination = (termination or Termination(max_iterations=cap)).restart()
        self.path: list[np.ndarray] = []
        self.times: list[float] = []
        self.clearance: list[float] = []
        self.events: list[FlightEvent] = []
        self.replans: list[Replan] = []
        self.checker: HazardChecker | None = None  # known bodies and avoided threats
        self.bodies_checker: HazardChecker | None = None  # known bodies only: what LOITER is about
        self.checked = -1  # knowledge version last judged
        self.costed: set[int] = set()  # threat events already weighed
        self.costly: tuple[int, ...] = ()  # threat events that triggered the last cost replan
        self.pending: str | None = None  # trigger of an unsolved hazard
        self.last_try = -(10**9)
        self.heading = g.points[1] - g.points[0]

    # ---- records ----------------------------------------------------------------------------

    def record(self, q: np.ndarray, t: float) -> float:
        c = true_clearance(self.ms.scenario, q, t)
        self.path.append(np.asarray(q, float).copy())
        self.times.append(t)
        self.clearance.append(c)
        return c

    def event(self, kind: FlightEventKind, detail: str = "", index: int | None = None) -> None:
        i = len(self.path) - 1
        self.events.append(FlightEvent(kind, i, self.times[i], tuple(float(x) for x in self.path[i]), detail, index))

    def finish(self, status: FlightStatus, message: str) -> Flight:
        s = self.ms.scenario
        path = np.asarray(self.path, float).reshape(-1, s.dim)
        if status is FlightStatus.SUCCESS and len(path) > 1:
            status, message = honest(status, judging_cost(s).evaluate(path).violations, message)
        times = np.asarray(self.times, float)
        exp = exposure(s, path, times, self.ms.cost.sample_spacing)
        glob = self.ms.glob.points.copy()
        for a in (path, times, glob):
            a.setflags(write=False)
        clearance = np.asarray(self.clearance, float)
        clearance.setflags(write=False)
        return Flight(status=status, message=message, waypoints=path, times=times, clearance=clearance, exposure=exp,
                      exposure_normalized=exp / self.ms.cost.normalizer.threat_max, events=tuple(self.events),
                      replans=tuple(self.replans), global_plan=self.gplan, global_path=glob,
                      global_trajectory=self.traj, wall_time_s=time.perf_counter() - self.t_wall, **self.common)

    # ---- the loop ---------------------------------------------------------------------------

    def run(self) -> Flight:
        ms, route = self.ms, self.route
        t = 0.0
        self.record(route.q, t)
        for k in range(self.termination.max_iterations + 1 if self.termination.max_iterations is not None else 10**7):
            for kind, detail, index in ms.knowledge.observe(t, route.q):
                self.event(FlightEventKind(kind), detail, index)
            if self.strategy != "none":
                stop = self.judge(k, t)
                if stop is not None:
                    return stop
            if self.termination.done(k):
                self.event(FlightEventKind.TIMEOUT, f"termination after {k} steps")
                return self.finish(FlightStatus.TIMEOUT, f"termination after {k} control steps")
            q_old = route.q.copy()
            for point, flown, merged in route.advance(ms.step):
                c = self.record(point, t + flown / ms.speed)
                if merged >= 0:
                    self.event(FlightEventKind.REJOIN, f"piece {merged} merged onto the global trajectory")
                if c < 0:
                    self.event(FlightEventKind.COLLISION, f"true clearance {c:.3f} m")
                    return self.finish(FlightStatus.COLLISION, f"collision at t = {self.times[-1]:.2f} s: "
                                                               f"true clearance {c:.3f} m")
            t = self.times[-1]
            moved = route.q - q_old
            if np.linalg.norm(moved) > 1e-12:
                self.heading = self.path[-1] - self.path[-2]
            if route.done:
                self.event(FlightEventKind.GOAL, "goal reached")
                return self.finish(FlightStatus.SUCCESS, f"goal reached at t = {t:.2f} s")
        return self.finish(FlightStatus.TIMEOUT, "step cap reached")  # pragma: no cover - termination fires first

    def judge(self, k: int, t: float) -> Flight | None:
        """Judge the route if knowledge changed (or retry an unsolved hazard); replan; LOITER when stuck."""
        ms, route = self.ms, self.route
        kn = ms.knowledge
        changed = kn.version != self.checked
        if not changed and self.pending is None:
            return None
        times = route.times(t, ms.speed)
        why_cost = ""
        if changed:
            why_cost = self.weigh_threats(times)
            self.rebuild()
        bad, labels = self.bodies_checker.unsafe_segments(route.points, times)
        if bad.any():
            trigger, detail = "hazard", f"route meets {', '.join(labels)}"
        elif why_cost or (changed and self.checker is not self.bodies_checker
                          and self.checker.unsafe_segments(route.points, times)[0].any()):
            trigger, detail = "cost", why_cost or "route crosses an avoided threat"
        else:
            self.pending = None
            return None
        if changed or self.pending is None:
            self.event(FlightEventKind.HAZARD, detail)
        if not changed and k - self.last_try < _RETRY_STEPS:
            return self.hold_if_blocked(bad, times, t)
        self.last_try = k
        if self.replan(trigger, t):
            self.pending = None
            return None
        if trigger == "cost":  # no piece round the threat passed: keep flying, accept the exposure
            for tr in kn.known("threat"):
                tr.avoid = False
            kn.version += 1
            self.rebuild()
            self.pending = None
            return None
        self.pending = trigger
        return self.hold_if_blocked(bad, times, t)

    def rebuild(self) -> None:
        """Checkers for the current knowledge: with avoided threats (what replans keep out of), and bodies only."""
        kn, ms = self.ms.knowledge, self.ms
        self.checked = kn.version
        self.checker = HazardChecker(kn, ms.margin, include_avoid=True)
        avoided = any(tr.avoid for tr in kn.known("threat"))
        self.bodies_checker = HazardChecker(kn, ms.margin, include_avoid=False) if avoided else self.checker

    def hold_if_blocked(self, bad: np.ndarray, times: np.ndarray, t: float) -> Flight | None:
        """LOITER when the first unsafe segment starts within a control step."""
        if not bad.any():
            return None
        j = int(np.flatnonzero(bad)[0])
        ahead = (times[j] - t) * self.ms.speed
        if ahead > 1.5 * self.ms.step:
            return None
        msg = (f"hazard {ahead:.2f} m ahead and no verified safe piece after "
               f"{sum(1 for r in self.replans if not r.accepted)} failed attempt(s): "
               f"{self.replans[-1].message if self.replans else 'no attempt'}; holding at the last safe point")
        self.event(FlightEventKind.LOITER, msg)
        return self.finish(FlightStatus.LOITER, msg)

    def weigh_threats(self, times: np.ndarray) -> str:
        """Why newly known threats make the route too costly ('' if they do not): they raise its normalised
        threat term past the threshold. For ``local`` they become avoided (no-go discs)."""
        kn, ms = self.ms.knowledge, self.ms
        new = {tr.index for tr in kn.known("threat")} - self.costed
        if not new:
            return ""
        self.costed |= new
        spacing = ms.cost.sample_spacing
        before = threat_integral(kn.timed_threats(exclude=new), self.route.points, times, spacing)
        after = threat_integral(kn.timed_threats(), self.route.points, times, spacing)
        rise = (after - before) / ms.cost.normalizer.threat_max
        if rise <= self.threshold:
            return ""
        self.costly = tuple(sorted(new))
        if self.strategy == "local":  # Paper B knows no costs: a threat worth avoiding is a no-go disc
            for i in new:
                kn.tracks[i].avoid = True
            kn.version += 1
        names = ", ".join(kn.tracks[i].label for i in sorted(new))
        return f"{names} raise the remaining threat term by {rise:.3f} (> {self.threshold:g})"

    def replan(self, trigger: str, t: float) -> bool:
        """One replanning attempt; splices the piece and returns True when one is accepted."""
        ms, route = self.ms, self.route
        number = len(self.replans)
        q = route.q.copy()
        u = self.heading / np.linalg.norm(self.heading)
        self.event(FlightEventKind.REPLAN_START, f"#{number} {self.strategy} ({trigger})")
        t0 = time.perf_counter()
        s_lo = route.next_global_arc()
        # A costly threat is no body: the window must still reach past its range of effect.
        zones = tuple(ms.knowledge.tracks[i].shape_at(t) for i in self.costly) if trigger == "cost" else ()
        cands = rejoin_candidates(ms, q, t, s_lo, self.checker, zones)
        if self.strategy == "local":
            new, out = local(ms, q, u, t, cands, self.checker, number)
        else:
            judge = None
            if trigger == "cost":  # a threat is no hazard: only a cheaper route is worth flying
                flown = np.asarray(self.path, float)
                old_j = route_objective(ms, np.vstack([flown, route.points[1:]]), t)

                def judge(new_route, flown=flown, old_j=old_j):
                    new_j = route_objective(ms, np.vstack([flown, new_route[1:]]), t)
                    return None if new_j < old_j else f"no cheaper route: objective {new_j:.4f} >= {old_j:.4f}"

            new, out = window(ms, q, u, t, cands, self.checker, number, route.points, zones, judge)
        wall = time.perf_counter() - t0
        ok = new is not None
        piece = out.piece if ok else np.zeros((0, ms.scenario.dim))
        rejoin = ms.glob.at(out.s_merge) if ok else None
        self.replans.append(Replan(number, self.strategy, trigger, t, q, ok, out.message, wall, piece, rejoin,
                                   out.s_merge if ok else None, out.attempts,
                                   out.verification.to_dict() if ok and out.verification is not None else None))
        self.event(FlightEventKind.REPLAN_END, f"#{number} {'accepted' if ok else 'failed'} in {wall:.3f} s: {out.message}")
        if ok:
            route.splice(new, out.s_merge, ms.glob, number, len(out.piece))
        return ok
