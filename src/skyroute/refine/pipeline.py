"""``refine(plan) -> Trajectory``: resample, smooth (QP), optimise (NLP), verify, and fall back honestly.

Every stage's path is verified independently (:func:`~skyroute.refine.verify.verify`); the returned
trajectory is the NLP's when it verifies (SUCCESS), else the best verified earlier stage with a
FALLBACK_* status whose message says why the NLP result was not used. A trajectory that fails any
check is never marked usable: when no stage verifies the status is INFEASIBLE (the request cannot be
met: :func:`precheck` proves it, or IPOPT finds the NLP locally infeasible from a warm start; the
binding constraint is named) or FAILED (the solver did not get there).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from ..core.params import Interval, check_option
from ..core.plan import Plan
from ..core.polyline import path_length
from ..core.scenario import Scenario
from ..errors import InfeasibleError, SolverError
from . import kernels
from .deadline import Effort
from .resample import min_spacing, prune, resample, resample_uniform, straight_line, with_courses
from .result import STAGE_FALLBACK, RefineStatus, SolveReport, StageRecord, Trajectory, timestamps
from .verify import Tolerances, climb_angles_deg, course_deg, verify

STAGES: tuple[str, ...] = ("resample", "smooth", "nlp")
DEFAULT_WAYPOINTS = {2: 40, 3: 60}
MARGIN_FRACTION = 2.5e-4
"""Default margin: this fraction of the largest horizontal extent (paper_2d 5 mm, paper_3d 2.5 m)."""
REACH_SPACINGS = 2.0
"""A piece gets a segment's slot within this many mean spacings of it (plus the ramp influence)."""
MAX_ROUNDS = 30
"""Bound on corridor rounds (IPOPT solves); the loop normally converges in a handful."""
TIME_LIMIT_S = 10.0
"""Default wall-time budget of one ``refine`` call (s), model build included."""


def default_margin(scenario: Scenario) -> float:
    """Clearance (m) kept beyond the vehicle radius by the optimiser: 2.5e-4 of the largest horizontal extent."""
    ext = scenario.bounds.hi[:2] - scenario.bounds.lo[:2]
    return MARGIN_FRACTION * float(np.max(ext))


def _progress(progress, stage: str, message: str) -> None:
    if progress is not None:
        progress(stage, message)


_OPTIONS = {
    "time_limit": Interval(float, 0, finite=True),
    "n_waypoints": Interval(int, 3, closed="left", allow_none=True),
    "max_rounds": Interval(int, 1, closed="left"),
    "margin": Interval(float, 0, closed="left", allow_none=True, finite=True),
    "max_iterations": Interval(int, 0, closed="left", allow_none=True),
}


def _check_options(n_waypoints, stages, max_rounds, margin, time_limit, max_iterations=None) -> tuple[str, ...]:
    given = {"time_limit": time_limit, "n_waypoints": n_waypoints, "max_rounds": max_rounds, "margin": margin,
             "max_iterations": max_iterations}
    for name, constraint in _OPTIONS.items():
        check_option("refine", name, given[name], constraint)
    stages = tuple(stages)
    if not stages or any(s not in STAGES for s in stages) or list(stages) != sorted(stages, key=STAGES.index) \
            or len(set(stages)) != len(stages):
        raise ValueError(f"The 'stages' parameter of refine must be an ordered subset of {STAGES}. Got {stages!r} instead.")
    if stages[0] != "resample":
        raise ValueError(f"The 'stages' parameter of refine must start with 'resample' (the later stages need its "
                         f"N waypoints). Got {stages!r} instead.")
    return stages


def check_options(*, n_waypoints: int | None = None, stages=STAGES, max_rounds: int = MAX_ROUNDS,
                  margin: float | None = None, time_limit: float = TIME_LIMIT_S, max_iterations: int | None = None,
                  **_other) -> None:
    """Raise ValueError for an out-of-range option of :func:`refine`, before anything is built.

    Options not checked here (``ipopt_options``, ``tolerances``, ...) are accepted as given.
    """
    _check_options(n_waypoints, stages, max_rounds, margin, time_limit, max_iterations)


