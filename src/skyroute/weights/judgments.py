"""Judgments files: the TOML in which a user states the AHP judgments behind the cost weights.

Format (one judgments form is required, everything else is optional)::

    criteria = ["length", "turn", "altitude"]   # default: the seven cost terms, in TERMS order
    aggregation = "aij"      # [[experts]] files only: "aij" (judgments, default) or "aip" (priorities)

    # exactly one of these three forms ...
    matrix = [[1, 3, 5], ["1/3", 1, 2], ["1/5", "1/2", 1]]   # full matrix, criteria order
    [judgments]              # upper triangle, each pair once; "a/b" = how much a outweighs b
    "length/turn" = 3
    [scores]                 # Paper A's match scores s_ab in [0, 1]; s_ba = 1 - s_ab unless given
    "length/turn" = 0.7

    # ... or several experts, each holding one of them
    [[experts]]
    name = "pilot"           # default "expert 1", "expert 2", ...
    weight = 2               # importance in the group, default 1
    [experts.judgments]
    "length/turn" = 3

Numbers may be written as fraction strings ("1/3"). Only the standard library's ``tomllib`` is used.
"""

from __future__ import annotations

import math
import os
import re
import tomllib
import warnings
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ..checks import one_of
from ..core.terms import TERMS, Weights
from ..errors import InconsistentJudgmentsError, ScenarioError
from .ahp import (
    METHODS,
    ON_INCONSISTENT,
    AHPResult,
    InconsistentJudgmentsWarning,
    JudgmentMatrix,
    JudgmentScaleWarning,
    Repair,
    aggregate_judgments,
    aggregate_priorities,
    check_criteria,
    parse_number,
    solve_ahp,
    suggest_repair,
    to_weights,
)

FORMS = ("matrix", "judgments", "scores")
AGGREGATIONS = ("aij", "aip")
_TOP_KEYS = ("criteria", "aggregation", *FORMS, "experts")
_EXPERT_KEYS = ("name", "weight", *FORMS)


@dataclass(frozen=True, eq=False)
class ExpertJudgments:
    """One expert's judgment matrix and importance in the group."""

    name: str
    matrix: JudgmentMatrix
    weight: float = 1.0


@dataclass(frozen=True, eq=False)
class JudgmentSet:
    """A loaded judgments file: one matrix (``group`` false, one unnamed expert) or several experts."""

    source: str
    criteria: tuple[str, ...]
    experts: tuple[ExpertJudgments, ...]
    group: bool
    aggregation: str = "aij"

    @property
    def matrix(self) -> JudgmentMatrix:
        """The file's matrix, or for a group the experts' aggregated judgments (AIJ)."""
        if not self.group:
            return self.experts[0].matrix
        return aggregate_judgments(
            [e.matrix for e in self.experts], expert_weights=[e.weight for e in self.experts]
        )


def _relocated(exc: ScenarioError, source: str, prefix: str) -> ScenarioError:
    # Re-anchor an error raised on a matrix at its place in the file (experts[1].judgments."a/b").
    message = str(exc)
    for part in (exc.source, exc.field):
        if part and message.startswith(f"{part}: "):
            message = message[len(part) + 2 :]
    field = prefix + exc.field if exc.field else (prefix.rstrip(".") or None)
    return ScenarioError(message, field=field, source=source)


def _read_toml(source: str) -> dict:
    try:
        with open(source, "rb") as f:
            return tomllib.load(f)
    except OSError as exc:
        raise ScenarioError(f"cannot read the judgments file ({exc.strerror})", source=source) from None
    except UnicodeDecodeError:
        raise ScenarioError("not UTF-8 text", source=source) from None
    except tomllib.TOMLDecodeError as exc:
        text = str(exc)
        where = re.search(r"\(at line (\d+), column (\d+)\)", text)
        field = f"line {where[1]}, column {where[2]}" if where else None
        reason = text[: where.start()].strip() if where else text
        raise ScenarioError(f"not valid TOML: {reason}", field=field, source=source) from None


