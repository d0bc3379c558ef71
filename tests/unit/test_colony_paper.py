"""Issue 16: Paper A's mode of the colonies, alternatives, warm start, multi-route refinement, Problem.cache."""

from __future__ import annotations

import json
import math
from collections import Counter

import numpy as np
import pytest
from conftest import EXAMPLES, run_cli
from hypothesis import given, settings
from hypothesis import strategies as st

import skyroute
from skyroute.core.plan import Termination
from skyroute.core.planners import LatticeSearch, make_planner
from skyroute.core.planners._colony_walk import walk
from skyroute.core.planners.aca import AntColonyPotentialField
from skyroute.core.planners.aco import AntColony
from skyroute.core.planners.colony_model import ColonyGraph, route_bias, step_model, step_weights
from skyroute.core.planners.routes import distinct_threshold, frechet_exceeds
from skyroute.core.problem import Problem
from skyroute.io import scenario_from_dict
from skyroute.refine.result import RefineStatus

BUDGET = Termination(max_iterations=10)


def _turns_deg(path: np.ndarray) -> np.ndarray:
    seg = np.diff(path, axis=0)
    a, b = seg[:-1], seg[1:]
    cos = np.einsum("ij,ij->i", a, b) / (np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1))
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def _frechet(p: np.ndarray, q: np.ndarray) -> float:
    """Discrete Fréchet distance by the textbook dynamic programme (Eiter and Mannila)."""
    d = np.linalg.norm(p[:, None] - q[None], axis=2)
    c = np.full(d.shape, np.inf)
    for i in range(len(p)):
        for j in range(len(q)):
            prev = 0.0 if i == j == 0 else min(c[i - 1, j] if i else np.inf, c[i, j - 1] if j else np.inf,
                                              c[i - 1, j - 1] if i and j else np.inf)
            c[i, j] = max(prev, d[i, j])
    return float(c[-1, -1])


# ---- parameters ------------------------------------------------------------------------------

def test_paper_mode_takes_paper_defaults_and_explicit_values_win():
    aco = AntColony(heuristic="paper")
    assert (aco.distance, aco.turn_gain, aco.beta, aco.rho, aco.restart_after) == ("euclidean", 0.0, 5.0, 0.5, 0)
    assert AntColony(heuristic="paper", beta=3.0).beta == 3.0
    assert AntColonyPotentialField(heuristic="paper").lam == 1.0
    assert AntColony().heuristic == "cost-to-go" and AntColony().beta == 4.0  # the default mode is unchanged
    with pytest.raises(ValueError, match=r"The 'heuristic' parameter of AntColony must be one of \['cost-to-go', 'paper'\]"):
        AntColony(heuristic="astar")


# ---- the paper step rule -----------------------------------------------------------------------

@pytest.mark.parametrize("name", ["aco", "aca"])
def test_paper_mode_never_turns_beyond_the_lattice_allowance(name, paper_2d):
    optimum = LatticeSearch().plan(paper_2d).cost.objective
    for seed in range(2):
        plan = make_planner(name, heuristic="paper").plan(paper_2d, termination=BUDGET, seed=seed)
        assert plan and plan.extra["heuristic"] == "paper"
        assert _turns_deg(plan.waypoints).max() <= 45.0 + 1e-6
        assert plan.cost.objective >= optimum - 1e-9


def test_paper_aca_result_is_pinned(paper_2d):
    """Seed 0, 30 ants x 50 iterations (the benchmark's budget): the walk's optimisations keep every draw."""
    plan = make_planner("aca", heuristic="paper", n_ants=30).plan(paper_2d, termination=Termination(max_iterations=50),
                                                                  seed=0)
    assert plan.cost.objective == pytest.approx(0.2758975207519066, rel=1e-12, abs=1e-12)
    assert len(plan.waypoints) == 26
    assert (plan.iterations, plan.iterations_to_converge) == (50, 33)
    assert plan.extra["alternative_objectives"] == pytest.approx([0.6336928434883846, 0.8516438550713264], rel=1e-12)


def test_paper_aca_adds_the_field_term_to_one_over_d(paper_2d):
    """Eq. 24 as written: eta* = r/d(j) + a_eff lam |F| cos+, against the default mode's eta (1 + a_eff lam |F| cos+).

    So the paper factor minus 1 is the default factor minus 1 times d(j)/r (d from the lattice points here).
    """
    paper, default = AntColonyPotentialField(heuristic="paper", lam=0.7), AntColonyPotentialField(lam=0.7)
    lat = paper_2d.lattice
    usable = lat.mask & np.isfinite(step_model(paper_2d, "paper", 0.0).move[: lat.n_nodes])  # the goal reachable after the move
    src, slot = np.nonzero(usable)
    d = np.linalg.norm(lat.points[lat.neighbors[src, slot]] - lat.points[lat.goal], axis=1)
    steps = np.maximum(d, 0.5 * lat.resolution) / lat.resolution
    for k in (0, 25, 49):
        f_paper, f_default = paper.eta_factor(paper_2d, k, 50), default.eta_factor(paper_2d, k, 50)
        np.testing.assert_allclose(f_paper[src, slot] - 1.0, (f_default[src, slot] - 1.0) * steps, rtol=1e-9, atol=1e-12)
        assert np.all(f_default[src, slot] >= 1.0) and np.any(f_default[src, slot] > 1.0)


