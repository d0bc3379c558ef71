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

import numpy as np

from ..core.terms import TERMS
from ..errors import ScenarioError
from .aggregate import aggregate_judgments
from .matrix import JudgmentMatrix, JudgmentScaleWarning, check_criteria, parse_number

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
