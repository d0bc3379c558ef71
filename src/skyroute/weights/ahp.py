"""Analytic hierarchy process: judgment matrices, priorities, consistency, repair and group judgments.

Paper A sets the seven cost weights from expert judgments on Saaty's 1-9 scale (formulas.md §1.5,
Eqs. 12-14). The formulas are the textbook ones: priorities are the principal eigenvector of the
judgment matrix ``A w = lambda_max w`` (or the row geometric means), ``CI = (lambda_max - n) / (n - 1)``
and ``CR = CI / RI(n)`` with Saaty's random index; judgments are accepted when ``CR < 0.1``.

cvxpy is imported inside :func:`suggest_repair` only, so importing this module stays cheap.
"""

from __future__ import annotations

import itertools
import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from ..checks import one_of
from ..core.terms import TERMS, Weights
from ..errors import BackendUnavailableError, InconsistentJudgmentsError, ScenarioError, SolverError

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
# suggest_repair searches every subset of this many largest-residual judgments for the fewest changes.
_REPAIR_SEARCH = 8

METHODS = ("eigenvector", "geometric_mean")
ON_INCONSISTENT = ("raise", "warn", "accept")


class JudgmentScaleWarning(UserWarning):
    """A judgment lies outside Saaty's 1/9..9 scale (an error with ``strict=True``)."""


class InconsistentJudgmentsWarning(UserWarning):
    """Judgments with CR at or above the threshold, accepted with ``on_inconsistent="warn"``."""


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


def _fmt(value: float, digits: int = 3) -> str:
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
        message = f"{criteria[i]}/{criteria[j]} = {_fmt(a[i, j])} is outside Saaty's 1/9..9 scale"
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


def to_weights(criteria: tuple[str, ...], weights: np.ndarray) -> Weights:
    """Priorities over the seven cost terms (any order of ``criteria``) as cost :class:`Weights`."""
    if sorted(criteria) != sorted(TERMS):
        raise ScenarioError(
            f"criteria {list(criteria)} are not the cost terms {list(TERMS)}; they cannot be cost weights",
            field="criteria",
        )
    return Weights.from_dict(dict(zip(criteria, weights.tolist(), strict=True)))


@dataclass(frozen=True, eq=False)
class AHPResult:
    """Priorities of one judgment matrix with their consistency.

    ``weights`` is (n,), sums to 1, in ``criteria`` order. ``lambda_max`` is the principal eigenvalue
    of the matrix whatever the method, so CI and CR are Saaty's for both methods.
    """

    criteria: tuple[str, ...]
    weights: np.ndarray
    lambda_max: float
    ci: float
    cr: float
    consistent: bool
    method: str

    def as_weights(self) -> Weights:
        """The priorities as cost ``Weights`` (criteria must be the seven cost terms, in any order)."""
        return to_weights(self.criteria, self.weights)

    def as_dict(self) -> dict[str, float]:
        return dict(zip(self.criteria, self.weights.tolist(), strict=True))


def _principal(a: np.ndarray) -> tuple[float, np.ndarray]:
    """Perron eigenvalue and eigenvector (normalised to sum 1) of a positive matrix."""
    values, vectors = np.linalg.eig(a)
    k = int(np.argmax(values.real))
    # The Perron vector has one sign; abs removes eig's arbitrary global sign.
    w = np.abs(vectors[:, k].real)
    w /= w.sum()
    # One power step polishes eig's rounding; it leaves the Perron vector where it is.
    w = a @ w
    w /= w.sum()
    # lambda_max >= n for every positive reciprocal matrix; anything below is rounding.
    return max(float(values[k].real), float(len(a))), w


def _geometric_mean(a: np.ndarray) -> np.ndarray:
    w = np.exp(np.log(a).mean(axis=1))
    return w / w.sum()


