"""The lattice and the exact LatticeSearch: structure, brute force, reference optima, properties."""

from __future__ import annotations

import sys

import numpy as np
import pytest
from conftest import EXAMPLES, unclipped_objective

import skyroute
from skyroute import CostModel, Problem, ScenarioError, Status, Weights
from skyroute.core.collision import CollisionWorld
from skyroute.core.lattice import Lattice, offsets
from skyroute.core.planners import LatticeSearch
from skyroute.io import scenario_from_dict


def world(lo, hi, start, goal, obstacles=(), no_fly=(), margin=None, **extra):
    """A scenario; ``start`` and ``goal`` are positions or tables; ``margin`` the boundary fence's (default: none given)."""
    goal = goal if isinstance(goal, dict) else {"position": list(goal)}
    bounds = {"min": list(lo), "max": list(hi)} if margin is None else {"min": list(lo), "max": list(hi), "margin": margin}
    start = start if isinstance(start, dict) else {"position": list(start)}
    data = {"bounds": bounds, "start": start, "goal": goal, "obstacles": list(obstacles), "no_fly": list(no_fly), **extra}
    return scenario_from_dict(data)


def undirected_edges(lat: Lattice) -> set[tuple[int, int]]:
    src, dst, _ = lat.edges()
    return {(int(min(u, v)), int(max(u, v))) for u, v in zip(src, dst, strict=True)}


def assert_well_formed(lat: Lattice) -> None:
    n, k = lat.mask.shape
    assert lat.neighbors.shape == lat.edge_length.shape == (n, k)
    assert np.all(lat.neighbors[~lat.mask] == -1) and np.all(lat.neighbors[lat.mask] >= 0)
    src, dst, length = lat.edges()
    np.testing.assert_allclose(length, np.linalg.norm(lat.points[dst] - lat.points[src], axis=1), rtol=1e-12)
    adj = lat.to_csgraph()
    assert (adj != adj.T).nnz == 0  # every edge both ways, with the same length
    assert not np.any(src == dst)
    # lattice slots: the neighbour at offset o is the point res * o away
    offs = offsets(lat.scenario.dim)
    slot = np.nonzero(lat.mask)[1]
    lat_slot = slot < len(offs)  # the first k slots are the lattice offsets; start/goal links come after
    np.testing.assert_allclose(lat.points[dst[lat_slot]] - lat.points[src[lat_slot]], offs[slot[lat_slot]] * lat.resolution, atol=1e-9)


def test_offsets():
    o2, o3 = offsets(2), offsets(3)
    assert o2.shape == (8, 2) and o3.shape == (26, 3)
    for o in (o2, o3):
        assert len({tuple(x) for x in o}) == len(o) and not np.any(np.all(o == 0, axis=1))
        assert {tuple(-x) for x in o} == {tuple(x) for x in o}  # closed under reversal


def test_empty_world_counts_2d_and_3d():
    lat = Lattice.build(world([0, 0], [4, 3], [0, 0], [4, 3]), 1.0)
    assert lat.shape == (5, 4) and lat.n_nodes == 20
    assert lat.n_edges == 4 * 4 + 5 * 3 + 2 * 4 * 3  # rows, columns, both diagonals
    assert np.bincount(lat.mask.sum(axis=1)).tolist() == [0, 0, 0, 4, 0, 10, 0, 0, 6]  # corners 3, sides 5, inside 8
    assert_well_formed(lat)
    lat3 = Lattice.build(world([0, 0, 0], [2, 2, 2], [0, 0, 0], [2, 2, 2]), 1.0)
    assert lat3.n_nodes == 27 and lat3.mask.shape[1] == 26
    assert lat3.n_edges == 3 * 2 * 9 + 6 * 4 * 3 + 4 * 8  # 13 directions: axes, face diagonals, space diagonals
    assert lat3.mask[13].all()  # the centre node has all 26 neighbours
    assert_well_formed(lat3)
    # off-lattice start and goal become extra nodes joined to their lattice neighbours
    lat_off = Lattice.build(world([0, 0], [4, 3], [0.5, 0.25], [3.5, 2.5]), 1.0)
    assert lat_off.n_nodes == 22 and lat_off.start == 20 and lat_off.goal == 21
    np.testing.assert_allclose(lat_off.points[[20, 21]], [[0.5, 0.25], [3.5, 2.5]])
    assert lat_off.mask[20].sum() == 4 and lat_off.stats["endpoint_links"] == 8
    assert_well_formed(lat_off)


