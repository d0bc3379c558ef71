"""Results of planning: statuses, stopping conditions and the frozen ``Plan``."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from ..encoding import to_jsonable
from ..errors import SkyrouteError
from .params import Interval, check_option
from .polyline import path_length
from .status import ResultStatus, SolverStats, honest

if TYPE_CHECKING:
    from .terms import CostBreakdown


class Status(ResultStatus):
    """Outcome of a planner or a simulation. Only SUCCESS and APPROXIMATE carry a usable path (``bool(status)``).

    APPROXIMATE: a path that breaks a hard limit (named in the message; see ``core.status.honest``).
    """

    SUCCESS = "SUCCESS"
    APPROXIMATE = "APPROXIMATE"
    NO_PATH = "NO_PATH"
    TIMEOUT = "TIMEOUT"
    LOCAL_MINIMUM = "LOCAL_MINIMUM"
    INFEASIBLE = "INFEASIBLE"
    COLLISION = "COLLISION"


class PlanningFailed(SkyrouteError):
    """Raised by ``Plan.raise_for_status()`` for callers who prefer exceptions to statuses."""


@dataclass(frozen=True)
class Termination:
    """When a loop must stop: any of max iterations, iterations without improvement, wall time (s).

    Every planner loop consults ``done(iteration, stall)``; there is no unbounded loop.
    """

    max_iterations: int | None = 100
    stall_iterations: int | None = None
    time_limit_s: float | None = None
    _t0: list = field(default_factory=lambda: [time.perf_counter()], repr=False, compare=False)

    def __post_init__(self) -> None:
        for name in ("max_iterations", "stall_iterations"):
            v = getattr(self, name)
            check_option("Termination", name, v, Interval(int, 0, None, "left", allow_none=True))
        check_option("Termination", "time_limit_s", self.time_limit_s, Interval(float, 0, None, "left", allow_none=True, finite=True))

    def restart(self) -> Termination:
        """A copy whose clock starts now."""
        return Termination(self.max_iterations, self.stall_iterations, self.time_limit_s)

    def elapsed(self) -> float:
        return time.perf_counter() - self._t0[0]

    def done(self, iteration: int, stall: int = 0) -> bool:
        if self.max_iterations is not None and iteration >= self.max_iterations:
            return True
        if self.stall_iterations is not None and stall >= self.stall_iterations:
            return True
        return self.time_limit_s is not None and self.elapsed() >= self.time_limit_s

    def timed_out(self) -> bool:
        return self.time_limit_s is not None and self.elapsed() >= self.time_limit_s


@dataclass(frozen=True)
class Plan:
    """A planner's result.

    Attributes
    ----------
    status : Status
    waypoints : (n, dim) float array (m, ENU); empty (0, dim) when there is no path.
    cost : CostBreakdown or None
    planner : registry name of the planner
    seed : the seed used (None for deterministic planners)
    history_best, history_mean : best and mean cost per iteration (empty for non-iterative planners)
    iterations : iterations run
    iterations_to_converge : first iteration whose best is within 1% of the final best
    wall_time_s : planning time (s), lattice construction excluded
    message : human-readable detail of the status
    extra : planner-specific statistics (no stability guaranteed)
    alternatives : other distinct routes the planner found, (m, dim) waypoint arrays, cheapest first
        (the colonies' best few walks that differ from the plan and from each other; empty for
        ``LatticeSearch``). ``skyroute.refine.multi.refine_best`` refines them beside the plan.
    """

    status: Status
    waypoints: np.ndarray
    cost: CostBreakdown | None
    planner: str
    scenario_name: str = ""
    seed: int | None = None
    history_best: np.ndarray = field(default_factory=lambda: np.zeros(0))
    history_mean: np.ndarray = field(default_factory=lambda: np.zeros(0))
    iterations: int = 0
    iterations_to_converge: int | None = None
    wall_time_s: float = 0.0
    message: str = ""
    extra: dict[str, Any] = field(default_factory=dict)
    alternatives: tuple = ()
    problem: Any = field(default=None, repr=False, compare=False)

    def __post_init__(self) -> None:
        # Honest statuses in one place for every planner: a path that breaks a limit is APPROXIMATE.
        if self.cost is not None:
            status, message = honest(self.status, self.cost.violations, self.message)
            object.__setattr__(self, "status", status)
            object.__setattr__(self, "message", message)

    def __bool__(self) -> bool:
        return bool(self.status) and len(self.waypoints) > 1

    @property
    def stats(self) -> SolverStats:
        """Planner, search time (s; the lattice build is not in it), iterations and ``extra``."""
        return SolverStats(self.planner, 0.0, float(self.wall_time_s), int(self.iterations), self.extra)

    @property
    def length(self) -> float:
        """Path length (m)."""
        if len(self.waypoints) < 2:
            return 0.0
        return path_length(self.waypoints)

    @property
    def inflection_points(self) -> int:
        """Interior waypoints where the heading changes by more than 1 degree."""
        return count_inflections(self.waypoints)

    def raise_for_status(self) -> Plan:
        if not self:
            raise PlanningFailed(f"{self.planner} on {self.scenario_name!r}: {self.status.value}: {self.message}")
        return self

    def to_dict(self) -> dict:
        """The ``plan.json`` schema of DESIGN.md (non-finite numbers, e.g. an iteration where no ant arrived, as null)."""
        return to_jsonable({
            "scenario": self.scenario_name,
            "planner": self.planner,
            "seed": self.seed,
            "status": self.status.value,
            "message": self.message,
            "waypoints": np.asarray(self.waypoints).tolist(),
            "length": self.length,
            "inflection_points": self.inflection_points,
            "cost": self.cost.to_dict() if self.cost is not None else None,
            "history": {"best": np.asarray(self.history_best).tolist(), "mean": np.asarray(self.history_mean).tolist()},
            "iterations": self.iterations,
            "iterations_to_converge": self.iterations_to_converge,
            "wall_time_s": self.wall_time_s,
            "extra": self.extra,
            "alternatives": [np.asarray(a).tolist() for a in self.alternatives],
        })


def count_inflections(waypoints: np.ndarray, threshold_deg: float = 1.0) -> int:
    """Number of interior waypoints whose heading change exceeds ``threshold_deg``."""
    p = np.asarray(waypoints, float)
    if len(p) < 3:
        return 0
    seg = np.diff(p, axis=0)
    seg = seg[np.linalg.norm(seg, axis=1) > 1e-12]
    if len(seg) < 2:
        return 0
    a, b = seg[:-1], seg[1:]
    cos = np.einsum("ij,ij->i", a, b) / (np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1))
    return int(np.count_nonzero(np.degrees(np.arccos(np.clip(cos, -1, 1))) > threshold_deg))


def iterations_to_converge(history_best: np.ndarray, tol: float = 0.01) -> int | None:
    """First iteration (1-based) whose best cost is within ``tol`` (relative) of the final best."""
    h = np.asarray(history_best, float)
    finite = np.isfinite(h)
    if not finite.any():
        return None
    final = h[finite][-1]
    ok = np.flatnonzero(finite & (h <= final + tol * abs(final)))
    return int(ok[0]) + 1
