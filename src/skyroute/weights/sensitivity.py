"""Weight-sensitivity and Monte-Carlo studies: runs = scenarios x weight variants x planners x seeds.

A :class:`Study` holds concrete weight :class:`Variant` s, made by the generators below (the study file
uses the same ones): the base weights, one-at-a-time scaling of each weight (renormalised), Dirichlet
samples around the base, and AHP judgments moved by Saaty steps or by log-normal noise. Execution is in
:mod:`skyroute.weights.study_exec` (:func:`run_study`); the analyses here read its rows: stability
intervals per weight, Monte-Carlo statistics per planner (Paper A, Tables 5-7) and tornado data.

Study file (TOML; paths relative to the file)::

    name = "paper-2d-sensitivity"     # default: the file's stem
    scenarios = ["paper_2d.toml"]
    planners = ["lattice"]            # registry names (skyroute.planners())
    seeds = [0, 1, 2]                 # or a count: seeds = 3 means 0, 1, 2
    refine = false                    # or [false, true]: every run with and without refinement
    resolution = 0.5                  # optional lattice spacing (m); default from each world
    max_iterations = 50               # optional iteration budget of iterative planners

    [refine_options]                  # optional arguments of skyroute.refine for refined runs
    stages = ["resample", "smooth", "nlp"]

    [planner_params.aca]              # optional hyperparameters, per listed planner
    n_ants = 20

    [weights]
    base = "paper_default"            # or a judgments file, or a table {length = 0.4, turn = 0.2, ...}

    [weights.one_at_a_time]           # each weight scaled by each factor, then renormalised
    factors = [0.5, 0.8, 1.25, 2.0]
    terms = ["length", "threat"]      # optional; default all seven

    [weights.dirichlet]               # samples with mean = base: alpha = concentration * base
    n = 10
    concentration = 50.0
    seed = 0

    [weights.judgments]               # perturbed AHP judgments
    file = "judgments_paper.toml"     # default: weights.base when that is a judgments file
    steps = [1]                       # each judgment moved k Saaty steps up and down, one at a time
    noise = 0.3                       # and/or n matrices with every judgment times exp(N(0, noise^2))
    n = 5
    seed = 0

Wall-time budgets are deliberately not offered: they would make a run's result depend on the machine.
"""

from __future__ import annotations

import functools
import logging
import math
import os
import tomllib
from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..core.geometry import path_length
from ..core.terms import TERMS, Weights
from ..errors import ScenarioError
from .ahp import SAATY_SCALE, JudgmentMatrix, solve_ahp
from .study_exec import COLUMNS as COLUMNS
from .study_exec import TIMING_COLUMNS as TIMING_COLUMNS
from .study_exec import RunSpec as RunSpec
from .study_exec import StudyRun as StudyRun
from .study_exec import decode_path as decode_path
from .study_exec import execute_run as execute_run
from .study_exec import file_sha256, resample_path
from .study_exec import read_results as read_results
from .study_exec import run_study as run_study

log = logging.getLogger(__name__)

SUCCESS = ("SUCCESS", "APPROXIMATE")
_LOG_SCALE = np.log(SAATY_SCALE)
_SAATY_MIN, _SAATY_MAX = SAATY_SCALE[0], SAATY_SCALE[-1]


# -------------------------------------------------------------------------------------- variants


@dataclass(frozen=True)
class Variant:
    """A named set of weights and where it came from.

    Attributes
    ----------
    name : unique within a study; enters the run_id
    weights : Weights
    kind : "base", "oat", "dirichlet", "judgments", "judgments_noise" or "explicit"
    term : the scaled weight (oat) or the moved judgment ``"a/b"`` (judgments)
    factor : the scale factor (oat) or the signed number of Saaty steps (judgments)
    cr : consistency ratio of the judgments behind AHP variants
    """

    name: str
    weights: Weights
    kind: str = "explicit"
    term: str | None = None
    factor: float | None = None
    cr: float | None = None


def base_variant(weights: Weights, *, cr: float | None = None) -> Variant:
    """The reference variant every other one is compared with (named ``base``)."""
    return Variant("base", weights, "base", cr=cr)


