"""Judgment matrices on Saaty's 1-9 scale: criteria, parsing, validation (reciprocity, scale bounds) and
the ``JudgmentMatrix`` built from a full matrix, an upper triangle or pairwise scores."""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from ..core.terms import TERMS
from ..errors import ScenarioError

# Saaty's random index RI(n), n = 1..15 (the table in most AHP texts; the dip at n = 12 is in the
# published table, not a typo). It caps the number of criteria, since CR needs RI.
RANDOM_INDEX: tuple[float, ...] = (
    0.0, 0.0, 0.58, 0.90, 1.12, 1.24, 1.32, 1.41, 1.45, 1.49, 1.51, 1.48, 1.56, 1.57, 1.59,
)  # fmt: skip
MAX_CRITERIA = len(RANDOM_INDEX)

# The 1-9 scale and its reciprocals, ascending: what a revised judgment is rounded to.
SAATY_SCALE: tuple[float, ...] = tuple(1.0 / k for k in range(9, 1, -1)) + tuple(
    float(k) for k in range(1, 10)
)
_LOG_SCALE = np.log(SAATY_SCALE)

# Relative tolerance of the reciprocity and scale-bound checks. TOML cannot write 1/3 as a number and
# users type 0.33; 5% passes every two-decimal reciprocal (0.11 .. 0.5), far below a real mistake
# (3 against 3 is 800%). The upper triangle is then taken as exact and the lower one rebuilt.
RECIPROCAL_RTOL = 0.05
_DIAGONAL_ATOL = 1e-9

# How far the two scores of one match may miss summing to 1 (0.7 + 0.3 is not exactly 1.0 in floats).
SCORE_SUM_TOL = 1e-6


class JudgmentScaleWarning(UserWarning):
    """A judgment lies outside Saaty's 1/9..9 scale (an error with ``strict=True``)."""


class JudgmentResidual(NamedTuple):
    """A judgment ``a[i, j]`` and the ratio ``fitted`` that all the other judgments imply for it."""

    i: str
    j: str
    value: float
    fitted: float


class JudgmentChange(NamedTuple):
    """One revised judgment: ``a[i, j]`` goes from ``old`` to ``new`` (``a[j, i]`` follows)."""

    i: str
    j: str
    old: float
    new: float


def check_criteria(criteria: Sequence[str]) -> tuple[str, ...]:
    """Criterion names as a tuple: unique, non-empty, without '/', at most ``MAX_CRITERIA``."""
    if isinstance(criteria, str) or not isinstance(criteria, Sequence):
        raise ScenarioError(f"must be a list of names, got {criteria!r}", field="criteria")
    names = tuple(criteria)
    for name in names:
        if not isinstance(name, str) or not name.strip() or "/" in name:
            raise ScenarioError(
                f"names must be non-empty strings without '/', got {name!r}", field="criteria"
            )
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        raise ScenarioError(f"duplicate name(s) {duplicates}", field="criteria")
    if not 1 <= len(names) <= MAX_CRITERIA:
        raise ScenarioError(
            f"need 1 to {MAX_CRITERIA} criteria (Saaty's random index stops there), got {len(names)}",
            field="criteria",
        )
    return names


def parse_number(value: object, field: str) -> float:
    """A judgment or score as a float; strings such as ``"1/3"`` are read as fractions."""
    if isinstance(value, bool):
        raise ScenarioError(f"must be a number, got {value!r}", field=field)
    if isinstance(value, int | float | np.integer | np.floating):
        return float(value)
    if isinstance(value, str) and len(value) <= 64:
        # Numerator and denominator as floats: Fraction("1e999999999") would build a billion-digit integer.
        num, slash, den = value.strip().partition("/")
        try:
            x = float(num) / float(den) if slash else float(num)
        except (ValueError, ZeroDivisionError):
            x = math.nan
        if math.isfinite(x):
            return x
    from ..limits import excerpt

    raise ScenarioError(f'must be a finite number or a fraction such as "1/3", got {excerpt(value)}', field=field)


def _parse_pair(key: str, criteria: tuple[str, ...], field: str) -> tuple[int, int]:
    parts = key.split("/") if isinstance(key, str) else []
    if len(parts) != 2:
        raise ScenarioError('keys must name two criteria as "a/b"', field=field)
    index = []
    for name in (p.strip() for p in parts):
        if name not in criteria:
            raise ScenarioError(f"unknown criterion {name!r}; criteria are {list(criteria)}", field=field)
        index.append(criteria.index(name))
    return index[0], index[1]


def format_ratio(value: float, digits: int = 3) -> str:
    # Judgments below 1 read best as reciprocals ("1/7"), as they are written on the scale.
    if value >= 1.0:
        return f"{value:.{digits}g}"
    return f"1/{1.0 / value:.{digits}g}"


