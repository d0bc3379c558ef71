"""The fewest judgment revisions that make a judgment matrix consistent (``suggest_repair``).

cvxpy is imported inside the L1 fit only, so importing this module stays cheap.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from ..errors import BackendUnavailableError, SolverError
from .matrix import JudgmentChange, JudgmentMatrix, round_to_scale
from .priorities import consistency_ratio, solve_ahp

# suggest_repair searches every subset of this many largest-residual judgments for the fewest changes.
_REPAIR_SEARCH = 8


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
            suspects.append((residual, int(i), int(j), fitted, round_to_scale(fitted)))
    suspects.sort(key=lambda s: -s[0])
    rounded = [(i, j, new) for _, i, j, _, new in suspects if not math.isclose(new, a[i, j])]

    def revised(changes) -> np.ndarray:
        b = np.array(a)
        for i, j, new in changes:
            b[i, j], b[j, i] = new, 1.0 / new
        return b

    def result(changes) -> Repair:
        b = revised(changes)
        cr = consistency_ratio(b)
        c = matrix.criteria
        log = tuple(JudgmentChange(c[i], c[j], float(a[i, j]), float(new)) for i, j, new in changes)
        return Repair(log, cr, before.cr, cr < cr_threshold, JudgmentMatrix._checked(b, c, matrix.strict))

    top = rounded[:_REPAIR_SEARCH]
    for k in range(1, len(top) + 1):
        passing = [
            (cr, combo)
            for combo in itertools.combinations(top, k)
            if (cr := consistency_ratio(revised(combo))) < cr_threshold
        ]
        if passing:
            return result(min(passing, key=lambda p: p[0])[1])
    for k in range(len(top) + 1, len(rounded) + 1):
        if consistency_ratio(revised(rounded[:k])) < cr_threshold:
            return result(rounded[:k])
    return result([(i, j, fitted) for _, i, j, fitted, _ in suspects])