def one_at_a_time(base: Weights, factors: Iterable[float], terms: Iterable[str] = TERMS) -> tuple[Variant, ...]:
    """Each weight of ``terms`` scaled by each factor, the seven then renormalised to sum 1.

    A factor of 1, and any factor on a zero weight, would repeat the base and is skipped. The scaled
    weight becomes ``f w / (1 - w + f w)``; the others keep their ratios.

    Raises
    ------
    ScenarioError
        A negative or non-finite factor, or an unknown term.
    """
    factors = [_number(f, f"factors[{i}]", low=0.0) for i, f in enumerate(factors)]
    terms = list(terms)
    for i, t in enumerate(terms):
        if t not in TERMS:
            raise ScenarioError(f"unknown term {t!r}; terms are {list(TERMS)}", field=f"terms[{i}]")
    w0 = base.as_array()
    out = []
    for t in terms:
        k = TERMS.index(t)
        if w0[k] == 0.0:
            log.info("one-at-a-time: weight %s is 0 in the base; scaling it changes nothing, skipped", t)
            continue
        for f in sorted(set(factors)):
            if f == 1.0:
                continue
            w = w0.copy()
            w[k] *= f
            out.append(Variant(f"oat:{t}*{f:g}", Weights.from_array(w), "oat", term=t, factor=f))
    return tuple(out)


def dirichlet(base: Weights, n: int, concentration: float, seed: int) -> tuple[Variant, ...]:
    """``n`` weight vectors drawn from Dirichlet(concentration * base): mean = base, spread ~ 1/concentration.

    Weights that are 0 in the base stay 0 (a Dirichlet parameter must be positive).
    """
    n = _integer(n, "n", low=0)
    concentration = _number(concentration, "concentration", low=0.0, open_low=True)
    seed = _integer(seed, "seed", low=0)
    w0 = base.as_array()
    nz = w0 > 0
    samples = np.random.default_rng(seed).dirichlet(concentration * w0[nz], size=n)
    out = []
    for i, s in enumerate(samples):
        w = np.zeros(len(TERMS))
        w[nz] = s
        out.append(Variant(f"dirichlet:{i:03d}", Weights.from_array(w), "dirichlet"))
    return tuple(out)


def stepped_judgments(matrix: JudgmentMatrix, steps: Iterable[int] = (1,)) -> list[tuple[str, int, JudgmentMatrix]]:
    """Each judgment moved, one at a time, ``k`` steps up and down Saaty's scale (1/9, 1/8, ..., 8, 9).

    A judgment between scale values (e.g. 7/3 from match scores) first snaps to the nearest one in
    log space; moves past 1/9 or 9 stop there, and a move that lands back on the judgment is skipped.

    Returns
    -------
    ``[(pair "a/b", signed steps, moved matrix), ...]``
    """
    steps = [_integer(k, f"steps[{i}]", low=1) for i, k in enumerate(steps)]
    c = matrix.criteria
    out = []
    for i, j in zip(*np.triu_indices(matrix.n, 1), strict=True):
        a = float(matrix.values[i, j])
        idx = int(np.argmin(np.abs(_LOG_SCALE - math.log(a))))
        for k in sorted(set(steps)):
            for sign in (-1, 1):
                value = SAATY_SCALE[min(max(idx + sign * k, 0), len(SAATY_SCALE) - 1)]
                if not math.isclose(value, a, rel_tol=1e-12):
                    out.append((f"{c[i]}/{c[j]}", sign * k, matrix.with_judgment(c[i], c[j], value)))
    return out


def judgment_steps(matrix: JudgmentMatrix, steps: Iterable[int] = (1,)) -> tuple[Variant, ...]:
    """Variants from :func:`stepped_judgments`: principal-eigenvector weights, CR recorded (kept even if >= 0.1)."""
    out = []
    for pair, k, moved in stepped_judgments(matrix, steps):
        r = solve_ahp(moved, on_inconsistent="accept")
        out.append(Variant(f"judgments:{pair}{k:+d}", r.as_weights(), "judgments", term=pair, factor=float(k),
                           cr=float(r.cr)))
    return tuple(out)


