"""The peers benchmark's adapters: grid conversion, scoring, verification, worlds, OMPL wrapper.

These check that the harness compares like with like; they do not time anything. OMPL- and
pmp-dependent tests skip where those optional packages (extra ``[bench]``) are not installed.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import EXAMPLES

import skyroute
from benchmarks.peers import pmp_runner
from benchmarks.peers.large_world import N_OBSTACLES, large_world, large_world_dict
from benchmarks.peers.scoring import Run, World, fallback_verify, score_path, summarise
from benchmarks.peers.skyroute_runner import colony_params
from benchmarks.peers.worlds_fallback import _reachable, random_world_2d, random_world_3d
from skyroute import CostModel, Weights


@pytest.fixture(scope="module")
def paper_2d() -> World:
    return World("paper_2d", skyroute.load_scenario(EXAMPLES / "paper_2d.toml"), "examples/paper_2d.toml")


def _inside_or_on(scenario, points) -> np.ndarray:
    """Reference: a point is an obstacle cell iff some obstacle or no-fly shape's exact SDF is <= 0."""
    d = np.full(len(points), np.inf)
    for shape in (*scenario.obstacles, *scenario.no_fly):
        d = np.minimum(d, shape.sdf(points))
    return d - scenario.vehicle.radius <= 1e-9


# ---- python-motion-planning grid ------------------------------------------------------------------


def test_lattice_grid_marks_exactly_the_cells_inside_or_on_obstacles(paper_2d):
    s = paper_2d.scenario
    spec = pmp_runner.lattice_grid(s, 1.0)
    assert spec.shape == (21, 21)
    idx = np.indices(spec.shape).reshape(2, -1).T
    expected = _inside_or_on(s, idx.astype(float)).reshape(spec.shape)
    np.testing.assert_array_equal(spec.blocked, expected)
    # Hand-checked cells: a box corner and a box edge are "on" (blocked); the ring's hole is free,
    # its inner and outer circles are blocked, one step beyond the outer circle is free.
    for cell, blocked in [((4, 12), True), ((5, 15), True), ((3, 12), False), ((10, 10), False),
                          ((10, 8), True), ((10, 7), True), ((10, 6), False), ((13, 3), True)]:
        assert spec.blocked[cell] == blocked, cell
    assert spec.start == (0, 20) and spec.goal == (20, 0)


def test_grid_cells_map_back_to_world_points(paper_2d):
    spec = pmp_runner.lattice_grid(paper_2d.scenario, 1.0)
    # pmp cells carry the one-cell margin; to_world removes it.
    shifted = [(spec.start[0] + 1, spec.start[1] + 1), (spec.goal[0] + 1, spec.goal[1] + 1)]
    np.testing.assert_allclose(spec.to_world(shifted), [paper_2d.scenario.start_point, paper_2d.scenario.goal_point])


def test_lattice_grid_refuses_what_pmp_cannot_represent(paper_2d):
    with pytest.raises(ValueError, match="not a lattice point"):
        pmp_runner.lattice_grid(paper_2d.scenario, 0.3)
    s3 = skyroute.load_scenario(EXAMPLES / "paper_3d.toml")
    with pytest.raises(ValueError, match="2D"):
        pmp_runner.lattice_grid(s3, 100.0)


def test_pmp_env_and_astar_reproduce_the_published_grid_optimum(paper_2d):
    pytest.importorskip("python_motion_planning")
    ok, why = pmp_runner.available()
    if not ok:
        pytest.skip(why)
    spec = pmp_runner.lattice_grid(paper_2d.scenario, 1.0)
    env = pmp_runner.make_env(spec)
    bi, bj = np.nonzero(spec.blocked)
    assert set(zip((bi + 1).tolist(), (bj + 1).tolist(), strict=True)) <= env.obstacles
    assert (0, 0) in env.obstacles and (22, 22) in env.obstacles  # the border ring outside the world
    run = pmp_runner.run_astar(spec, env=env)
    assert run.found
    np.testing.assert_allclose(run.path[0], paper_2d.scenario.start_point)
    np.testing.assert_allclose(run.path[-1], paper_2d.scenario.goal_point)
    # worlds/README.md: pmp's own graph optimum on paper_2d at resolution 1 is 32.97.
    assert np.linalg.norm(np.diff(run.path, axis=0), axis=1).sum() == pytest.approx(32.9706, abs=1e-3)


# ---- scoring and verification ----------------------------------------------------------------------


