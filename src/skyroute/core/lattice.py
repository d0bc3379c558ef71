"""The search lattice shared by every discrete planner.

Lattice points sit at multiples of the resolution from ``bounds.min`` (2D 8-connected, 3D
26-connected). A point is a node when the vehicle, centred there, does not overlap any obstacle or
no-fly zone (touching a surface is allowed); an edge is kept when the capsule swept along it does not
enter any (no corner cutting). Start and goal are joined to their nearest lattice nodes by clear
segments.

Building is vectorised: analytic signed distances certify most edges at once (two balls of free
space around the endpoints cover the segment when their radii add up to its length), a batched
bisection settles most of the rest, and only the few edges that graze a surface go to FCL.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np

from .. import limits
from ..errors import ScenarioError
from .collision import CollisionWorld
from .scenario import Scenario

_TOUCH = 1e-9  # clearances within this of zero count as touching, not overlapping (m)


def offsets(dim: int) -> np.ndarray:
    """Neighbour offsets in lattice steps: (8, 2) in 2D, (26, 3) in 3D, in a fixed order."""
    steps = [o for o in itertools.product((-1, 0, 1), repeat=dim) if any(o)]
    return np.asarray(steps, dtype=np.int64)


def default_resolution(scenario: Scenario, target_nodes: int | None = None) -> float:
    """A resolution (m) that resolves the world's gaps while keeping the lattice to a few 10^4 nodes (2D)."""
    target = target_nodes or (20_000 if scenario.dim == 2 else 15_000)
    extent = scenario.bounds.hi - scenario.bounds.lo
    by_size = float((np.prod(extent) / target) ** (1.0 / scenario.dim))
    res = max(by_size, scenario.straight_distance / 400.0)
    res = min(res, max(scenario.feature_size / 2.0, by_size / 4.0))
    # Round up to a 1-2-2.5-5 number so lattices stay on readable coordinates, and on up that ladder
    # while the lattice would exceed the limits: a default must never be refused (a 6 x 3 km world with
    # 60 m shapes asked for 50 m and 4.09 GB). Only an explicit resolution meets the limit's error.
    res = _ladder(res, 0.999)
    while not _fits(scenario, res):
        res = _ladder(res, 1.001)
    return res


def _ladder(res: float, above: float) -> float:
    """The smallest 1-2-2.5-5 number (m) at or beyond ``above * res``."""
    mag = 10 ** math.floor(math.log10(res) + 1e-9)  # 1000 is 10^3, not 10^2.999...
    return float(min(m * mag for m in (1, 2, 2.5, 5, 10, 20) if m * mag >= res * above))


def _fits(scenario: Scenario, resolution: float) -> bool:
    """Whether a lattice at ``resolution`` (m) is within the point and memory limits."""
    points = limits.grid_points(scenario.bounds.lo, scenario.bounds.hi, resolution)
    return (points <= limits.limit("lattice_points")
            and limits.lattice_bytes(points, scenario.dim) <= limits.limit("lattice_bytes"))


def check_size(scenario: Scenario, resolution: float) -> None:
    """Refuse, before allocating, a lattice over ``limits`` in points or estimated memory (exact integers)."""
    points = limits.grid_points(scenario.bounds.lo, scenario.bounds.hi, resolution)
    hint = f"; at {resolution:g} m; use a coarser resolution or "
    try:
        limits.check("lattice_points", points, field="resolution")
        limits.check("lattice_bytes", limits.lattice_bytes(points, scenario.dim), field="resolution")
    except ScenarioError as exc:
        message = str(exc).removeprefix("resolution: ").replace("; use ", hint, 1)
        raise ScenarioError(message, field="resolution") from None


