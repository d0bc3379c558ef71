"""Parameters and options as data: declared constraints, one message format, tunable ranges.

The global planners, the local planners and the ``Sensor`` declare ``PARAMS``: a mapping from
``__init__`` keyword to a ``Param`` (its constraint, default and, for tunables, the range a study should
sweep). Functions with options (``fly``, ``refine_best``, ...) check them with :func:`check_option`.
Every failure is phrased the same way, naming the parameter, the caller and the accepted values:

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
    finite: bool = False  # reject infinities even where a bound is open

    def accepts(self, value: Any) -> bool:
        if value is None:
            return self.allow_none
        if isinstance(value, bool):
            return False
        if self.kind is int:
            if not isinstance(value, numbers.Integral):
                return False
        elif not isinstance(value, numbers.Real) or math.isnan(value) or (self.finite and math.isinf(value)):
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
class OfType:
    """Any value of one type (not ``bool`` for numbers), e.g. ``str`` choices validated by their owner."""

    kind: type

    def accepts(self, value: Any) -> bool:
        return isinstance(value, self.kind) and not isinstance(value, bool)

    def describe(self) -> str:
        return f"a{'n' if self.kind is int else ''} {self.kind.__name__}"


Constraint = Interval | Options | Boolean | InstanceOf | TimeIntervals | OfType


class Param:
    """A declared parameter: its constraint, default, the (low, high) range studies sweep, and a doc.

    ``Param(constraint, default=..., search=..., doc=...)``, or the shorthand of the global planners
    ``Param(kind, low, high, default, closed="both", doc=...)``: a finite int or float interval (its
    ends included as ``closed`` says), or any value of ``kind`` for other types.
    """

    __slots__ = ("constraint", "default", "search", "doc")

    def __init__(self, constraint: Constraint | type, low: float | None = None, high: float | None = None,
                 default: Any = None, *, closed: str = "both", search: tuple[float, float] | None = None,
                 doc: str = ""):
        if isinstance(constraint, type):
            kind = constraint
            constraint = Interval(kind, low, high, closed, finite=True) if kind in (int, float) else OfType(kind)
        self.constraint, self.default, self.search, self.doc = constraint, default, search, doc

    @property
    def kind(self) -> type | None:
        """The value's type for intervals and plain types (what a command line converts text to)."""
        return getattr(self.constraint, "kind", None)

    @property
    def low(self) -> float | None:
        return getattr(self.constraint, "low", None)

    @property
    def high(self) -> float | None:
        return getattr(self.constraint, "high", None)

    def check(self, owner: str, name: str, value: Any) -> None:
        """Raise the one-format ``ValueError`` unless ``value`` satisfies the constraint."""
        check_option(owner, name, value, self.constraint)

    def __repr__(self) -> str:
        return f"Param({self.constraint!r}, default={self.default!r})"


def check_option(owner: str, name: str, value: Any, constraint: Constraint) -> Any:
    """``value`` if it satisfies ``constraint``, else the one-format ``ValueError`` naming ``name`` of ``owner``."""
    if not constraint.accepts(value):
        raise ValueError(f"The {name!r} parameter of {owner} must be {constraint.describe()}. Got {value!r} instead.")
    return value


def _fmt(x: float) -> str:
    return str(int(x)) if float(x).is_integer() else repr(float(x))


class Parametrized:
    """Mixin: ``get_params``, ``tunables``, ``__repr__`` and validation from the class's ``PARAMS``."""

    PARAMS: ClassVar[dict[str, Param]] = {}

    def _validate_params(self) -> None:
        for name, spec in self.PARAMS.items():
            spec.check(type(self).__name__, name, getattr(self, name))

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
