"""Cost weights from expert judgments: AHP priorities, consistency, repair, group judgments and files."""

from __future__ import annotations

from .ahp import RANDOM_INDEX as RANDOM_INDEX
from .ahp import SAATY_SCALE as SAATY_SCALE
from .ahp import AHPResult as AHPResult
from .ahp import GroupPriorities as GroupPriorities
from .ahp import InconsistentJudgmentsWarning as InconsistentJudgmentsWarning
from .ahp import JudgmentChange as JudgmentChange
from .ahp import JudgmentMatrix as JudgmentMatrix
from .ahp import JudgmentResidual as JudgmentResidual
from .ahp import JudgmentScaleWarning as JudgmentScaleWarning
from .ahp import Repair as Repair
from .ahp import aggregate_judgments as aggregate_judgments
from .ahp import aggregate_priorities as aggregate_priorities
from .ahp import solve_ahp as solve_ahp
from .ahp import suggest_repair as suggest_repair
from .judgments import ExpertJudgments as ExpertJudgments
from .judgments import ExpertReport as ExpertReport
from .judgments import JudgmentSet as JudgmentSet
from .judgments import RepairedJudgment as RepairedJudgment
from .judgments import WeightsReport as WeightsReport
from .judgments import load_judgments as load_judgments
from .judgments import weights_from_file as weights_from_file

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