def _check_every_edge(scenario, lat: Lattice, world: CollisionWorld) -> None:
    """Every edge is clear by FCL capsules and by dense exact distances; every missing edge is not clear."""
    src, dst, _ = lat.edges()
    a, b = lat.points[src], lat.points[dst]
    assert world.segments_clear(a, b).all()
    t = np.linspace(0, 1, 65)
    samples = (a[:, None, :] + t[None, :, None] * (b - a)[:, None, :]).reshape(-1, a.shape[1])
    assert scenario.clearance(samples, cap=1.0).min() >= -1e-9  # exact below the cap
    # nodes: exactly the lattice points the vehicle can sit on (touching allowed)
    idx = np.indices(lat.shape).reshape(scenario.dim, -1).T
    grid = scenario.bounds.lo + idx * lat.resolution
    free = scenario.clearance(grid) >= -1e-9
    assert int(free.sum()) == lat.stats["free_points"]
    # completeness: a neighbouring pair of free points without an edge is not clear (by FCL)
    edges = undirected_edges(lat)
    node = {tuple(np.round(p, 9)): i for i, p in enumerate(lat.points)}
    missing = []
    for p in grid[free]:
        for o in offsets(scenario.dim):
            q = p + o * lat.resolution
            i, j = node.get(tuple(np.round(p, 9))), node.get(tuple(np.round(q, 9)))
            if j is not None and i < j and (i, j) not in edges:
                missing.append((p, q))
    if missing:
        assert not world.segments_clear(np.array([m[0] for m in missing]), np.array([m[1] for m in missing])).any()


def test_paper_2d_lattice_edges():
    s = skyroute.load_scenario(EXAMPLES / "paper_2d.toml")
    w = CollisionWorld(s)
    lat = Lattice.build(s, 1.0, world=w)
    assert lat.stats["grid_points"] == 441 and lat.stats["free_points"] == 402 and lat.n_nodes == 402
    assert lat.points[lat.start].tolist() == [0.0, 20.0] and lat.points[lat.goal].tolist() == [20.0, 0.0]
    assert_well_formed(lat)
    _check_every_edge(s, lat, w)
    # shared/worlds/README.md measures 1337 edges with the exact ring; FCL's ring is a circumscribed
    # 96-gon, so the edges at the four lattice points lying exactly on the ring's outer circle (7, 10),
    # (13, 10), (10, 7), (10, 13) are judged touching-or-worse and left out: 5 at each.
    on_ring = [i for i, p in enumerate(lat.points) if abs(np.hypot(*(p - 10)) - 3.0) < 1e-9]
    assert len(on_ring) == 4 and all(not lat.mask[i].any() for i in on_ring)
    assert lat.n_edges == 1337 - 4 * 5


def test_bug2_wall_lattice_matches_reference_counts():
    s = skyroute.load_scenario(EXAMPLES / "bug2_wall.toml")
    w = CollisionWorld(s)
    lat = Lattice.build(s, 1.0, world=w)
    assert lat.stats["grid_points"] == 11211 and lat.n_edges == 42812  # shared/worlds/README.md
    src, dst, _ = lat.edges()
    near = np.flatnonzero(np.minimum(s.clearance(lat.points[src]), s.clearance(lat.points[dst])) < 1.5)  # around the wall
    assert 300 < near.size < 3000
    assert w.segments_clear(lat.points[src[near]], lat.points[dst[near]]).all()