def precheck(scenario: Scenario, l_min: float, tolerances: Tolerances | None = None) -> str | None:
    """A reason the request is infeasible on its face, or None.

    Start and goal must lie in the altitude band (3D, within the verifier's ``tolerances.altitude_m``). The final segment must
    arrive along a course within the attack tolerance and the first must leave along the start course;
    if every such segment of length ``l_min`` (m) would begin (end) outside the bounds or inside a
    shape, no trajectory exists. Cheap, conservative: None proves nothing.
    """
    lo, hi = scenario.bounds.lo, scenario.bounds.hi
    step = max(l_min, 1e-6 * float(np.max(hi - lo)))

    def blocked(points: np.ndarray) -> np.ndarray:
        out = np.any((points < lo - 1e-12) | (points > hi + 1e-12), axis=1)
        if scenario.obstacles or scenario.no_fly:
            out |= scenario.clearance(points) < 0
        return out

    goal, start = scenario.goal_point, scenario.start_point
    band, tol = scenario.vehicle.altitude, (tolerances or Tolerances()).altitude_m
    if scenario.dim == 3 and band is not None:
        # Start and goal are fixed: one outside the altitude band puts every trajectory outside it.
        agl = scenario.altitude_agl(np.vstack([start, goal]))
        for name, a in zip(("start.position", "goal.position"), agl, strict=True):
            if a < band.min - tol or a > band.max + tol:
                side, bound = ("below", f"vehicle.altitude.min = {band.min:g}") if a < band.min else ("above", f"vehicle.altitude.max = {band.max:g}")
                return (f"{name} is {a:.2f} m above ground, {side} {bound} m: every trajectory from it leaves the "
                        f"altitude band; move it into the band or widen the band")
    if scenario.goal.attack_course_deg is not None:
        a, tol = scenario.goal.attack_course_deg, scenario.goal.attack_tolerance_deg
        c = np.radians(np.linspace(a - tol, a + tol, 73))
        e = np.zeros((len(c), scenario.dim))
        e[:, 0], e[:, 1] = np.sin(c), np.cos(c)
        if np.all(blocked(goal - step * e)):
            return (f"terminal attack course (goal.attack_course_deg = {a:g} +- {tol:g}): every final segment "
                    f"along it would start outside the bounds or inside a shape; choose a course that reaches the "
                    f"goal from inside the world")
    if scenario.start.course_deg is not None:
        c0 = math.radians(scenario.start.course_deg)
        e = np.zeros(scenario.dim)
        e[0], e[1] = math.sin(c0), math.cos(c0)
        if blocked((start + step * e)[None, :])[0]:
            return (f"start course (start.course_deg = {scenario.start.course_deg:g}): the first segment would leave "
                    f"the bounds or enter a shape at once; change the course or move the start")
    return None


