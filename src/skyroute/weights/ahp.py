"""Analytic hierarchy process: judgment matrices, priorities, consistency, repair and group judgments.

Paper A sets the seven cost weights from expert judgments on Saaty's 1-9 scale (formulas.md §1.5,
Eqs. 12-14). The formulas are the textbook ones: priorities are the principal eigenvector of the
judgment matrix ``A w = lambda_max w`` (or the row geometric means), ``CI = (lambda_max - n) / (n - 1)``
and ``CR = CI / RI(n)`` with Saaty's random index; judgments are accepted when ``CR < 0.1``.

This module is the AHP's public face; the parts live in ``matrix.py`` (judgment matrices and their
checks), ``priorities.py`` (the solve), ``repair.py`` (``suggest_repair``) and ``aggregate.py`` (groups).
cvxpy is imported inside :func:`suggest_repair` only, so importing this module stays cheap.
"""

from __future__ import annotations

from .aggregate import GroupPriorities as GroupPriorities
from .aggregate import aggregate_judgments as aggregate_judgments
from .aggregate import aggregate_priorities as aggregate_priorities
from .matrix import MAX_CRITERIA as MAX_CRITERIA
from .matrix import RANDOM_INDEX as RANDOM_INDEX
from .matrix import RECIPROCAL_RTOL as RECIPROCAL_RTOL
from .matrix import SAATY_SCALE as SAATY_SCALE
from .matrix import SCORE_SUM_TOL as SCORE_SUM_TOL
from .matrix import JudgmentChange as JudgmentChange
from .matrix import JudgmentMatrix as JudgmentMatrix
from .matrix import JudgmentResidual as JudgmentResidual
from .matrix import JudgmentScaleWarning as JudgmentScaleWarning
from .matrix import check_criteria as check_criteria
from .matrix import parse_number as parse_number
from .priorities import METHODS as METHODS
from .priorities import ON_INCONSISTENT as ON_INCONSISTENT
from .priorities import AHPResult as AHPResult
from .priorities import InconsistentJudgmentsWarning as InconsistentJudgmentsWarning
from .priorities import solve_ahp as solve_ahp
from .priorities import to_weights as to_weights
from .repair import Repair as Repair
from .repair import suggest_repair as suggest_repair
