"""Group judgments: aggregation of individual judgments (AIJ) or of individual priorities (AIP)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..core.terms import Weights
from ..errors import ScenarioError
from .matrix import JudgmentMatrix
from .priorities import AHPResult, to_weights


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