def refine(plan: Plan, *, n_waypoints: int | None = None, stages: tuple[str, ...] = STAGES,
           ipopt_options: dict | None = None, cold_start: bool = False, max_rounds: int = MAX_ROUNDS,
           margin: float | None = None, tolerances: Tolerances | None = None, time_limit: float = TIME_LIMIT_S,
           max_iterations: int | None = None, progress=None) -> Trajectory:
    """Refine a discrete plan into a verified, flyable trajectory.

    Parameters
    ----------
    plan : Plan
        A plan with a path and its ``problem`` (any planner: lattice, aco, aca).
    n_waypoints : int, optional
        N; default 40 in 2D, 60 in 3D, fewer when the vehicle's turn radius limit forces a longer spacing.
    stages : tuple of str
        Ordered subset of ``("resample", "smooth", "nlp")`` starting with ``"resample"``.
    ipopt_options : dict, optional
        IPOPT options over :data:`skyroute.refine.model.IPOPT_DEFAULTS` (e.g. ``max_iter``, ``tol``,
        ``print_level``).
    cold_start : bool
        Start the NLP from the straight start-goal line instead of the smoothed plan (benchmarks);
        the resample and smooth stages are then skipped, the discrete plan stays as the fallback.
    max_rounds : int
        Bound on NLP solves in the corridor loop (each re-linearises the separating planes).
    margin : float, optional
        Clearance (m) beyond the vehicle radius that pruning, smoothing and the NLP keep; default
        :func:`default_margin`.
    tolerances : Tolerances, optional
        Verification slack.
    time_limit : float, s
        Wall-time budget of the whole call, model build included; when it runs out the best verified
        stage so far is returned (a FALLBACK_* status whose message says so).
    max_iterations : int, optional
        IPOPT iterations allowed over the whole NLP stage (all rounds and starts). Unlike
        ``time_limit`` it is deterministic: the same call stops at the same iterate on any host. When
        it runs out, the best verified round or stage is returned as with the time limit.
    progress : callable, optional
        ``progress(stage, message)`` is called as the stages run (the CLI shows it).

    Returns
    -------
    Trajectory
        Expected failures are statuses (FALLBACK_*, INFEASIBLE, FAILED), never exceptions.

    Raises
    ------
    InfeasibleError
        The plan carries no path to refine (and ``cold_start`` is False).
    SolverError
        The plan has no ``problem`` attached, or a backend crashed.
    ValueError
        An option is out of range.
    """
    t_start = time.perf_counter()
    stages = _check_options(n_waypoints, stages, max_rounds, margin, time_limit, max_iterations)
    problem = getattr(plan, "problem", None)
    if problem is None:
        raise SolverError("the plan has no problem attached (scenario, world, cost); plan it with skyroute.plan()")
    has_path = len(plan.waypoints) >= 2
    if not has_path and not cold_start:
        raise InfeasibleError(f"the plan has no path to refine (status {plan.status.value}: {plan.message}); "
                              f"plan with a finer resolution, or pass cold_start=True")
    scenario = problem.scenario
    run = _Run(problem, default_margin(scenario) if margin is None else float(margin), tolerances or Tolerances(),
               Effort(t_start + float(time_limit), math.inf if max_iterations is None else int(max_iterations)), progress)
    if has_path:
        run.record("discrete", plan.waypoints, f"{plan.planner} plan")
    cost_before = run.records[0].cost if run.records else run.cost.evaluate(straight_line(scenario, 2))

    s_min = min_spacing(scenario)
    n = n_waypoints or DEFAULT_WAYPOINTS[scenario.dim]
    if s_min > 0:  # N - 1 segments of at least s_min must fit comfortably in the start-goal distance
        d_h = float(np.linalg.norm(scenario.goal_point[:2] - scenario.start_point[:2]))
        n = max(3, min(n, int(0.8 * d_h / s_min) + 1))
    start_path = straight_line(scenario, n) if cold_start else run.start_path(plan.waypoints, n, s_min, stages)

    ref_len = path_length(start_path)
    l_min = max(s_min, 0.01 * ref_len / (n - 1))
    nlp = _NlpOutcome()
    reason = precheck(scenario, l_min, run.tol)
    if reason is not None:
        nlp.infeasible, nlp.binding, nlp.message = True, reason, f"infeasible request: {reason}"
    elif "nlp" in stages:
        second = resample_uniform(plan.waypoints, n) if has_path and not cold_start else None
        nlp = run.nlp(start_path, second, n, l_min, max(3.0 * ref_len / (n - 1), 1.5 * l_min), ipopt_options,
                      max_rounds, cold_start)
    else:
        nlp.message = "the nlp stage was not requested"

    chosen, status, message = _choose(run.records, run.check, nlp.message, nlp.infeasible, nlp.binding,
                                      reason is not None)
    p = chosen.waypoints
    seg = np.diff(p, axis=0)
    report = SolveReport(
        status=status, message=message, backend={"nlp": "ipopt", "smooth": "osqp"}.get(chosen.name, "none"),
        iterations=nlp.iterations, solve_time_s=nlp.solve_time_s, wall_time_s=time.perf_counter() - t_start,
        rounds=nlp.rounds, cost_before=cost_before, cost_after=chosen.cost, violations=dict(chosen.cost.violations),
        min_clearance=chosen.verification.min_clearance, binding=nlp.binding if not status else None,
        stages=tuple(run.records), extra=nlp.extra,
    )
    kernels.flush()  # after the call, not beside it (see kernels.flush)
    return Trajectory(p, timestamps(p, scenario.vehicle.speed), course_deg(seg) if len(seg) else np.zeros(0),
                      climb_angles_deg(p), report, chosen.verification, chosen.name, plan)


