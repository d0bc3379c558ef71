"""Checks of user-given numbers and options, shared by every layer (it imports only ``errors``).

Each check returns the value in its canonical type or raises :class:`~skyroute.errors.ScenarioError`
naming the field, what it must be and what it got.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .errors import ScenarioError


def number(value: Any, name: str, *, low: float | None = None, open_low: bool = False,
           source: str | None = None) -> float:
    """A finite real number ``>= low`` (``> low`` with ``open_low``), as float."""
    ok = isinstance(value, int | float | np.integer | np.floating) and not isinstance(value, bool)
    ok = ok and math.isfinite(float(value))
    if ok and low is not None:
        ok = float(value) > low if open_low else float(value) >= low
    if not ok:
        bound = "" if low is None else f" {'>' if open_low else '>='} {low:g}"
        raise ScenarioError(f"must be a finite number{bound}, got {value!r}", field=name, source=source)
    return float(value)


def integer(value: Any, name: str, *, low: int | None = None, high: int | None = None,
            source: str | None = None) -> int:
    """An integer in ``[low, high]`` (bools are not integers here), as int."""
    ok = isinstance(value, int | np.integer) and not isinstance(value, bool)
    if not ok or (low is not None and value < low) or (high is not None and value > high):
        bound = "" if low is None else f" >= {low}"
        bound += "" if high is None else f"{' and' if bound else ''} <= {high}"
        raise ScenarioError(f"must be an integer{bound}, got {value!r}", field=name, source=source)
    return int(value)


def one_of(value: Any, name: str, choices, *, source: str | None = None) -> Any:
    """``value`` if it is one of ``choices``."""
    if value not in choices:
        raise ScenarioError(f"must be one of {list(choices)}, got {value!r}", field=name, source=source)
    return value
