"""Terrain at its own resolution: exact altitude above ground along segments, judged against brute force.

The reference everywhere is an independent dense check: ``Terrain.height`` (scipy's bilinear
interpolator, or the Gaussian sum) sampled at 2,001 points per segment, with the sampling error
bounded by the altitude's Lipschitz constant along the segment, which is computed from the grid's
differences (not from the code under test).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import pytest
from conftest import EXAMPLES
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import skyroute
from skyroute.core import ground
from skyroute.core.collision import CollisionWorld
from skyroute.core.terrain import Terrain
from skyroute.io import scenario_from_dict
from skyroute.refine.verify import verify

_DIR = Path(tempfile.mkdtemp(prefix="skyroute-terrain-"))
_T = np.linspace(0.0, 1.0, 2001)


def _heightmap(seed: int, size=(100.0, 80.0)):
    """A random heightmap over ``size`` (m): uneven cells, rough heights, sometimes a narrow spike."""
    rng = np.random.default_rng(seed)
    nx, ny = int(rng.integers(2, 12)), int(rng.integers(2, 12))
    x = np.r_[0.0, np.sort(rng.uniform(1, size[0] - 1, nx - 2)), size[0]]
    y = np.r_[0.0, np.sort(rng.uniform(1, size[1] - 1, ny - 2)), size[1]]
    x, y = np.unique(x), np.unique(y)
    z = rng.uniform(-20.0, 40.0, (len(y), len(x)))
    if rng.random() < 0.5:
        z[rng.integers(len(y)), rng.integers(len(x))] += rng.choice([-1, 1]) * 300.0
    path = _DIR / f"h{seed}.npz"
    np.savez(path, x=x, y=y, z=z)
    return Terrain.model_validate({"file": str(path)}), (x, y, z)


def _lipschitz_along(grid, a, b) -> float:
    """|d/dt (z - h)| along a-b bounded from the grid differences: a bilinear cell's d h/dx is a
    convex combination of its two rows' differences (likewise y); the segments stay over the grid."""
    x, y, z = grid
    gx = np.max(np.abs(np.diff(z, axis=1)) / np.diff(x)[None, :])
    gy = np.max(np.abs(np.diff(z, axis=0)) / np.diff(y)[:, None])
    d = np.abs(b - a)
    return float(d[2] + d[0] * gx + d[1] * gy)


def _dense_agl(terrain, a, b):
    """Brute-force altitude range above ground of segments a[k]-b[k] (one terrain query for all)."""
    a, b = np.atleast_2d(a), np.atleast_2d(b)
    p = (a[:, None, :] + _T[None, :, None] * (b - a)[:, None, :]).reshape(-1, 3)
    g = (p[:, 2] - terrain.height(p)).reshape(len(a), len(_T))
    return g.min(axis=1), g.max(axis=1)


@settings(max_examples=50, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 10_000), st.data())
def test_heightmap_agl_range_is_exact_over_1000_random_segments(seed, data):
    """50 random heightmaps x 20 random segments = 1,000 cases: the exact minimum never exceeds the
    brute-force one (no false 'ok'), and lies within the dense sampling's error bound of it."""
    terrain, grid = _heightmap(seed)
    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1)))
    n = 20
    a = np.c_[rng.uniform(0, 100, n), rng.uniform(0, 80, n), rng.uniform(-50, 350, n)]
    b = np.c_[rng.uniform(0, 100, n), rng.uniform(0, 80, n), rng.uniform(-50, 350, n)]
    b[:2] = a[:2] + [0.0, 0.0, 10.0]  # vertical segments
    b[2, :2] = a[2, :2] + 1e-3  # nearly a point
    b[3, 1] = a[3, 1]  # along a grid row direction
    lo, hi = ground.segment_agl_range(terrain, a, b)
    dmin, dmax = _dense_agl(terrain, a, b)
    for k in range(n):
        slack = _lipschitz_along(grid, a[k], b[k]) / (len(_T) - 1) + 1e-9
        assert lo[k] <= dmin[k] + 1e-9
        assert lo[k] >= dmin[k] - slack
        assert hi[k] >= dmax[k] - 1e-9
        assert hi[k] <= dmax[k] + slack


