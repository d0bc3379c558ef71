"""Trajectory refinement: resample, convex smoothing (OSQP), corridor NLP (CasADi/IPOPT), verification (FCL).

``skyroute.refine(plan, ...)`` calls :func:`refine`; the module itself is callable so that the
subpackage and the function share one name. Heavy backends load on first use only.
"""

from __future__ import annotations

import sys
import types

# Results and the verifier load no numerical backend (casadi and osqp load inside ``refine`` only).
from .pipeline import RefineStatus as RefineStatus
from .pipeline import SolveReport as SolveReport
from .pipeline import StageRecord as StageRecord
from .pipeline import Trajectory as Trajectory
from .verify import Tolerances as Tolerances
from .verify import Verification as Verification

__all__ = ["refine", "RefineStatus", "SolveReport", "StageRecord", "Trajectory", "Tolerances", "Verification"]
# (the checker itself is ``skyroute.refine.verify.verify``; re-exporting it would shadow its module)


def refine(plan, **options):
    """Refine a discrete plan into a verified trajectory. See ``skyroute.refine.pipeline.refine``."""
    from .pipeline import refine as _refine

    return _refine(plan, **options)


class _CallableModule(types.ModuleType):
    def __call__(self, plan, **options):
        return refine(plan, **options)


sys.modules[__name__].__class__ = _CallableModule
