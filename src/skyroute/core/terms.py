"""The seven cost terms, their weights, their normalisation and one path's per-term breakdown.

The order ``length, turn, altitude, threat, obstacle, no_fly, attack`` is used everywhere (arrays,
tables, files), so a weight vector and a term vector always line up.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING

import numpy as np

from ..errors import ScenarioError

if TYPE_CHECKING:
    from .scenario import Scenario

TERMS: tuple[str, ...] = ("length", "turn", "altitude", "threat", "obstacle", "no_fly", "attack")


@dataclass(frozen=True)
class Weights:
    """Seven non-negative weights summing to 1, one per cost term.

    Given weights are normalised to sum 1; zeros are allowed (``Weights(length=1)`` is length only).
    With no argument at all every term weighs 1/7.
    """

    length: float = 0.0
    turn: float = 0.0
    altitude: float = 0.0
    threat: float = 0.0
    obstacle: float = 0.0
    no_fly: float = 0.0
    attack: float = 0.0

    def __post_init__(self) -> None:
        values = [getattr(self, t) for t in TERMS]
        for t, v in zip(TERMS, values, strict=True):
            if not isinstance(v, int | float | np.floating | np.integer) or not math.isfinite(v) or v < 0:
                raise ScenarioError(f"must be a finite number >= 0, got {v!r}", field=f"weights.{t}")
        total = float(sum(values))
        if total == 0.0:
            values = [1.0 / len(TERMS)] * len(TERMS)
            total = 1.0
        for t, v in zip(TERMS, values, strict=True):
            object.__setattr__(self, t, float(v) / total)

    @classmethod
    def from_array(cls, values) -> Weights:
        """Weights from a length-7 sequence in ``TERMS`` order."""
        arr = np.asarray(values, dtype=float).ravel()
        if arr.shape != (len(TERMS),):
            raise ScenarioError(f"need {len(TERMS)} weights in order {TERMS}, got shape {arr.shape}", field="weights")
        return cls(**dict(zip(TERMS, arr.tolist(), strict=True)))

    @classmethod
    def from_dict(cls, mapping: dict[str, float]) -> Weights:
        unknown = set(mapping) - set(TERMS)
        if unknown:
            raise ScenarioError(f"unknown term(s) {sorted(unknown)}; terms are {list(TERMS)}", field="weights")
        return cls(**{k: float(v) for k, v in mapping.items()})

    @classmethod
    def paper_default(cls) -> Weights:
        """AHP weights of the ranking Paper A states: {length, turn, obstacle, no_fly} > altitude > {threat, attack}.

        This is skyroute's reconstruction (Paper A's Table 4 is not available): the principal
        eigenvector of the judgment matrix built from match scores 0.5 within a group, 0.7 between the
        first group and altitude, 0.8 between the first and last group, 0.6 between altitude and the
        last group, converted by a_ij = s_ij / s_ji (formulas.md §1.5). ``tests`` recompute it with
        the AHP solver.
        """
        return cls(**PAPER_DEFAULT)

    def as_array(self) -> np.ndarray:
        return np.array([getattr(self, t) for t in TERMS], dtype=float)

    def as_dict(self) -> dict[str, float]:
        return {t: getattr(self, t) for t in TERMS}

    def __iter__(self):
        return iter(f.name for f in fields(self))


# Principal eigenvector of the matrix described in Weights.paper_default (lambda_max = 7.0029, CR = 0.0004).
PAPER_DEFAULT: dict[str, float] = {
    "length": 0.2031364481,
    "turn": 0.2031364481,
    "altitude": 0.0838894467,
    "threat": 0.0517823805,
    "obstacle": 0.2031364481,
    "no_fly": 0.2031364481,
    "attack": 0.0517823805,
}


@dataclass(frozen=True)
class Normalizer:
    """Upper ends of the linear normalisations (lower ends: d_sg for length, 0 otherwise)."""

    d_sg: float
    length_max: float
    turn_max: float = 2 * math.pi
    altitude_max: float = 1.0
    threat_max: float = 1.0
    obstacle_max: float = 1.0
    no_fly_max: float = 1.0
    attack_full_deg: float = 90.0

    @classmethod
    def for_scenario(cls, scenario: Scenario) -> Normalizer:
        """DESIGN.md's defaults: L_max = max_range or 3 d_sg; others scaled by d_sg."""
        d = max(scenario.straight_distance, 1e-9)
        band = scenario.vehicle.altitude
        alt_span = (band.max - band.cruise) if band is not None else 1.0
        imax = max((t.intensity for t in scenario.threats), default=1.0)
        lmax = scenario.vehicle.max_range if scenario.vehicle.max_range is not None else 3.0 * d
        lmax = max(lmax, d * (1.0 + 1e-9))
        return cls(d_sg=d, length_max=lmax, altitude_max=d * max(alt_span, 1e-9), threat_max=d * imax, obstacle_max=d, no_fly_max=d)

    def scales(self) -> np.ndarray:
        """Divisor of each term's (offset) raw value, in TERMS order (attack handled by its trapezoid)."""
        return np.array([self.length_max - self.d_sg, self.turn_max, self.altitude_max, self.threat_max,
                         self.obstacle_max, self.no_fly_max, 1.0])


@dataclass(frozen=True)
class CostBreakdown:
    """Per-term evaluation of one path: ``raw``, ``normalized``, ``weighted`` (TERMS-keyed), ``violations``, ``total``."""

    raw: dict[str, float]
    normalized: dict[str, float]
    weighted: dict[str, float]
    violations: dict[str, float]
    total: float
    penalty: float
    saturated: tuple[str, ...] = ()

    @property
    def objective(self) -> float:
        """What discrete planners minimise: ``total + penalty``."""
        return self.total + self.penalty

    @property
    def feasible(self) -> bool:
        return all(v <= 1e-9 for v in self.violations.values())

    def to_dict(self) -> dict:
        return {
            "total": self.total,
            "penalty": self.penalty,
            "objective": self.objective,
            "terms": {t: {"raw": self.raw[t], "normalized": self.normalized[t], "weight": (self.weighted[t] / self.normalized[t]) if self.normalized[t] else None, "weighted": self.weighted[t]} for t in TERMS},
            "violations": dict(self.violations),
            "saturated": list(self.saturated),
        }
