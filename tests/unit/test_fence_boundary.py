"""The boundary fence (issue 14): the side walls of the bounds weigh like an obstacle in the cost model,
the lattice, the colonies and the NLP; ``bounds.margin`` is validated. The random checks of the ramp and
of the edge share are in property/test_fence_properties.py, the paper_2d targets in regression/."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import run_cli, unclipped_objective

import skyroute
from skyroute.core.cost import CostModel
from skyroute.core.fence import share_near_boundary
from skyroute.core.scenario import Scenario
from skyroute.errors import ScenarioError


def _empty(w: float, h: float, margin: float | None = None, radius: float = 0.0, **extra) -> Scenario:
    bounds = {"min": [0.0, 0.0], "max": [w, h]}
    if margin is not None:
        bounds["margin"] = margin
    return Scenario(bounds=bounds, start={"position": [0.5 * w, 0.5 * h]}, goal={"position": [0.5 * w + 1e-3, 0.5 * h]},
                    vehicle={"radius": radius}, **extra)


# ---- scenario field ---------------------------------------------------------------------------


@pytest.mark.parametrize("bad", [-0.5, float("nan"), float("inf")])
def test_bad_margin_is_a_typed_error_naming_the_field(bad):
    with pytest.raises(ScenarioError) as err:
        _empty(10, 10, margin=bad)
    assert err.value.field == "bounds.margin"


def test_bad_margin_on_the_cli_is_one_line_and_exit_2(tmp_path):
    f = tmp_path / "w.toml"
    f.write_text('[bounds]\nmin = [0, 0]\nmax = [10, 10]\nmargin = -1\n[start]\nposition = [1, 1]\n[goal]\nposition = [9, 9]\n')
    proc = run_cli("validate", f)
    assert proc.returncode == 2
    out = (proc.stdout + proc.stderr).strip()
    assert "bounds.margin" in out and "Traceback" not in out and len(out.splitlines()) == 1


def test_margin_defaults_to_the_obstacle_influence_and_zero_turns_the_fence_off():
    s = _empty(40, 20)
    cost = CostModel(s)
    assert cost.boundary_margin == cost.influence == pytest.approx(2.0)
    assert CostModel(_empty(40, 20, margin=3.5)).boundary_margin == 3.5
    along = np.array([[1.0, 0.0], [39.0, 0.0]])  # on the south wall
    assert CostModel(s).evaluate(along).raw["obstacle"] == pytest.approx(38.0)
    assert CostModel(_empty(40, 20, margin=0.0)).evaluate(along).raw["obstacle"] == 0.0


def test_fence_is_in_the_lattice_edge_costs():
    """Problem.edge_raw (what LatticeSearch and the colonies add up) carries the fence: an edge along the
    wall costs its full length in the obstacle term, one margin inside costs nothing."""
    from skyroute.core.problem import Problem

    s = Scenario(bounds={"min": [0, 0], "max": [10, 10], "margin": 2.0}, start={"position": [1, 1]}, goal={"position": [9, 9]})
    p = Problem.build(s, resolution=1.0)
    raw, _ = p.edge_raw
    src, slot = np.nonzero(p.lattice.mask)
    a, b = p.lattice.points[src], p.lattice.points[p.lattice.neighbors[src, slot]]
    along = (a[:, 1] == 0) & (b[:, 1] == 0)
    deep = np.all((a >= 2) & (a <= 8) & (b >= 2) & (b <= 8), axis=1)
    assert np.allclose(raw[along, 4], raw[along, 0])
    assert np.all(raw[deep, 4] == 0.0)


def test_lattice_search_with_the_fence_equals_brute_force():
    """Every simple path of a small fenced lattice scored by CostModel: LatticeSearch finds the minimum."""
    from skyroute.core.planners.lattice_search import LatticeSearch
    from skyroute.core.problem import Problem

    s = Scenario(bounds={"min": [0, 0], "max": [3, 3], "margin": 1.0}, start={"position": [0, 0]}, goal={"position": [3, 2]},
                 vehicle={"max_turn_deg": 180.0}, obstacles=[{"type": "circle", "center": [2, 1], "radius": 0.4}])
    problem = Problem.build(s, resolution=1.0, cost=CostModel(s, sample_spacing=0.25))
    lat = problem.lattice
    adj = [[] for _ in range(lat.n_nodes)]
    for u, v, _ in zip(*lat.edges(), strict=True):
        adj[int(u)].append(int(v))
    paths, stack = [], [lat.start]

    def dfs(u):
        if u == lat.goal:
            paths.append(list(stack))
            return
        for v in adj[u]:
            if v not in stack:
                stack.append(v)
                dfs(v)
                stack.pop()

    dfs(lat.start)
    assert len(paths) > 1000
    cost = problem.cost
    raw, _, _ = cost.raw_batch([lat.points[p] for p in paths])
    unclipped = unclipped_objective(cost, [lat.points[p] for p in paths])
    plan = LatticeSearch().plan(problem)
    assert plan.extra["search_objective"] == pytest.approx(unclipped.min(), rel=1e-9, abs=1e-12)
    assert raw[int(np.argmin(unclipped)), 4] > 0  # the fence is in what was minimised


# ---- the NLP ------------------------------------------------------------------------------------


def test_refinement_keeps_off_a_wall_between_endpoints_on_it():
    """Start and goal on the south wall of an empty world: with the fence the refined trajectory leaves
    the wall (what keeps it there without the fence is only the length term)."""
    base = {"start": {"position": [2.0, 0.0]}, "goal": {"position": [28.0, 0.0]}, "vehicle": {"max_turn_deg": 45.0}}
    fenced = Scenario(bounds={"min": [0, 0], "max": [30, 20]}, **base)
    plan = skyroute.plan(fenced, planner="lattice")
    traj = skyroute.refine(plan, time_limit=60.0)
    assert traj.report.status.value == "SUCCESS"
    w = np.asarray(traj.waypoints)
    assert share_near_boundary(fenced, plan.waypoints) < 0.5
    assert share_near_boundary(fenced, w) < 0.25
    cost = CostModel(fenced)
    assert cost.evaluate(w).objective < cost.evaluate(np.array([[2.0, 0.0], [28.0, 0.0]])).objective


