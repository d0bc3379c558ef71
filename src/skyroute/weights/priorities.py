"""AHP priorities and consistency of one judgment matrix (formulas.md §1.5, Eq. 14): the principal
eigenvector or the row geometric means, ``lambda_max``, CI, CR, and the judgments that fit the rest worst."""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from ..checks import one_of
from ..core.terms import TERMS, Weights
from ..errors import InconsistentJudgmentsError, ScenarioError
from .matrix import RANDOM_INDEX, JudgmentMatrix, JudgmentResidual, format_ratio

METHODS = ("eigenvector", "geometric_mean")
ON_INCONSISTENT = ("raise", "warn", "accept")


class InconsistentJudgmentsWarning(UserWarning):
    """Judgments with CR at or above the threshold, accepted with ``on_inconsistent="warn"``."""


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


def consistency_ratio(a: np.ndarray) -> float:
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
    parts = [f"{r.i}/{r.j} = {format_ratio(r.value)}" for r in worst]
    fitted = [format_ratio(r.fitted, 2) for r in worst]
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
