"""The safe corridor of refinement: supporting planes, nearest points, the parametric model, bounded effort."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from conftest import EXAMPLES, run_cli
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

import skyroute
from skyroute.core.geometry import Box, Circle, Cone, Prism, Sphere
from skyroute.io import scenario_from_dict
from skyroute.refine.corridor import Corridor, convex_pieces, nearest_on_segments
from skyroute.refine.result import RefineStatus

LENGTH_ONLY = skyroute.Weights(length=1)


def _world(obstacles, dim=2):
    hi = [20.0, 20.0] if dim == 2 else [20.0, 20.0, 20.0]
    start, goal = ([0.5, 0.5], [19.5, 19.5]) if dim == 2 else ([0.5, 0.5, 0.5], [19.5, 19.5, 19.5])
    return scenario_from_dict({"bounds": {"min": [0.0] * dim, "max": hi}, "start": {"position": start},
                               "goal": {"position": goal}, "vehicle": {"radius": 0.0}, "obstacles": obstacles})


_SHAPES_2D = st.one_of(
    st.builds(lambda x, y, r: {"type": "circle", "center": [x, y], "radius": r},
              st.floats(6, 14), st.floats(6, 14), st.floats(0.5, 3)),
    st.builds(lambda x, y, w, h: {"type": "box", "min": [x, y], "max": [x + w, y + h]},
              st.floats(5, 12), st.floats(5, 12), st.floats(0.5, 4), st.floats(0.5, 4)),
    st.builds(lambda x, y, r, k: {"type": "prism", "vertices": [
        [x + r * math.cos(2 * math.pi * j / k), y + r * math.sin(2 * math.pi * j / k)] for j in range(k)]},
        st.floats(6, 14), st.floats(6, 14), st.floats(1, 3), st.integers(3, 7)),
)


@settings(deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(_SHAPES_2D, st.lists(st.floats(0, 20), min_size=4, max_size=4))
# A segment ending at a diamond's centre: its SDF normal there is no face normal (found by hypothesis).
@example({"type": "prism", "vertices": [[7.0, 6.0], [6.0, 7.0], [5.0, 6.0], [6.0, 5.0]]}, [0.0, 0.0, 6.0, 6.0])
def test_planes_support_the_piece_and_touch_the_segment(shape, coords):
    """The plane of a segment holds the whole piece on one side and passes at the segment's clearance."""
    scenario = _world([shape])
    corridor = Corridor(scenario, slots=2, reach=100.0)
    a, b = np.array(coords[:2]), np.array(coords[2:])
    if np.linalg.norm(b - a) < 1e-3:
        return
    planes, dist, chosen = corridor.planes(np.array([a, b]))
    assert chosen[0], "a piece within reach gets a slot"
    n, beta = planes[0, 0, :2], planes[0, 0, 2]
    assert np.linalg.norm(n) == pytest.approx(1.0, abs=1e-6)
    piece = corridor.pieces[chosen[0][0]].shape
    rng = np.random.default_rng(0)
    lo, hi = corridor.pieces[chosen[0][0]].lo, corridor.pieces[chosen[0][0]].hi
    pts = rng.uniform(lo, hi, size=(4000, 2))
    inside = pts[piece.sdf(pts) <= 0]
    assert np.all(inside @ n <= beta + 1e-7)  # the piece lies behind its plane
    # The plane passes at the segment's true clearance (dense check, independent of the search).
    t = np.linspace(0, 1, 4001)[:, None]
    clearance = float(np.min(piece.sdf(a + t * (b - a))))
    if clearance > 1e-6:
        assert min(a @ n, b @ n) - beta == pytest.approx(clearance, abs=2e-3 * max(1.0, clearance))


@pytest.mark.parametrize("shape", [Circle(center=(5, 5), radius=2), Box(min=(4, 4), max=(7, 6)),
                                   Prism(vertices=((4, 4), (8, 4), (6, 7)))])
def test_nearest_on_segments_matches_dense_sampling(shape):
    rng = np.random.default_rng(1)
    a, b = rng.uniform(0, 12, (50, 2)), rng.uniform(0, 12, (50, 2))
    p, d = nearest_on_segments(shape, a, b)
    t = np.linspace(0, 1, 20001)[None, :, None]
    dense = shape.sdf((a[:, None, :] + t * (b - a)[:, None, :]).reshape(-1, 2)).reshape(50, -1).min(axis=1)
    step = np.linalg.norm(b - a, axis=1) / 20000
    assert np.all(d >= dense - step - 1e-9)  # no point of the segment is nearer than d (1-Lipschitz bound)
    miss = dense > 1e-6  # where the segment misses the shape, d is its clearance
    np.testing.assert_allclose(d[miss], dense[miss], atol=1e-4)
    np.testing.assert_allclose(shape.sdf(p), d)