@settings(deadline=None, derandomize=True)
@given(st.integers(0, 10_000))
def test_hills_agl_lower_bound_is_never_above_the_truth(seed):
    rng = np.random.default_rng(seed)
    hills = [{"center": rng.uniform(0, 1000, 2).tolist(), "height": float(rng.uniform(-200, 400)),
              "sigma": float(rng.uniform(3, 200))} for _ in range(int(rng.integers(1, 5)))]
    terrain = Terrain.model_validate({"hills": hills, "base": float(rng.uniform(-10, 10))})
    a = np.c_[rng.uniform(0, 1000, (8, 2)), rng.uniform(0, 500, 8)]
    b = np.c_[rng.uniform(0, 1000, (8, 2)), rng.uniform(0, 500, 8)]
    lo, hi = ground.segment_agl_range(terrain, a, b, tol=1e-4)
    lip = sum(abs(h["height"]) / h["sigma"] * np.exp(-0.5) for h in hills)
    dmin, dmax = _dense_agl(terrain, a, b)
    for k in range(8):
        slack = (abs(b[k, 2] - a[k, 2]) + lip * np.linalg.norm(b[k, :2] - a[k, :2])) / (len(_T) - 1)
        assert dmin[k] - slack - 1e-4 - 1e-9 <= lo[k] <= dmin[k] + 1e-9
        assert dmax[k] - 1e-9 <= hi[k] <= dmax[k] + slack + 1e-4 + 1e-9


def _one_segment_world(terrain_file: str, a, b, floor: float, radius: float = 0.0):
    return scenario_from_dict({
        "bounds": {"min": [0, 0, -400], "max": [100, 80, 800]},
        "start": {"position": list(a)}, "goal": {"position": list(b)},
        "vehicle": {"radius": radius, "max_climb_deg": 90, "max_dive_deg": 90,
                    "altitude": {"min": floor, "max": 1500, "cruise": floor}},
        "terrain": {"file": terrain_file},
    })


def _check_verify_case(seed: int) -> None:
    terrain, _ = _heightmap(seed)
    rng = np.random.default_rng(seed + 1)
    for _ in range(20):  # endpoints must be above ground for the scenario to load
        a = np.r_[rng.uniform(0, 100), rng.uniform(0, 80), rng.uniform(0, 400)]
        b = np.r_[rng.uniform(0, 100), rng.uniform(0, 80), rng.uniform(0, 400)]
        if min(a[2] - terrain.height(a[None])[0], b[2] - terrain.height(b[None])[0]) > 1.0:
            break
    else:
        return
    floor = float(rng.uniform(0, 60))
    s = _one_segment_world(str(_DIR / f"h{seed}.npz"), a, b, floor)
    v = verify(s, np.array([a, b]))
    dmin = _dense_agl(terrain, a, b)[0][0]
    if dmin < floor - v.tolerances.altitude_m:
        assert not v.ok
    if dmin < 0:
        assert not v.collision_free
    assert v.altitude_min_m <= dmin + 1e-9


@settings(deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 10_000))
def test_verify_never_passes_a_segment_that_dips_below_the_floor(seed):
    """Whole-pipeline check (scenario, FCL world, verify) on random single-segment flights: every
    segment the dense check finds below the floor or under ground is rejected."""
    _check_verify_case(seed)


@pytest.mark.slow
@settings(max_examples=1000, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 10_000))
def test_verify_never_passes_a_segment_that_dips_below_the_floor_1000(seed):
    """The same over 1,000 random heightmap flights (slow: one scenario each)."""
    _check_verify_case(seed)


def test_a_narrow_peak_under_a_segment_is_found():
    """The issue's case: a 300 m, 30 m wide peak between two waypoints 1.8 km apart."""
    s = skyroute.load_scenario(EXAMPLES / "narrow_peaks.toml")
    peak = float(s.terrain.height(np.array([[1000.0, 750.0]]))[0])
    # a path that climbs to 37 m above the peak's top just there, and is far above the ground elsewhere
    path = np.array([s.start_point, [1000.0, 750.0, peak + 37.0], s.goal_point])
    path[0, 2], path[-1, 2] = 150.0, 150.0
    v = verify(s, path)
    assert not v.ok
    assert v.altitude_min_m == pytest.approx(37.0, abs=1e-6)
    assert any("below altitude.min" in f for f in v.failures)
    # the straight start-goal line at 150 m runs into the peak
    world = CollisionWorld(s)
    assert not world.segments_clear(s.start_point[None], s.goal_point[None])[0]
    assert world.first_hit(np.array([s.start_point, s.goal_point])).group == "terrain"


