"""ACO and ACA on the colony engine (issue 4); the contract every planner keeps is in contract/."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import BUDGET, EXAMPLES, plan_with

import skyroute
import skyroute.core.planners.aca  # noqa: F401  (registers "aca")
import skyroute.core.planners.aco  # noqa: F401  (registers "aco")
from skyroute.core.plan import Status, Termination
from skyroute.core.planners import REGISTRY, LatticeSearch, make_planner
from skyroute.core.planners._colony_walk import walk
from skyroute.core.planners.aca import AntColonyPotentialField
from skyroute.core.planners.aco import AntColony
from skyroute.core.planners.colony_model import ColonyGraph, inverse_eta, step_model, step_weights
from skyroute.core.problem import Problem
from skyroute.io import scenario_from_dict

ACA_TOLERANCE = 0.01  # ACA's median objective on paper_2d at 1 m (and on a small 3D world), relative to the exact lattice optimum
PLANNERS = sorted(REGISTRY)
COLONIES = [name for name in PLANNERS if REGISTRY[name].stochastic]


@pytest.fixture(scope="module")
def optimum(paper_2d) -> float:
    return LatticeSearch().plan(paper_2d).cost.objective


def _small_3d() -> Problem:
    data = {"name": "small-3d", "bounds": {"min": [0, 0, 0], "max": [1000, 1000, 600]},
            "start": {"position": [100, 100, 200]}, "goal": {"position": [900, 850, 200]},
            "vehicle": {"max_turn_deg": 30, "altitude": {"min": 50, "max": 550, "cruise": 200}},
            "obstacles": [{"type": "cone", "base": [500, 480, 0], "radius": 250, "height": 500},
                          {"type": "sphere", "center": [300, 700, 250], "radius": 150}]}
    return Problem.build(scenario_from_dict(data), resolution=100.0)


# ---- colonies: bounds, accuracy, exact scoring -------------------------------------------------

@pytest.mark.parametrize("name", COLONIES)
def test_colony_never_beats_the_exact_optimum(name, paper_2d, optimum):
    for seed in range(3):
        assert plan_with(name, paper_2d, seed=seed).cost.objective >= optimum - 1e-9


def test_aca_is_within_tolerance_of_the_optimum_on_paper_2d(paper_2d, optimum):
    costs = [AntColonyPotentialField().plan(paper_2d, seed=s).cost.objective for s in range(3)]
    assert np.median(costs) <= (1.0 + ACA_TOLERANCE) * optimum


@pytest.mark.parametrize("name", COLONIES)
def test_history_and_convergence_are_recorded(name, paper_2d):
    plan = plan_with(name, paper_2d, seed=1)
    h = plan.history_best
    assert len(h) == plan.iterations == BUDGET.max_iterations == len(plan.history_mean)
    assert np.all(np.diff(h[np.isfinite(h)]) <= 1e-12)
    assert 1 <= plan.iterations_to_converge <= plan.iterations
    assert plan.extra["search_objective"] == pytest.approx(h[-1], abs=1e-12)
    assert plan.seed == 1 and plan.planner == name and plan.wall_time_s > 0


@pytest.mark.parametrize("name", COLONIES)
def test_a_termination_without_limits_falls_back_to_max_iterations(name, paper_2d):
    plan = make_planner(name, max_iterations=3).plan(paper_2d, termination=Termination(max_iterations=None), seed=0)
    assert plan.status is Status.SUCCESS and plan.iterations == 3


def test_plan_without_seed_records_a_seed_that_reproduces_it(paper_2d):
    first = AntColony().plan(paper_2d, termination=BUDGET)
    again = AntColony().plan(paper_2d, termination=BUDGET, seed=first.seed)
    np.testing.assert_array_equal(first.waypoints, again.waypoints)


def _attack_2d() -> Problem:
    data = skyroute.io.scenario_to_dict(skyroute.load_scenario(EXAMPLES / "paper_2d.toml"))
    data["goal"]["attack_course_deg"] = 135.0
    data["goal"]["attack_tolerance_deg"] = 5.0
    return Problem.build(scenario_from_dict(data), resolution=1.0)


def _start_course_2d() -> Problem:
    """paper_2d leaving its north-west corner on course 300 (north-west, out of the map): every first
    edge turns from it, most beyond the 45 deg limit (penalised)."""
    data = skyroute.io.scenario_to_dict(skyroute.load_scenario(EXAMPLES / "paper_2d.toml"))
    data["start"]["course_deg"] = 300.0
    return Problem.build(scenario_from_dict(data), resolution=1.0)


_BUILT: dict = {}  # one Problem per world for the four walks on it below (building one takes up to a second)


@pytest.mark.parametrize("make", [lambda: Problem.build(skyroute.load_scenario(EXAMPLES / "paper_2d.toml"), resolution=1.0),
                                  _attack_2d, _start_course_2d, _small_3d],
                         ids=["paper_2d", "attack_course", "start_course", "small_3d"])
@pytest.mark.parametrize("distance", ["geodesic", "euclidean"])
@pytest.mark.parametrize("tabulated", [True, False], ids=["tables", "per-step"])
def test_incremental_ant_score_equals_cost_evaluate(make, distance, tabulated):
    problem = _BUILT[make] if make in _BUILT else _BUILT.setdefault(make, make())
    planner = AntColony(distance=distance, turn_gain=0.0)  # heading-blind ants turn a lot: a harder check
    graph = ColonyGraph.of(problem)
    tau = np.ones(problem.lattice.n_nodes + 1)
    steps = int(4 * graph.hops[problem.lattice.start])
    model = step_model(problem, distance, planner.turn_gain)
    weights = step_weights(graph, model, planner.beta) if tabulated else None
    if tabulated:
        assert weights is not None
    walks = walk(graph, problem, tau, model, None, planner, np.random.default_rng(0), steps, weights=weights)
    arrived = np.flatnonzero(walks.arrived)
    assert arrived.size >= 5
    for ant in arrived:
        path = problem.lattice.points[walks.nodes(ant)]
        cost = problem.cost.evaluate(path)
        expected = cost.objective if not cost.saturated else _unclipped_objective(problem, path)
        assert walks.score[ant] == pytest.approx(expected, rel=1e-9, abs=1e-9)


@pytest.mark.parametrize("bound", [np.inf, 1.3], ids=["no-bound", "branch-and-bound"])
def test_tabulated_and_per_step_walks_agree(paper_2d, optimum, bound):
    """The lookup tables are an optimisation only: the same draws give the same walks and scores."""
    planner = AntColonyPotentialField(turn_gain=0.5)  # a partial cost-to-go: walks spread out
    graph = ColonyGraph.of(paper_2d)
    model = step_model(paper_2d, planner.distance, planner.turn_gain)
    inv = inverse_eta(graph, planner.eta_factor(paper_2d, 0, 50))
    steps = int(4 * graph.hops[paper_2d.lattice.start])
    runs = []
    for weights in (step_weights(graph, model, planner.beta), None):
        tau = np.linspace(0.5, 2.0, paper_2d.lattice.n_nodes + 1)
        runs.append((walk(graph, paper_2d, tau, model, inv, planner, np.random.default_rng(5), steps,
                          bound * optimum, weights=weights), tau))
    (a, tau_a), (b, tau_b) = runs
    np.testing.assert_array_equal(a.arrived, b.arrived)
    np.testing.assert_array_equal(a.length, b.length)
    np.testing.assert_allclose(a.score, b.score, rtol=1e-12)
    np.testing.assert_array_equal(tau_a, tau_b)


def _unclipped_objective(problem: Problem, path: np.ndarray) -> float:
    """``CostModel``'s objective without the clipping of saturated terms (what the search adds up)."""
    cm = problem.cost
    raw, att, viol = cm.raw_batch([path])
    shifted = raw.copy()
    shifted[:, 0] -= cm.normalizer.d_sg
    norm = shifted / cm.normalizer.scales()
    norm[:, 6] = att
    return float(norm[0] @ cm.weights.as_array() + cm.penalty_weight * viol[0].sum())