def _consistency(lambda_max: float, n: int) -> tuple[float, float]:
    if n <= 2:  # every reciprocal 1x1 or 2x2 matrix is consistent
        return 0.0, 0.0
    ci = (lambda_max - n) / (n - 1)
    return ci, ci / RANDOM_INDEX[n - 1]


def _cr(a: np.ndarray) -> float:
    return _consistency(_principal(a)[0], len(a))[1]


def _worst(matrix: JudgmentMatrix) -> list[JudgmentResidual]:
    """The judgments that fit the rest worst: within half the largest log residual, at most three.

    Residuals ``r_ij = log a_ij - log(w_i / w_j)`` are taken against the geometric-mean priorities,
    the log least-squares fit, whatever the solve method: they are a linear projection of the
    judgment errors, so one bad judgment among n stands out (``(1 - 2/n) d`` against ``d/n`` for its
    neighbours), where the eigenvector smears it over its row and column. Every judgment has leverage
    ``2/n`` in that fit, so the ratio the other judgments imply is ``a_ij exp(-r_ij / (1 - 2/n))``.
    """
    a, c, n = matrix.values, matrix.criteria, matrix.n
    x = np.log(a).mean(axis=1)
    rows = []
    for i, j in zip(*np.triu_indices(n, 1), strict=True):
        r = math.log(a[i, j]) - (x[i] - x[j])
        rest = float(a[i, j] * math.exp(-r / (1 - 2 / n)))
        rows.append((abs(r), JudgmentResidual(c[i], c[j], float(a[i, j]), rest)))
    rows.sort(key=lambda row: -row[0])
    return [judgment for r, judgment in rows[:3] if r >= 0.5 * rows[0][0]]


def _inconsistency_message(worst: list[JudgmentResidual], cr: float, threshold: float) -> str:
    parts = [f"{r.i}/{r.j} = {_fmt(r.value)}" for r in worst]
    fitted = [_fmt(r.fitted, 2) for r in worst]
    if len(worst) == 1:
        head = f"judgment {parts[0]} is inconsistent with the rest (fitted {fitted[0]})"
        it = "it"
    else:
        listed = ", ".join(f"{p} (fitted {f})" for p, f in zip(parts, fitted, strict=True))
        head = f"judgments {listed} are inconsistent with the rest"
        it = "them"
    return f"{head}; CR = {cr:.2g} >= {threshold:g}; revise {it} or call suggest_repair()"


def solve_ahp(
    matrix: JudgmentMatrix,
    *,
    method: str = "eigenvector",
    cr_threshold: float = 0.1,
    on_inconsistent: str = "raise",
) -> AHPResult:
    """Priorities, lambda_max, CI and CR of a judgment matrix (formulas.md §1.5, Eq. 14).

    Parameters
    ----------
    matrix : JudgmentMatrix
        An array is accepted too and validated with the default criteria.
    method : {"eigenvector", "geometric_mean"}
        Principal eigenvector ``A w = lambda_max w``, or row geometric means ``(prod_j a_ij)^(1/n)``;
        both normalised to sum 1 and equal on a consistent matrix.
    cr_threshold : float
        Judgments are consistent when ``CR < cr_threshold`` (Saaty's 0.1).
    on_inconsistent : {"raise", "warn", "accept"}
        What to do when ``CR >= cr_threshold``; the result records ``consistent`` either way.

    Raises
    ------
    InconsistentJudgmentsError
        ``CR >= cr_threshold`` with ``on_inconsistent="raise"``; names the judgments that fit the
        rest worst (largest ``|log a_ij - log(w_i / w_j)|``, listed in ``worst``) and carries ``cr``.
    """
    one_of(method, "method", METHODS)
    one_of(on_inconsistent, "on_inconsistent", ON_INCONSISTENT)
    if (
        isinstance(cr_threshold, bool)
        or not isinstance(cr_threshold, int | float)
        or not 0 < cr_threshold <= 1
    ):
        raise ScenarioError(f"must be a number in (0, 1], got {cr_threshold!r}", field="cr_threshold")
    if not isinstance(matrix, JudgmentMatrix):
        matrix = JudgmentMatrix(matrix)
    a = matrix.values
    lambda_max, w = _principal(a)
    if method == "geometric_mean":
        w = _geometric_mean(a)
    w.setflags(write=False)
    ci, cr = _consistency(lambda_max, matrix.n)
    result = AHPResult(matrix.criteria, w, lambda_max, ci, cr, cr < cr_threshold, method)
    if not result.consistent and on_inconsistent != "accept":
        worst = _worst(matrix)
        message = _inconsistency_message(worst, cr, cr_threshold)
        if on_inconsistent == "raise":
            raise InconsistentJudgmentsError(message, cr=cr, worst=worst)
        warnings.warn(message, InconsistentJudgmentsWarning, stacklevel=2)
    return result