def test_ground_clearance_with_radius_is_a_ball_clearance():
    """gap - r sqrt(1 + L^2) >= 0 implies the ball of radius r stays off the ground: checked against
    the ground sampled every r / 5 within r of 60 points of each segment."""
    terrain, _ = _heightmap(7)
    rng = np.random.default_rng(3)
    r = 3.0
    off = np.linspace(-r, r, 11)
    ox, oy = (v.ravel() for v in np.meshgrid(off, off))
    checked = 0
    for _ in range(40):
        a = np.r_[rng.uniform(5, 95), rng.uniform(5, 75), rng.uniform(0, 300)]
        b = np.r_[rng.uniform(5, 95), rng.uniform(5, 75), rng.uniform(0, 300)]
        c = ground.segment_clearance(terrain, a[None], b[None], r)[0]
        assert c <= ground.segment_agl_range(terrain, a[None], b[None])[0][0] - r + 1e-9
        if c < 0:
            continue
        checked += 1
        p = a + np.linspace(0, 1, 60)[:, None] * (b - a)
        q = np.c_[(p[:, None, 0] + ox).ravel(), (p[:, None, 1] + oy).ravel()]
        surf = np.c_[q, terrain.height(q)].reshape(len(p), len(ox), 3)
        d = np.linalg.norm(surf - p[:, None, :], axis=2)
        assert d.min() >= r - 1e-9
    assert checked >= 5


def test_box_height_range_brackets_the_ground():
    terrain, _ = _heightmap(11)
    rng = np.random.default_rng(5)
    lo = rng.uniform(0, 60, (20, 2))
    hi = np.minimum(lo + rng.uniform(0, 30, (20, 2)), [100.0, 80.0])  # over the grid, as within the bounds
    hmin, hmax = ground.box_height_range(terrain, lo, hi)
    for k in range(20):
        gx, gy = np.meshgrid(np.linspace(lo[k, 0], hi[k, 0], 60), np.linspace(lo[k, 1], hi[k, 1], 60))
        h = terrain.height(np.c_[gx.ravel(), gy.ravel()])
        assert hmin[k] <= h.min() + 1e-9 and hmax[k] >= h.max() - 1e-9


def test_profile_samples_the_ground_at_its_cells():
    s = skyroute.load_scenario(EXAMPLES / "narrow_peaks.toml")
    along, _, h = ground.profile(s.terrain, np.array([s.start_point, s.goal_point]))
    assert np.max(np.diff(along)) <= 0.5 * ground.cell_size(s.terrain) + 1e-9
    assert h.max() == pytest.approx(s.terrain.height(np.array([[1000.0, 750.0]]))[0], abs=1e-6)


def test_no_false_ok_on_the_narrow_peak_world():
    """120 random two-leg flights over the narrow-peak world, judged by verify and by brute force:
    whenever the dense check finds the path below the floor (or under ground), verify rejects it."""
    s = skyroute.load_scenario(EXAMPLES / "narrow_peaks.toml")
    world = CollisionWorld(s)
    rng = np.random.default_rng(0)
    floor = s.vehicle.altitude.min
    t = np.linspace(0, 1, 8001)[:, None]
    rejected = 0
    for _ in range(120):
        # the middle waypoint near a peak or pit, at a height around the floor over it
        c = np.array([[1000.0, 750.0], [640.0, 700.0], [1380.0, 820.0], [820.0, 790.0], [1200.0, 710.0]])[rng.integers(5)]
        mid = c + rng.normal(0, 25, 2)
        z = s.terrain.height(mid[None])[0] + rng.uniform(-20, 120)
        path = np.array([s.start_point, [*mid, z], s.goal_point])
        dense = np.vstack([path[k] + t * (path[k + 1] - path[k]) for k in range(2)])
        agl = dense[:, 2] - s.terrain.height(dense)
        v = verify(s, path, world)
        assert v.altitude_min_m <= agl.min() + 1e-9
        if agl.min() < floor - v.tolerances.altitude_m:
            assert not v.ok
            rejected += 1
        if agl.min() < 0:
            assert not v.collision_free
    assert rejected > 40


@settings(max_examples=30, deadline=None, derandomize=True)
@given(st.integers(0, 10_000))
def test_hills_surface_is_the_height_and_its_slope(seed):
    """The closed-form slopes of analytic hills match central differences of the height, and the height
    is the height: the ground's distance uses them at every sample of a 3D lattice's edges."""
    rng = np.random.default_rng(seed)
    hills = [{"center": rng.uniform(0, 1000, 2).tolist(), "height": float(rng.uniform(10, 300)),
              "sigma": float(rng.uniform(50, 400))} for _ in range(int(rng.integers(1, 5)))]
    t = Terrain(hills=hills, base=float(rng.uniform(-20, 20)))
    xy = rng.uniform(-200, 1200, (200, 2))
    h, hx, hy = t.surface(xy)
    np.testing.assert_array_equal(h, t.height(xy))
    e = 1e-3
    np.testing.assert_allclose(hx, (t.height(xy + [e, 0]) - t.height(xy - [e, 0])) / (2 * e), rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(hy, (t.height(xy + [0, e]) - t.height(xy - [0, e])) / (2 * e), rtol=1e-5, atol=1e-7)
