"""Local, step-by-step planners of Paper B: APF, Bug2, APF+Bug2, a faulty range sensor, ``simulate``.

All three planners share one stepping loop (``_stepper.run``) and one distance metric, the surface
clearance ``sdf - vehicle.radius`` (m).
"""

from __future__ import annotations

from ..params import Options, check_option
from ..params import jsonable_params as jsonable_params
from ..plan import Status as Status
from ..plan import Termination as Termination
from ._stepper import Event as Event
from ._stepper import EventKind as EventKind
from ._stepper import LocalPlanner as LocalPlanner
from ._stepper import Mode as Mode
from .apf import PotentialField as PotentialField
from .bug2 import Bug2 as Bug2
from .hybrid import PotentialFieldBug2 as PotentialFieldBug2
from .sensor import Sensor as Sensor
from .simulate import Simulation as Simulation
from .simulate import default_termination as default_termination
from .simulate import linear_target as linear_target
from .simulate import simulate as simulate

LOCAL_PLANNERS: dict[str, type[LocalPlanner]] = {cls.name: cls for cls in (PotentialField, Bug2, PotentialFieldBug2)}
"""The local planners by name (``apf``, ``bug2``, ``apf-bug2``)."""


def local_planner(name: str, **params) -> LocalPlanner:
    """A local planner instance from its name and hyperparameters."""
    check_option("simulate", "planner", name, Options(tuple(sorted(LOCAL_PLANNERS))))
    return LOCAL_PLANNERS[name](**params)


__all__ = [
    "LOCAL_PLANNERS",
    "local_planner",
    "Bug2",
    "Event",
    "EventKind",
    "LocalPlanner",
    "Mode",
    "PotentialField",
    "PotentialFieldBug2",
    "Sensor",
    "Simulation",
    "Status",
    "Termination",
    "default_termination",
    "jsonable_params",
    "linear_target",
    "simulate",
]