@dataclass
class _NlpOutcome:
    """What the NLP stage hands to the choice of the returned stage and to the report."""

    message: str = ""
    binding: str | None = None
    infeasible: bool = False
    iterations: int = 0
    solve_time_s: float = 0.0
    rounds: int = 0
    extra: dict = field(default_factory=dict)


class _Run:
    """One ``refine`` call's context: the problem, margin, tolerances, effort left and the stage records."""

    def __init__(self, problem, margin: float, tol: Tolerances, effort: Effort, progress):
        self.scenario, self.world, self.cost = problem.scenario, problem.world, problem.cost
        self.margin, self.tol, self.effort, self.progress = margin, tol, effort, progress
        self.records: list[StageRecord] = []

    def record(self, name: str, path, message: str = "", t0: float | None = None) -> StageRecord:
        path = np.asarray(path, float)
        rec = StageRecord(name, path, self.cost.evaluate(path), message, 0.0 if t0 is None else time.perf_counter() - t0)
        self.records.append(rec)
        return rec

    def check(self, rec: StageRecord) -> StageRecord:
        """``rec`` verified (once; the record is replaced by its verified copy)."""
        if rec.verification is None:
            rec = replace(rec, verification=verify(self.scenario, rec.waypoints, self.world, self.tol))
            self.records[next(i for i, r in enumerate(self.records) if r.name == rec.name)] = rec
        return rec

    def start_path(self, waypoints: np.ndarray, n: int, s_min: float, stages: tuple[str, ...]) -> np.ndarray:
        """The NLP's start: the plan pruned, given its courses, resampled to ``n`` and smoothed (QP)."""
        world, cost, margin = self.world, self.cost, self.margin
        t0 = time.perf_counter()
        pruned = prune(waypoints, world, margin=2.0 * margin, cost=cost)
        if len(pruned) > n // 2:  # the cost-aware shortcuts kept too many corners for N waypoints
            pruned = prune(waypoints, world, margin=2.0 * margin)
        lead = max(s_min, path_length(pruned) / (n - 1))
        pruned = with_courses(pruned, world, lead=lead, margin=2.0 * margin)
        resampled = resample(pruned, n, min_spacing=s_min)
        if len(resampled) != n:  # more corners than N: N points evenly along the path (the NLP keeps N)
            resampled = resample_uniform(pruned, n)
        self.record("resample", resampled, f"pruned to {len(pruned)} vertices, {n} waypoints", t0)
        if "smooth" not in stages:
            return resampled
        from .smooth import smooth

        t0 = time.perf_counter()
        sm = smooth(self.scenario, resampled, margin=margin)
        if not sm.ok:
            return resampled
        rec = self.record("smooth", sm.waypoints, f"OSQP: {sm.status}, {sm.iterations} iterations", t0)
        # Smoothing is geometric: where the weights keep the plan away from shapes on purpose it can
        # raise the cost, and the NLP then starts in a worse basin than the resampled plan's.
        return sm.waypoints if rec.cost.total <= self.records[-2].cost.total else resampled

    def nlp(self, start_path: np.ndarray, second: np.ndarray | None, n: int, l_min: float, l_max: float,
            ipopt_options: dict | None, max_rounds: int, cold_start: bool) -> _NlpOutcome:
        """The corridor NLP from ``start_path`` (and from ``second`` when the first start ends above the
        plan's cost or unverified); records the ``nlp`` stage."""
        from .loop import optimise
        from .model import is_cached
        from .setup import FAINT_REGULARISER, REGULARISER, Setup

        scenario, world, cost, margin = self.scenario, self.world, self.cost, self.margin
        t0 = time.perf_counter()
        ref_len = path_length(start_path)
        # The corridor holds planes for pieces within reach of each segment: those the ramps see
        # (within `influence`) and those a segment can meet while its waypoints slide.
        ramps = cost.weights.obstacle > 0 or cost.weights.no_fly > 0
        reach = (cost.influence if ramps else 0.0) + REACH_SPACINGS * ref_len / (n - 1) + margin
        setup = Setup(scenario, cost, n, margin=margin, l_min=l_min, l_max=l_max, ref_length=ref_len,
                      ipopt_options=ipopt_options)
        _progress(self.progress, "nlp", "building the model" if not is_cached(setup.key) else "re-using the cached model")

        def run(path, what, polish=False, faint=False):
            _progress(self.progress, "nlp", f"from {what}")
            # The same model (the regulariser's weight is a parameter) with the regulariser faint.
            rounds_setup = setup.with_regulariser(FAINT_REGULARISER) if faint else setup
            try:
                return optimise(rounds_setup, world, path, reach=reach, max_rounds=max_rounds, effort=self.effort,
                                tolerances=self.tol, on_round=lambda r, msg: _progress(self.progress, "nlp", msg),
                                polish=polish)
            except RuntimeError as exc:  # CasADi/IPOPT crashed (not a normal IPOPT status)
                raise SolverError(f"IPOPT failed to run: {exc}") from exc

        first = self.records[0] if self.records else None
        plan_cost = first.cost.objective if first is not None and first.name == "discrete" else math.inf
        can_fade = REGULARISER[scenario.dim] > FAINT_REGULARISER  # 3D's regulariser is faint already
        out, scored, iterations, solve_time, rounds = _starts(run, cost, start_path, second, plan_cost, self.effort,
                                                              can_fade)
        extra = {"ipopt": out.stats, "return_status": out.return_status, "build_s": out.build_s,
                 "model_built": out.built, "round_log": out.history, "timed_out": out.timed_out,
                 "n_constraints": out.n_constraints, "n_variables": out.n_variables, "planes": out.planes,
                 "pinned": out.pinned,
                 "note": "raw IPOPT statistics, passed through unchanged; no stability guaranteed"}
        verification = out.verification if out.verification is not None else verify(scenario, out.waypoints, world, self.tol)
        if not out.verified and verification.ok:  # an unconverged iterate is not used even if it verifies
            verification = replace(verification, ok=False, failures=(*verification.failures, out.message))
        self.records.append(StageRecord("nlp", out.waypoints, scored, out.message,
                                        time.perf_counter() - t0, verification))
        # IPOPT's local infeasibility counts as evidence only from a warm start: from the straight line it
        # mostly means the start was poor (the same world often solves warm).
        return _NlpOutcome(out.message, out.binding, out.infeasible and not cold_start, iterations, solve_time,
                           rounds, extra)