def _check_keys(table: dict, allowed: tuple[str, ...], prefix: str, source: str) -> None:
    for key in table:
        if key not in allowed:
            raise ScenarioError(
                f"unknown key; expected one of {list(allowed)}", field=prefix + key, source=source
            )


def _one_form(table: dict, forms: tuple[str, ...], prefix: str, source: str) -> str:
    found = [k for k in forms if k in table]
    if len(found) != 1:
        wanted = ", ".join(f"`{prefix}{k}`" for k in forms)
        got = f"found {', '.join(prefix + k for k in found)}" if found else "found none"
        raise ScenarioError(
            f"give exactly one of {wanted}; {got}",
            field=(prefix + found[0]) if found else prefix.rstrip(".") or None,
            source=source,
        )
    return found[0]


def _rows(value: object, n: int, where: str) -> np.ndarray:
    if not isinstance(value, list) or len(value) != n:
        raise ScenarioError(f"must be a list of {n} rows, one per criterion", field=where)
    a = np.empty((n, n))
    for i, row in enumerate(value):
        if not isinstance(row, list) or len(row) != n:
            raise ScenarioError(f"row must hold {n} numbers, one per criterion", field=f"{where}[{i}]")
        for j, entry in enumerate(row):
            a[i, j] = parse_number(entry, f"{where}[{i}][{j}]")
    return a


def _matrix(form: str, value: object, criteria: tuple[str, ...], source: str, prefix: str) -> JudgmentMatrix:
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            if form == "matrix":
                matrix = JudgmentMatrix(_rows(value, len(criteria), "matrix"), criteria)
            elif not isinstance(value, dict):
                raise ScenarioError(f'must be a table of "a/b" = value, got {value!r}', field=form)
            elif form == "judgments":
                matrix = JudgmentMatrix.from_upper_triangle(value, criteria)
            else:
                matrix = JudgmentMatrix.from_scores(value, criteria)
    except ScenarioError as exc:
        raise _relocated(exc, source, prefix) from None
    for w in caught:
        if issubclass(w.category, JudgmentScaleWarning):
            warnings.warn(f"{source}: {prefix}{w.message}", JudgmentScaleWarning, stacklevel=4)
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    return matrix


def _experts(value: object, criteria: tuple[str, ...], source: str) -> tuple[ExpertJudgments, ...]:
    if not isinstance(value, list) or not value or not all(isinstance(t, dict) for t in value):
        raise ScenarioError("must be one or more [[experts]] tables", field="experts", source=source)
    experts: list[ExpertJudgments] = []
    for k, table in enumerate(value):
        prefix = f"experts[{k}]."
        _check_keys(table, _EXPERT_KEYS, prefix, source)
        name = table.get("name", f"expert {k + 1}")
        if not isinstance(name, str) or not name.strip():
            raise ScenarioError(
                f"must be a non-empty string, got {name!r}", field=prefix + "name", source=source
            )
        if any(e.name == name for e in experts):
            raise ScenarioError(f"expert {name!r} appears twice", field=prefix + "name", source=source)
        weight = table.get("weight", 1.0)
        if (
            isinstance(weight, bool)
            or not isinstance(weight, int | float)
            or not (math.isfinite(weight) and weight > 0)
        ):
            raise ScenarioError(
                f"must be a number > 0, got {weight!r}", field=prefix + "weight", source=source
            )
        form = _one_form(table, FORMS, prefix, source)
        experts.append(
            ExpertJudgments(name, _matrix(form, table[form], criteria, source, prefix), float(weight))
        )
    return tuple(experts)