def test_3d_lattice_edges_are_clear():
    s = world([0, 0, 0], [8, 8, 6], [0, 0, 0], [8, 8, 6], vehicle={"radius": 0.3},
              obstacles=[{"type": "cone", "base": [3, 3, 0], "radius": 2, "height": 4}, {"type": "sphere", "center": [6, 5, 3], "radius": 1.5},
                         {"type": "box", "min": [1, 5, 2], "max": [3, 7, 6]}, {"type": "ellipsoid", "center": [6, 2, 4], "radii": [1, 1.5, 1]}],
              no_fly=[{"type": "cylinder", "center": [4, 7], "radius": 0.8, "z_min": 0, "z_max": 4},
                      {"type": "annulus", "center": [6, 6], "r_inner": 0.5, "r_outer": 1.0, "z_min": 0, "z_max": 1.5}])
    w = CollisionWorld(s)
    lat = Lattice.build(s, 1.0, world=w)
    assert_well_formed(lat)
    _check_every_edge(s, lat, w)
    assert lat.n_edges > 1000


def test_resolution_validation():
    s = world([0, 0], [10, 10], [0, 0], [10, 10])
    for bad in (0, -1, float("nan"), float("inf")):
        with pytest.raises(ScenarioError, match="resolution"):
            Lattice.build(s, bad)
    with pytest.raises(ScenarioError, match="coarser"):
        Lattice.build(s, 1e-3)


def test_default_resolution_is_never_refused_by_the_limits():
    """A 6 x 3 km world with 60 m towers asked for 50 m by default, 4.09 GB against the 4 GB limit: the
    default now steps up the 1-2-2.5-5 ladder until it fits; an explicit 50 m still gets the limit's error."""
    from skyroute import limits
    from skyroute.core.lattice import default_resolution

    towers = [{"type": "cylinder", "center": [500.0 + 1000 * i, 1500.0], "radius": 31.0, "z_max": 900.0}
              for i in range(5)]
    s = scenario_from_dict({"bounds": {"min": [0, 0, 0], "max": [6000, 3000, 1800]},
                            "start": {"position": [100, 300, 200]}, "goal": {"position": [5900, 2700, 200]},
                            "vehicle": {"max_climb_deg": 30, "max_dive_deg": 30}, "obstacles": towers})
    res = default_resolution(s)
    points = limits.grid_points(s.bounds.lo, s.bounds.hi, res)
    assert limits.lattice_bytes(points, 3) <= limits.limit("lattice_bytes")
    assert res == 100.0  # 50 m is over the limit, and 100 m is the next step of the ladder
    with pytest.raises(ScenarioError, match="memory estimate"):
        Lattice.build(s, 50.0)


# ---------------------------------------------------------------------------------------------
# LatticeSearch against brute force.


def _simple_paths(lat: Lattice):
    adj = [[] for _ in range(lat.n_nodes)]
    for u, v, _ in zip(*lat.edges(), strict=True):
        adj[int(u)].append(int(v))
    out, stack, seen = [], [lat.start], {lat.start}

    def dfs(u):
        if u == lat.goal:
            out.append(list(stack))
            return
        for v in adj[u]:
            if v not in seen:
                seen.add(v)
                stack.append(v)
                dfs(v)
                stack.pop()
                seen.discard(v)

    dfs(lat.start)
    return out


def _tiny_world(attack=None, max_turn=180.0, course=None):
    goal = {"position": [3, 3]}
    if attack is not None:
        goal.update(attack_course_deg=attack, attack_tolerance_deg=5)
    start = {"position": [0, 0]} if course is None else {"position": [0, 0], "course_deg": course}
    # margin 0: with the boundary fence every path of this 3 x 3 world saturates a term, and the clipped
    # comparison below needs an unsaturated optimum (test_fence_boundary brute-forces the fenced search).
    return world([0, 0], [3, 3], start, goal, vehicle={"max_turn_deg": max_turn},
                 obstacles=[{"type": "circle", "center": [1, 2], "radius": 0.5}],
                 no_fly=[{"type": "box", "min": [1.6, 0.4], "max": [2.4, 0.8]}],
                 threats=[{"kind": "radar", "position": [2, 2.5], "radius": 1.5, "intensity": 1.0}], margin=0.0)


