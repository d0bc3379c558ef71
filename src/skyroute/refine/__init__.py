"""Trajectory refinement: resample, convex smoothing (OSQP), corridor NLP (CasADi/IPOPT), verification (FCL).

:func:`refine` is the entry point; ``skyroute.refine(plan, ...)`` is the same function, bound on the
top-level package (``skyroute.refine`` names the function there, this subpackage is
``skyroute.refine`` only in ``import skyroute.refine.verify``-style imports). Heavy backends load
on first use only.
"""

from __future__ import annotations

from .pipeline import refine as refine

# Results and the verifier load no numerical backend (casadi and osqp load inside ``refine`` only).
from .result import RefineStatus as RefineStatus
from .result import SolveReport as SolveReport
from .result import StageRecord as StageRecord
from .result import Trajectory as Trajectory
from .verify import Tolerances as Tolerances
from .verify import Verification as Verification

__all__ = ["refine", "RefineStatus", "SolveReport", "StageRecord", "Trajectory", "Tolerances", "Verification"]
# (the checker itself is ``skyroute.refine.verify.verify``; re-exporting it would shadow its module)