def test_walk_probability_matches_the_sampled_frequency():
    """The first-iteration probability of the commonest walk against its frequency among 10,000 ants."""
    data = {"name": "tiny", "bounds": {"min": [0, 0], "max": [4, 3]}, "start": {"position": [0, 0]},
            "goal": {"position": [4, 3]}, "obstacles": [{"type": "box", "min": [1.5, 0.5], "max": [2.5, 2.5]}]}
    problem = Problem.build(scenario_from_dict(data), resolution=1.0)
    planner = AntColony(heuristic="paper", n_ants=10_000)
    graph = ColonyGraph.of(problem)
    model = step_model(problem, "paper", 0.0)
    tau = np.full(problem.lattice.n_nodes + 1, planner.tau0)
    walks = walk(graph, problem, tau, model, None, planner, np.random.default_rng(0), 40, math.inf,
                 step_weights(graph, model, planner.beta))
    counts = Counter(walks.nodes(i).tobytes() for i in np.flatnonzero(walks.arrived))
    top, n = counts.most_common(1)[0]
    p = 10 ** planner.walk_log10_probability(problem, np.frombuffer(top, np.int64))
    assert abs(n / 10_000 - p) < 4 * math.sqrt(p * (1 - p) / 10_000)


# ---- alternatives --------------------------------------------------------------------------------

@settings(deadline=None)
@given(st.lists(st.tuples(st.floats(-5, 5), st.floats(-5, 5)), min_size=1, max_size=7),
       st.lists(st.tuples(st.floats(-5, 5), st.floats(-5, 5)), min_size=1, max_size=7),
       st.floats(0.0, 8.0))
def test_frechet_decision_agrees_with_the_dynamic_programme(p, q, thr):
    p, q = np.array(p), np.array(q)
    f = _frechet(p, q)
    if abs(f - thr) > 1e-9:
        assert frechet_exceeds(p, q, thr) == (f > thr)


@pytest.mark.parametrize("seed", range(4))
def test_frechet_decision_on_long_polylines_agrees_with_the_dynamic_programme(seed):
    # Rows of more than 8 and 64 columns: the decision packs each row's free cells into one int.
    rng = np.random.default_rng(seed)
    for _ in range(25):
        n, m = rng.integers(2, 90, 2)
        p = np.cumsum(rng.normal(size=(n, 2)), axis=0)
        q = p[np.linspace(0, n - 1, m).astype(int)] + rng.normal(scale=0.7, size=(m, 2))
        f = _frechet(p, q)
        for thr in (0.5 * f, 0.999 * f, 1.001 * f, 2.0 * f):
            assert frechet_exceeds(p, q, thr) == (f > thr)


@pytest.mark.parametrize("heuristic", ["cost-to-go", "paper"])
def test_alternatives_are_valid_distinct_and_no_cheaper_than_the_plan(heuristic, paper_2d):
    plan = make_planner("aca", heuristic=heuristic, n_alternatives=3).plan(
        paper_2d, termination=Termination(max_iterations=30), seed=1)
    routes = [plan.waypoints, *plan.alternatives]
    assert len(plan.alternatives) == len(plan.extra["alternative_objectives"]) <= 3
    s = paper_2d.scenario
    thr = distinct_threshold(plan.waypoints, paper_2d.lattice.resolution)
    for i, r in enumerate(routes):
        assert np.allclose(r[0], s.start_point) and np.allclose(r[-1], s.goal_point)
        assert paper_2d.world.path_clear(r)
        for other in routes[:i]:
            assert _frechet(r, other) > thr
    objs = plan.extra["alternative_objectives"]  # the search's objective (before any clipping of saturated terms)
    assert all(j >= plan.extra["search_objective"] - 1e-12 for j in objs) and objs == sorted(objs)
    assert len(plan.to_dict()["alternatives"]) == len(plan.alternatives)


# ---- warm start and the problem cache ----------------------------------------------------------------

def test_route_bias_is_the_gaussian_of_the_distance_to_the_route(paper_2d):
    from shapely.geometry import LineString, Point

    route = LatticeSearch().plan(paper_2d).waypoints
    graph = ColonyGraph.of(paper_2d)
    lat = paper_2d.lattice
    bias = route_bias(graph, lat.points, route, 2.0)
    line = LineString(route)
    rng = np.random.default_rng(0)
    for i in rng.choice(lat.n_nodes, 30, replace=False):
        for s in np.flatnonzero(lat.mask[i]):
            j = lat.neighbors[i, s]
            assert bias[i, s] == pytest.approx(math.exp(-(line.distance(Point(lat.points[j])) / 2.0) ** 2), abs=1e-12)


