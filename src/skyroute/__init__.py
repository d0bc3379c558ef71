"""skyroute: UAV path planning that plans, then refines."""

from __future__ import annotations

from .errors import (
    BackendUnavailableError as BackendUnavailableError,
)
from .errors import (
    InconsistentJudgmentsError as InconsistentJudgmentsError,
)
from .errors import (
    InfeasibleError as InfeasibleError,
)
from .errors import (
    ScenarioError as ScenarioError,
)
from .errors import (
    SkyrouteError as SkyrouteError,
)
from .errors import (
    SolverError as SolverError,
)
from .core.terms import TERMS as TERMS
from .core.terms import Weights as Weights

__version__ = "0.1.0"