def test_colony_solves_a_3d_world():
    problem = _small_3d()
    plan = AntColonyPotentialField().plan(problem, termination=BUDGET, seed=0)
    assert plan.status is Status.SUCCESS and problem.world.path_clear(plan.waypoints)
    assert plan.cost.objective >= LatticeSearch().plan(problem).cost.objective - 1e-9


@pytest.fixture(scope="module")
def paper_3d_coarse() -> Problem:
    """Paper A's 3D world at 500 m (1.7k nodes): small enough for tests, and turns still dominate its objective."""
    return Problem.build(skyroute.load_scenario(EXAMPLES / "paper_3d.toml"), resolution=500.0)


@pytest.mark.parametrize("name", COLONIES)
def test_colony_is_within_tolerance_of_the_optimum_in_3d(name, paper_3d_coarse):
    """Under the lattice turn allowance a 45 deg turn on paper_3d weighs as much as ~1.4 km of flight: a guide
    blind to turns leads the ants round the cones by a zigzag (1.05-1.2 x the optimum before ``state_togo``)."""
    problem = paper_3d_coarse
    optimum = LatticeSearch().plan(problem).cost.objective
    costs = [make_planner(name).plan(problem, seed=s).cost.objective for s in range(3)]
    assert np.median(costs) <= (1.0 + ACA_TOLERANCE) * optimum