def test_warm_start_is_optional_and_changes_the_walks(paper_2d):
    aca = AntColonyPotentialField(heuristic="paper")
    a = aca.plan(paper_2d, termination=BUDGET, seed=4)
    b = aca.plan(paper_2d, termination=BUDGET, seed=4, warm_start=None)
    np.testing.assert_array_equal(a.waypoints, b.waypoints)
    route = LatticeSearch().plan(paper_2d).waypoints
    c = aca.plan(paper_2d, termination=BUDGET, seed=4, warm_start=route)
    near = lambda w: float(np.mean([np.min(np.linalg.norm(route - p, axis=1)) for p in w]))  # noqa: E731
    assert near(c.waypoints) < near(a.waypoints)


def test_problem_cache_builds_once():
    problem = Problem.build(skyroute.load_scenario(EXAMPLES / "paper_2d.toml"), resolution=2.0)
    calls = []
    first = problem.cache(("k", 1), lambda: calls.append(1) or np.arange(3))
    again = problem.cache(("k", 1), lambda: calls.append(1) or np.arange(5))
    assert first is again and calls == [1] and problem.cached(("k", 1)) is first and problem.cached("other") is None


# ---- CLI -------------------------------------------------------------------------------------------------

def _cli(*args, tmp_path):
    return run_cli("plan", EXAMPLES / "paper_2d.toml", "--resolution", "1", "--out", tmp_path, *args)


def test_cli_paper_heuristic_and_params(tmp_path):
    r = _cli("--planner", "aca", "--heuristic", "paper", "--param", "beta=3", "--iterations", "5", tmp_path=tmp_path)
    assert r.returncode == 0, r.stderr
    data = json.loads((tmp_path / "plan.json").read_text())
    assert data["extra"]["heuristic"] == "paper" and data["iterations"] == 5


@pytest.mark.parametrize(("args", "needle"), [
    (("--param", "gamma=1"), "NAME one of n_ants (int 1..10000), alpha"),
    (("--param", "beta=x"), "--param beta: 'x' is not a float"),
    (("--param", "rho=0"), "The 'rho' parameter of AntColonyPotentialField must be a float in the range (0, 1]"),
    (("--heuristic", "astar"), "must be one of ['cost-to-go', 'paper']"),
])
def test_cli_bad_colony_parameters_are_one_line_exit_2(args, needle, tmp_path):
    r = _cli("--planner", "aca", *args, tmp_path=tmp_path)
    assert r.returncode == 2 and needle in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr


# ---- multi-route refinement --------------------------------------------------------------------------------

def test_refine_best_rejects_bad_options(paper_2d):
    from skyroute.refine.multi import refine_best

    plan = LatticeSearch().plan(paper_2d)
    with pytest.raises(ValueError, match=r"The 'alternatives' parameter of refine_best must be an int in the range \[1, 4\]"):
        refine_best(plan, alternatives=5)
    with pytest.raises(ValueError, match="The 'budget' parameter of refine_best"):
        refine_best(plan, budget=-1.0)


def test_refine_best_spends_an_iteration_budget_and_is_deterministic(paper_2d):
    from skyroute.refine import refine
    from skyroute.refine.multi import refine_best

    plan = LatticeSearch().plan(paper_2d)
    single = refine(plan)
    runs = [refine_best(plan, first=single, budget=0.5, seed=1) for _ in range(2)]
    info = runs[0].report.extra["multi"]
    own = info["routes"][0]["iterations"]
    assert own == single.report.iterations
    spent = [r["iterations"] for r in info["routes"][1:]]
    assert any(r["status"] != "SKIPPED" for r in info["routes"][1:])
    assert sum(spent) <= int(0.5 * own)
    # a count, not a clock: the same call keeps the same route and returns the same trajectory
    assert runs[1].report.extra["multi"]["chosen"] == info["chosen"]
    assert [r["iterations"] for r in runs[1].report.extra["multi"]["routes"]] == [own, *spent]
    assert np.array_equal(runs[0].waypoints, runs[1].waypoints)


@pytest.mark.slow
def test_refine_best_is_never_worse_than_the_plan_s_own_refinement():
    from benchmarks.worlds import random_world_2d
    from skyroute.refine import refine
    from skyroute.refine.multi import refine_best

    problem = Problem.build(random_world_2d(3), resolution=1.0)
    plan = LatticeSearch().plan(problem)
    single = refine(plan)
    best = refine_best(plan, first=single, budget=5.0)
    assert single.status is RefineStatus.SUCCESS and best.status is RefineStatus.SUCCESS
    assert best.report.cost_after.total <= single.report.cost_after.total + 1e-12
    info = best.report.extra["multi"]
    assert info["routes"][0]["refined"] == single.report.cost_after.total
    refined = [r["refined"] for r in info["routes"] if r["status"] == "SUCCESS"]
    assert best.report.cost_after.total == min(refined)
