"""Global planners on the lattice. Importing this package registers them."""

from ..params import Param as Param
from .aca import AntColonyPotentialField as AntColonyPotentialField
from .aco import AntColony as AntColony
from .base import REGISTRY as REGISTRY
from .base import Planner as Planner
from .base import make_planner as make_planner
from .base import register as register
from .lattice_search import LatticeSearch as LatticeSearch

__all__ = ["REGISTRY", "Param", "Planner", "make_planner", "register", "LatticeSearch", "AntColony", "AntColonyPotentialField"]
