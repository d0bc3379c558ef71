"""The one status vocabulary of every result (Plan, Trajectory, Simulation, Flight) and its rules.

Each result's status is a :class:`ResultStatus`: a string enum whose truth value says whether the
result carries a path that may be used, by one rule for all of them (as OMPL's ``PlannerStatus``: an
exact or approximate solution is truthy). :func:`honest` is the other rule: a result whose path breaks
a hard limit (collision, no-fly, turn, climb, altitude, attack, start course, range) is never SUCCESS, it is
APPROXIMATE with the broken limits named.
"""

from __future__ import annotations

import enum
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from .polyline import path_length

# Statuses whose result carries a usable path (verified, for refinement's fallbacks).
USABLE: frozenset[str] = frozenset({"SUCCESS", "APPROXIMATE", "FALLBACK_SMOOTH", "FALLBACK_RESAMPLED",
                                    "FALLBACK_DISCRETE"})
# A violation (rad or m, as CostModel reports them) at or below this is rounding, not a broken limit.
VIOLATION_TOL = 1e-9


def is_usable(status: str | None) -> bool:
    """Whether a status (an enum member or its string, e.g. a results row's) carries a usable path."""
    return status is not None and str(status) in USABLE


class ResultStatus(enum.StrEnum):
    """Base of the status enums; ``bool(status)`` is :func:`is_usable`."""

    def __bool__(self) -> bool:
        return self.value in USABLE


class TimedPath:
    """What every result with a timed path has (``waypoints`` (N, dim) m, ``times`` (N,) s, ``status``):
    its truth value, length and flight time. Mixed into Trajectory, Simulation and Flight."""

    def __bool__(self) -> bool:
        return bool(self.status)

    @property
    def length(self) -> float:
        """Path length (m)."""
        return path_length(self.waypoints)

    @property
    def flight_time_s(self) -> float:
        """Time (s) from the first waypoint to the last."""
        return float(self.times[-1]) if len(self.times) else 0.0


def violated(violations: Mapping[str, float], tol: float = VIOLATION_TOL) -> dict[str, float]:
    """The violations above ``tol``, in their given order."""
    return {k: float(v) for k, v in violations.items() if v > tol}


def describe_violations(violations: Mapping[str, float], tol: float = VIOLATION_TOL) -> str:
    """``"violates turn (0.0123), climb (0.4)"``, or "" when no limit is broken."""
    bad = violated(violations, tol)
    return "violates " + ", ".join(f"{k} ({v:.3g})" for k, v in bad.items()) if bad else ""


def honest(status: ResultStatus, violations: Mapping[str, float] | None, message: str = "",
           *, approximate: ResultStatus | None = None) -> tuple[ResultStatus, str]:
    """``(status, message)`` with a SUCCESS that breaks a limit turned into APPROXIMATE, the limits named.

    ``approximate`` is the member to use (default ``type(status).APPROXIMATE``); other statuses and
    results without violations pass unchanged.
    """
    if status.value != "SUCCESS" or not violations:
        return status, message
    note = describe_violations(violations)
    if not note:
        return status, message
    demoted = approximate if approximate is not None else type(status)("APPROXIMATE")
    return demoted, f"{message}; {note}" if message else note


@dataclass(frozen=True)
class SolverStats:
    """How a result was computed, in the same words for every result type.

    Attributes
    ----------
    solver : what computed it (planner name, refinement backend, local planner, flight strategy)
    setup_s : time spent building before solving (s; 0 when not measured apart)
    solve_s : time spent solving (s)
    iterations : iterations (colony iterations, IPOPT iterations, control steps, ...)
    extra : solver-specific figures, passed through unchanged (no stability guaranteed)
    """

    solver: str
    setup_s: float = 0.0
    solve_s: float = 0.0
    iterations: int = 0
    extra: Mapping[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {"solver": self.solver, "setup_s": self.setup_s, "solve_s": self.solve_s,
                "iterations": self.iterations, "extra": dict(self.extra)}
