"""ACO: Paper A's ant colony (formulas.md §1.6) on the shared colony engine."""

from __future__ import annotations

from ._colony import ColonyPlanner
from .base import register


@register
class AntColony(ColonyPlanner):
    """Ant colony optimisation on the lattice (Paper A, Eqs. 15-18).

    Node pheromone, transition ``tau_j^alpha * eta_ij^beta`` with ``eta_j = r / d(j, G)``
    (``distance="euclidean"``; the default ``"geodesic"`` is the reduced cost against the lattice's
    (node, heading) cost-to-go), ACS local update (``xi``, ``tau0``), global update (``rho``, ``Q / J``)
    on the iteration-best and global-best paths, ``tau`` clamped to ``[tau_min, tau_max]``. Every
    parameter and engine choice is documented in :mod:`skyroute.core.planners._colony` (how the
    defaults were chosen: ``benchmarks/README.md``); this class adds nothing to the engine's defaults
    (its ``eta_factor`` is None: the engine's ``eta`` as it is). ``heuristic="paper"`` is Paper A as
    written (``eta = r / d``).

    Examples
    --------
    >>> AntColony(n_ants=30, alpha=1.0, beta=4.0, rho=0.2)  # doctest: +SKIP
    """

    name = "aco"