def load_judgments(path: str | os.PathLike) -> JudgmentSet:
    """Read and validate a judgments file (format in this module's docstring).

    Raises
    ------
    ScenarioError
        Naming the file and the field (``experts[1].judgments."length/threat"``), or the line and
        column of a TOML syntax error.
    """
    source = os.fspath(path)
    data = _read_toml(source)
    _check_keys(data, _TOP_KEYS, "", source)
    try:
        criteria = check_criteria(data.get("criteria", TERMS))
    except ScenarioError as exc:
        raise _relocated(exc, source, "") from None
    form = _one_form(data, (*FORMS, "experts"), "", source)
    aggregation = data.get("aggregation", "aij")
    if form != "experts" and "aggregation" in data:
        raise ScenarioError("applies to [[experts]] files only", field="aggregation", source=source)
    if aggregation not in AGGREGATIONS:
        raise ScenarioError(
            f"must be one of {list(AGGREGATIONS)}, got {aggregation!r}", field="aggregation", source=source
        )
    if form == "experts":
        return JudgmentSet(source, criteria, _experts(data["experts"], criteria, source), True, aggregation)
    matrix = _matrix(form, data[form], criteria, source, "")
    return JudgmentSet(source, criteria, (ExpertJudgments("", matrix),), False, aggregation)


class RepairedJudgment(NamedTuple):
    """A suggested revision; ``expert`` is None for a single-matrix file (or the group's aggregate)."""

    expert: str | None
    i: str
    j: str
    old: float
    new: float


def _tagged(expert: str | None, repair: Repair | None) -> tuple[RepairedJudgment, ...]:
    return () if repair is None else tuple(RepairedJudgment(expert, *c) for c in repair.changes)


def _changes_dict(changes) -> list[dict]:
    return [{"expert": c.expert, "i": c.i, "j": c.j, "old": c.old, "new": c.new} for c in changes]


@dataclass(frozen=True, eq=False)
class ExpertReport:
    """One expert's own priorities and consistency within a group file."""

    name: str
    weight: float
    result: AHPResult
    repair: Repair | None

    def to_dict(self) -> dict:
        r = self.result
        return {
            "name": self.name,
            "weight": self.weight,
            "weights": r.as_dict(),
            "lambda_max": r.lambda_max,
            "ci": r.ci,
            "cr": r.cr,
            "consistent": r.consistent,
            "repair": _changes_dict(_tagged(self.name, self.repair)),
        }


@dataclass(frozen=True, eq=False)
class WeightsReport:
    """The weights a judgments file yields, their consistency and, when inconsistent, the repair.

    For ``aggregation="aip"`` there is no group matrix: ``lambda_max``, ``ci`` and ``cr`` are those of
    the least consistent expert, since each expert's priorities enter the result directly.
    ``aggregation`` is None for a single-matrix file; ``experts`` is empty then.
    """

    source: str
    criteria: tuple[str, ...]
    weights: np.ndarray
    lambda_max: float
    ci: float
    cr: float
    consistent: bool
    method: str
    aggregation: str | None
    repair: tuple[RepairedJudgment, ...]
    repaired_cr: float | None
    experts: tuple[ExpertReport, ...]

    def as_weights(self) -> Weights:
        return to_weights(self.criteria, self.weights)

    def to_dict(self) -> dict:
        return {
            "source": self.source,
            "criteria": list(self.criteria),
            "method": self.method,
            "aggregation": self.aggregation,
            "weights": dict(zip(self.criteria, self.weights.tolist(), strict=True)),
            "lambda_max": self.lambda_max,
            "ci": self.ci,
            "cr": self.cr,
            "consistent": self.consistent,
            "repair": _changes_dict(self.repair),
            "repaired_cr": self.repaired_cr,
            "experts": [e.to_dict() for e in self.experts],
        }


def _solve_checked(matrix, where: str, method: str, cr_threshold: float, on_inconsistent: str) -> AHPResult:
    # Solve once leniently, then re-raise or warn with the file's name in front of the message.
    result = solve_ahp(matrix, method=method, cr_threshold=cr_threshold, on_inconsistent="accept")
    if result.consistent or on_inconsistent == "accept":
        return result
    try:
        solve_ahp(matrix, method=method, cr_threshold=cr_threshold, on_inconsistent="raise")
    except InconsistentJudgmentsError as exc:
        message = f"{where}: {exc}"
        if on_inconsistent == "raise":
            raise InconsistentJudgmentsError(message, cr=exc.cr, worst=exc.worst) from None
        warnings.warn(message, InconsistentJudgmentsWarning, stacklevel=3)
    return result