def _validate(a: np.ndarray, criteria: tuple[str, ...], strict: bool, label, stacklevel: int = 4) -> None:
    """Check positivity, unit diagonal, reciprocity and the scale; ``label(i, j)`` names an entry."""
    n = len(criteria)
    for i, j in np.ndindex(n, n):
        if not (math.isfinite(a[i, j]) and a[i, j] > 0):
            raise ScenarioError(
                f"{criteria[i]}/{criteria[j]} must be a finite number > 0, got {a[i, j]!r}", field=label(i, j)
            )
    for i in range(n):
        if abs(a[i, i] - 1.0) > _DIAGONAL_ATOL:
            raise ScenarioError(
                f"a criterion compared with itself must be 1, got {a[i, i]:g}", field=label(i, i)
            )
    off_scale = []
    for i, j in zip(*np.triu_indices(n, 1), strict=True):
        if abs(a[i, j] * a[j, i] - 1.0) > RECIPROCAL_RTOL:
            raise ScenarioError(
                f"{criteria[j]}/{criteria[i]} = {a[j, i]:g} is not the reciprocal of "
                f"{criteria[i]}/{criteria[j]} = {a[i, j]:g}; set it to 1/{a[i, j]:g}",
                field=label(j, i),
            )
        if not 1.0 / 9.0 / (1 + RECIPROCAL_RTOL) <= a[i, j] <= 9.0 * (1 + RECIPROCAL_RTOL):
            off_scale.append((i, j))
    for i, j in off_scale:
        message = f"{criteria[i]}/{criteria[j]} = {format_ratio(a[i, j])} is outside Saaty's 1/9..9 scale"
        if strict:
            raise ScenarioError(message, field=label(i, j))
        warnings.warn(f"{label(i, j)}: {message}", JudgmentScaleWarning, stacklevel=stacklevel)


def _matrix_label(i: int, j: int) -> str:
    return f"matrix[{i}][{j}]"


