"""skyroute: UAV path planning that plans, then refines."""

from __future__ import annotations

from .core.terms import TERMS as TERMS
from .core.terms import CostBreakdown as CostBreakdown
from .core.terms import Normalizer as Normalizer
from .core.terms import Weights as Weights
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

__version__ = "0.1.0"
from .api import fly as fly
from .api import plan as plan
from .api import planners as planners
from .api import run_study as run_study
from .api import simulate as simulate
from .core.cost import CostModel as CostModel
from .core.plan import Plan as Plan
from .core.plan import Status as Status
from .core.plan import Termination as Termination
from .core.problem import Problem as Problem
from .core.scenario import Scenario as Scenario
from .io import load_scenario as load_scenario
from .io import save_scenario as save_scenario

# Binds the function over the subpackage's name. The subpackage is imported here, eagerly, so that no
# later first import of it can rebind ``skyroute.refine`` to the module.
from .refine import refine as refine
