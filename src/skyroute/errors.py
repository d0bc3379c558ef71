"""The library's typed exceptions.

Expected outcomes of planning (no path, timeout, local minimum) are statuses on results, never
exceptions; these are raised for misuse and bad input only, always with a message naming the
offending field and the fix.
"""

from __future__ import annotations


class SkyrouteError(Exception):
    """Base class of every error skyroute raises on purpose."""


class ScenarioError(SkyrouteError, ValueError):
    """A scenario (file or object) is malformed or describes an impossible task.

    ``field`` is the dotted path of the offending entry (e.g. ``obstacles[2].radius``) when known.
    """

    def __init__(self, message: str, *, field: str | None = None, source: str | None = None):
        self.field = field
        self.source = source
        prefix = f"{source}: " if source else ""
        where = f"{field}: " if field else ""
        super().__init__(f"{prefix}{where}{message}")


class InfeasibleError(SkyrouteError):
    """The requested limits cannot be met (e.g. an attack course the turn limit cannot reach)."""


class InconsistentJudgmentsError(SkyrouteError, ValueError):
    """AHP judgments whose consistency ratio is at or above the threshold."""

    def __init__(self, message: str, *, cr: float | None = None, worst: list | None = None):
        self.cr = cr
        self.worst = worst or []
        super().__init__(message)


class SolverError(SkyrouteError):
    """A numerical backend failed in a way that is not a normal status (e.g. it crashed)."""


class BackendUnavailableError(SkyrouteError, ImportError):
    """An optional backend is not installed; the message names the pip extra to install."""


__all__ = [
    "SkyrouteError",
    "ScenarioError",
    "InfeasibleError",
    "InconsistentJudgmentsError",
    "SolverError",
    "BackendUnavailableError",
]
