"""The vehicle as data: size, speed, turn/climb/dive limits, flight envelope, altitude band, range."""

from __future__ import annotations

import math
from typing import Annotated, Literal

from pydantic import Field, model_validator

from .fields import FrozenModel as _Model
from .fields import NonNegFloat, PositiveFloat


class AltitudeBand(_Model):
    """Altitude limits (m, AGL over terrain, else above z = 0) and the cruise altitude."""

    min: NonNegFloat = 0.0
    max: PositiveFloat = 2000.0
    cruise: NonNegFloat = 200.0

    @model_validator(mode="after")
    def _check(self):
        if not self.min < self.max:
            raise ValueError(f"min ({self.min}) must be below max ({self.max})")
        if not self.min <= self.cruise <= self.max:
            raise ValueError(f"cruise ({self.cruise}) must lie within [min, max] = [{self.min}, {self.max}]")
        return self


GRAVITY = 9.80665
"""Standard gravity (m/s^2), for the coordinated-turn radius ``v^2 / (g tan(bank))``."""


class Vehicle(_Model):
    """Vehicle: ``kind`` (fixed_wing | multirotor, for export), collision ``radius`` (m), ``speed`` (m/s),
    turn/climb/dive limits (deg), altitude band, range (m).

    ``max_bank_deg`` (optional, in (0, 90)) and ``max_climb_rate`` (optional, m/s) are the flight
    envelope behind the geometric limits: a coordinated turn at ``speed`` and bank ``phi`` has radius
    ``speed^2 / (g tan(phi))``, and climbing at ``speed`` along angle ``gamma`` rises ``speed sin(gamma)``
    m/s. :attr:`turn_radius_limit` and :attr:`climb_limit_deg` combine them with the geometric ones.
    """

    kind: Literal["fixed_wing", "multirotor"] = "fixed_wing"
    radius: NonNegFloat = 0.0
    speed: PositiveFloat = 35.0
    max_turn_deg: Annotated[float, Field(gt=0, le=180, allow_inf_nan=False)] = 45.0
    min_turn_radius: NonNegFloat = 0.0
    max_climb_deg: Annotated[float, Field(ge=0, le=90, allow_inf_nan=False)] = 45.0
    max_dive_deg: Annotated[float, Field(ge=0, le=90, allow_inf_nan=False)] = 45.0
    max_bank_deg: Annotated[float, Field(gt=0, lt=90, allow_inf_nan=False)] | None = None
    max_climb_rate: PositiveFloat | None = None
    altitude: AltitudeBand | None = None
    max_range: PositiveFloat | None = None

    @property
    def turn_radius_limit(self) -> float:
        """Smallest admissible turn radius (m): ``max(min_turn_radius, speed^2 / (g tan(max_bank_deg)))``."""
        if self.max_bank_deg is None:
            return self.min_turn_radius
        return max(self.min_turn_radius, self.speed**2 / (GRAVITY * math.tan(math.radians(self.max_bank_deg))))

    @property
    def climb_limit_deg(self) -> float:
        """Steepest admissible climb (deg): ``max_climb_deg``, and ``asin(max_climb_rate / speed)`` with a rate limit."""
        if self.max_climb_rate is None or self.max_climb_rate >= self.speed:
            return self.max_climb_deg
        return min(self.max_climb_deg, math.degrees(math.asin(self.max_climb_rate / self.speed)))