_BUILT: dict = {}  # one Problem per world for the four walks on it below (building one takes up to a second)


@pytest.mark.parametrize("make", [lambda: Problem.build(skyroute.load_scenario(EXAMPLES / "paper_2d.toml"), resolution=1.0),
                                  _attack_2d, _small_3d], ids=["paper_2d", "attack_course", "small_3d"])
def test_state_cost_to_go_is_the_exact_optimum_at_full_turn_weight(make):
    """At ``turn_gain = 1`` the (node, heading) cost-to-go from the start is what LatticeSearch minimises."""
    problem = make()
    graph = ColonyGraph.of(problem)
    exact = LatticeSearch().plan(problem)
    assert exact.extra["exact"]
    start = graph.state_togo(problem, 1.0)[problem.lattice.start, 0] + problem.objective_offset
    assert start == pytest.approx(exact.extra["search_objective"], rel=1e-9, abs=1e-9)
    blind = graph.state_togo(problem, 0.0)
    np.testing.assert_array_equal(blind[:-1, 0], graph.togo)
    assert np.all(graph.state_togo(problem, 0.5)[:-1].min(1) >= graph.togo - 1e-12)


@pytest.mark.parametrize("turn_gain", [0.5, 3.0])
def test_branch_and_bound_never_cuts_a_walk_that_could_still_win(paper_2d, turn_gain):
    """The bound is a true lower bound: a walk that ends at objective J survives any bound >= J."""
    planner = AntColony(turn_gain=turn_gain)
    graph = ColonyGraph.of(paper_2d)
    model = step_model(paper_2d, planner.distance, planner.turn_gain)
    steps = int(4 * graph.hops[paper_2d.lattice.start])
    free = walk(graph, paper_2d, np.ones(paper_2d.lattice.n_nodes + 1), model, None, planner, np.random.default_rng(2), steps)
    bound = float(np.median(free.score[free.arrived]))
    cut = walk(graph, paper_2d, np.ones(paper_2d.lattice.n_nodes + 1), model, None, planner, np.random.default_rng(2), steps, bound)
    keep = free.arrived & (free.score <= bound)
    assert keep.sum() >= 3
    np.testing.assert_array_equal(cut.arrived[keep], True)
    np.testing.assert_array_equal(cut.score[keep], free.score[keep])


def test_too_large_a_state_graph_falls_back_to_the_heading_blind_guide(monkeypatch, optimum):
    import skyroute.core.planners.colony_model as colony

    monkeypatch.setattr(colony, "_STATE_MAX", 10)
    problem = Problem.build(skyroute.load_scenario(EXAMPLES / "paper_2d.toml"), resolution=1.0)  # fresh caches
    assert ColonyGraph.of(problem).state_togo(problem, 1.0) is None
    plan = AntColony().plan(problem, termination=BUDGET, seed=0)
    assert plan.status is Status.SUCCESS and plan.extra["guide"] == "node"
    assert plan.cost.objective >= optimum - 1e-9
    assert AntColony().plan(Problem.build(problem.scenario, resolution=1.0), termination=BUDGET, seed=0).extra["guide"] == "node"
    monkeypatch.undo()
    assert AntColony().plan(Problem.build(problem.scenario, resolution=1.0), termination=BUDGET, seed=0).extra["guide"] == "state"


