"""OMPL (pip package ``ompl`` 2.x, nanobind bindings) on skyroute's collision geometry.

Each world becomes a ``RealVectorStateSpace`` of its dimension (2 or 3) over the scenario bounds. State
validity and motion validity both come from skyroute's ``CollisionWorld``, so OMPL sees exactly the
obstacles skyroute sees:

- a state is valid when the vehicle's ball there touches nothing (FCL, through the same broad-phase
  manager the lattice uses) *and* the analytic clearance is positive — FCL models prisms, annuli and
  meshes as surfaces, so a point inside one would otherwise read as free — and, in 3D, when it lies in
  the altitude band (the lattice excludes those points too);
- a motion is valid when the capsule swept along it is clear (``CollisionWorld.segments_clear``): a
  continuous check, not OMPL's default sampling at a resolution, which is what lets OMPL's simplified
  paths graze corners in the published figures.

The objective is path length; after ``solve(budget)`` an exact solution is shortened with
``PathSimplifier.simplifyMax``. OMPL knows nothing of turn or climb limits, which is the point of
counting how often its paths break them.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .scoring import Run, World

PLANNERS: dict[str, str] = {
    "RRT*": "RRTstar",
    "Informed RRT*": "InformedRRTstar",
    "BIT*": "BITstar",
    "PRM*": "PRMstar",
    "RRT-Connect": "RRTConnect",
}
"""Display name -> ``ompl.geometric`` class name."""

_SEEDED: list[int] = []


def available() -> tuple[bool, str]:
    """Whether OMPL imports, and its version or the reason it does not."""
    try:
        from importlib.metadata import version

        from ompl import base as ob  # noqa: F401
        from ompl import geometric as og  # noqa: F401
    except Exception as exc:  # ImportError, or a broken native library (OSError)
        return False, f"ompl unavailable: {type(exc).__name__}: {exc}"
    try:
        return True, f"ompl {version('ompl')}"
    except Exception:  # metadata missing in a source build: still usable
        return True, "ompl (version unknown)"


def seed(value: int) -> None:
    """Seed OMPL's global RNG once per process (OMPL ignores later calls once an RNG exists)."""
    if _SEEDED:
        return
    from ompl import util as ou

    ou.setLogLevel(ou.LOG_NONE)  # OMPL logs every planner start to stderr; the table says what matters
    ou.RNG.setSeed(int(value))
    _SEEDED.append(int(value))


@dataclass(eq=False)
class OmplWorld:
    """Space information for one world, built once and reused by every planner and run."""

    world: World
    si: object
    space: object
    validator: object  # kept referenced: OMPL holds it by pointer

    @classmethod
    def build(cls, w: World) -> OmplWorld:
        from ompl import base as ob

        s = w.scenario
        dim = s.dim
        space = ob.RealVectorStateSpace(dim)
        bounds = ob.RealVectorBounds(dim)
        for i in range(dim):
            bounds.setLow(i, float(s.bounds.lo[i]))
            bounds.setHigh(i, float(s.bounds.hi[i]))
        space.setBounds(bounds)
        si = ob.SpaceInformation(space)
        cw = w.world
        band = s.vehicle.altitude if dim == 3 else None

        def coords(state) -> np.ndarray:
            return np.array([[state[i] for i in range(dim)]])

        def state_valid(state) -> bool:
            p = coords(state)
            if band is not None:
                agl = float(s.altitude_agl(p)[0])
                if not band.min <= agl <= band.max:
                    return False
            return bool(s.clearance(p)[0] > 0.0) and bool(cw.segments_clear(p, p)[0])

        class CapsuleMotionValidator(ob.MotionValidator):
            """Swept-capsule check of a straight motion between two states (FCL, continuous)."""

            def checkMotion(self, a, b) -> bool:  # noqa: N802 (OMPL's name)
                return bool(cw.segments_clear(coords(a), coords(b))[0])

        si.setStateValidityChecker(state_valid)
        validator = CapsuleMotionValidator(si)
        si.setMotionValidator(validator)
        si.setup()
        return cls(w, si, space, validator)

    def _state(self, point) -> object:
        st = self.si.allocState()
        for i, v in enumerate(np.asarray(point, float)):
            st[i] = float(v)
        return st

    def solve(self, planner: str, budget_s: float, *, simplify: bool = True) -> Run:
        """Run one planner for ``budget_s`` seconds; the path only when OMPL reports an exact solution."""
        from ompl import base as ob
        from ompl import geometric as og

        s = self.world.scenario
        t0 = time.perf_counter()
        pdef = ob.ProblemDefinition(self.si)
        pdef.setStartAndGoalStates(self._state(s.start_point), self._state(s.goal_point))
        pdef.setOptimizationObjective(ob.PathLengthOptimizationObjective(self.si))
        algo = getattr(og, PLANNERS[planner])(self.si)
        algo.setProblemDefinition(pdef)
        algo.setup()
        t1 = time.perf_counter()
        status = algo.solve(float(budget_s))
        t2 = time.perf_counter()
        if not pdef.hasExactSolution():
            # An approximate solution stops short of the goal: for this benchmark it is no path.
            return Run(None, t2 - t1, time.perf_counter() - t0, status=str(status.asString()))
        path = pdef.getSolutionPath()
        if simplify:
            og.PathSimplifier(self.si).simplifyMax(path)
        dim = s.dim
        pts = np.array([[st[i] for i in range(dim)] for st in path.getStates()], float)
        return Run(pts, t2 - t1, time.perf_counter() - t0, status=str(status.asString()))