def _group_cr(matrices, weights, aggregation: str, method: str, cr_threshold: float) -> float:
    if aggregation == "aij":
        return solve_ahp(aggregate_judgments(matrices, expert_weights=weights), on_inconsistent="accept").cr
    return max(
        solve_ahp(m, method=method, cr_threshold=cr_threshold, on_inconsistent="accept").cr for m in matrices
    )


def weights_from_file(
    path: str | os.PathLike,
    *,
    method: str = "eigenvector",
    on_inconsistent: str = "raise",
    cr_threshold: float = 0.1,
    aggregation: str | None = None,
) -> WeightsReport:
    """Weights from a judgments file, with lambda_max, CI, CR and, when inconsistent, a suggested repair.

    Parameters
    ----------
    method, on_inconsistent, cr_threshold
        As for :func:`solve_ahp`. A group is judged on its aggregated matrix (AIJ) or on every expert
        (AIP); each expert's CR is reported either way.
    aggregation : {"aij", "aip"}, optional
        Overrides the file's ``aggregation`` for ``[[experts]]`` files.

    Raises
    ------
    ScenarioError
        A malformed file (see :func:`load_judgments`) or option.
    InconsistentJudgmentsError
        With ``on_inconsistent="raise"``; the message starts with the file (and expert) name.
    """
    one_of(method, "method", METHODS)
    one_of(on_inconsistent, "on_inconsistent", ON_INCONSISTENT)
    judgments = load_judgments(path)
    source = judgments.source
    if aggregation is not None:
        one_of(aggregation, "aggregation", AGGREGATIONS)
    options = {"method": method, "cr_threshold": cr_threshold, "on_inconsistent": on_inconsistent}

    if not judgments.group:
        matrix = judgments.matrix
        r = _solve_checked(matrix, source, **options)
        repair = None if r.consistent else suggest_repair(matrix, cr_threshold)
        return WeightsReport(
            source, r.criteria, r.weights, r.lambda_max, r.ci, r.cr, r.consistent, method, None,
            _tagged(None, repair), None if repair is None else repair.cr, (),
        )  # fmt: skip

    agg = aggregation or judgments.aggregation
    lenient = {**options, "on_inconsistent": "accept"}
    experts = []
    for e in judgments.experts:
        r = solve_ahp(e.matrix, **lenient)
        experts.append(
            ExpertReport(
                e.name, e.weight, r, None if r.consistent else suggest_repair(e.matrix, cr_threshold)
            )
        )
    matrices = [e.matrix for e in judgments.experts]
    expert_weights = [e.weight for e in judgments.experts]
    if agg == "aij":
        group = judgments.matrix
        r = _solve_checked(group, f"{source}: aggregated judgments of {len(experts)} experts", **options)
        weights, lambda_max, ci, cr, consistent = r.weights, r.lambda_max, r.ci, r.cr, r.consistent
    else:
        g = aggregate_priorities([e.result for e in experts], expert_weights=expert_weights)
        worst = max(experts, key=lambda e: e.result.cr)
        if not g.consistent:
            _solve_checked(
                judgments.experts[experts.index(worst)].matrix, f"{source}: expert {worst.name!r}", **options
            )
        weights, consistent = g.weights, g.consistent
        lambda_max, ci, cr = worst.result.lambda_max, worst.result.ci, worst.result.cr

    repair: tuple[RepairedJudgment, ...] = ()
    repaired_cr = None
    if not consistent:
        repair = tuple(c for e in experts for c in _tagged(e.name, e.repair))
        if repair:
            fixed = [e.repair.matrix if e.repair else m for e, m in zip(experts, matrices, strict=True)]
            repaired_cr = _group_cr(fixed, expert_weights, agg, method, cr_threshold)
        else:
            # Every expert is consistent but their aggregate is not: only the group matrix can be repaired.
            fix = suggest_repair(judgments.matrix, cr_threshold)
            repair, repaired_cr = _tagged(None, fix), fix.cr
    return WeightsReport(
        source, judgments.criteria, weights, lambda_max, ci, cr, consistent, method, agg, repair, repaired_cr,
        tuple(experts),
    )  # fmt: skip
