"""The boundary fence (issue 14): the side walls of the bounds weigh like an obstacle in the cost model,
the lattice, the colonies and the NLP; ``bounds.margin`` is validated; the edge share is measured exactly.
The paper_2d targets are in regression/test_fence_paper_2d.py."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import run_cli, unclipped_objective
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import skyroute
from skyroute.core.cost import CostModel
from skyroute.core.fence import length_near_boundary, share_near_boundary
from skyroute.core.scenario import Scenario
from skyroute.errors import ScenarioError

FAST = settings(deadline=None, suppress_health_check=[HealthCheck.too_slow])  # example count: the conftest profile


def _empty(w: float, h: float, margin: float | None = None, radius: float = 0.0, **extra) -> Scenario:
    bounds = {"min": [0.0, 0.0], "max": [w, h]}
    if margin is not None:
        bounds["margin"] = margin
    return Scenario(bounds=bounds, start={"position": [0.5 * w, 0.5 * h]}, goal={"position": [0.5 * w + 1e-3, 0.5 * h]},
                    vehicle={"radius": radius}, **extra)


def _fence_reference(w: float, h: float, r: float, m: float, a: np.ndarray, b: np.ndarray) -> float:
    """Exact integral (ramp * m) of clip(1 - (d - r) / m, 0, 1) along a-b, d the distance to the nearest
    side of [0, w] x [0, h]: the integrand is linear between the points where two wall distances cross or
    the ramp meets 0 or 1, so the trapezoid rule between those points is exact."""
    def walls(t):
        p = a + t * (b - a)
        return np.array([p[0], w - p[0], p[1], h - p[1]])

    d0, d1 = walls(0.0), walls(1.0)
    slope = d1 - d0
    ts = {0.0, 1.0}
    for i in range(4):
        for level in (r, r + m):  # the ramp's kinks at 1 and 0
            if slope[i] != 0:
                ts.add((level - d0[i]) / slope[i])
        for j in range(i + 1, 4):  # where the nearest wall changes
            if slope[i] != slope[j]:
                ts.add((d0[j] - d0[i]) / (slope[i] - slope[j]))
    ts = sorted(t for t in ts if 0.0 <= t <= 1.0)

    def f(t):
        return float(np.clip(1.0 - (walls(t).min() - r) / m, 0.0, 1.0))

    L = float(np.linalg.norm(b - a))
    return sum(0.5 * (f(t0) + f(t1)) * (t1 - t0) * L for t0, t1 in zip(ts[:-1], ts[1:], strict=True))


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


# ---- cost model: zero inside, analytic ramp toward the edge ------------------------------------


@FAST
@given(st.data())
def test_fence_is_zero_for_paths_at_least_margin_inside(data):
    """On random worlds (circles and boxes, random margin and radius), a path that keeps at least
    ``margin + r`` from every side wall costs exactly what it costs with the fence off."""
    w = data.draw(st.floats(20, 80))
    h = data.draw(st.floats(20, 80))
    m = data.draw(st.floats(0.5, 5.0))
    r = data.draw(st.floats(0.0, 0.5))
    shapes = []
    for _ in range(data.draw(st.integers(0, 4))):
        c = [data.draw(st.floats(0, w)), data.draw(st.floats(0, h))]
        if data.draw(st.booleans()):
            shapes.append({"type": "circle", "center": c, "radius": data.draw(st.floats(0.5, 4))})
        else:
            half = data.draw(st.floats(0.5, 4))
            shapes.append({"type": "box", "min": [c[0] - half, c[1] - half], "max": [c[0] + half, c[1] + half]})
    try:
        s = Scenario(bounds={"min": [0, 0], "max": [w, h], "margin": m}, start={"position": [0.5 * w, 0.5 * h]},
                     goal={"position": [0.5 * w + 1, 0.5 * h]}, vehicle={"radius": r}, obstacles=shapes)
    except ScenarioError:  # a shape over the start or goal
        assume(False)
    inner = (m + r) * (1 + 1e-9)  # exactly at the margin the ramp is 0 up to rounding
    k = data.draw(st.integers(2, 6))
    pts = np.array([[data.draw(st.floats(inner, w - inner)), data.draw(st.floats(inner, h - inner))] for _ in range(k)])
    on, off = CostModel(s), CostModel(s, boundary_margin=0.0)
    assert on.influence == off.influence
    assert on.evaluate(pts).raw["obstacle"] == off.evaluate(pts).raw["obstacle"]
    assert np.all(on.boundary_ramp(pts) == 0.0)


@FAST
@given(st.data())
def test_fence_integral_matches_the_analytic_ramp(data):
    """Any segment in an empty box: the obstacle term (then only the fence) equals the exact integral of
    the clipped ramp, within the midpoint rule's error at the ramp's kinks."""
    w, h = data.draw(st.floats(5, 60)), data.draw(st.floats(5, 60))
    m = data.draw(st.floats(0.2, 0.4 * min(w, h)))
    r = data.draw(st.floats(0.0, 0.3))
    s = _empty(w, h, margin=m, radius=r)
    a = np.array([data.draw(st.floats(0, w)), data.draw(st.floats(0, h))])
    b = np.array([data.draw(st.floats(0, w)), data.draw(st.floats(0, h))])
    L = float(np.linalg.norm(b - a))
    if L < 1e-6:
        return
    cost = CostModel(s)
    got = cost.evaluate(np.vstack([a, b])).raw["obstacle"]
    want = _fence_reference(w, h, r, m, a, b)
    piece = L / max(2, math.ceil(L / cost.sample_spacing))
    # The midpoint rule is exact on linear pieces; each of the <= 12 kinks costs at most piece^2 / (4 m).
    assert got == pytest.approx(want, abs=12 * piece**2 / (4 * m) + 1e-9)


@FAST
@given(st.floats(2.0, 6.0), st.floats(0.0, 0.5), st.lists(st.floats(0.0, 8.0).map(lambda d: round(d, 3)), min_size=2,
                                                           max_size=6, unique=True))
def test_fence_grows_toward_the_edge(m, r, offsets):
    """A segment parallel to the south wall at distance d costs L * clip(1 - (d - r) / m, 0, 1): exact,
    and larger the closer it runs (1 from contact, d <= r, to the wall)."""
    s = _empty(60, 40, margin=m, radius=r)
    cost = CostModel(s)
    values = []
    for d in sorted(offsets):
        path = np.array([[20.0, d], [40.0, d]])
        got = cost.evaluate(path).raw["obstacle"]
        assert got == pytest.approx(20.0 * min(1.0, max(0.0, 1.0 - (d - r) / m)), abs=1e-9)
        values.append(got)
    assert all(x >= y for x, y in zip(values[:-1], values[1:], strict=True))
    # Strictly between contact (the clip at 1, within the radius) and the margin.
    inside = [v for d, v in zip(sorted(offsets), values, strict=True) if r <= d < m + r]
    assert all(x > y for x, y in zip(inside[:-1], inside[1:], strict=True))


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


# ---- the edge share measure ---------------------------------------------------------------------


@FAST
@given(st.data())
def test_edge_share_matches_dense_sampling(data):
    w, h = data.draw(st.floats(5, 50)), data.draw(st.floats(5, 50))
    s = _empty(w, h)
    within = data.draw(st.floats(0.1, 3.0))
    pts = np.array([[data.draw(st.floats(0, w)), data.draw(st.floats(0, h))] for _ in range(data.draw(st.integers(2, 5)))])
    near, total = length_near_boundary(s, pts, within)
    t = (np.arange(20000) + 0.5) / 20000
    ref = 0.0
    for p, q in zip(pts[:-1], pts[1:], strict=True):
        x = p + t[:, None] * (q - p)
        d = np.minimum.reduce([x[:, 0], w - x[:, 0], x[:, 1], h - x[:, 1]])
        ref += float(np.linalg.norm(q - p)) * float(np.mean(d < within))
    assert total == pytest.approx(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)))
    assert near == pytest.approx(ref, abs=2e-4 * total + 1e-9)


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