@pytest.mark.parametrize("shape", [Prism(vertices=((4, 4), (8, 4), (6, 7)), z_min=2, z_max=6),
                                   Prism(vertices=((4, 4), (8, 4), (6, 7))),
                                   Box(min=(4, 4, 2), max=(7, 6, 5)), Box(min=(4, 4), max=(7, 6))])
def test_nearest_on_segments_in_3d_matches_dense_sampling(shape):
    """3D prisms and boxes: segments inside the height band take the polygon's closed form, the others
    (over, under or through the band) the search; both agree with dense sampling."""
    rng = np.random.default_rng(3)
    a, b = rng.uniform(0, 12, (80, 3)), rng.uniform(0, 12, (80, 3))
    a[:30, 2], b[:30, 2] = rng.uniform(2.5, 4.5, 30), rng.uniform(2.5, 4.5, 30)  # within the band
    p, d = nearest_on_segments(shape, a, b)
    t = np.linspace(0, 1, 20001)[None, :, None]
    dense = shape.sdf((a[:, None, :] + t * (b - a)[:, None, :]).reshape(-1, 3)).reshape(80, -1).min(axis=1)
    step = np.linalg.norm(b - a, axis=1) / 20000
    assert np.all(d >= dense - step - 1e-9)
    miss = dense > 1e-6
    np.testing.assert_allclose(d[miss], dense[miss], atol=1e-4)
    np.testing.assert_allclose(shape.sdf(p), d)


def test_non_convex_shapes_are_covered_by_convex_pieces():
    u_shape = {"type": "prism", "vertices": [[5, 5], [9, 5], [9, 9], [8, 9], [8, 6], [6, 6], [6, 9], [5, 9]]}
    ring = {"type": "annulus", "center": [14, 14], "r_inner": 1.0, "r_outer": 2.0}
    scenario = _world([u_shape, ring])
    pieces = convex_pieces(scenario)
    assert {pc.index for pc in pieces} == {0, 1}
    rng = np.random.default_rng(2)
    pts = rng.uniform(0, 20, (20000, 2))
    union = np.min([pc.shape.sdf(pts) for pc in pieces], axis=0)
    exact = scenario.obstacle_sdf(pts)
    inside_exact, inside_pieces = exact < -1e-6, union < -1e-6
    assert np.all(inside_pieces[inside_exact])  # the pieces cover the shapes
    # ... and add at most the ring's tessellation (FCL's circumscribed polygon), nothing else.
    extra = inside_pieces & ~inside_exact
    assert np.all(np.abs(np.linalg.norm(pts[extra] - [14, 14], axis=1) - 2.0) < 0.01)


def test_model_is_reused_by_a_world_of_the_same_structure():
    def circle_world(cx):
        return _world([{"type": "circle", "center": [cx, 10.0], "radius": 2.0}])

    first = skyroute.refine(skyroute.plan(circle_world(9.0), weights=LENGTH_ONLY))
    second = skyroute.refine(skyroute.plan(circle_world(11.0), weights=LENGTH_ONLY))
    assert first.status is RefineStatus.SUCCESS and second.status is RefineStatus.SUCCESS
    assert second.report.extra["model_built"] is False
    assert second.verification.ok and second.report.extra["build_s"] == 0.0


def test_time_limit_returns_a_verified_stage_and_says_so():
    scenario = skyroute.load_scenario(EXAMPLES / "paper_2d.toml")
    plan = skyroute.plan(scenario)
    skyroute.refine(plan)  # the model is cached: the limit below falls on the solve, not the build
    traj = skyroute.refine(plan, time_limit=1e-3)
    assert traj.status is not RefineStatus.SUCCESS and traj.verification.ok and bool(traj)
    assert "time limit" in traj.report.message


def test_iteration_limit_is_exact_deterministic_and_said():
    scenario = skyroute.load_scenario(EXAMPLES / "paper_2d.toml")
    plan = skyroute.plan(scenario)
    full = skyroute.refine(plan)
    assert full.status is RefineStatus.SUCCESS and full.report.iterations > 30
    first = full.report.extra["round_log"][0]["iterations"]
    cut = [skyroute.refine(plan, max_iterations=first - 5) for _ in range(2)]
    for traj in cut:
        # The budget ends inside the first round: the verified discrete plan or smoothed start comes back
        assert traj.report.iterations == first - 5 and traj.status is not RefineStatus.SUCCESS and traj.verification.ok
        assert "iteration limit" in traj.report.message
    assert np.array_equal(cut[0].waypoints, cut[1].waypoints)
    # a budget the full solve fits in changes nothing
    same = skyroute.refine(plan, max_iterations=full.report.iterations)
    assert same.status is RefineStatus.SUCCESS and np.array_equal(same.waypoints, full.waypoints)