def noisy_judgments(matrix: JudgmentMatrix, sigma: float, n: int, seed: int) -> list[JudgmentMatrix]:
    """``n`` matrices with every judgment multiplied by ``exp(N(0, sigma^2))``, clipped to [1/9, 9]."""
    sigma = _number(sigma, "noise", low=0.0)
    n = _integer(n, "n", low=0)
    seed = _integer(seed, "seed", low=0)
    rng = np.random.default_rng(seed)
    iu = np.triu_indices(matrix.n, 1)
    out = []
    for _ in range(n):
        a = np.array(matrix.values)
        a[iu] = np.clip(a[iu] * np.exp(sigma * rng.standard_normal(len(iu[0]))), _SAATY_MIN, _SAATY_MAX)
        a.T[iu] = 1.0 / a[iu]
        out.append(JudgmentMatrix(a, matrix.criteria))
    return out


def judgment_noise(matrix: JudgmentMatrix, sigma: float, n: int, seed: int) -> tuple[Variant, ...]:
    """Variants from :func:`noisy_judgments` (same seed, same variants), CR recorded."""
    out = []
    for s, m in enumerate(noisy_judgments(matrix, sigma, n, seed)):
        r = solve_ahp(m, on_inconsistent="accept")
        out.append(Variant(f"judgments_noise:{s:03d}", r.as_weights(), "judgments_noise", cr=float(r.cr)))
    return tuple(out)


# ------------------------------------------------------------------------------------------ study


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
        from ..core.planners import REGISTRY, make_planner
        from ..io import load_scenario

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
        for i, s in enumerate(self.seeds):
            _integer(s, f"seeds[{i}]", low=0, source=self.source)
        if len(set(self.seeds)) != len(self.seeds):
            raise self._error("lists a seed twice", "seeds")
        self._validate_refine_options()
        for i, r in enumerate(self.refine):
            if not isinstance(r, bool):
                raise self._error(f"must be true or false, got {r!r}", f"refine[{i}]")
        if len(set(self.refine)) != len(self.refine):
            raise self._error("lists a value twice", "refine")
        if self.resolution is not None:
            _number(self.resolution, "resolution", low=0.0, open_low=True, source=self.source)
        if self.max_iterations is not None:
            _integer(self.max_iterations, "max_iterations", low=1, source=self.source)
        for i, v in enumerate(self.variants):
            if not isinstance(v, Variant):
                raise self._error(f"must be a Variant, got {type(v).__name__}", f"variants[{i}]")
        names = Counter(v.name for v in self.variants)
        for i, v in enumerate(self.variants):
            if names[v.name] > 1:
                raise self._error(f"variant name {v.name!r} is used twice; names must be unique", f"variants[{i}]")
        for i, s in enumerate(self.scenarios):
            path = self.scenario_path(s)
            if not path.is_file():
                raise self._error(f"no scenario file {str(path)!r}", f"scenarios[{i}]")
            try:
                load_scenario(path)
            except ScenarioError as exc:
                raise self._error(f"invalid scenario: {exc}", f"scenarios[{i}]") from None

    def _validate_refine_options(self) -> None:
        if not self.refine_options:
            return
        try:
            from ..refine.pipeline import refine
        except ImportError:
            return  # the runs will record refine_status UNAVAILABLE; nothing to check against
        import inspect

        accepted = set(inspect.signature(refine).parameters) - {"plan"}
        for key in self.refine_options:
            if key not in accepted:
                raise self._error(f"refine takes no option {key!r}; it takes {sorted(accepted)}", f"refine_options.{key}")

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
        """Read a study file (format in this module's docstring).

        Raises
        ------
        ScenarioError
            Naming the file and the field (``weights.dirichlet.concentration``), or the TOML line.
        """
        return load_study(path)


_TOP_KEYS = ("name", "scenarios", "planners", "seeds", "refine", "resolution", "max_iterations",
             "planner_params", "refine_options", "weights")
_WEIGHT_KEYS = ("base", "one_at_a_time", "dirichlet", "judgments")
_OAT_KEYS = ("factors", "terms")
_DIRICHLET_KEYS = ("n", "concentration", "seed")
_JUDGMENT_KEYS = ("file", "steps", "noise", "n", "seed")


