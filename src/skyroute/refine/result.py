"""What :func:`~skyroute.refine.refine` returns: the status family, each stage's record, the report and the trajectory."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ..core.cost import CostBreakdown
from ..core.plan import Plan
from ..core.polyline import path_length
from ..core.status import ResultStatus, SolverStats, TimedPath
from ..encoding import to_jsonable
from .verify import Verification


class RefineStatus(ResultStatus):
    """Outcome of :func:`refine`. SUCCESS and FALLBACK_* carry a verified trajectory (``bool`` is True)."""

    SUCCESS = "SUCCESS"
    FALLBACK_SMOOTH = "FALLBACK_SMOOTH"
    FALLBACK_RESAMPLED = "FALLBACK_RESAMPLED"
    FALLBACK_DISCRETE = "FALLBACK_DISCRETE"
    INFEASIBLE = "INFEASIBLE"
    FAILED = "FAILED"


STAGE_FALLBACK = {"smooth": RefineStatus.FALLBACK_SMOOTH, "resample": RefineStatus.FALLBACK_RESAMPLED,
             "discrete": RefineStatus.FALLBACK_DISCRETE}


@dataclass(frozen=True)
class StageRecord:
    """One stage's path: name, waypoints (m), cost, message, time (s) and its verification.

    Earlier stages are verified only when needed (the NLP result did not verify and a fallback is
    chosen); ``verification`` is None for a stage that was never checked.
    """

    name: str
    waypoints: np.ndarray
    cost: CostBreakdown
    message: str = ""
    time_s: float = 0.0
    verification: Verification | None = None

    def to_dict(self) -> dict:
        v = self.verification
        return {"stage": self.name, "verified": None if v is None else v.ok, "length": path_length(self.waypoints),
                "objective": self.cost.objective, "failures": [] if v is None else list(v.failures),
                "message": self.message, "time_s": self.time_s}


@dataclass(frozen=True)
class SolveReport:
    """How refinement went.

    Attributes
    ----------
    status : RefineStatus
    message : str
        Why this status: the stage used, the NLP's outcome, the binding constraint when infeasible.
    backend : str
        Backend of the stage the waypoints come from (``ipopt``, ``osqp``, ``none``).
    iterations : int
        IPOPT iterations over all rounds (0 when the NLP did not run).
    solve_time_s : float
        IPOPT wall time over all rounds (s).
    wall_time_s : float
        Whole ``refine`` call (s), building included.
    rounds : int
        NLP solves (each re-linearises the FCL cuts).
    cost_before, cost_after : CostBreakdown
        The plan's and the trajectory's cost under the plan's CostModel, per term.
    violations : dict
        ``cost_after.violations``.
    min_clearance : float
        From the trajectory's verification (m).
    binding : str or None
        The binding constraint when INFEASIBLE (or when the NLP failed).
    stages : tuple of StageRecord
    extra : dict
        Raw IPOPT statistics and model sizes; passed through unchanged, **no stability guaranteed**.
    """

    status: RefineStatus
    message: str
    backend: str
    iterations: int
    solve_time_s: float
    wall_time_s: float
    rounds: int
    cost_before: CostBreakdown
    cost_after: CostBreakdown
    violations: dict
    min_clearance: float
    binding: str | None = None
    stages: tuple[StageRecord, ...] = ()
    extra: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Trajectory(TimedPath):
    """A refined path with its timing and the report of how it was made.

    Attributes
    ----------
    waypoints : (N, dim) float array, m (ENU)
    times : (N,) float array, s from the start, flown at constant airspeed ``vehicle.speed`` (a verified
        trajectory keeps every climb within ``vehicle.max_climb_rate`` at that speed); ``flight_time_s`` is the last
    courses_deg : (N-1,) float array, course of each segment (deg clockwise from north)
    climb_deg : (N-1,) float array, flight-path angle of each segment (deg, up positive; 0 in 2D)
    report : SolveReport
    verification : Verification of ``waypoints``
    stage : str, the stage the waypoints come from (``nlp``, ``smooth``, ``resample``, ``discrete``)
    plan : the Plan refined
    """

    waypoints: np.ndarray
    times: np.ndarray
    courses_deg: np.ndarray
    climb_deg: np.ndarray
    report: SolveReport
    verification: Verification
    stage: str
    plan: Plan = field(repr=False, compare=False, default=None)

    def __post_init__(self) -> None:
        # The one guard behind every status refine can give: a usable status needs a verified path.
        if self.report.status and not self.verification.ok:
            first = self.verification.failures[0] if self.verification.failures else "verification failed"
            object.__setattr__(self, "report", replace(self.report, status=RefineStatus.FAILED,
                                                       message=f"{self.report.message}; unverified: {first}"))

    @property
    def status(self) -> RefineStatus:
        return self.report.status

    @property
    def stats(self) -> SolverStats:
        """Backend, model build and verification time (setup, s), IPOPT time (s), IPOPT iterations, raw extras."""
        r = self.report
        return SolverStats(r.backend, max(0.0, float(r.wall_time_s - r.solve_time_s)), float(r.solve_time_s),
                           int(r.iterations), r.extra)

    def to_dict(self) -> dict:
        """``trajectory.json`` (DESIGN.md "Results on disk"): the plan's fields, then the refined ones."""
        d = self.plan.to_dict() if self.plan is not None else {}
        r = self.report
        d.update({
            "plan_status": d.get("status"),
            "status": r.status.value,
            "message": r.message,
            "waypoints": self.waypoints.tolist(),
            "length": self.length,
            "cost": r.cost_after.to_dict(),
            "cost_before": r.cost_before.to_dict(),
            "times": self.times.tolist(),
            "flight_time_s": self.flight_time_s,
            "courses_deg": self.courses_deg.tolist(),
            "climb_deg": self.climb_deg.tolist(),
            "solve": {"status": r.status.value, "stage": self.stage, "backend": r.backend, "iterations": r.iterations,
                      "time": r.solve_time_s, "wall_time_s": r.wall_time_s, "rounds": r.rounds,
                      "binding": r.binding, "message": r.message},
            "verification": self.verification.to_dict(),
            "stages": [s.to_dict() for s in r.stages],
        })
        return to_jsonable(d)


def timestamps(path: np.ndarray, speed: float) -> np.ndarray:
    """Time (s) at each waypoint of ``path`` (N, dim) m flown at constant airspeed ``speed`` (m/s)."""
    seg = np.diff(np.asarray(path, float), axis=0)
    return np.r_[0.0, np.cumsum(np.linalg.norm(seg, axis=1))] / float(speed)
