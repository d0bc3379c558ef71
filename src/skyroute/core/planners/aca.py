"""ACA: Paper A's ant colony with a potential-field heuristic (formulas.md §1.7-1.8)."""

from __future__ import annotations

import numpy as np

from ..distance import sdf_gradient
from ..params import Param
from ..problem import Problem
from ._colony import COLONY_PARAMS, PAPER_DEFAULTS, ColonyPlanner
from .base import register
from .colony_model import ColonyGraph, step_model

_A_FLOOR = 0.2  # Paper A: the control factor never drops below 0.2, so the field stays active
_RHO_FLOOR = 0.5  # repulsion distances are floored at half a lattice step (the lattice cannot resolve closer)


@register
class AntColonyPotentialField(ColonyPlanner):
    """The colony of :class:`~skyroute.core.planners.aco.AntColony` with Paper A's hybrid heuristic.

    ``eta*_ij = eta_j + a_eff * lambda * |F_i| * max(cos theta_ij, 0)`` (Eq. 24), where ``F_i`` is the
    artificial-potential-field resultant at node ``i`` (Khatib, Eqs. 19-21: attraction to the goal plus
    repulsion from every obstacle and no-fly zone within ``d0``), ``theta_ij`` the angle between
    ``F_i`` and the move ``i -> j``, and ``a_eff = max(0.2, min(1, d(i, G) / D) * (K - k) / K)``
    (Eqs. 23-24; ``D = D_factor * d(S, G)``, ``k`` the 0-based iteration, ``K`` the budget).

    Escape near the goal (Paper A's weight adjustment): within ``d_th`` of the goal the attraction
    gain grows as ``k_a * d_th / d`` and the repulsion gain shrinks as ``k_r * d / d_th``, so the
    potential is lowest at the goal even beside an obstacle.

    Scales (formulas.md §3.8 leaves them open): distances in the field are in lattice steps (``d0`` and
    ``d_th`` too) and ``|F|`` is divided by the attraction at the start, ``k_a * d(S, G)``. With the
    default heuristic the field term is measured in units of the move's own ``eta``,
    ``eta* = eta * (1 + a_eff * lambda * |F| * max(cos theta, 0))``; with ``heuristic="paper"`` it is
    added to ``eta = r / d`` as Eq. 24 writes it (:meth:`eta_factor`). The field is computed once per
    lattice and cached on the problem. How ``lambda`` was chosen: ``benchmarks/README.md``.
    """

    name = "aca"
    PAPER = {**PAPER_DEFAULTS, "lam": 1.0}
    PARAMS = {
        **COLONY_PARAMS,
        "lam": Param(float, 0.0, 100.0, 0.25, doc="lambda: weight of the potential-field term"),
        "D_factor": Param(float, 1.0, 100.0, 1.0, doc="D = D_factor * d(start, goal) in a = d(i, G) / D"),
        "k_a": Param(float, 0.0, None, 1.0, closed="neither", doc="attraction gain"),
        "k_r": Param(float, 0.0, None, 1.0, doc="repulsion gain"),
        "d0": Param(float, 0.0, None, 3.0, closed="neither", doc="repulsion range (lattice steps)"),
        "d_th": Param(float, 0.0, None, 3.0, doc="escape threshold distance to the goal (lattice steps)"),
    }

    def eta_factor(self, problem: Problem, iteration: int, K: int) -> np.ndarray:
        """Per-(node, slot) factor ``eta* / eta`` (n, k) for 0-based ``iteration`` of ``K`` (Eq. 24).

        Default heuristic: ``1 + lam a_eff |F| cos+`` (the field in units of the move's own ``eta``).
        ``heuristic="paper"``: Eq. 24 as written, ``eta* = eta + a_eff lam |F| cos+`` with ``eta = r/d``,
        so the factor is ``1 + a_eff lam |F| cos+ d(j, G) / r``.
        """
        along, a = self._field(problem)
        fade = max(K - iteration, 0) / max(K, 1)
        if float(a.max()) * fade <= _A_FLOOR:  # every node at the floor: one factor for the rest of the run,
            # kept, so the engine sees the same object and reuses its inverse
            key = ("aca_floor_factor", self.heuristic, self.lam, *self._field_key())
            return problem.cache(key, lambda: _read_only(self._factor(problem, along, np.maximum(_A_FLOOR, a * fade))))
        return self._factor(problem, along, np.maximum(_A_FLOOR, a * fade))

    def _factor(self, problem: Problem, along: np.ndarray, a_eff: np.ndarray) -> np.ndarray:
        """Eq. 24's factor (n, k) for the control factors ``a_eff`` (n,)."""
        if self.heuristic == "paper":
            return 1.0 + (self.lam * a_eff)[:, None] * along * self._dist_steps(problem)
        return 1.0 + (self.lam * a_eff)[:, None] * along

    def _dist_steps(self, problem: Problem) -> np.ndarray:
        """``1/eta = d(j, G) / r`` per (node, slot) of the paper step model (n, k), 0 where absent."""
        def build():
            move = step_model(problem, "paper", 0.0).move[: problem.lattice.n_nodes]
            out = np.where(np.isfinite(move), move, 0.0)
            out.setflags(write=False)
            return out
        return problem.cache("aca_paper_dist", build)

    def _field(self, problem: Problem) -> tuple[np.ndarray, np.ndarray]:
        """(``|F_i| max(cos theta_ij, 0)`` scaled, (n, k); ``min(1, d(i, G) / D)``, (n,)), cached."""
        return problem.cache(("aca_field", *self._field_key()), lambda: _potential_field(problem, *self._field_key()))

    def _field_key(self) -> tuple[float, ...]:
        return self.k_a, self.k_r, self.d0, self.d_th, self.D_factor