def load_study(path: str | os.PathLike) -> Study:
    """A :class:`Study` from a TOML study file (see :meth:`Study.from_file`)."""
    path = Path(path)
    src = str(path)
    try:
        from ..io import read_text

        if not path.is_file() and not path.is_dir():
            raise FileNotFoundError(src)
        data = tomllib.loads(read_text(path, what="study file"))  # bounded size, no folder or binary file
    except FileNotFoundError:
        raise ScenarioError("no such study file", source=src) from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"not valid TOML: {exc}", source=src) from None
    base_dir = path.resolve().parent
    _keys(data, _TOP_KEYS, "", src)
    for key in ("scenarios", "planners"):
        if key not in data:
            raise ScenarioError("is required", field=key, source=src)
    scenarios = _list_of(data["scenarios"], str, "scenarios", src)
    planners = _list_of(data["planners"], str, "planners", src)
    seeds = data.get("seeds", [0])
    if isinstance(seeds, int) and not isinstance(seeds, bool):
        from ..limits import check

        check("study_runs", seeds, field="seeds", source=src)  # before list(range(seeds)) is built
        seeds = list(range(_integer(seeds, "seeds", low=1, source=src)))
    seeds = _list_of(seeds, int, "seeds", src)
    refine = data.get("refine", False)
    refine = _list_of([refine] if isinstance(refine, bool) else refine, bool, "refine", src)
    params = data.get("planner_params", {})
    if not isinstance(params, dict) or not all(isinstance(v, dict) for v in params.values()):
        raise ScenarioError("must be tables [planner_params.NAME] of hyperparameters", field="planner_params", source=src)
    refine_options = data.get("refine_options", {})
    if not isinstance(refine_options, dict):
        raise ScenarioError("must be a table [refine_options] of refine() arguments", field="refine_options", source=src)
    variants = _variants_from(data.get("weights", {}), base_dir, src)
    name = data.get("name", path.stem)
    if not isinstance(name, str):
        raise ScenarioError(f"must be a string, got {name!r}", field="name", source=src)
    return Study(
        scenarios=tuple(scenarios), variants=variants, planners=tuple(planners), seeds=tuple(seeds),
        refine=tuple(refine), resolution=data.get("resolution"), max_iterations=data.get("max_iterations"),
        planner_params=params, refine_options=refine_options, name=name, base_dir=str(base_dir), source=src,
    )  # fmt: skip


def _variants_from(table: Any, base_dir: Path, src: str) -> tuple[Variant, ...]:
    from .judgments import load_judgments, weights_from_file

    if not isinstance(table, dict):
        raise ScenarioError("must be a table", field="weights", source=src)
    _keys(table, _WEIGHT_KEYS, "weights.", src)
    raw = table.get("base", "paper_default")
    judgments_file: Path | None = None
    cr = None
    if isinstance(raw, dict):
        try:
            base = Weights.from_dict(raw)
        except ScenarioError as exc:
            raise ScenarioError(_strip(exc), field=f"weights.base{_sub(exc.field, 'weights')}", source=src) from None
    elif raw == "paper_default":
        base = Weights.paper_default()
    elif isinstance(raw, str):
        judgments_file = _file(raw, base_dir, "weights.base", src)
        report = weights_from_file(judgments_file)
        base, cr = report.as_weights(), float(report.cr)
    else:
        raise ScenarioError(f'must be "paper_default", a judgments file or a table of weights, got {raw!r}',
                            field="weights.base", source=src)
    out = [base_variant(base, cr=cr)]
    if "one_at_a_time" in table:
        t = _table(table["one_at_a_time"], "weights.one_at_a_time", _OAT_KEYS, src)
        if "factors" not in t:
            raise ScenarioError("is required", field="weights.one_at_a_time.factors", source=src)
        factors = _list_of(t["factors"], float, "weights.one_at_a_time.factors", src)
        terms = _list_of(t.get("terms", list(TERMS)), str, "weights.one_at_a_time.terms", src)
        out += _located(lambda: one_at_a_time(base, factors, terms), "weights.one_at_a_time.", src)
    if "dirichlet" in table:
        t = _table(table["dirichlet"], "weights.dirichlet", _DIRICHLET_KEYS, src)
        for key in ("n", "concentration"):
            if key not in t:
                raise ScenarioError("is required", field=f"weights.dirichlet.{key}", source=src)
        out += _located(lambda: dirichlet(base, t["n"], t["concentration"], t.get("seed", 0)), "weights.dirichlet.", src)
    if "judgments" in table:
        t = _table(table["judgments"], "weights.judgments", _JUDGMENT_KEYS, src)
        if "file" in t:
            if not isinstance(t["file"], str):
                raise ScenarioError(f"must be a file name, got {t['file']!r}", field="weights.judgments.file", source=src)
            judgments_file = _file(t["file"], base_dir, "weights.judgments.file", src)
        if judgments_file is None:
            raise ScenarioError("needs a judgments file (or weights.base set to one)", field="weights.judgments.file",
                                source=src)
        if "steps" not in t and "noise" not in t:
            raise ScenarioError("give steps = [k, ...] or noise = sigma (or both)", field="weights.judgments", source=src)
        matrix = load_judgments(judgments_file).matrix
        if "steps" in t:
            steps = _list_of(t["steps"], int, "weights.judgments.steps", src)
            out += _located(lambda: judgment_steps(matrix, steps), "weights.judgments.", src)
        if "noise" in t:
            if "n" not in t:
                raise ScenarioError("is required with noise", field="weights.judgments.n", source=src)
            out += _located(lambda: judgment_noise(matrix, t["noise"], t["n"], t.get("seed", 0)), "weights.judgments.", src)
    return tuple(out)