@dataclass(frozen=True, eq=False)
class Lattice:
    """A lattice graph over a scenario.

    Attributes
    ----------
    points : (n, dim) float array, node positions (m). Nodes ``start`` and ``goal`` are included.
    neighbors : (n, k) int array, neighbour node index per offset (-1 where absent).
    mask : (n, k) bool array, whether the edge is usable.
    edge_length : (n, k) float array (m).
    start, goal : node indices of the start and goal.
    """

    scenario: Scenario
    resolution: float
    shape: tuple[int, ...]
    points: np.ndarray
    neighbors: np.ndarray
    mask: np.ndarray
    edge_length: np.ndarray
    start: int
    goal: int
    n_grid: int
    stats: dict = field(default_factory=dict)

    @property
    def n_nodes(self) -> int:
        return len(self.points)

    @property
    def n_edges(self) -> int:
        """Number of undirected lattice edges (start/goal links included)."""
        return int(self.mask.sum() // 2)

    def edges(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Directed edge list ``(src, dst, length)``."""
        src, slot = np.nonzero(self.mask)
        return src, self.neighbors[src, slot], self.edge_length[src, slot]

    def to_csgraph(self):
        """scipy.sparse CSR adjacency weighted by edge length (m)."""
        from scipy.sparse import csr_matrix

        src, dst, w = self.edges()
        return csr_matrix((w, (src, dst)), shape=(self.n_nodes, self.n_nodes))

    @classmethod
    def build(cls, scenario: Scenario, resolution: float | None = None, *, world: CollisionWorld | None = None) -> Lattice:
        """Build the lattice of ``scenario`` at ``resolution`` (m; default from :func:`default_resolution`)."""
        res = float(resolution) if resolution is not None else default_resolution(scenario)
        if not math.isfinite(res) or res <= 0:
            raise ScenarioError(f"must be a positive number of metres, got {resolution!r}", field="resolution")
        lo, hi = scenario.bounds.lo, scenario.bounds.hi
        check_size(scenario, res)
        shape = tuple(int(math.floor((top - bottom) / res + 1e-9)) + 1 for bottom, top in zip(lo, hi, strict=True))
        n_grid = math.prod(shape)
        dim = scenario.dim
        idx = np.indices(shape).reshape(dim, -1).T
        grid = lo + idx * res
        clearance = scenario.clearance(grid)
        free = clearance >= -_TOUCH
        if dim == 3:
            band = scenario.vehicle.altitude
            if band is not None:
                agl = scenario.altitude_agl(grid)
                free &= (agl >= band.min - _TOUCH) & (agl <= band.max + _TOUCH)

        # Compact node numbering: free grid points first, then start and goal as extra nodes.
        node_of = np.full(n_grid, -1, dtype=np.int64)
        free_ids = np.flatnonzero(free)
        node_of[free_ids] = np.arange(free_ids.size)
        offs = offsets(dim)
        strides = np.array([int(np.prod(shape[d + 1 :])) for d in range(dim)], dtype=np.int64)
        pts = grid[free_ids]
        cl = clearance[free_ids]
        nb_idx = idx[free_ids][:, None, :] + offs[None, :, :]
        inside = np.all((nb_idx >= 0) & (nb_idx < np.asarray(shape)), axis=2)
        flat = np.where(inside, (nb_idx * strides).sum(axis=2), 0)
        nbr = np.where(inside, node_of[flat], -1)
        lengths = np.broadcast_to(np.linalg.norm(offs, axis=1) * res, nbr.shape).copy()

        # Check each undirected edge once (from its lower-index end), then mirror.
        cand = (nbr > np.arange(len(pts))[:, None])
        src, slot = np.nonzero(cand)
        dst = nbr[src, slot]
        world = world or CollisionWorld(scenario)
        ok, counts = _edges_clear(scenario, world, pts[src], pts[dst], cl[src], cl[dst])
        mask = np.zeros_like(nbr, dtype=bool)
        mask[src[ok], slot[ok]] = True
        opposite = np.array([np.flatnonzero(np.all(offs == -o, axis=1))[0] for o in offs])
        mask[dst[ok], opposite[slot[ok]]] = True
        nbr = np.where(mask, nbr, -1)

        lattice_pts, nbr, mask, lengths, s_node, g_node, n_links = _attach_endpoints(
            scenario, world, pts, nbr, mask, lengths, res
        )
        stats = {"grid_points": n_grid, "free_points": int(free_ids.size), "endpoint_links": n_links, **counts}
        return cls(scenario, res, shape, lattice_pts, nbr, mask, lengths, s_node, g_node, n_grid, stats)


def _edges_clear(scenario: Scenario, world: CollisionWorld, a, b, ca, cb, depth: int = 6):
    """Vectorised edge test; returns (ok (m,) bool, counters)."""
    m = len(a)
    ok = np.zeros(m, bool)
    undecided = np.ones(m, bool)
    L = np.linalg.norm(b - a, axis=1)
    # FCL is the judge of every path and its round shapes are tessellated conservatively: the analytic
    # certificates must clear them by the tessellation error (0 in worlds of exact FCL primitives), so
    # that every lattice edge also passes ``world.segments_clear``.
    margin = 2.0 * world.tessellation_error * (1.0 + 1e-6)
    certified = ca + cb >= L + margin
    ok[certified] = True
    undecided[certified] = False
    n_cert = int(certified.sum())
    # Batched bisection: split each undecided edge into 2^d pieces and test piece clearances.
    for d in range(1, depth + 1):
        ids = np.flatnonzero(undecided)
        if ids.size == 0:
            break
        parts = 2**d
        t = np.linspace(0.0, 1.0, parts + 1)
        samples = a[ids, None, :] + t[None, :, None] * (b[ids] - a[ids])[:, None, :]
        c = scenario.clearance(samples.reshape(-1, a.shape[1])).reshape(len(ids), parts + 1)
        blocked = np.any(c < -_TOUCH, axis=1)
        covered = np.all(c[:, :-1] + c[:, 1:] >= (L[ids] / parts)[:, None] + margin, axis=1)
        undecided[ids[blocked]] = False
        good = covered & ~blocked
        ok[ids[good]] = True
        undecided[ids[good]] = False
    rest = np.flatnonzero(undecided)
    if rest.size:
        ok[rest] = world.segments_clear(a[rest], b[rest])
    return ok, {"edges_checked": m, "edges_certified_sdf": n_cert, "edges_fcl": int(rest.size)}


def _attach_endpoints(scenario, world, pts, nbr, mask, lengths, res):
    """Snap start and goal onto coincident nodes, or add them as nodes joined to nearby free nodes by clear segments."""
    n, k = nbr.shape
    points = [pts]
    links_of: dict[int, list[tuple[int, float]]] = {}
    ends = []
    for p in (scenario.start_point, scenario.goal_point):
        d = np.linalg.norm(pts - p, axis=1) if n else np.zeros(0)
        if n and d.min() <= 1e-9 * max(1.0, res):
            ends.append(int(np.argmin(d)))
            continue
        node = n + len(links_of)
        near = np.flatnonzero(d <= res * math.sqrt(scenario.dim) + 1e-9)
        near = near[np.argsort(d[near])]
        if near.size:
            near = near[world.segments_clear(np.repeat(p[None], near.size, 0), pts[near])]
        links_of[node] = [(int(j), float(d[j])) for j in near]
        ends.append(node)
        points.append(p[None])
    s_node, g_node = ends
    if s_node in links_of and g_node in links_of:
        gap = float(np.linalg.norm(scenario.start_point - scenario.goal_point))
        if gap <= res * math.sqrt(scenario.dim) and world.segments_clear(scenario.start_point[None], scenario.goal_point[None])[0]:
            links_of[s_node].append((g_node, gap))
    total = n + len(links_of)
    pairs = [(u, v, dist) for u, lst in links_of.items() for v, dist in lst]
    pairs += [(v, u, dist) for u, v, dist in pairs]
    extra = np.zeros(total, int)
    for u, _, _ in pairs:
        extra[u] += 1
    width = k + int(extra.max(initial=0))
    nbr2 = np.full((total, width), -1, np.int64)
    mask2 = np.zeros((total, width), bool)
    len2 = np.zeros((total, width))
    nbr2[:n, :k], mask2[:n, :k], len2[:n, :k] = nbr, mask, lengths
    fill = np.full(total, k)
    for u, v, dist in pairs:
        nbr2[u, fill[u]], mask2[u, fill[u]], len2[u, fill[u]] = v, True, dist
        fill[u] += 1
    return np.vstack(points), nbr2, mask2, len2, s_node, g_node, len(pairs) // 2
