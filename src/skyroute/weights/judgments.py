"""The weights a judgments file yields (``weights_from_file``): priorities, consistency and, when the
judgments are inconsistent, the suggested repair, for one matrix or a group of experts. The file format
and its reader are in ``judgment_file.py``.
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass
from typing import NamedTuple

from ..checks import one_of
from ..errors import InconsistentJudgmentsError
from .aggregate import aggregate_judgments, aggregate_priorities
from .judgment_file import AGGREGATIONS as AGGREGATIONS
from .judgment_file import FORMS as FORMS
from .judgment_file import ExpertJudgments as ExpertJudgments
from .judgment_file import JudgmentSet as JudgmentSet
from .judgment_file import load_judgments as load_judgments
from .priorities import (
    METHODS,
    ON_INCONSISTENT,
    AHPResult,
    InconsistentJudgmentsWarning,
    solve_ahp,
)
from .repair import Repair, suggest_repair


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
class WeightsReport(AHPResult):
    """The weights a judgments file yields, their consistency and, when inconsistent, the repair: an
    :class:`~.priorities.AHPResult` with where it came from.

    For ``aggregation="aip"`` there is no group matrix: ``lambda_max``, ``ci`` and ``cr`` are those of
    the least consistent expert, since each expert's priorities enter the result directly.
    ``aggregation`` is None for a single-matrix file; ``experts`` is empty then.
    """

    source: str = ""
    aggregation: str | None = None
    repair: tuple[RepairedJudgment, ...] = ()
    repaired_cr: float | None = None
    experts: tuple[ExpertReport, ...] = ()

    def to_dict(self) -> dict:
        return {
            "source": self.source,
            "criteria": list(self.criteria),
            "method": self.method,
            "aggregation": self.aggregation,
            "weights": self.as_dict(),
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
            r.criteria, r.weights, r.lambda_max, r.ci, r.cr, r.consistent, method, source=source,
            repair=_tagged(None, repair), repaired_cr=None if repair is None else repair.cr,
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
        judgments.criteria, weights, lambda_max, ci, cr, consistent, method, source=source, aggregation=agg,
        repair=repair, repaired_cr=repaired_cr, experts=tuple(experts),
    )  # fmt: skip