# ----------------------------------------------------------------------------- validation helpers


def _number(value: Any, name: str, *, low: float | None = None, open_low: bool = False, source: str | None = None) -> float:
    ok = isinstance(value, int | float | np.integer | np.floating) and not isinstance(value, bool)
    ok = ok and math.isfinite(float(value))
    if ok and low is not None:
        ok = float(value) > low if open_low else float(value) >= low
    if not ok:
        bound = "" if low is None else f" {'>' if open_low else '>='} {low:g}"
        raise ScenarioError(f"must be a finite number{bound}, got {value!r}", field=name, source=source)
    return float(value)


def _integer(value: Any, name: str, *, low: int | None = None, source: str | None = None) -> int:
    ok = isinstance(value, int | np.integer) and not isinstance(value, bool)
    if not ok or (low is not None and value < low):
        bound = "" if low is None else f" >= {low}"
        raise ScenarioError(f"must be an integer{bound}, got {value!r}", field=name, source=source)
    return int(value)


def _keys(table: dict, allowed: Sequence[str], prefix: str, src: str) -> None:
    for key in table:
        if key not in allowed:
            raise ScenarioError(f"unknown key; allowed here: {', '.join(allowed)}", field=f"{prefix}{key}", source=src)


def _table(value: Any, name: str, allowed: Sequence[str], src: str) -> dict:
    if not isinstance(value, dict):
        raise ScenarioError(f"must be a table [{name}]", field=name, source=src)
    _keys(value, allowed, f"{name}.", src)
    return value


def _list_of(value: Any, kind: type, name: str, src: str) -> list:
    if not isinstance(value, list):
        raise ScenarioError(f"must be a list, got {value!r}", field=name, source=src)
    for i, v in enumerate(value):
        good = isinstance(v, kind) and (kind is bool or not isinstance(v, bool))
        if kind is float:
            good = isinstance(v, int | float) and not isinstance(v, bool)
        if not good:
            raise ScenarioError(f"must be a {kind.__name__}, got {v!r}", field=f"{name}[{i}]", source=src)
    return list(value)


def _file(name: str, base_dir: Path, field: str, src: str) -> Path:
    p = Path(name)
    p = p if p.is_absolute() else base_dir / p
    if not p.is_file():
        raise ScenarioError(f"no such file {str(p)!r}", field=field, source=src)
    return p


def _strip(exc: ScenarioError) -> str:
    message = str(exc)
    for part in (exc.source, exc.field):
        if part and message.startswith(f"{part}: "):
            message = message[len(part) + 2 :]
    return message


def _sub(field: str | None, head: str) -> str:
    if not field or field == head:
        return ""
    return field[len(head):] if field.startswith(head + ".") else f".{field}"