@pytest.mark.parametrize("bad", [-1, 1.5, True])
def test_bad_iteration_limit_names_the_option(bad):
    plan = skyroute.plan(_world([{"type": "circle", "center": [10, 10], "radius": 2.0}]), weights=LENGTH_ONLY)
    with pytest.raises(ValueError, match="max_iterations"):
        skyroute.refine(plan, max_iterations=bad)


@pytest.mark.parametrize("bad", [0.0, -1.0, math.inf, math.nan, True])
def test_bad_time_limit_names_the_option(bad):
    plan = skyroute.plan(_world([{"type": "circle", "center": [10, 10], "radius": 2.0}]), weights=LENGTH_ONLY)
    with pytest.raises(ValueError, match="time_limit"):
        skyroute.refine(plan, time_limit=bad)


def test_cli_time_limit_zero_is_one_line_and_exit_2(tmp_path):
    proc = run_cli("plan", EXAMPLES / "paper_2d.toml", "--refine", "--time-limit", "0", "--out", tmp_path)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "--time-limit" in lines[0]


def test_cli_max_iterations_bounds_the_refinement(tmp_path):
    proc = run_cli("plan", EXAMPLES / "paper_2d.toml", "--refine", "--max-iterations", "10", "--out", tmp_path)
    assert proc.returncode == 0, proc.stderr
    data = json.loads((tmp_path / "trajectory.json").read_text())
    assert data["solve"]["iterations"] == 10 and "iteration limit" in data["message"]
    assert data["status"].startswith("FALLBACK_")


def test_sphere_and_cone_planes_in_3d():
    scenario = _world([{"type": "sphere", "center": [10, 10, 10], "radius": 3.0},
                       {"type": "cone", "base": [4, 15, 0], "radius": 3.0, "height": 8.0}], dim=3)
    corridor = Corridor(scenario, slots=2, reach=100.0)
    path = np.array([[1.0, 1.0, 12.0], [18.0, 14.0, 12.0], [2.0, 18.0, 3.0]])
    planes, _, chosen = corridor.planes(path)
    rng = np.random.default_rng(3)
    for i, js in enumerate(chosen):
        for k, j in enumerate(js):
            pc = corridor.pieces[j]
            assert isinstance(pc.shape, Sphere | Cone)
            pts = rng.uniform(pc.lo, pc.hi, size=(5000, 3))
            inside = pts[pc.shape.sdf(pts) <= 0]
            assert np.all(inside @ planes[i, k, :3] <= planes[i, k, 3] + 1e-7)


def test_slots_hold_the_nearest_piece_of_each_shape_before_a_second_piece_of_one():
    """A ring's convex cover puts many pieces at the same clearance; ranked by distance alone they took
    every slot, and the box 2 m away had neither a plane nor a ramp in the NLP."""
    scenario = scenario_from_dict({
        "bounds": {"min": [0, 0], "max": [40, 20]}, "start": {"position": [1, 10]}, "goal": {"position": [39, 10]},
        "vehicle": {"radius": 0.0}, "obstacles": [{"type": "box", "min": [15, 2], "max": [25, 8]}],
        "no_fly": [{"type": "annulus", "center": [20, 15], "r_inner": 2, "r_outer": 4.5}]})
    corridor = Corridor(scenario, slots=3, reach=5.0)
    _, clearance, chosen = corridor.planes(np.array([[15.0, 10.0], [25.0, 10.0]]))
    shapes = [(corridor.pieces[j].group, corridor.pieces[j].index) for j in chosen[0]]
    assert shapes == [("no_fly", 0), ("obstacles", 0), ("no_fly", 0)]
    np.testing.assert_allclose(clearance[0, 1], 2.0, atol=1e-9)  # the box's clearance, exactly
    assert clearance[0, 0] == pytest.approx(0.5, abs=0.01)  # the ring's outer radius 4.5 at 5 m from its centre