@pytest.mark.parametrize("seed, attack, course, max_turn", [(0, None, None, 180.0), (1, None, None, 180.0),
                                                         (2, 90.0, None, 180.0), (3, 200.0, None, 180.0),
                                                         (4, 45.0, None, 180.0), (5, None, 270.0, 45.0),
                                                         (6, 90.0, 180.0, 45.0), (7, None, 300.0, 90.0)])
def test_lattice_search_equals_brute_force_enumeration(seed, attack, course, max_turn):
    """The exact search's optimum is the best of every simple lattice path under the cost model, the
    turn from a start course included (courses pointing west or south of a start in the south-west
    corner: every path turns away from them)."""
    s = _tiny_world(attack, max_turn=max_turn, course=course)
    rng = np.random.default_rng(seed)
    weights = Weights.from_array(rng.uniform(0, 1, 7))
    problem = Problem.build(s, resolution=1.0, cost=CostModel(s, weights=weights, sample_spacing=0.25))
    lat = problem.lattice
    assert lat.n_nodes == 15  # the circle removes the lattice point (1, 2)
    paths = _simple_paths(lat)
    assert len(paths) > 1000
    pts = [lat.points[p] for p in paths]
    unclipped = unclipped_objective(problem.cost, pts)
    clipped = problem.cost.objective_batch(pts)
    plan = LatticeSearch().plan(problem)
    # APPROXIMATE when the optimum breaks a limit (the attack course, here), named: statuses are honest.
    assert plan.status in (Status.SUCCESS, Status.APPROXIMATE) and plan.extra["exact"]
    assert (plan.status is Status.SUCCESS) == plan.cost.feasible
    best = int(np.argmin(unclipped))
    assert plan.extra["search_objective"] == pytest.approx(unclipped[best], rel=1e-9, abs=1e-12)
    # the optimum is unsaturated here, so the clipped cost agrees
    assert plan.extra["saturated"] == [] and plan.cost.objective == pytest.approx(clipped.min(), rel=1e-9)
    assert plan.cost.objective == pytest.approx(plan.extra["search_objective"], rel=1e-9)
    np.testing.assert_allclose(plan.waypoints[[0, -1]], [s.start_point, s.goal_point])


def test_lattice_search_with_turn_limit_is_no_worse_than_any_simple_path():
    s = _tiny_world(attack=0.0, max_turn=45.0)
    problem = Problem.build(s, resolution=1.0, cost=CostModel(s, sample_spacing=0.25))
    paths = _simple_paths(problem.lattice)
    plan = LatticeSearch().plan(problem)
    best = unclipped_objective(problem.cost, [problem.lattice.points[p] for p in paths]).min()
    assert plan.extra["search_objective"] <= best + 1e-9
    assert plan.cost.objective == pytest.approx(plan.extra["search_objective"], rel=1e-9)


def test_path_ends_at_its_first_arrival_at_the_goal():
    # Arriving at (2, 2) heading south-west is cheapest by flying through it to (3, 3) and back; a path
    # (like an ant's walk) ends when it first reaches the goal, so the search must go round instead.
    s = world([0, 0], [3, 3], [0, 0], {"position": [2, 2], "attack_course_deg": 225, "attack_tolerance_deg": 5}, vehicle={"max_turn_deg": 180})
    problem = Problem.build(s, resolution=1.0, cost=CostModel(s, weights=Weights(length=1, turn=0.2, attack=1), sample_spacing=0.5))
    plan = LatticeSearch().plan(problem)
    goal_hits = np.flatnonzero(np.all(np.isclose(plan.waypoints, s.goal_point), axis=1))
    assert goal_hits.tolist() == [len(plan.waypoints) - 1]
    np.testing.assert_allclose(plan.waypoints[-2], [3, 3])  # arrives from the north-east, on course
    assert plan.cost.normalized["attack"] == 0.0
    simple = [p for p in _simple_paths(problem.lattice)]
    best = unclipped_objective(problem.cost, [problem.lattice.points[p] for p in simple]).min()
    assert plan.extra["search_objective"] == pytest.approx(best, rel=1e-9) == plan.cost.objective