def _located(make, prefix: str, src: str) -> tuple[Variant, ...]:
    # Generators name their own arguments (``factors[2]``); re-anchor those in the file's tables.
    try:
        return make()
    except ScenarioError as exc:
        raise ScenarioError(_strip(exc), field=f"{prefix}{exc.field}" if exc.field else prefix.rstrip("."),
                            source=src) from None


# -------------------------------------------------------------------------------------- analyses


def route_distance(a: np.ndarray, b: np.ndarray, *, metric: str = "hausdorff", spacing: float | None = None) -> float:
    """Distance (m) between two routes (polylines): symmetric Hausdorff or discrete Fréchet.

    Parameters
    ----------
    a, b : (n, dim) waypoints
    metric : {"hausdorff", "frechet"}
        Hausdorff ignores direction and order: the largest distance from a point of either route to
        the other route (its segments, not only its vertices). Fréchet also requires the two to be
        walked in step ("dog leash"), on points resampled along both.
    spacing : resampling step (m); default 1/200 of the longer route. Either value is then within
        ``spacing / 2`` of the continuous one (Hausdorff is exact, 0, for two copies of one route).
    """
    a, b = np.asarray(a, float), np.asarray(b, float)
    if metric not in ("hausdorff", "frechet"):
        raise ScenarioError(f'must be "hausdorff" or "frechet", got {metric!r}', field="metric")
    if len(a) == 0 or len(b) == 0:
        return math.inf
    if spacing is None:
        longest = max(path_length(p) for p in (a, b))
        spacing = longest / 200 if longest > 0 else 1.0
    ra, rb = resample_path(a, spacing), resample_path(b, spacing)
    if metric == "frechet":
        return _discrete_frechet(ra, rb)
    return max(_farthest_from(ra, b), _farthest_from(rb, a))


def _farthest_from(points: np.ndarray, polyline: np.ndarray) -> float:
    """max over ``points`` of the distance to the polyline's segments."""
    if len(polyline) == 1:
        return float(np.linalg.norm(points - polyline[0], axis=1).max())
    p0, seg = polyline[:-1], np.diff(polyline, axis=0)
    len2 = np.maximum(np.einsum("ij,ij->i", seg, seg), 1e-300)
    rel = points[:, None, :] - p0[None, :, :]
    t = np.clip(np.einsum("nmj,mj->nm", rel, seg) / len2, 0.0, 1.0)
    d = np.linalg.norm(rel - t[..., None] * seg[None, :, :], axis=2)
    return float(d.min(axis=1).max())


def _discrete_frechet(a: np.ndarray, b: np.ndarray) -> float:
    # Eiter & Mannila's recurrence, one anti-diagonal at a time: cells i + j = k depend only on the
    # diagonals k-1 and k-2, so each diagonal is one vectorised step.
    from scipy.spatial.distance import cdist

    d = cdist(a, b)
    n, m = d.shape
    ca = np.full((n, m), np.inf)
    ca[0, 0] = d[0, 0]
    for k in range(1, n + m - 1):
        i = np.arange(max(0, k - m + 1), min(n, k + 1))
        j = k - i
        prev = np.full(len(i), np.inf)
        up = i > 0
        prev[up] = ca[i[up] - 1, j[up]]
        left = j > 0
        prev[left] = np.minimum(prev[left], ca[i[left], j[left] - 1])
        diag = up & left
        prev[diag] = np.minimum(prev[diag], ca[i[diag] - 1, j[diag] - 1])
        ca[i, j] = np.maximum(prev, d[i, j])
    return float(ca[-1, -1])


@dataclass(frozen=True)
class StabilityInterval:
    """How far one weight can move, one at a time, before the chosen route changes.

    The route counts as changed when its distance to the base route exceeds ``threshold`` (m) or it
    has no usable path. ``factor_low``..``factor_high`` is the widest tested range of scale factors
    around 1 in which every tested factor kept the route, and ``weight_low``..``weight_high`` the
    renormalised weight there. ``changed_low`` / ``changed_high`` are the nearest tested factors that
    changed it (None: no tested factor did, so the interval is open on that side); the true limit lies
    between ``factor_low`` and ``changed_low`` (likewise above).
    """

    scenario: str
    planner: str
    seed: int
    refine: bool
    term: str
    base_weight: float
    weight_low: float
    weight_high: float
    factor_low: float
    factor_high: float
    changed_low: float | None
    changed_high: float | None
    metric: str
    threshold: float

    def to_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


