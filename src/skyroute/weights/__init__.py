"""Cost weights from expert judgments: AHP priorities, consistency, repair, group judgments and files."""

from __future__ import annotations

from .aggregate import GroupPriorities as GroupPriorities
from .aggregate import aggregate_judgments as aggregate_judgments
from .aggregate import aggregate_priorities as aggregate_priorities
from .judgment_file import ExpertJudgments as ExpertJudgments
from .judgment_file import JudgmentSet as JudgmentSet
from .judgment_file import load_judgments as load_judgments
from .judgments import ExpertReport as ExpertReport
from .judgments import RepairedJudgment as RepairedJudgment
from .judgments import WeightsReport as WeightsReport
from .judgments import weights_from_file as weights_from_file
from .matrix import RANDOM_INDEX as RANDOM_INDEX
from .matrix import SAATY_SCALE as SAATY_SCALE
from .matrix import JudgmentChange as JudgmentChange
from .matrix import JudgmentMatrix as JudgmentMatrix
from .matrix import JudgmentResidual as JudgmentResidual
from .matrix import JudgmentScaleWarning as JudgmentScaleWarning
from .priorities import AHPResult as AHPResult
from .priorities import InconsistentJudgmentsWarning as InconsistentJudgmentsWarning
from .priorities import solve_ahp as solve_ahp
from .repair import Repair as Repair
from .repair import suggest_repair as suggest_repair

__all__ = [
    "RANDOM_INDEX",
    "SAATY_SCALE",
    "AHPResult",
    "GroupPriorities",
    "InconsistentJudgmentsWarning",
    "JudgmentChange",
    "JudgmentMatrix",
    "JudgmentResidual",
    "JudgmentScaleWarning",
    "Repair",
    "aggregate_judgments",
    "aggregate_priorities",
    "solve_ahp",
    "suggest_repair",
    "ExpertJudgments",
    "ExpertReport",
    "JudgmentSet",
    "RepairedJudgment",
    "WeightsReport",
    "load_judgments",
    "weights_from_file",
]