def test_final_vertical_run_is_scored_like_the_cost_model():
    # The goal sits straight above lattice nodes; the attack term uses the last horizontal segment.
    s = world([0, 0, 0], [3, 3, 3], [0, 0, 0], {"position": [3, 3, 3], "attack_course_deg": 0, "attack_tolerance_deg": 0},
              vehicle={"max_climb_deg": 90, "max_dive_deg": 90, "max_turn_deg": 180})
    for w in (Weights(attack=1, length=0.01), Weights(attack=1, turn=1, length=0.1)):
        problem = Problem.build(s, resolution=1.0, weights=w)
        plan = LatticeSearch().plan(problem)
        assert plan.cost.objective == pytest.approx(plan.extra["search_objective"], rel=1e-9, abs=1e-12)
        assert plan.cost.normalized["attack"] == 0.0  # it arrives heading north (or climbs after heading north)


def test_too_large_a_heading_graph_falls_back_to_the_turn_blind_node_search():
    # Length only: turns cost nothing, so the node search's optimum is the exact one, flagged inexact all the same.
    s = skyroute.load_scenario(EXAMPLES / "paper_2d.toml")
    problem = Problem.build(s, resolution=1.0, weights=Weights(length=1))
    exact = LatticeSearch().plan(problem)
    blind = LatticeSearch(max_transitions=10).plan(problem)
    assert exact.extra["exact"] and not blind.extra["exact"]
    assert blind.extra["transitions"] == exact.extra["transitions"] > 10
    assert round(blind.length, 4) == round(exact.length, 4) == 31.2132


@pytest.mark.parametrize("name, res, want", [("paper_2d", 1.0, 31.2132), ("bug2_wall", 1.0, 138.9533)])
def test_length_only_optima_match_reference(name, res, want):
    s = skyroute.load_scenario(EXAMPLES / f"{name}.toml")
    plan = skyroute.plan(s, weights=Weights(length=1), resolution=res)
    assert plan.status is Status.SUCCESS
    assert round(plan.length, 4) == want
    from scipy.sparse.csgraph import dijkstra

    lat = plan.problem.lattice
    assert plan.length == pytest.approx(dijkstra(lat.to_csgraph(), indices=lat.start)[lat.goal], rel=1e-12)
    assert plan.problem.world.path_clear(plan.waypoints)
    assert plan.cost.objective == pytest.approx(plan.extra["search_objective"], rel=1e-9)


def test_enclosed_goal_returns_no_path_fast():
    ring = [{"type": "box", "min": [x, y], "max": [x + 1, y + 1]} for x in range(10, 15) for y in range(10, 15) if x in (10, 14) or y in (10, 14)]
    s = world([0, 0], [20, 20], [1, 1], [12.5, 12.5], obstacles=ring)
    plan = skyroute.plan(s, resolution=0.5)
    assert plan.status is Status.NO_PATH and not plan and len(plan.waypoints) == 0 and plan.cost is None
    assert "not reachable" in plan.message  # fast: the reachability check refuses it before any search
    s3 = world([0, 0, 0], [10, 10, 10], [1, 1, 1], [5, 5, 5], obstacles=[{"type": "annulus", "center": [5, 5], "r_inner": 1, "r_outer": 2.5}],
               no_fly=[{"type": "box", "min": [2, 2, 7], "max": [8, 8, 8]}, {"type": "box", "min": [2, 2, 0], "max": [8, 8, 2.5]}])
    assert skyroute.plan(s3, resolution=1.0).status is Status.NO_PATH


def test_plan_is_deterministic_and_inputs_untouched():
    s = skyroute.load_scenario(EXAMPLES / "paper_2d.toml")
    problem = Problem.build(s, resolution=1.0)
    mask = problem.lattice.mask.copy()
    p1, p2 = LatticeSearch().plan(problem), LatticeSearch().plan(problem, seed=123)
    p3 = skyroute.plan(s, resolution=1.0)
    assert np.array_equal(p1.waypoints, p2.waypoints) and np.array_equal(p1.waypoints, p3.waypoints)
    assert p1.cost.objective == p2.cost.objective == p3.cost.objective
    assert np.array_equal(problem.lattice.mask, mask)
    assert p1.problem.world.path_clear(p1.waypoints)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(pytest.main([__file__, "-q"]))
