"""Hyperparameters as data: declared constraints, one message format, tunable ranges.

Every local planner and the ``Sensor`` declare ``PARAMS``: a mapping from ``__init__`` keyword to a
``Param`` (its constraint and, for tunables, the range a study should sweep). ``__init__`` stores the
keywords and calls ``_validate_params()``, which phrases every failure the same way:

    The 'eta' parameter of PotentialField must be a float in the range (0, inf). Got -1 instead.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import Any, ClassVar


@dataclass(frozen=True)
class Interval:
    """A real (``kind=float``) or integer (``kind=int``) interval; ``None`` bounds are infinite."""

    kind: type
    low: float | None = None
    high: float | None = None
    closed: str = "neither"  # "neither" | "left" | "right" | "both"
    allow_none: bool = False

    def accepts(self, value: Any) -> bool:
        if value is None:
            return self.allow_none
        if isinstance(value, bool):
            return False
        if self.kind is int:
            if not isinstance(value, numbers.Integral):
                return False
        elif not isinstance(value, numbers.Real) or math.isnan(value):
            return False
        lo_ok = self.low is None or (value >= self.low if self.closed in ("left", "both") else value > self.low)
        hi_ok = self.high is None or (value <= self.high if self.closed in ("right", "both") else value < self.high)
        return lo_ok and hi_ok

    def describe(self) -> str:
        left = "[" if self.closed in ("left", "both") and self.low is not None else "("
        right = "]" if self.closed in ("right", "both") and self.high is not None else ")"
        lo = "-inf" if self.low is None else _fmt(self.low)
        hi = "inf" if self.high is None else _fmt(self.high)
        text = f"{'an int' if self.kind is int else 'a float'} in the range {left}{lo}, {hi}{right}"
        return text + (" or None" if self.allow_none else "")


@dataclass(frozen=True)
class Options:
    """One of a fixed set of values (strings, or None when listed)."""

    values: tuple

    def accepts(self, value: Any) -> bool:
        return any(value is v or (v is not None and value == v) for v in self.values)

    def describe(self) -> str:
        shown = ", ".join(repr(v) for v in self.values)
        return f"one of {{{shown}}}"


@dataclass(frozen=True)
class Boolean:
    def accepts(self, value: Any) -> bool:
        return isinstance(value, bool)

    def describe(self) -> str:
        return "a bool"


@dataclass(frozen=True)
class InstanceOf:
    """An instance of ``cls`` (used for nested planners), or None when ``allow_none``."""

    cls: type
    allow_none: bool = False

    def accepts(self, value: Any) -> bool:
        return isinstance(value, self.cls) or (self.allow_none and value is None)

    def describe(self) -> str:
        return f"an instance of {self.cls.__name__}" + (" or None" if self.allow_none else "")


@dataclass(frozen=True)
class TimeIntervals:
    """A tuple of ``(start_s, end_s)`` pairs of finite floats with ``0 <= start_s < end_s``."""

    def accepts(self, value: Any) -> bool:
        try:
            return isinstance(value, tuple) and all(
                len(p) == 2 and math.isfinite(p[0]) and math.isfinite(p[1]) and 0 <= p[0] < p[1] for p in value
            )
        except TypeError:
            return False

    def describe(self) -> str:
        return "a sequence of (start_s, end_s) pairs with 0 <= start_s < end_s"

    @staticmethod
    def normalise(value: Any) -> Any:
        """Pairs as a tuple of float tuples; anything unconvertible is returned as is, for the error message."""
        try:
            return tuple((float(a), float(b)) for a, b in value)
        except (TypeError, ValueError):
            return value


@dataclass(frozen=True)
class Param:
    """A hyperparameter: its constraint and, if tunable, the (low, high) range studies sweep."""

    constraint: Interval | Options | Boolean | InstanceOf | TimeIntervals
    search: tuple[float, float] | None = None
    doc: str = ""


def _fmt(x: float) -> str:
    return str(int(x)) if float(x).is_integer() else repr(float(x))


class Parametrized:
    """Mixin: ``get_params``, ``tunables``, ``__repr__`` and validation from the class's ``PARAMS``."""

    PARAMS: ClassVar[dict[str, Param]] = {}

    def _validate_params(self) -> None:
        for name, spec in self.PARAMS.items():
            value = getattr(self, name)
            if not spec.constraint.accepts(value):
                raise ValueError(
                    f"The {name!r} parameter of {type(self).__name__} must be {spec.constraint.describe()}. "
                    f"Got {value!r} instead."
                )

    def get_params(self, deep: bool = True) -> dict[str, Any]:
        """The hyperparameters as ``{name: value}``; with ``deep``, nested ones as ``outer__inner``."""
        out: dict[str, Any] = {}
        for name in self.PARAMS:
            value = getattr(self, name)
            out[name] = value
            if deep and isinstance(value, Parametrized):
                out.update({f"{name}__{k}": v for k, v in value.get_params(deep=True).items()})
        return out

    @classmethod
    def tunables(cls) -> dict[str, tuple[float, float]]:
        """``{name: (low, high)}`` for the parameters a study may sweep (nested with ``outer__inner``)."""
        out: dict[str, tuple[float, float]] = {}
        for name, spec in cls.PARAMS.items():
            if spec.search is not None:
                out[name] = spec.search
            if isinstance(spec.constraint, InstanceOf) and issubclass(spec.constraint.cls, Parametrized):
                out.update({f"{name}__{k}": v for k, v in spec.constraint.cls.tunables().items()})
        return out

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={getattr(self, k)!r}" for k in self.PARAMS)
        return f"{type(self).__name__}({args})"


def jsonable_params(obj: Parametrized) -> dict[str, Any]:
    """Shallow parameters with nested planners as their own dicts (for ``simulation.json``)."""
    out: dict[str, Any] = {}
    for name in obj.PARAMS:
        value = getattr(obj, name)
        if isinstance(value, Parametrized):
            out[name] = {"type": type(value).__name__, **jsonable_params(value)}
        elif isinstance(value, tuple):
            out[name] = [list(v) if isinstance(v, tuple) else v for v in value]
        elif isinstance(value, float) and not math.isfinite(value):
            out[name] = None
        else:
            out[name] = value
    return out