def test_score_path_matches_the_cost_model(paper_2d):
    s = paper_2d.scenario
    path = np.array([[0, 20], [3, 17.5], [8, 11], [12, 9], [12, 3.5], [20, 0]], float)
    score = score_path(paper_2d, path, use_refine_verify=False)
    paper = CostModel(s).evaluate(path)
    length_only = CostModel(s, weights=Weights(length=1)).evaluate(path)
    assert score.cost_paper == pytest.approx(paper.total, rel=1e-12)
    assert score.cost_length == pytest.approx(length_only.total, rel=1e-12)
    assert score.length == pytest.approx(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
    assert score.threat == pytest.approx(paper.raw["threat"])
    assert score.violations == pytest.approx(paper.violations)
    assert score.max_turn_deg == pytest.approx(np.degrees(CostModel(s).turn_angles(path)).max())


def test_fallback_verify_flags_collisions_and_turns(paper_2d):
    s = paper_2d.scenario
    straight = np.array([s.start_point, s.goal_point])  # crosses the ring and R-boxes
    v = fallback_verify(paper_2d, straight)
    assert not v.valid and not v.collision_free and "collision" in v.failures
    # Free of obstacles but with a 90 degree corner: a turn-limit failure only.
    corner = np.array([[0, 20], [0, 19], [1, 19]], float)
    v = fallback_verify(paper_2d, corner)
    assert v.collision_free and v.failures == ("turn",)
    ok = np.array([[0, 20], [1, 19], [2, 18.5]], float)
    assert fallback_verify(paper_2d, ok).valid


def test_fallback_verify_catches_a_segment_wholly_inside_a_prism(paper_2d):
    # Inside the U's left wall (x 13..14, y 4..8) without touching its surface: FCL alone, which
    # models prisms as surfaces, may call this clear; the analytic samples must not.
    inside = np.array([[13.2, 4.5], [13.2, 7.5]])
    v = fallback_verify(paper_2d, inside)
    assert not v.collision_free


def test_refine_verify_agrees_with_the_fallback_on_lattice_and_colliding_paths(paper_2d):
    from benchmarks.peers.scoring import refine_verify, verify_path

    fn, why = refine_verify()
    if fn is None:
        pytest.skip(why)
    s = paper_2d.scenario
    good = skyroute.plan(s, "lattice", weights=Weights(length=1), resolution=1.0).waypoints
    bad = np.array([s.start_point, s.goal_point])
    for path in (good, bad):
        a, b = verify_path(paper_2d, path), fallback_verify(paper_2d, path)
        assert a.verifier == "skyroute.refine.verify"
        assert (a.valid, a.collision_free) == (b.valid, b.collision_free)


def test_summarise_counts_runs_and_takes_medians(paper_2d):
    s = paper_2d.scenario
    p1 = np.array([[0, 20], [1, 19], [2, 18.5]], float)
    runs = [Run(p1, 0.1, 0.2), Run(None, 0.3, 0.3, status="NO_PATH"), Run(p1, 0.2, 0.4)]
    row = summarise(paper_2d, runs, system="x")
    assert row["system"] == "x" and row["runs"] == 3 and row["found"] == "2/3"
    assert row["wall s"] == pytest.approx(0.3) and row["wall min"] == 0.2 and row["wall max"] == 0.4
    assert row["cost (Paper A w)"] == pytest.approx(CostModel(s).evaluate(p1).total)
    assert row["_valid_all"] is False  # one run found nothing


def test_colony_params_pass_the_ant_budget_only_when_declared():
    from skyroute.core.planners import REGISTRY, Param, Planner

    class _Fake(Planner):
        name = "_fake_colony"
        PARAMS = {"n_ants": Param(int, 1, None, 10)}

        def plan(self, problem, *, termination=None, seed=None):  # pragma: no cover - never planned
            raise NotImplementedError

    REGISTRY["_fake_colony"] = _Fake
    try:
        assert colony_params("_fake_colony", 30) == ({"n_ants": 30}, "")
        assert colony_params("_fake_colony", None) == ({}, "")
        assert colony_params("lattice", 30)[0] == {}
    finally:
        del REGISTRY["_fake_colony"]


# ---- worlds ----------------------------------------------------------------------------------------


def test_large_world_is_deterministic_large_and_has_free_reachable_endpoints():
    assert large_world_dict(7) == large_world_dict(7)
    assert large_world_dict(7) != large_world_dict(8)
    s = large_world()
    assert len(s.obstacles) >= 100 and len(s.obstacles) == N_OBSTACLES
    assert np.all(s.bounds.hi - s.bounds.lo >= 200)
    assert np.all(s.clearance(np.array([s.start_point, s.goal_point])) > 0)
    assert _reachable(s, 2.0)


def test_fallback_random_worlds_are_seeded_and_reachable():
    a, b = random_world_2d(3), random_world_2d(3)
    assert a.model_dump() == b.model_dump() and a.model_dump() != random_world_2d(4).model_dump()
    assert _reachable(a, 2.0)
    # Integer endpoints: the 2D worlds are lattice worlds for pmp at resolution 1.
    pmp_runner.lattice_grid(a, 1.0)
    c = random_world_3d(0)
    assert c.dim == 3 and _reachable(c, 50.0)


# ---- OMPL ------------------------------------------------------------------------------------------


def test_ompl_validity_and_capsule_motion_checks_follow_skyroute_geometry(paper_2d):
    pytest.importorskip("ompl")
    from benchmarks.peers import ompl_runner

    ow = ompl_runner.OmplWorld.build(paper_2d)

    def state(p):
        return ow._state(p)

    # Inside a prism wall and inside the ring: invalid; the ring's hole and open space: valid.
    assert not ow.si.isValid(state([13.2, 5.0]))
    assert not ow.si.isValid(state([10.0, 8.4]))
    assert ow.si.isValid(state([10.0, 10.0])) and ow.si.isValid(state([1.0, 1.0]))
    # A motion through box R1 (4..7 x 12..15) between two free states is rejected, a free one is not.
    assert not ow.validator.checkMotion(state([3.0, 13.5]), state([8.0, 13.5]))
    assert ow.validator.checkMotion(state([0.0, 20.0]), state([3.0, 17.0]))


def test_ompl_rrt_connect_path_is_collision_free_under_the_fallback_check(paper_2d):
    pytest.importorskip("ompl")
    from benchmarks.peers import ompl_runner

    ompl_runner.seed(1)
    ow = ompl_runner.OmplWorld.build(paper_2d)
    run = ow.solve("RRT-Connect", 0.5)
    assert run.found
    np.testing.assert_allclose(run.path[0], paper_2d.scenario.start_point)
    np.testing.assert_allclose(run.path[-1], paper_2d.scenario.goal_point)
    assert fallback_verify(paper_2d, run.path).collision_free


# ---- targets ---------------------------------------------------------------------------------------


def _row(system, planner, budget, cost, *, refined=False, planned="paper", search=0.05, valid=True, broken=0):
    return {"system": system, "planner": planner, "budget s": budget, "planned for": planned, "refined": refined,
            "cost (Paper A w)": cost, "search s": search, "wall s": search + 0.1, "length": cost,
            "turn-limit broken": f"{broken}/5", "_n_found": 5, "_valid_all": valid, "_turn_broken_paths": broken}


def test_cost_target_compares_refined_skyroute_with_the_best_ompl_planner_at_each_budget():
    from benchmarks.suite_peers import _target_cost

    rows = {"w": [
        _row("OMPL", "BIT*", 0.1, 0.20, broken=2), _row("OMPL", "RRT*", 0.1, 0.30, broken=1),
        _row("skyroute", "aca + refine", 0.1, 0.17, refined=True),           # 0.85 x 0.20: met
        _row("skyroute", "lattice + refine", "exact", 0.10, refined=True, search=0.5),  # too slow for 0.1 s
        _row("OMPL", "BIT*", 1.0, 0.20),
        _row("skyroute", "aca + refine", 1.0, 0.05, refined=True, valid=False),  # a violation: excluded
    ]}
    target, detail = _target_cost(rows, (0.1, 1.0), True, "")
    by_budget = {d["budget s"]: d for d in detail}
    assert by_budget[0.1]["best OMPL"] == "BIT*" and by_budget[0.1]["best skyroute"] == "aca + refine"
    assert by_budget[0.1]["met"] and by_budget[0.1]["ratio"] == pytest.approx(0.85)
    # At 1 s the exact lattice fits the budget, the invalid colony row does not count.
    assert by_budget[1.0]["best skyroute"] == "lattice + refine" and by_budget[1.0]["met"]
    assert target["met"] and "3/15" in target["measured"]


# ---- checkpoint -----------------------------------------------------------------------------------


def test_checkpoint_resumes_finished_worlds_and_ignores_another_configuration(tmp_path):
    from benchmarks.suite_peers import Checkpoint

    path = tmp_path / "peers.partial.json"
    config = {"quick": False, "budgets": [0.1, 1.0], "runs": 5, "worlds": ["a", "b"]}
    cp = Checkpoint(path, config)
    assert cp.worlds == {}
    entry = {"rows": [{"length": np.float64(3.5), "_n_found": np.int64(2), "found": "2/2"}], "cmp_rows": []}
    cp.save("a", entry)

    again = Checkpoint(path, dict(config))
    assert list(again.worlds) == ["a"]
    assert again.worlds["a"]["rows"] == [{"length": 3.5, "_n_found": 2, "found": "2/2"}]  # plain JSON values

    other = Checkpoint(path, {**config, "runs": 2})  # a quick rerun must not pick up the full run's rows
    assert other.worlds == {}
    other.clear()
    assert not path.exists()