@dataclass(frozen=True, eq=False)
class Repair:
    """Judgment changes that bring CR under the threshold, as :func:`suggest_repair` proposes them."""

    changes: tuple[JudgmentChange, ...]
    cr: float
    cr_before: float
    consistent: bool
    matrix: JudgmentMatrix


def _l1_log_fit(a: np.ndarray) -> np.ndarray:
    """``x`` minimising ``sum_{i<j} |log a_ij - (x_i - x_j)|`` with ``sum x = 0`` (an LP, via cvxpy)."""
    try:
        import cvxpy as cp
    except ImportError as exc:
        raise BackendUnavailableError("suggest_repair needs cvxpy for its L1 fit; pip install cvxpy") from exc
    n = len(a)
    i, j = np.triu_indices(n, 1)
    d = np.zeros((len(i), n))
    d[np.arange(len(i)), i] = 1.0
    d[np.arange(len(i)), j] = -1.0
    x = cp.Variable(n)
    problem = cp.Problem(cp.Minimize(cp.norm1(d @ x - np.log(a[i, j]))), [cp.sum(x) == 0])
    problem.solve()
    if problem.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or x.value is None:
        raise SolverError(f"the L1 fit of the judgments failed with status {problem.status!r}")
    return np.asarray(x.value, dtype=float)


def _round_to_scale(value: float) -> float:
    return SAATY_SCALE[int(np.argmin(np.abs(_LOG_SCALE - math.log(value))))]


def suggest_repair(matrix: JudgmentMatrix, cr_threshold: float = 0.1) -> Repair:
    """The fewest judgment revisions that bring CR under ``cr_threshold``.

    A robust L1 fit of ``log a_ij ~ x_i - x_j`` ignores a few bad judgments instead of spreading them
    over the rest, so the judgments it fits worst are the suspects. Each suspect is revised to its
    fitted ratio ``exp(x_i - x_j)`` rounded to the 1-9 scale. Every subset of the eight worst suspects
    is tried, smallest first (lowest CR among equals); failing that, suspects are revised one at a
    time in residual order; failing that (rounding can keep CR up), to the unrounded fitted ratios.

    Raises
    ------
    BackendUnavailableError
        cvxpy is not installed.
    """
    if not isinstance(matrix, JudgmentMatrix):
        matrix = JudgmentMatrix(matrix)
    before = solve_ahp(matrix, cr_threshold=cr_threshold, on_inconsistent="accept")
    if before.consistent:
        return Repair((), before.cr, before.cr, True, matrix)
    a = matrix.values
    x = _l1_log_fit(a)
    suspects = []
    for i, j in zip(*np.triu_indices(matrix.n, 1), strict=True):
        residual = abs(math.log(a[i, j]) - (x[i] - x[j]))
        if residual > 1e-6:
            fitted = math.exp(x[i] - x[j])
            suspects.append((residual, int(i), int(j), fitted, _round_to_scale(fitted)))
    suspects.sort(key=lambda s: -s[0])
    rounded = [(i, j, new) for _, i, j, _, new in suspects if not math.isclose(new, a[i, j])]

    def revised(changes) -> np.ndarray:
        b = np.array(a)
        for i, j, new in changes:
            b[i, j], b[j, i] = new, 1.0 / new
        return b

    def result(changes) -> Repair:
        b = revised(changes)
        cr = _cr(b)
        c = matrix.criteria
        log = tuple(JudgmentChange(c[i], c[j], float(a[i, j]), float(new)) for i, j, new in changes)
        return Repair(log, cr, before.cr, cr < cr_threshold, JudgmentMatrix._checked(b, c, matrix.strict))

    top = rounded[:_REPAIR_SEARCH]
    for k in range(1, len(top) + 1):
        passing = [
            (cr, combo)
            for combo in itertools.combinations(top, k)
            if (cr := _cr(revised(combo))) < cr_threshold
        ]
        if passing:
            return result(min(passing, key=lambda p: p[0])[1])
    for k in range(len(top) + 1, len(rounded) + 1):
        if _cr(revised(rounded[:k])) < cr_threshold:
            return result(rounded[:k])
    return result([(i, j, fitted) for _, i, j, fitted, _ in suspects])