@pytest.mark.parametrize("dim", [2, 3])
def test_prism_pieces_at_once_give_the_planes_of_one_piece_at_a_time(dim):
    """The corridor takes convex prism pieces (a ring's cover, a split U) in one array pass; the slots,
    the distances and, for segments that miss their piece, the planes are those of the per-piece search
    (whose normals are central differences of the SDF: normals 1e-5 apart at most, offsets 1e-4 m in a
    20 m world)."""
    z = {} if dim == 2 else {"z_min": 2.0, "z_max": 12.0}
    scenario = _world([{"type": "annulus", "center": [10, 10], "r_inner": 2.0, "r_outer": 4.0, **z},
                       {"type": "prism", "vertices": [[13, 1], [18, 1], [18, 6], [17, 6], [17, 2], [14, 2], [14, 6],
                                                      [13, 6]], **z}], dim)
    rng = np.random.default_rng(dim)
    for _ in range(25):
        path = rng.uniform(0, 20, (10, dim))
        if dim == 3:
            path[:, 2] = rng.uniform(0, 16)  # in the band, or over it (the search)
        corridor = Corridor(scenario, slots=3, reach=6.0)
        planes, dist, chosen = corridor.planes(path)
        corridor._prisms = {}  # every piece through the per-piece search
        planes_1, dist_1, chosen_1 = corridor.planes(path)
        # The slots hold pieces at the same distances (adjacent pieces at equal distances, touching at a
        # shared vertex, may trade places).
        np.testing.assert_allclose(dist, dist_1, atol=1e-9)
        same = np.array([[(c + [None] * 3)[k] == (c1 + [None] * 3)[k] for k in range(3)]
                         for c, c1 in zip(chosen, chosen_1, strict=True)])
        miss = same & np.isfinite(dist) & (dist > 1e-6)
        np.testing.assert_allclose(planes[miss][:, :-1], planes_1[miss][:, :-1], atol=1e-5)
        np.testing.assert_allclose(planes[miss][:, -1], planes_1[miss][:, -1], atol=1e-4)


@pytest.mark.parametrize("dim", [2, 3])
def test_closed_form_planes_of_boxes_balls_and_cylinders_are_exact(dim):
    """Boxes, circles, spheres and vertical cylinders get their planes in closed form, all pairs at once.
    For every segment that misses its piece the distance is the piece's SDF minimised along the segment
    (dense samples are never below it, and at most half a sample spacing times the slope above), the
    piece lies behind the plane, and the plane passes at exactly that distance from the segment."""
    balls = ([{"type": "circle", "center": [5, 15], "radius": 2.0}] if dim == 2 else
             [{"type": "sphere", "center": [5, 15, 7], "radius": 2.0},
              {"type": "cylinder", "center": [15, 15], "radius": 1.5, "z_min": 3.0, "z_max": 10.0}])
    box = {"type": "box", "min": [3, 3] + ([4] if dim == 3 else []), "max": [7, 6] + ([9] if dim == 3 else [])}
    scenario = _world([box, *balls, {"type": "circle" if dim == 2 else "sphere",
                                     "center": [15, 5] + ([6] if dim == 3 else []), "radius": 1.0}], dim)
    rng = np.random.default_rng(10 + dim)
    t = np.linspace(0.0, 1.0, 20001)[:, None]
    checked = 0
    for _ in range(20):
        path = rng.uniform(0, 20, (8, dim))
        if dim == 3:
            path[:, 2] = rng.uniform(4.5, 8.5)  # inside every height band: the closed forms hold
        corridor = Corridor(scenario, slots=3, reach=6.0)
        planes, dist, chosen = corridor.planes(path)
        for i, js in enumerate(chosen):
            a, b = path[i], path[i + 1]
            for k, j in enumerate(js):
                shape = corridor.pieces[j].shape
                dense = float(np.min(shape.sdf(a + t * (b - a))))
                if dense <= 1e-6:
                    continue  # a segment that meets its piece takes the search
                n, beta = planes[i, k, :dim], planes[i, k, dim]
                assert dist[i, k] <= dense + 1e-9
                assert dist[i, k] >= dense - 5e-4 * np.linalg.norm(b - a) / 20.0
                assert min(a @ n, b @ n) - beta == pytest.approx(dist[i, k], abs=1e-9)
                lo, hi = corridor.pieces[j].lo, corridor.pieces[j].hi
                pts = rng.uniform(lo, hi, size=(3000, dim))
                assert np.all(pts[shape.sdf(pts) <= 0] @ n <= beta + 1e-9)
                checked += 1
    assert checked > 40


def test_a_segment_through_a_box_is_not_called_clear():
    """The closed-form polygon distance holds for segments that miss the polygon; one crossing a box
    through its middle was given +70 m and a plane offset as if clear (found on shapes_3d)."""
    scenario = skyroute.load_scenario(EXAMPLES / "shapes_3d.toml")
    corridor = Corridor(scenario, slots=3, reach=600.0)
    a, b = np.array([708.9069619, 1164.20019535, 75.47459815]), np.array([2903.5234551, 263.30366028, 474.11005003])
    _, dist, chosen = corridor.planes(np.array([a, b]))
    block = next(j for j in chosen[0] if corridor.pieces[j].label == "box 'block'")
    t = np.linspace(0, 1, 20001)[:, None]
    depth = float(np.min(corridor.pieces[block].shape.sdf(a + t * (b - a))))
    assert depth == pytest.approx(-150.0, abs=0.1)
    assert dist[0, chosen[0].index(block)] == pytest.approx(depth, abs=0.05)  # the samples are 0.1 m apart