def _starts(run, cost, start_path: np.ndarray, second: np.ndarray | None, plan_cost: float, effort: Effort,
            faint: bool = False):
    """The loop from ``start_path``; again from ``second``, then polished (to IPOPT's tolerance), then (with
    ``faint``) from the best result with the regulariser faint, while the result is unverified or above
    ``plan_cost``. Returns the best verified outcome (else the first), its cost breakdown, and the
    iterations, solve time (s) and rounds of all starts."""
    out = run(start_path, "the smoothed plan")
    best = [out, cost.evaluate(out.waypoints)]  # each outcome is scored once
    tally = [out.iterations, out.solve_time_s, out.rounds]

    def attempt(path, what: str, note: str, polish: bool = False, faint: bool = False):
        alt = run(path, what, polish, faint)
        tally[0], tally[1], tally[2] = tally[0] + alt.iterations, tally[1] + alt.solve_time_s, tally[2] + alt.rounds
        if not alt.verified:
            return
        scored = cost.evaluate(alt.waypoints)
        if not best[0].verified or scored.objective < best[1].objective:
            alt.message += f" ({note}; all starts took {tally[2]} rounds, {tally[0]} IPOPT iterations)"
            alt.build_s, alt.built = best[0].build_s, best[0].built
            best[:] = [alt, scored]

    if second is not None and not effort.exhausted() and (not out.verified or best[1].objective > plan_cost):
        # The NLP is local: pruning and smoothing can move its start out of the basin the plan's
        # weights chose (a route kept off the obstacles' ramps). A second start, the plan itself
        # resampled evenly, stays in that basin.
        attempt(second, "the plan resampled evenly (second start)", "second start: the plan resampled evenly")
    early = any(h["status"] == "Solved_To_Acceptable_Level" for h in best[0].history)
    if early and best[1].objective > plan_cost and not effort.exhausted():
        # Above the plan after IPOPT stopped at its acceptable level: from a saddle of the objective
        # (a straight plan) the early stop can land on the way down, above the plan. Once more from the
        # smoothed plan, the cold solve run to IPOPT's tolerance (see model.POLISH_OPTIONS).
        attempt(start_path, "the smoothed plan, run to IPOPT's tolerance",
                "run to IPOPT's tolerance after an acceptable-level stop above the plan's cost", polish=True)
    if faint and best[0].verified and best[1].objective > plan_cost and not effort.exhausted():
        # Verified but a hair above the plan: the spacing regulariser (setup.REGULARISER) pulls the spacing
        # even at a small cost in the true objective, which can decide the comparison with a nearly
        # straight plan (colony-suite world 9: 0.0255857 against 0.0255842). Once more from that result
        # with the regulariser faint.
        attempt(best[0].waypoints, "the best result, regulariser faint",
                "the best result solved again with the spacing regulariser faint", faint=True)
    return (*best, *tally)