def _expert_weights(expert_weights: Sequence[float] | None, count: int) -> np.ndarray:
    if expert_weights is None:
        return np.full(count, 1.0 / count)
    w = np.asarray(expert_weights, dtype=float)
    if w.shape != (count,) or not np.all(np.isfinite(w)) or np.any(w < 0) or w.sum() <= 0:
        raise ScenarioError(
            f"need {count} finite non-negative numbers, not all zero, got {list(expert_weights)!r}",
            field="expert_weights",
        )
    return w / w.sum()


def _same_criteria(items: Sequence, what: str) -> tuple[str, ...]:
    if not items:
        raise ScenarioError("need at least one", field=what)
    criteria = items[0].criteria
    for k, item in enumerate(items):
        if item.criteria != criteria:
            raise ScenarioError(
                f"criteria {list(item.criteria)} differ from {list(criteria)}", field=f"{what}[{k}]"
            )
    return criteria


def aggregate_judgments(
    matrices: Sequence[JudgmentMatrix], *, expert_weights: Sequence[float] | None = None
) -> JudgmentMatrix:
    """Group matrix by aggregation of individual judgments (AIJ): element-wise (weighted) geometric mean.

    The geometric mean keeps the matrix reciprocal and on the scale; solve it with :func:`solve_ahp`.
    """
    criteria = _same_criteria(matrices, "matrices")
    w = _expert_weights(expert_weights, len(matrices))
    logs = np.stack([np.log(m.values) for m in matrices])
    return JudgmentMatrix._checked(np.exp(np.tensordot(w, logs, axes=1)), criteria)


@dataclass(frozen=True, eq=False)
class GroupPriorities:
    """Group priorities by aggregation of individual priorities (AIP), with each expert's CR."""

    criteria: tuple[str, ...]
    weights: np.ndarray
    expert_cr: tuple[float, ...]
    consistent: bool

    def as_weights(self) -> Weights:
        return to_weights(self.criteria, self.weights)


def aggregate_priorities(
    results: Sequence[AHPResult], *, expert_weights: Sequence[float] | None = None
) -> GroupPriorities:
    """Group priorities (AIP): (weighted) geometric mean of the experts' priorities, renormalised to sum 1.

    ``consistent`` holds when every expert's result is consistent, since each enters directly.
    """
    criteria = _same_criteria(results, "results")
    w = _expert_weights(expert_weights, len(results))
    g = np.exp(np.tensordot(w, np.log(np.stack([r.weights for r in results])), axes=1))
    g /= g.sum()
    g.setflags(write=False)
    return GroupPriorities(criteria, g, tuple(r.cr for r in results), all(r.consistent for r in results))