def _read_only(x: np.ndarray) -> np.ndarray:
    x.setflags(write=False)
    return x


def _potential_field(problem: Problem, k_a: float, k_r: float, d0: float, d_th: float, D_factor: float):
    """Khatib field at every lattice node, projected on every edge; see ``AntColonyPotentialField``."""
    s = problem.scenario
    lat = problem.lattice
    g = ColonyGraph.of(problem)
    r = lat.resolution
    P = lat.points
    n = lat.n_nodes
    d_sg = max(float(np.linalg.norm(P[lat.goal] - P[lat.start])), r)
    to_goal = P[lat.goal] - P
    d = np.linalg.norm(to_goal, axis=1) / r  # lattice steps
    near_goal = d < d_th
    gain_a = np.where(near_goal, k_a * d_th / np.maximum(d, _RHO_FLOOR), k_a)
    gain_r = np.where(near_goal, k_r * d / max(d_th, 1e-12), k_r)
    force = gain_a[:, None] * to_goal / r  # F_att = -k_a (X - X_G), in lattice steps
    shapes = [*s.obstacles, *s.no_fly] + ([s.terrain] if s.terrain is not None else [])
    for shape in shapes:
        rho = (shape.sdf(P) - s.vehicle.radius) / r
        close = np.flatnonzero(rho < d0)
        if close.size == 0:
            continue
        rc = np.maximum(rho[close], _RHO_FLOOR)
        push = gain_r[close] * (1.0 / rc - 1.0 / d0) / rc**2
        force[close] += push[:, None] * sdf_gradient([shape], P[close])
    along = np.einsum("nkd,nd->nk", g.unit[:n], force) / (k_a * d_sg / r)  # |F_att(start)| = 1
    along = np.where(lat.mask, np.maximum(along, 0.0), 0.0)
    a = np.minimum(1.0, np.linalg.norm(to_goal, axis=1) / (D_factor * d_sg))
    along.setflags(write=False)
    a.setflags(write=False)
    return along, a
