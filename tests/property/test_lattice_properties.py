"""Property: every path LatticeSearch returns on a random world is collision-free by FCL capsules and by
the exact distances, honest about broken limits, and reproducible."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from skyroute import Problem, ScenarioError, Status, Weights
from skyroute.core.planners import LatticeSearch
from skyroute.io import scenario_from_dict


@st.composite
def random_worlds(draw):
    dim = draw(st.sampled_from([2, 3]))
    size = 10.0 if dim == 2 else 6.0
    lo, hi = [0.0] * dim, [size] * dim
    if dim == 3:
        hi[2] = 4.0
    coord = st.floats(1.0, size - 1.0, allow_nan=False).map(lambda v: round(v, 2))
    rad = st.floats(0.3, 2.0).map(lambda v: round(v, 2))
    shapes = []
    for _ in range(draw(st.integers(1, 5))):
        x, y = draw(coord), draw(coord)
        r = draw(rad)
        kinds = ["circle", "box", "prism", "annulus", "ellipse"] if dim == 2 else ["sphere", "box", "cylinder", "cone", "ellipsoid", "prism", "annulus"]
        kind = draw(st.sampled_from(kinds))
        z = draw(st.floats(0.5, 3.5).map(lambda v: round(v, 2)))
        if kind == "circle":
            shapes.append({"type": "circle", "center": [x, y], "radius": r})
        elif kind == "sphere":
            shapes.append({"type": "sphere", "center": [x, y, z], "radius": r})
        elif kind == "box":
            lo_b = [x - r, y - draw(rad)] + ([z - r] if dim == 3 else [])
            shapes.append({"type": "box", "min": lo_b, "max": [x + r, y + r] + ([z + draw(rad)] if dim == 3 else [])})
        elif kind == "cylinder":
            shapes.append({"type": "cylinder", "center": [x, y], "radius": r, "z_min": 0.0, "z_max": z})
        elif kind == "cone":
            shapes.append({"type": "cone", "base": [x, y, 0.0], "radius": r, "height": z})
        elif kind in ("ellipse", "ellipsoid"):
            radii = [r, draw(rad)] + ([draw(rad)] if dim == 3 else [])
            shapes.append({"type": "ellipsoid", "center": [x, y] + ([z] if dim == 3 else []), "radii": radii})
        elif kind == "prism":
            k = draw(st.integers(3, 6))
            jitter = draw(st.lists(st.floats(-0.45, 0.45), min_size=k, max_size=k))
            ang = (np.arange(k) + np.array(jitter)) * 2 * np.pi / k  # gaps < pi around the centre: a star, hence simple
            verts = [[round(x + r * math.cos(a), 3), round(y + r * math.sin(a), 3)] for a in ang]
            shapes.append({"type": "prism", "vertices": verts, **({"z_min": 0.0, "z_max": z} if dim == 3 else {})})
        else:
            shapes.append({"type": "annulus", "center": [x, y], "r_inner": round(r / 2, 3), "r_outer": r, **({"z_min": 0.0, "z_max": z} if dim == 3 else {})})
    split = draw(st.integers(0, len(shapes)))
    radius = draw(st.sampled_from([0.0, 0.0, 0.2]))
    weights = draw(st.sampled_from([None, Weights(length=1), Weights(length=1, turn=1, obstacle=1)]))
    attack = draw(st.sampled_from([None, None, 135.0]))
    goal = {"position": hi} if attack is None else {"position": hi, "attack_course_deg": attack}
    data = {"bounds": {"min": lo, "max": hi}, "start": {"position": lo}, "goal": goal, "vehicle": {"radius": radius, "max_climb_deg": 60},
            "obstacles": shapes[:split], "no_fly": shapes[split:], "threats": [{"kind": "sam", "position": [size / 2] * 2, "radius": 2.0}]}
    try:
        s = scenario_from_dict(data)
    except ScenarioError:
        assume(False)
    return s, weights


@settings(derandomize=True, max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(case=random_worlds())
def test_every_lattice_search_path_is_collision_free(case):
    s, weights = case
    problem = Problem.build(s, resolution=1.0, weights=weights)
    plan = LatticeSearch().plan(problem)
    if plan.status is Status.NO_PATH:
        from scipy.sparse.csgraph import dijkstra

        lat = problem.lattice
        assert not np.isfinite(dijkstra(lat.to_csgraph(), indices=lat.start)[lat.goal])  # truly disconnected
        return
    assert plan.status in (Status.SUCCESS, Status.APPROXIMATE)
    assert (plan.status is Status.SUCCESS) == plan.cost.feasible  # honest: APPROXIMATE iff a limit is broken
    path = plan.waypoints
    np.testing.assert_allclose(path[0], s.start_point)
    np.testing.assert_allclose(path[-1], s.goal_point)
    assert np.all(path >= s.bounds.lo - 1e-9) and np.all(path <= s.bounds.hi + 1e-9)
    assert problem.world.path_clear(path)  # FCL capsules
    t = np.linspace(0, 1, 101)
    dense = (path[:-1, None, :] + t[None, :, None] * np.diff(path, axis=0)[:, None, :]).reshape(-1, s.dim)
    assert s.clearance(dense).min() >= -1e-9  # exact distances
    assert plan.cost.violations["collision"] == 0.0 and plan.cost.violations["no_fly"] == 0.0
    if not plan.cost.saturated:
        assert plan.extra["search_objective"] == pytest.approx(plan.cost.objective, rel=1e-9, abs=1e-12)
    again = LatticeSearch().plan(Problem.build(s, resolution=1.0, weights=weights))
    assert np.array_equal(again.waypoints, path) and again.cost.objective == plan.cost.objective