@pytest.mark.parametrize("turn_gain", [0.0, 0.5, 1.0])
def test_geodesic_step_is_a_non_negative_reduced_cost(paper_2d, turn_gain):
    """``1/eta = 1 + x / r`` with ``x >= 0``, and every reachable state has a move with ``x = 0``."""
    graph = ColonyGraph.of(paper_2d)
    model = step_model(paper_2d, "geodesic", turn_gain)
    table = step_weights(graph, model, 1.0).reshape(graph.nbr.shape[0], graph.turn.shape[0], -1)
    togo = model.togo.reshape(table.shape[:2])
    live = np.isfinite(togo[:-1]) & (np.arange(paper_2d.lattice.n_nodes) != paper_2d.lattice.goal)[:, None]
    inv = table[:-1][live]
    assert np.all(inv[np.isfinite(inv)] >= 1.0 - 1e-9)
    np.testing.assert_allclose(inv.min(1), 1.0, atol=1e-9)


# ---- ACA's heuristic ---------------------------------------------------------------------------

def test_aca_heuristic_adds_a_non_negative_field_term_that_fades(paper_2d):
    aca = AntColonyPotentialField()
    early, late = aca.eta_factor(paper_2d, 0, 50), aca.eta_factor(paper_2d, 49, 50)
    assert early.shape == late.shape == paper_2d.lattice.mask.shape
    assert np.all(early >= 1.0) and np.all(late >= 1.0)  # a factor on the engine's eta
    assert np.all(early >= late - 1e-15) and np.any(early > late)
    # a_eff never drops below 0.2: the field still acts in the last iteration.
    assert np.any(late > 1.0)
    np.testing.assert_array_equal(AntColonyPotentialField(lam=0.0).eta_factor(paper_2d, 0, 50), 1.0)
    assert AntColony().eta_factor(paper_2d, 0, 50) is None  # ACO: the engine's eta as it is


def test_aca_field_is_cached_on_the_problem(paper_2d):
    aca = AntColonyPotentialField()
    aca.eta_factor(paper_2d, 0, 50)
    key = ("aca_field", aca.k_a, aca.k_r, aca.d0, aca.d_th, aca.D_factor)
    assert paper_2d.cached(key) is not None
    along, a = paper_2d.cached(key)
    assert along.shape == paper_2d.lattice.mask.shape and np.all(along >= 0) and np.all((a >= 0) & (a <= 1))


# ---- parameters ----------------------------------------------------------------------------------

@pytest.mark.parametrize(("cls", "kwargs", "message"), [
    (AntColony, {"n_ants": 0}, "The 'n_ants' parameter of AntColony must be an int in the range [1, 10000]. Got 0 instead."),
    (AntColony, {"rho": 0.0}, "The 'rho' parameter of AntColony must be a float in the range (0, 1]. Got 0.0 instead."),
    (AntColony, {"beta": float("nan")}, "The 'beta' parameter of AntColony must be a float in the range [0, 20]. Got nan instead."),
    (AntColony, {"distance": "manhattan"}, "The 'distance' parameter of AntColony must be one of ['euclidean', 'geodesic']. Got 'manhattan' instead."),
    (AntColony, {"tau_min": 2.0}, "must satisfy tau_min <= tau0 <= tau_max"),
    (AntColonyPotentialField, {"lam": -1.0}, "The 'lam' parameter of AntColonyPotentialField must be a float in the range [0, 100]. Got -1.0 instead."),
    (AntColonyPotentialField, {"D_factor": 0.5}, "The 'D_factor' parameter of AntColonyPotentialField must be a float in the range [1, 100]. Got 0.5 instead."),
    (AntColonyPotentialField, {"d0": 0}, "The 'd0' parameter of AntColonyPotentialField must be a float in the range (0, inf). Got 0 instead."),
])
def test_invalid_parameters_are_named_in_the_message(cls, kwargs, message):
    with pytest.raises(ValueError) as info:
        cls(**kwargs)
    assert message in str(info.value)


def test_unknown_parameter_is_a_type_error():
    with pytest.raises(TypeError, match="unknown parameter"):
        AntColony(ants=30)


def test_defaults_follow_the_suggested_budget():
    aco, aca = AntColony(), AntColonyPotentialField()
    assert aco.n_ants == aca.n_ants == 30 and aco.max_iterations == aca.max_iterations == 50
    assert set(AntColony.PARAMS) < set(AntColonyPotentialField.PARAMS)
    assert {"aco", "aca", "lattice"} <= set(REGISTRY)