def stability_intervals(
    rows: Sequence[Mapping[str, Any]],
    *,
    metric: str = "hausdorff",
    threshold: float | None = None,
    path_column: str = "path",
) -> list[StabilityInterval]:
    """Per-weight stability intervals from the one-at-a-time runs of a study.

    One interval per (scenario, planner, seed, refine, term) that has a successful ``base`` run and
    one-at-a-time runs of that term.

    Parameters
    ----------
    rows : results rows (:func:`read_results`)
    metric : "hausdorff" or "frechet" (see :func:`route_distance`)
    threshold : distance (m) above which a route has changed; default one lattice cell (the base
        run's resolution)
    path_column : "path" (the planned route) or "refined_path"
    """
    groups: dict[tuple, list[Mapping[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["scenario"], r["planner"], r["seed"], r["refine"]), []).append(r)
    out = []
    for (scenario, planner, seed, refine), group in sorted(groups.items(), key=lambda kv: tuple(map(str, kv[0]))):
        base = [r for r in group if r["variant_kind"] == "base" and r["status"] in SUCCESS and r.get(path_column)]
        if not base:
            continue
        base = base[0]
        base_path = decode_path(base[path_column])
        limit = float(threshold if threshold is not None else base["resolution"])
        spacing = limit / 4  # resampling error <= limit / 8, well inside the threshold
        for term in TERMS:
            oat = [r for r in group if r["variant_kind"] == "oat" and r["variant_term"] == term]
            if not oat:
                continue

            changed = functools.partial(_route_changed, base_path=base_path, column=path_column, metric=metric,
                                        spacing=spacing, limit=limit)
            below = sorted((r for r in oat if r["variant_factor"] < 1), key=lambda r: -r["variant_factor"])
            above = sorted((r for r in oat if r["variant_factor"] > 1), key=lambda r: r["variant_factor"])
            lo_row, lo_changed = _walk(below, changed)
            hi_row, hi_changed = _walk(above, changed)
            w_base = float(base[f"w_{term}"])
            out.append(StabilityInterval(
                scenario, planner, seed, refine, term, w_base,
                float(lo_row[f"w_{term}"]) if lo_row else w_base, float(hi_row[f"w_{term}"]) if hi_row else w_base,
                float(lo_row["variant_factor"]) if lo_row else 1.0, float(hi_row["variant_factor"]) if hi_row else 1.0,
                lo_changed, hi_changed, metric, limit,
            ))  # fmt: skip
    return out


def _route_changed(r, *, base_path, column: str, metric: str, spacing: float, limit: float) -> bool:
    if r["status"] not in SUCCESS or not r.get(column):
        return True
    return route_distance(base_path, decode_path(r[column]), metric=metric, spacing=spacing) > limit


def _walk(ordered, changed) -> tuple[Mapping | None, float | None]:
    # Walk away from factor 1: the last row that kept the route, and the first factor that changed it.
    last = None
    for r in ordered:
        if changed(r):
            return last, float(r["variant_factor"])
        last = r
    return last, None


def monte_carlo_stats(
    rows: Sequence[Mapping[str, Any]],
    *,
    by: Sequence[str] = ("scenario", "planner"),
    variant: str | None = "base",
    value: str = "total",
) -> list[dict[str, Any]]:
    """Statistics of ``value`` over runs, per group (Paper A, Tables 5-7: mean, max and best cost).

    Parameters
    ----------
    rows : results rows
    by : columns that define a group
    variant : only rows of this variant (default the base weights, so runs differ only by seed);
        None pools every variant
    value : the numeric column summarised (``total``, ``objective``, ``length``, ...)

    Returns
    -------
    One dict per group, sorted: the ``by`` columns, ``runs``, ``success`` (runs with a path),
    ``mean``, ``std`` (ddof 1; 0 for one run), ``max``, ``best`` (minimum) of ``value`` over the
    successful runs, and the means of ``length``, ``inflection_points``, ``iterations_to_converge``
    and ``plan_time_s``.
    """
    groups: dict[tuple, list[Mapping[str, Any]]] = {}
    for r in rows:
        if variant is not None and r["variant"] != variant:
            continue
        groups.setdefault(tuple(r[c] for c in by), []).append(r)
    out = []
    for key in sorted(groups, key=lambda k: tuple(map(str, k))):
        group = groups[key]
        ok = [r for r in group if r["status"] in SUCCESS and r.get(value) is not None]
        vals = np.array([r[value] for r in ok], float)
        entry: dict[str, Any] = dict(zip(by, key, strict=True))
        entry.update(runs=len(group), success=len(ok))
        if len(ok):
            entry.update(mean=float(vals.mean()), std=float(vals.std(ddof=1)) if len(ok) > 1 else 0.0,
                         max=float(vals.max()), best=float(vals.min()))
        else:
            entry.update(mean=None, std=None, max=None, best=None)
        for col in ("length", "inflection_points", "iterations_to_converge", "plan_time_s"):
            xs = [r[col] for r in ok if r.get(col) is not None]
            entry[f"mean_{col}"] = float(np.mean(xs)) if xs else None
        out.append(entry)
    return out


def tornado_data(
    rows: Sequence[Mapping[str, Any]],
    *,
    metric: str = "length",
    scenario: str | None = None,
    planner: str | None = None,
    refine: bool | None = None,
    route_metric: str = "hausdorff",
) -> list[dict[str, Any]]:
    """Per weight, ``metric`` at the smallest and largest one-at-a-time factor, widest span first.

    ``metric`` is a numeric column (``length``, ``total``, ``raw_threat``, ...) or ``"route_distance"``
    (distance of the route to the base route of the same seed, see :func:`route_distance`). Values
    are averaged over seeds. With several scenarios, planners or refine settings in ``rows``, choose
    one.

    Returns
    -------
    ``[{"term", "factor_low", "factor_high", "low", "high", "base"}, ...]``

    Raises
    ------
    ScenarioError
        ``rows`` mix several scenarios, planners or refine settings and none was chosen.
    """
    sel = list(rows)
    for col, want in (("scenario", scenario), ("planner", planner), ("refine", refine)):
        if want is not None:
            sel = [r for r in sel if r[col] == want]
        elif len({r[col] for r in sel}) > 1:
            raise ScenarioError(f"rows hold several values {sorted(map(str, {r[col] for r in sel}))}; choose one",
                                field=col)
    base = {r["seed"]: r for r in sel if r["variant_kind"] == "base" and r["status"] in SUCCESS}
    if not base:
        return []

    def value(r) -> float | None:
        if r["status"] not in SUCCESS:
            return None
        if metric == "route_distance":
            b = base.get(r["seed"])
            if b is None:
                return None
            return route_distance(decode_path(b["path"]), decode_path(r["path"]), metric=route_metric,
                                  spacing=float(b["resolution"]) / 4)
        return None if r.get(metric) is None else float(r[metric])

    def mean_at(rs) -> float | None:
        vals = [v for v in map(value, rs) if v is not None]
        return float(np.mean(vals)) if vals else None

    out = []
    for term in TERMS:
        oat = [r for r in sel if r["variant_kind"] == "oat" and r["variant_term"] == term]
        if not oat:
            continue
        f_lo = min(r["variant_factor"] for r in oat)
        f_hi = max(r["variant_factor"] for r in oat)
        out.append({"term": term, "factor_low": f_lo, "factor_high": f_hi,
                    "low": mean_at([r for r in oat if r["variant_factor"] == f_lo]),
                    "high": mean_at([r for r in oat if r["variant_factor"] == f_hi]),
                    "base": mean_at(list(base.values()))})
    out.sort(key=lambda e: -abs((e["high"] or 0.0) - (e["low"] or 0.0)))
    return out


__all__ = [
    "COLUMNS",
    "TIMING_COLUMNS",
    "RunSpec",
    "StabilityInterval",
    "Study",
    "StudyRun",
    "Variant",
    "base_variant",
    "decode_path",
    "dirichlet",
    "execute_run",
    "judgment_noise",
    "judgment_steps",
    "load_study",
    "monte_carlo_stats",
    "noisy_judgments",
    "one_at_a_time",
    "read_results",
    "route_distance",
    "run_study",
    "stability_intervals",
    "stepped_judgments",
    "tornado_data",
]
