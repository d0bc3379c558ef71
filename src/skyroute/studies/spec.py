"""A study: scenarios x weight variants x planners x seeds x refine, validated before any run.

The study file format and its parser are in :mod:`skyroute.studies.studyfile`; running is
:func:`skyroute.studies.run_study`.
"""

from __future__ import annotations

import os
from collections import Counter
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..checks import integer, number
from ..errors import ScenarioError
from .runspec import MAX_RUNS, RunSpec, file_sha256
from .studyfile import parse_study
from .variants import Variant


@dataclass(frozen=True)
class Study:
    """Runs = scenarios x variants x planners x seeds x refine, each one row of results.

    Parameters
    ----------
    scenarios : scenario file paths, relative to ``base_dir`` (a study's scenarios are files so that
        workers on other processes or machines can load them)
    variants : weight variants (see :func:`one_at_a_time`, :func:`dirichlet`, ...); unique names
    planners : registry names
    seeds : seeds of stochastic planners (deterministic ones ignore them, but every seed is a run)
    refine : for each value, every run with (True) or without (False) refinement
    resolution : lattice spacing (m); None for each world's default
    max_iterations : iteration budget of iterative planners; None for their default
    planner_params : {planner: {parameter: value}}
    refine_options : keyword arguments of ``skyroute.refine`` (``stages``, ``n_waypoints``,
        ``ipopt_options``, ...) for the runs with refinement
    name : shown in progress and logs
    base_dir : folder relative scenario paths are read from (the study file's)

    Raises
    ------
    ScenarioError
        Naming the field: an unknown planner or parameter, a missing or invalid scenario, duplicate
        variant names, a bad seed.
    """

    scenarios: tuple[str, ...]
    variants: tuple[Variant, ...]
    planners: tuple[str, ...] = ("lattice",)
    seeds: tuple[int, ...] = (0,)
    refine: tuple[bool, ...] = (False,)
    resolution: float | None = None
    max_iterations: int | None = None
    planner_params: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    refine_options: Mapping[str, Any] = field(default_factory=dict)
    name: str = "study"
    base_dir: str = "."
    source: str | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        for key in ("scenarios", "variants", "planners", "seeds", "refine"):
            value = getattr(self, key)
            if isinstance(value, str | bytes) or not isinstance(value, Iterable):
                raise self._error(f"must be a list, got {value!r}", key)
            object.__setattr__(self, key, tuple(value))
            if not getattr(self, key):
                raise self._error("must not be empty", key)
        object.__setattr__(self, "scenarios", tuple(os.fspath(s) for s in self.scenarios))
        object.__setattr__(self, "planner_params", {k: dict(v) for k, v in dict(self.planner_params).items()})
        # Lists (as TOML gives them) become tuples, so RunSpecs stay hashable.
        object.__setattr__(self, "refine_options",
                           {k: tuple(v) if isinstance(v, list) else v for k, v in dict(self.refine_options).items()})
        self._validate()

    def _error(self, message: str, field: str) -> ScenarioError:
        return ScenarioError(message, field=field, source=self.source)

    def _validate(self) -> None:
        self._validate_planners()
        for i, s in enumerate(self.seeds):
            integer(s, f"seeds[{i}]", low=0, source=self.source)
        if len(set(self.seeds)) != len(self.seeds):
            raise self._error("lists a seed twice", "seeds")
        self._validate_refine_options()
        for i, r in enumerate(self.refine):
            if not isinstance(r, bool):
                raise self._error(f"must be true or false, got {r!r}", f"refine[{i}]")
        if len(set(self.refine)) != len(self.refine):
            raise self._error("lists a value twice", "refine")
        if self.resolution is not None:
            number(self.resolution, "resolution", low=0.0, open_low=True, source=self.source)
        if self.max_iterations is not None:
            integer(self.max_iterations, "max_iterations", low=1, source=self.source)
        for i, v in enumerate(self.variants):
            if not isinstance(v, Variant):
                raise self._error(f"must be a Variant, got {type(v).__name__}", f"variants[{i}]")
        names = Counter(v.name for v in self.variants)
        for i, v in enumerate(self.variants):
            if names[v.name] > 1:
                raise self._error(f"variant name {v.name!r} is used twice; names must be unique", f"variants[{i}]")
        if self.n_runs > MAX_RUNS:
            raise self._error(f"defines {self.n_runs} runs (scenarios x variants x planners x seeds x refine), more "
                              f"than the limit {MAX_RUNS}; split it into several studies", "study")
        self._validate_scenarios()

    def _validate_planners(self) -> None:
        from ..core.planners import REGISTRY, make_planner

        for i, p in enumerate(self.planners):
            if p not in REGISTRY:
                raise self._error(f"unknown planner {p!r}; registered: {sorted(REGISTRY)}", f"planners[{i}]")
        if len(set(self.planners)) != len(self.planners):
            raise self._error("lists a planner twice", "planners")
        for p, params in self.planner_params.items():
            if p not in self.planners:
                raise self._error(f"{p!r} is not in planners {list(self.planners)}", f"planner_params.{p}")
            try:
                make_planner(p, **params)
            except (TypeError, ValueError) as exc:
                raise self._error(str(exc), f"planner_params.{p}") from None

    def _validate_scenarios(self) -> None:
        from ..io import load_scenario

        for i, s in enumerate(self.scenarios):
            path = self.scenario_path(s)
            if not path.is_file():
                raise self._error(f"no scenario file {str(path)!r}", f"scenarios[{i}]")
            try:
                load_scenario(path)
            except ScenarioError as exc:
                raise self._error(f"invalid scenario: {exc}", f"scenarios[{i}]") from None

    def _validate_refine_options(self) -> None:
        # Checked here, before any run, so a misspelt stage fails the study file instead of every row.
        if not self.refine_options:
            return
        try:
            from ..refine.pipeline import check_options, refine
        except ImportError:
            return  # the runs will record refine_status UNAVAILABLE; nothing to check against
        import inspect

        accepted = set(inspect.signature(refine).parameters) - {"plan"}
        for key, value in self.refine_options.items():
            if key not in accepted:
                raise self._error(f"refine takes no option {key!r}; it takes {sorted(accepted)}", f"refine_options.{key}")
            try:
                check_options(**{key: value})
            except (TypeError, ValueError) as exc:
                raise self._error(str(exc), f"refine_options.{key}") from None

    def scenario_path(self, scenario: str) -> Path:
        """Absolute path of a scenario entry."""
        p = Path(scenario)
        return (p if p.is_absolute() else Path(self.base_dir) / p).resolve()

    @property
    def n_runs(self) -> int:
        return len(self.scenarios) * len(self.variants) * len(self.planners) * len(self.seeds) * len(self.refine)

    def __len__(self) -> int:
        return self.n_runs

    def runs(self) -> tuple[RunSpec, ...]:
        """Every run, grouped by scenario (then refine, planner, variant, seed)."""
        out = []
        for s in self.scenarios:
            path = self.scenario_path(s)
            sha = file_sha256(path)
            for refine in self.refine:
                for planner in self.planners:
                    params = tuple(sorted(self.planner_params.get(planner, {}).items()))
                    for v in self.variants:
                        for seed in self.seeds:
                            out.append(RunSpec(
                                scenario=s, scenario_path=str(path), scenario_sha256=sha, planner=planner,
                                seed=int(seed), variant=v.name, weights=tuple(v.weights.as_array().tolist()),
                                variant_kind=v.kind, variant_term=v.term, variant_factor=v.factor, ahp_cr=v.cr,
                                refine=refine, resolution=self.resolution, max_iterations=self.max_iterations,
                                planner_params=params, refine_options=tuple(sorted(self.refine_options.items())),
                            ))  # fmt: skip
        return tuple(out)

    @classmethod
    def from_file(cls, path: str | os.PathLike) -> Study:
        """Read a study file (format in :mod:`skyroute.studies.studyfile`).

        Raises
        ------
        ScenarioError
            Naming the file and the field (``weights.dirichlet.concentration``), or the TOML line.
        """
        return cls(**parse_study(path))


def load_study(path: str | os.PathLike) -> Study:
    """A :class:`Study` from a TOML study file (format in :mod:`skyroute.studies.studyfile`)."""
    return Study.from_file(path)
