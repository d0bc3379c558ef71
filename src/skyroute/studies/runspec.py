"""The definition of one run of a study and its stable id.

A run is defined by a frozen :class:`RunSpec`; its ``run_id`` hashes that definition, and its row
depends on nothing else (lattice planners are exact, colonies are seeded, no wall-time budgets), so a
row computed serially, on a process pool or on a Dask worker is the same apart from its timings.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..limits import LIMITS

# Bumped when the row's columns or their meaning change: it enters every run_id, so results written
# under another schema are never mistaken for runs of this one.
ROW_SCHEMA = 1
# Runs of one study: a definition past this is a typo (``seeds = 1000000000``) rather than a plan.
MAX_RUNS = int(LIMITS["study_runs"].value)


@dataclass(frozen=True)
class RunSpec:
    """The complete definition of one run; everything its row depends on.

    Attributes
    ----------
    scenario : the scenario as the study names it (a path relative to the study file)
    scenario_path : absolute path the workers read (a remote cluster needs a shared filesystem)
    scenario_sha256 : digest of the file's bytes; a changed file means new runs
    weights : the seven weights in ``TERMS`` order
    variant, variant_kind, variant_term, variant_factor, ahp_cr : the weight variant, as in the row
    """

    scenario: str
    scenario_path: str
    scenario_sha256: str
    planner: str
    seed: int
    variant: str
    weights: tuple[float, ...]
    variant_kind: str = "explicit"
    variant_term: str | None = None
    variant_factor: float | None = None
    ahp_cr: float | None = None
    refine: bool = False
    resolution: float | None = None
    max_iterations: int | None = None
    planner_params: tuple[tuple[str, Any], ...] = ()
    refine_options: tuple[tuple[str, Any], ...] = ()

    @property
    def run_id(self) -> str:
        """Stable 16-hex-digit hash of the definition (not of where or when it runs)."""
        definition = {
            "schema": ROW_SCHEMA,
            "scenario": self.scenario,
            "sha256": self.scenario_sha256,
            "planner": self.planner,
            "params": _canonical(self.planner_params),
            "seed": self.seed,
            "variant": self.variant,
            # 12 significant digits: weights recomputed on another platform hash the same.
            "weights": [f"{w:.12g}" for w in self.weights],
            "refine": self.refine,
            "refine_options": _canonical(self.refine_options) if self.refine else None,
            "resolution": None if self.resolution is None else f"{self.resolution:.12g}",
            "max_iterations": self.max_iterations,
        }
        blob = json.dumps(definition, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(blob.encode()).hexdigest()[:16]

    @property
    def problem_key(self) -> tuple[str, str, float | None]:
        """What a lattice depends on: runs sharing it share one Problem per worker."""
        return (self.scenario_path, self.scenario_sha256, self.resolution)


def _canonical(items: tuple[tuple[str, Any], ...]) -> str:
    return json.dumps(dict(items), sort_keys=True, separators=(",", ":"), default=repr)


def file_sha256(path: str | os.PathLike) -> str:
    """Hex SHA-256 of a file's bytes."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()