def _choose(records: list[StageRecord], check, nlp_message: str, infeasible: bool, binding: str | None,
            request_infeasible: bool) -> tuple[StageRecord, RefineStatus, str]:
    """The NLP result if verified, else the verified earlier stage of least objective, else a failure.

    Earlier stages are verified here, best objective first, only until one passes.
    """
    last = records[-1]
    if last.name == "nlp" and last.verification is not None and last.verification.ok:
        # The NLP's verified result stands unless the discrete plan is cheaper under the same cost model and
        # verifies too (the NLP is local: from the smoothed start it can settle above the plan's basin).
        for rec in [r for r in records[:1] if r.name == "discrete"
                    and r.cost.objective < last.cost.objective - 1e-9 * max(1.0, abs(last.cost.objective))]:
            rec = check(rec)
            if rec.verification.ok:
                return rec, STAGE_FALLBACK[rec.name], (f"{nlp_message}; its weighted cost {last.cost.objective:.6g} is above "
                                                  f"the {rec.name} path's {rec.cost.objective:.6g}, which is returned instead")
        return last, RefineStatus.SUCCESS, nlp_message
    if not request_infeasible:  # an infeasible request: no stage can pass, so none is checked
        for rec in sorted((r for r in records if r.name != "nlp"), key=lambda r: (r.cost.objective, -records.index(r))):
            rec = check(rec)
            if rec.verification.ok:
                why = nlp_message or "the NLP did not run"
                return rec, STAGE_FALLBACK[rec.name], f"{why}; returning the verified {rec.name} path instead"
    last = check(records[-1])
    if infeasible:
        text = nlp_message if binding is None or binding in nlp_message else f"{nlp_message}; binding constraint: {binding}"
        return last, RefineStatus.INFEASIBLE, text
    failures = "; ".join(last.verification.failures)
    return last, RefineStatus.FAILED, (f"{nlp_message}; no stage produced a verified trajectory "
                                       f"(last: {last.name}: {failures})")


__all__ = ["refine", "precheck", "default_margin", "check_options"]
