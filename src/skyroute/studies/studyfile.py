"""Reading a study file (TOML) into the arguments of a :class:`~skyroute.studies.spec.Study`.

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

import os
import tomllib
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..checks import integer
from ..core.terms import TERMS, Weights
from ..errors import ScenarioError
from .variants import Variant, base_variant, dirichlet, judgment_noise, judgment_steps, one_at_a_time

_TOP_KEYS = ("name", "scenarios", "planners", "seeds", "refine", "resolution", "max_iterations",
             "planner_params", "refine_options", "weights")
_WEIGHT_KEYS = ("base", "one_at_a_time", "dirichlet", "judgments")
_OAT_KEYS = ("factors", "terms")
_DIRICHLET_KEYS = ("n", "concentration", "seed")
_JUDGMENT_KEYS = ("file", "steps", "noise", "n", "seed")


def parse_study(path: str | os.PathLike) -> dict[str, Any]:
    """The keyword arguments of :class:`~skyroute.studies.spec.Study` that a TOML study file defines.

    Raises
    ------
    ScenarioError
        Naming the file and the field (``weights.dirichlet.concentration``), or the TOML line.
    """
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
        count = integer(seeds, "seeds", low=1, source=src)
        from ..limits import check

        check("study_runs", count, field="seeds", source=src)  # before list(range(count)) is built
        seeds = list(range(count))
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
    return dict(
        scenarios=tuple(scenarios), variants=variants, planners=tuple(planners), seeds=tuple(seeds),
        refine=tuple(refine), resolution=data.get("resolution"), max_iterations=data.get("max_iterations"),
        planner_params=params, refine_options=refine_options, name=name, base_dir=str(base_dir), source=src,
    )  # fmt: skip


def _variants_from(table: Any, base_dir: Path, src: str) -> tuple[Variant, ...]:
    from ..weights.judgment_file import load_judgments
    from ..weights.judgments import weights_from_file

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