@dataclass(frozen=True, eq=False)
class JudgmentMatrix:
    """A validated pairwise-comparison matrix: ``values[i, j]`` says how much criterion i outweighs j.

    Parameters
    ----------
    values : (n, n) array_like
        Positive, finite, unit diagonal, reciprocal within ``RECIPROCAL_RTOL`` (5%, so typed 0.33
        passes for 1/3). The upper triangle is kept as given, the lower one rebuilt as its reciprocal.
    criteria : sequence of str
        Names in row order; default the seven cost terms (``TERMS``), so a default matrix is 7 x 7.
    strict : bool
        Entries outside 1/9..9 raise ``ScenarioError`` instead of warning ``JudgmentScaleWarning``.

    Raises
    ------
    ScenarioError
        Naming the offending entry (``matrix[i][j]``) or ``criteria``.
    """

    values: np.ndarray
    criteria: tuple[str, ...] = TERMS
    strict: bool = field(default=False, kw_only=True)

    def __post_init__(self) -> None:
        criteria = check_criteria(self.criteria)
        n = len(criteria)
        try:
            a = np.array(self.values, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ScenarioError(f"must be an {n} x {n} array of numbers ({exc})", field="matrix") from None
        if a.shape != (n, n):
            raise ScenarioError(
                f"shape {a.shape} does not fit the {n} criteria {list(criteria)}; need ({n}, {n})",
                field="matrix",
            )
        _validate(a, criteria, self.strict, _matrix_label)
        self._store(a, criteria)

    def _store(self, a: np.ndarray, criteria: tuple[str, ...]) -> None:
        a = a.copy()
        lower = np.tril_indices(len(criteria), -1)
        a[lower] = 1.0 / a.T[lower]
        np.fill_diagonal(a, 1.0)
        a.setflags(write=False)
        object.__setattr__(self, "values", a)
        object.__setattr__(self, "criteria", criteria)

    @classmethod
    def _checked(cls, a: np.ndarray, criteria: tuple[str, ...], strict: bool = False) -> JudgmentMatrix:
        # For values validated by the caller under its own field names (judgments, scores, repairs).
        obj = object.__new__(cls)
        object.__setattr__(obj, "strict", strict)
        obj._store(a, criteria)
        return obj

    @classmethod
    def from_upper_triangle(
        cls, judgments: Mapping[str, float | str], criteria: Sequence[str] = TERMS, *, strict: bool = False
    ) -> JudgmentMatrix:
        """Matrix from one judgment per pair, keyed ``"a/b"`` (how much a outweighs b).

        Either orientation may be given (``"threat/length" = "1/5"``), but each pair only once, and
        every pair is required. Values may be numbers or fraction strings.
        """
        criteria = check_criteria(criteria)
        n = len(criteria)
        a = np.ones((n, n))
        keys: dict[tuple[int, int], str] = {}
        for key, raw in judgments.items():
            where = f'judgments."{key}"'
            i, j = _parse_pair(key, criteria, where)
            if i == j:
                raise ScenarioError("compares a criterion with itself; the diagonal is always 1", field=where)
            pair = (min(i, j), max(i, j))
            if pair in keys:
                raise ScenarioError(f'repeats the pair of "{keys[pair]}"; give each pair once', field=where)
            keys[pair] = key
            value = parse_number(raw, where)
            if not (math.isfinite(value) and value > 0):
                raise ScenarioError(f"must be a finite number > 0, got {raw!r}", field=where)
            a[i, j], a[j, i] = value, 1.0 / value
        _require_all_pairs(keys, criteria, "judgments")
        _validate(a, criteria, strict, lambda i, j: f'judgments."{keys[(min(i, j), max(i, j))]}"', 3)
        return cls._checked(a, criteria, strict)

    @classmethod
    def from_scores(
        cls, scores: Mapping[str, float | str], criteria: Sequence[str] = TERMS
    ) -> JudgmentMatrix:
        """Matrix from Paper A's round-robin match scores (formulas.md §1.5, Eq. 13).

        ``scores["a/b"] = s_ab`` in [0, 1] is a's share of the point of its match with b, so
        ``s_ab + s_ba = 1``; give one or both sides of each match (``"a/a"``, if given, must be 0.5).
        Judgments are ``a_ab = s_ab / s_ba`` clipped to [1/9, 9], so a score of 0.9 or more means 9.
        """
        criteria = check_criteria(criteria)
        n = len(criteria)
        s = np.full((n, n), np.nan)
        keys: dict[tuple[int, int], str] = {}
        for key, raw in scores.items():
            where = f'scores."{key}"'
            i, j = _parse_pair(key, criteria, where)
            value = parse_number(raw, where)
            if not 0.0 <= value <= 1.0:
                raise ScenarioError(
                    f"a match score must lie in [0, 1] (a match is worth 1 point), got {raw!r}", field=where
                )
            if i == j:
                if abs(value - 0.5) > SCORE_SUM_TOL:
                    raise ScenarioError(f"a criterion scores 0.5 against itself, got {raw!r}", field=where)
                continue
            if (i, j) in keys:
                raise ScenarioError(f'repeats "{keys[(i, j)]}"', field=where)
            keys[(i, j)] = key
            s[i, j] = value
        _require_all_pairs({(min(p), max(p)): k for p, k in keys.items()}, criteria, "scores")
        a = np.ones((n, n))
        for i, j in zip(*np.triu_indices(n, 1), strict=True):
            s_ij, s_ji = s[i, j], s[j, i]
            if math.isnan(s_ij):
                s_ij = 1.0 - s_ji
            elif math.isnan(s_ji):
                s_ji = 1.0 - s_ij
            elif abs(s_ij + s_ji - 1.0) > SCORE_SUM_TOL:
                raise ScenarioError(
                    f'"{keys[(i, j)]}" = {s_ij:g} and "{keys[(j, i)]}" = {s_ji:g} sum to {s_ij + s_ji:g}; '
                    "the two scores of a match must sum to 1",
                    field=f'scores."{keys[(j, i)]}"',
                )
            # A score of 1 (or 0) would mean an infinite ratio; the clip is part of the conversion.
            a[i, j] = 9.0 if s_ji <= s_ij / 9.0 else min(max(s_ij / s_ji, 1.0 / 9.0), 9.0)
        return cls._checked(a, criteria)

    @property
    def n(self) -> int:
        return len(self.criteria)

    def __getitem__(self, pair: tuple[str, str]) -> float:
        i, j = (self.criteria.index(name) for name in pair)
        return float(self.values[i, j])

    def with_judgment(self, i: str, j: str, value: float) -> JudgmentMatrix:
        """A copy with ``a[i, j] = value`` and ``a[j, i] = 1 / value``."""
        a = np.array(self.values)
        ii, jj = self.criteria.index(i), self.criteria.index(j)
        a[ii, jj], a[jj, ii] = value, 1.0 / value
        return JudgmentMatrix(a, self.criteria, strict=self.strict)

    def upper_triangle(self) -> dict[str, float]:
        """The judgments as ``{"a/b": a_ab}`` for a before b in ``criteria``."""
        c = self.criteria
        return {
            f"{c[i]}/{c[j]}": float(self.values[i, j])
            for i, j in zip(*np.triu_indices(self.n, 1), strict=True)
        }


def _require_all_pairs(keys: Mapping[tuple[int, int], str], criteria: tuple[str, ...], where: str) -> None:
    n = len(criteria)
    missing = [
        f'"{criteria[i]}/{criteria[j]}"'
        for i, j in zip(*np.triu_indices(n, 1), strict=True)
        if (i, j) not in keys
    ]
    if missing:
        raise ScenarioError(
            f"missing pair(s) {', '.join(missing)}; every pair of criteria needs a value", field=where
        )


def scale_index(value: float) -> int:
    """Index in ``SAATY_SCALE`` of the scale value nearest ``value`` (> 0) in log space."""
    return int(np.argmin(np.abs(_LOG_SCALE - math.log(value))))


def round_to_scale(value: float) -> float:
    """The 1-9 scale value (or reciprocal) nearest ``value`` (> 0) in log space."""
    return SAATY_SCALE[scale_index(value)]
