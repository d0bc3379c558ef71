"""Exact signed distances against hand values, and FCL (CollisionWorld) against the exact distances."""

from __future__ import annotations

import math

import numpy as np
import pytest

import skyroute
from skyroute.core.collision import CollisionWorld, winding_numbers
from skyroute.core.distance import polygon_sdf, sdf_gradient, union_sdf
from skyroute.core.fcl_shapes import SEGMENTS, tessellation_error
from skyroute.core.geometry import (
    Annulus,
    Box,
    Circle,
    Cone,
    Cylinder,
    Ellipsoid,
    Prism,
    Sphere,
)
from skyroute.core.meshio import icosphere, write_obj
from skyroute.io import scenario_from_dict

SQ2, SQ3 = math.sqrt(2.0), math.sqrt(3.0)
U_SHAPE = [[13, 3], [18, 3], [18, 8], [17, 8], [17, 4], [14, 4], [14, 8], [13, 8]]  # paper_2d's U
TESS = 1.0 / math.cos(math.pi / SEGMENTS) - 1.0  # relative error of a circumscribed 96-gon


def sdf(shape, *points) -> np.ndarray:
    return shape.sdf(np.array(points, dtype=float))


def world(shapes, lo, hi, *, no_fly=(), radius=0.0, base_dir=".", start=None, goal=None):
    """A CollisionWorld over ``shapes`` with start and goal in the corners of the bounds."""
    data = {
        "bounds": {"min": list(lo), "max": list(hi)},
        "start": {"position": list(start if start is not None else lo)},
        "goal": {"position": list(goal if goal is not None else hi)},
        "vehicle": {"radius": radius},
        "obstacles": list(shapes),
        "no_fly": list(no_fly),
    }
    return CollisionWorld(scenario_from_dict(data, base_dir=base_dir))


# ---------------------------------------------------------------------------------------------
# Analytic distances: hand values.


def test_box_2d_faces_corners_inside():
    b = Box(min=(0, 0), max=(2, 1))
    got = sdf(b, (1, 0.5), (0.2, 0.5), (1, 0.9), (3, 0.5), (1, -2), (3, 2), (-1, -1), (2, 0.5), (2, 1))
    np.testing.assert_allclose(got, [-0.5, -0.2, -0.1, 1.0, 2.0, SQ2, SQ2, 0.0, 0.0], atol=1e-15)


def test_box_3d_faces_edges_corners_and_2d_box_spanning_height():
    b = Box(min=(0, 0, 0), max=(2, 1, 4))
    got = sdf(b, (1, 0.5, 2), (1, 0.5, 3.8), (1, 0.5, 5), (3, 2, 2), (3, 2, 5), (-1, 0.5, -1))
    np.testing.assert_allclose(got, [-0.5, -0.2, 1.0, SQ2, SQ3, SQ2], atol=1e-15)
    tall = Box(min=(0, 0), max=(2, 1))  # 2D corners in a 3D world: the whole height
    np.testing.assert_allclose(sdf(tall, (1, 0.5, 1e6), (3, 0.5, -1e6), (3, 2, 7)), [-0.5, 1.0, SQ2])


def test_circle_and_sphere():
    c = Circle(center=(1, 2), radius=3)
    np.testing.assert_allclose(sdf(c, (1, 2), (5, 2), (4, 6), (1, -1)), [-3, 1, 2, 0], atol=1e-15)
    s = Sphere(center=(1, 2, 3), radius=2)
    np.testing.assert_allclose(sdf(s, (1, 2, 3), (1, 2, 6), (4, 6, 3), (1, 2.5, 3)), [-2, 1, 3, -1.5], atol=1e-15)


def test_cylinder_side_caps_rims_inside():
    c = Cylinder(center=(0, 0), radius=2, z_min=1, z_max=4)
    pts = [(3, 0, 2), (0, 0, 5), (1, 0, 0), (3, 0, 5), (0, -3, -1), (1.9, 0, 2.5), (0, 0, 3.9), (0, 0, 2.5), (0, 1.2, 1.1)]
    want = [1, 1, 1, SQ2, math.sqrt(5), -0.1, -0.1, -1.5, -0.1]
    np.testing.assert_allclose(sdf(c, *pts), want, atol=1e-12)
    open_top = Cylinder(center=(0, 0), radius=2)  # z_min 0, no top
    np.testing.assert_allclose(sdf(open_top, (0, 0, 1e6), (0, 0, -3), (5, 0, 1e6)), [-2, 3, 3])


def test_cone_base_slant_apex_rim_and_inside_near_axis():
    # R = 3, H = 4: slant 5 long, outward unit normal (4, 3)/5 in the (radial, up) half-plane.
    c = Cone(base=(1, -1, 2), radius=3, height=4)
    o = np.array([1, -1, 2])
    n = np.array([4, 3]) / 5
    on_slant = np.array([1.5, 2.0])  # midpoint of the slant (radial, up)
    out = on_slant + 1.0 * n
    pts = {
        "below base centre": ((0, 0, -2), 2.0),
        "below rim, outside": ((5, 0, -1), math.sqrt(5.0)),
        "beside rim at base height": ((5, 0, 0.5), math.sqrt(4.25)),
        "above apex": ((0, 0, 6), 2.0),
        "off the slant": ((out[0], 0, out[1]), 1.0),
        "off the slant, other azimuth": ((0, -out[0], out[1]), 1.0),
        "inside near base": ((0.1, 0, 1), -1.0),
        "inside near apex": ((0, 0, 3), -0.6),
        "on axis, mid": ((0, 0, 2), -1.2),
        "apex": ((0, 0, 4), 0.0),
        "rim": ((3, 0, 0), 0.0),
    }
    got = sdf(c, *[o + np.array(p) for p, _ in pts.values()])
    np.testing.assert_allclose(got, [v for _, v in pts.values()], atol=1e-12, err_msg=str(list(pts)))


def test_ellipsoid_exact_on_axes():
    e = Ellipsoid(center=(1, 1, 1), radii=(1, 2, 3))
    pts = [(6, 1, 1), (1, 7, 1), (1, 1, 6), (1, 1, -4), (1.5, 1, 1), (1, 1, 1), (2, 1, 1), (1, 1, 4)]
    np.testing.assert_allclose(sdf(e, *pts), [4, 4, 2, 2, -0.5, -1, 0, 0], atol=1e-12)
    e2 = Ellipsoid(center=(0, 0), radii=(2, 1))
    np.testing.assert_allclose(sdf(e2, (0, 0), (5, 0), (0, -3), (0, 0.5)), [-1, 3, 2, -0.5], atol=1e-12)


def _ellipsoid_surface(radii, n):
    r = np.asarray(radii, float)
    if len(r) == 2:
        t = np.linspace(0, 2 * np.pi, 40 * n, endpoint=False)
        return np.column_stack([r[0] * np.cos(t), r[1] * np.sin(t)])
    th, ph = np.meshgrid(np.linspace(0, np.pi, n), np.linspace(0, 2 * np.pi, 2 * n, endpoint=False))
    th, ph = th.ravel(), ph.ravel()
    return np.column_stack([r[0] * np.sin(th) * np.cos(ph), r[1] * np.sin(th) * np.sin(ph), r[2] * np.cos(th)])


def _nearest_sample_distance(samples, pts):
    """min_j |pts_i - samples_j| by one matrix product per chunk of samples."""
    best = np.full(len(pts), np.inf)
    q2 = (pts**2).sum(axis=1)
    for start in range(0, len(samples), 50_000):
        s = samples[start : start + 50_000]
        d2 = q2[:, None] + (s**2).sum(axis=1)[None, :] - 2.0 * pts @ s.T
        np.minimum(best, d2.min(axis=1), out=best)
    return np.sqrt(np.maximum(best, 0.0))


@pytest.mark.parametrize("radii", [(1, 2, 3), (3, 1, 2), (2, 2, 3), (1, 3, 3), (2, 1)])
def test_ellipsoid_against_dense_surface_sampling(radii):
    rng = np.random.default_rng(7)
    dim = len(radii)
    r = np.asarray(radii, float)
    e = Ellipsoid(center=(0.0,) * dim, radii=radii)
    pts = np.vstack([
        rng.uniform(-5, 5, (60, dim)),  # mostly outside
        rng.uniform(-0.8, 0.8, (60, dim)) * r,  # inside
    ])
    flat = pts[:20].copy()
    flat[:, int(np.argmin(r))] = 0.0  # the degenerate plane of the smallest axis, inside and out
    pts = np.vstack([pts, flat * 0.3, np.zeros((1, dim))])
    surf = _ellipsoid_surface(radii, 300)
    brute = _nearest_sample_distance(surf, pts)
    got = e.sdf(pts)
    inside = ((pts / r) ** 2).sum(axis=1) < 1
    assert np.array_equal(got < 0, inside)
    # The exact distance is the minimum over the surface: never above a sample's distance ...
    assert np.all(np.abs(got) <= brute + 1e-9)
    # ... and within the sampling error of the closest sample.
    far = brute > 0.5
    np.testing.assert_allclose(np.abs(got[far]), brute[far], rtol=1e-3)


def test_prism_square_and_orientation():
    ccw = Prism(vertices=[[0, 0], [2, 0], [2, 2], [0, 2]])
    cw = Prism(vertices=[[0, 0], [0, 2], [2, 2], [2, 0]])
    pts = [(1, 1), (0.5, 1), (3, 1), (3, 3), (-1, -2), (2, 1)]
    want = [-1, -0.5, 1, SQ2, math.sqrt(5), 0]
    np.testing.assert_allclose(sdf(ccw, *pts), want, atol=1e-15)
    np.testing.assert_allclose(sdf(cw, *pts), want, atol=1e-15)


def test_prism_non_convex_u_shape():
    u = Prism(vertices=U_SHAPE)
    cases = {
        (15.5, 6): 1.5,  # in the notch: nearest are the inner arm faces
        (15.5, 5): 1.0,  # in the notch, nearer its floor
        (13.5, 6): -0.5,  # inside the left arm
        (17.5, 6): -0.5,  # inside the right arm
        (15.5, 3.5): -0.5,  # inside the base
        (13.5, 9): 1.0,  # above the left arm
        (19, 2): SQ2,  # beyond an outer corner
        (14.5, 4.5): 0.5,  # at the inner corner
        (15.5, 8.5): math.hypot(1.5, 0.5),  # above the notch: nearest is an arm's inner top corner
        (14, 6): 0.0,
    }
    np.testing.assert_allclose(sdf(u, *cases), list(cases.values()), atol=1e-12)


def test_prism_extruded_in_3d():
    u = Prism(vertices=U_SHAPE, z_min=1, z_max=3)
    cases = {
        (15.5, 3.5, 2): -0.5,
        (15.5, 3.5, 2.8): -0.2,
        (15.5, 3.5, 5): 2.0,
        (19, 2, 5): math.sqrt(6.0),  # corner of the extrusion: hypot(sqrt 2, 2)
        (15.5, 6, 2): 1.5,
        (15.5, 6, 0): math.hypot(1.5, 1.0),  # below the notch: to an arm's bottom edge
        (13.5, 6, -1): 2.0,  # under the left arm
    }
    np.testing.assert_allclose(sdf(u, *cases), list(cases.values()), atol=1e-12)
    tall = Prism(vertices=U_SHAPE)  # no z range: the whole height
    np.testing.assert_allclose(sdf(tall, (13.5, 6, 1e5), (15.5, 6, -1e5)), [-0.5, 1.5])


def test_polygon_sdf_matches_shapely_on_random_star_polygons():
    shapely = pytest.importorskip("shapely")
    from shapely.geometry import Point, Polygon

    rng = np.random.default_rng(3)
    for _ in range(5):
        k = int(rng.integers(5, 12))
        ang = np.sort(rng.uniform(0, 2 * np.pi, k))
        rad = rng.uniform(1, 4, k)
        verts = np.column_stack([rad * np.cos(ang), rad * np.sin(ang)])  # star-shaped, hence simple
        poly = Polygon(verts)
        pts = rng.uniform(-5, 5, (200, 2))
        want = np.array([poly.exterior.distance(Point(p)) * (-1 if poly.contains(Point(p)) else 1) for p in pts])
        np.testing.assert_allclose(polygon_sdf(pts, verts), want, atol=1e-12)
    assert shapely.__version__


def test_annulus_inner_outer_2d_and_3d():
    a = Annulus(center=(0, 0), r_inner=1, r_outer=3)
    np.testing.assert_allclose(
        sdf(a, (0, 0), (0.5, 0), (1, 0), (2, 0), (0, -2.5), (4, 0), (3, 4)), [1, 0.5, 0, -1, -0.5, 1, 2], atol=1e-15
    )
    a3 = Annulus(center=(0, 0), r_inner=1, r_outer=3, z_min=0, z_max=2)
    np.testing.assert_allclose(
        sdf(a3, (2, 0, 1), (2, 0, 1.9), (2, 0, 3), (0, 0, 1), (0, 0, 4), (4, 0, 3), (0, 2, -1)),
        [-1, -0.1, 1, 1, math.sqrt(5), SQ2, 1],
        atol=1e-12,
    )
    disc = Annulus(center=(0, 0), r_inner=0, r_outer=3)
    np.testing.assert_allclose(sdf(disc, (0, 0), (4, 0)), [-3, 1])


def test_union_sdf_cap_gradient():
    shapes = [Sphere(center=(0, 0, 0), radius=1), Box(min=(5, 5, 5), max=(6, 6, 6))]
    pts = np.array([[0, 0, 3], [5.5, 5.5, 7], [3, 3, 3], [0, 0, 0.5], [40, 0, 0]], float)
    exact = union_sdf(shapes, pts)
    np.testing.assert_allclose(exact, [2, 1, min(3 * SQ3 - 1, 2 * SQ3), -0.5, math.sqrt(34**2 + 50)])
    capped = union_sdf(shapes, pts, cap=2.5)
    below = exact < 2.5
    np.testing.assert_allclose(capped[below], exact[below])  # exact below the cap ...
    assert np.all(capped[~below] >= 2.5 - 1e-12) and np.all(capped[~below] <= exact[~below] + 1e-12)  # ... a bound above
    assert np.all(np.isinf(union_sdf([], pts)))
    g = sdf_gradient(shapes, np.array([[0, 0, 3.0], [2, 0, 0], [0, 0.5, 0], [5.5, 5.5, 7]]))
    np.testing.assert_allclose(g, [[0, 0, 1], [1, 0, 0], [0, 1, 0], [0, 0, 1]], atol=1e-6)


@pytest.mark.parametrize("dim", [2, 3])
def test_union_sdf_cap_over_many_shapes_is_exact_below_the_cap_and_a_lower_bound_above(dim):
    # Enough shapes and points for the sorted-slab path; the reference is each shape's own exact SDF.
    rng = np.random.default_rng(dim)
    shapes = []
    for k in range(30):
        c = rng.uniform(0, 100, dim)
        if k % 2:
            shapes.append((Circle if dim == 2 else Sphere)(center=tuple(c), radius=float(rng.uniform(1, 5))))
        else:
            half = rng.uniform(1, 4, dim)
            shapes.append(Box(min=tuple(c - half), max=tuple(c + half)))
    pts = rng.uniform(-10, 110, size=(6000, dim))
    exact = np.min([s.sdf(pts) for s in shapes], axis=0)
    cap = 6.0
    capped = union_sdf(shapes, pts, cap=cap)
    below = exact < cap
    np.testing.assert_allclose(capped[below], exact[below], atol=1e-12)
    assert np.all(capped[~below] >= cap - 1e-12) and np.all(capped[~below] <= exact[~below] + 1e-12)


@pytest.mark.parametrize("seed", range(3))
def test_union_sdf_skips_costly_shapes_only_where_their_box_proves_them_farther(tmp_path, seed):
    """Meshes, prisms, cones and ellipsoids are evaluated only where their bounding box could be nearer
    than the cheap shapes (or than ``start``); the result is still exactly the minimum of every SDF,
    overlapping interiors included, and with a cap exact below it."""
    rng = np.random.default_rng(seed)
    v, t = icosphere(2)
    write_obj(tmp_path / "ball.obj", v, t)
    mesh = world([{"type": "mesh", "file": "ball.obj", "scale": 6.0, "offset": [30, 30, 20]}], [0, 0, 0],
                 [60, 60, 40], base_dir=tmp_path).scenario.obstacles[0]
    shapes = [mesh, Sphere(center=(28, 30, 20), radius=4.0),  # overlaps the mesh's interior
              Box(min=(5, 5, 0), max=(12, 15, 10)), Cone(base=(45, 10, 0), radius=6, height=15),
              Ellipsoid(center=(10, 45, 20), radii=(3, 5, 7)),
              Prism(vertices=[(40, 40), (50, 40), (50, 50), (45, 44), (40, 50)], z_min=0, z_max=30)]
    pts = np.vstack([rng.uniform(0, 60, (1500, 3)) * (1, 1, 40 / 60), 30 + rng.uniform(-7, 7, (300, 3)) * (1, 1, 1)])
    pts[-300:, 2] = 20 + (pts[-300:, 2] - 30)
    each = np.array([s.sdf(pts) for s in shapes])
    exact = each.min(axis=0)
    assert np.array_equal(union_sdf(shapes, pts), exact)
    ground = pts[:, 2] - rng.uniform(0, 5)  # a flat floor as the start, as the terrain is
    assert np.array_equal(union_sdf(shapes, pts, start=ground), np.minimum(exact, ground))
    capped = union_sdf(shapes, pts, cap=3.0)
    assert np.array_equal(capped[exact < 3.0], exact[exact < 3.0])
    assert np.all(capped[exact >= 3.0] >= 3.0 - 1e-12) and np.all(capped <= exact + 1e-12)
    # Anything with an sdf may sit in the list (the corridor passes the terrain): it has no box to skip by.
    hills = scenario_from_dict({"name": "h", "bounds": {"min": [0, 0, 0], "max": [60, 60, 40]},
                                "start": {"position": [1, 1, 30]}, "goal": {"position": [59, 59, 30]},
                                "terrain": {"hills": [{"center": [30, 30], "height": 15, "sigma": 8}]}}).terrain
    np.testing.assert_array_equal(union_sdf([hills, *shapes], pts), np.minimum(exact, hills.sdf(pts)))


# ---------------------------------------------------------------------------------------------
# FCL against the analytic distances.

PRIMITIVES = [
    {"type": "sphere", "center": [10, 20, 30], "radius": 25},
    {"type": "box", "min": [-10, -20, -30], "max": [20, 30, 10]},
    {"type": "cylinder", "center": [10, -10], "radius": 20, "z_min": -20, "z_max": 30},
    {"type": "cone", "base": [5, 10, -20], "radius": 30, "height": 40},
    {"type": "ellipsoid", "center": [10, 0, -10], "radii": [10, 20, 30]},
]


@pytest.mark.parametrize("shape", PRIMITIVES, ids=lambda s: s["type"])
def test_fcl_primitive_distances_match_analytic(shape):
    lo, hi = [-100, -100, -100], [100, 100, 100]
    w = world([shape], lo, hi)
    exact_shape = w.scenario.obstacles[0]
    rng = np.random.default_rng(11)
    pts = rng.uniform(-80, 80, (150, 3))
    exact = exact_shape.sdf(pts)
    d, nearest, which = w.distance(pts)
    out = exact > 1.0
    assert out.sum() > 100
    np.testing.assert_allclose(d[out], exact[out], rtol=1e-6)
    np.testing.assert_allclose(exact_shape.sdf(nearest[out]), 0.0, atol=1e-3)  # nearest points on the surface
    inside = exact < -1.0
    assert np.all(d[inside] < 0)  # penetrating points are signed
    np.testing.assert_allclose(d[inside], exact[inside], rtol=1e-3)
    assert np.all(which == 0)


def test_fcl_tessellated_shapes_2d_within_tessellation_error():
    shapes = [
        {"type": "prism", "vertices": U_SHAPE},
        {"type": "circle", "center": [5, 15], "radius": 2.5},
        {"type": "box", "min": [2, 3], "max": [5, 7]},
    ]
    no_fly = [{"type": "annulus", "center": [10, 10], "r_inner": 1.5, "r_outer": 3.0}, {"type": "ellipsoid", "center": [3, 10], "radii": [1.5, 1.0]}]
    w = world(shapes, [0, 0], [20, 20], no_fly=no_fly)
    rng = np.random.default_rng(5)
    pts = rng.uniform(0, 20, (300, 2))
    for shape in [*w.scenario.obstacles, *w.scenario.no_fly]:
        single = world([], [0, 0], [20, 20], no_fly=[shape.model_dump(exclude_none=True)])
        d, nearest, _ = single.distance(pts)
        exact = shape.sdf(pts)
        err = tessellation_error(shape)
        if shape.type in ("annulus", "ellipsoid"):
            assert err == pytest.approx(TESS * (3.0 if shape.type == "annulus" else 1.5))
        else:
            assert err == 0.0  # polygons are exact; a circle is an exact FCL cylinder
        out = exact > 0  # outside exact to the tessellation; inside through EPA penetration depths (~1e-6 m)
        np.testing.assert_array_less(np.abs(d - exact)[out], err + 1e-9, err_msg=shape.type)
        np.testing.assert_array_less(np.abs(d - exact)[~out], err + 1e-5, err_msg=shape.type)
        clear = np.abs(exact) > err + 1e-9
        assert np.array_equal(d[clear] < 0, exact[clear] < 0), shape.type  # inside is signed, deep inside too
    # A point deep inside a large 2D box (5 m from every side) is not mistaken for 1 m from a slab cap.
    big = world([{"type": "box", "min": [0, 0], "max": [10, 10]}], [-20, -20], [20, 20])
    assert big.distance(np.array([[5.0, 5.0]]))[0][0] == pytest.approx(-5.0, abs=1e-6)


def test_fcl_mesh_icosphere_within_tessellation_error(tmp_path):
    v, t = icosphere(3)
    radius, centre = 5.0, np.array([50.0, 40.0, 30.0])
    write_obj(tmp_path / "ball.obj", v, t)
    mesh = {"type": "mesh", "file": "ball.obj", "scale": radius, "offset": list(centre)}
    w = world([mesh], [0, 0, 0], [100, 100, 100], base_dir=tmp_path)
    m = w.scenario.obstacles[0]
    tri = m.vertices[m.triangles]
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    r_in = float(np.min(np.abs(np.einsum("ij,ij->i", normals, tri[:, 0] - centre))))  # inscribed radius
    gap = radius - r_in
    assert 0 < gap < 0.01 * radius
    rng = np.random.default_rng(2)
    pts = centre + rng.uniform(-12, 12, (200, 3))
    ball = np.linalg.norm(pts - centre, axis=1) - radius
    d, _, _ = w.distance(pts)
    np.testing.assert_array_less(np.abs(d - ball), gap + 1e-9)
    np.testing.assert_array_less(np.abs(m.sdf(pts) - ball), gap + 1e-9)
    clear = np.abs(ball) > gap
    assert np.array_equal(d[clear] < 0, ball[clear] < 0)


def test_mesh_winding_number_sign_either_orientation(tmp_path):
    v, t = icosphere(2)
    rng = np.random.default_rng(4)
    pts = rng.uniform(-2, 2, (300, 3))
    r = np.linalg.norm(pts, axis=1)
    pts = pts[np.abs(r - 1) > 0.05]
    r = np.linalg.norm(pts, axis=1)
    wn = winding_numbers(v[t], pts)
    np.testing.assert_allclose(wn[r < 0.95], 1.0, atol=1e-9)
    np.testing.assert_allclose(wn[r > 1.05], 0.0, atol=1e-9)
    np.testing.assert_allclose(winding_numbers(v[t[:, ::-1]], pts[r < 0.95]), -1.0, atol=1e-9)
    for name, tris in (("out.obj", t), ("in.obj", t[:, ::-1])):  # outward and inward-facing triangles
        write_obj(tmp_path / name, v, tris)
        w = world([{"type": "mesh", "file": name, "offset": [5, 5, 5]}], [0, 0, 0], [10, 10, 10], base_dir=tmp_path)
        m = w.scenario.obstacles[0]
        assert np.array_equal(m.sdf(pts + 5) < 0, r < 1), name
        np.testing.assert_allclose(m.winding_number(pts[r < 0.95] + 5), 1.0 if name == "out.obj" else -1.0, atol=1e-9)


# ---------------------------------------------------------------------------------------------
# Swept capsules.


def _min_clearance_along(shapes, a, b, radius, samples=201):
    """Sampled minimum of the exact clearance along each segment, and the sampling's Lipschitz slack."""
    t = np.linspace(0, 1, samples)
    pts = (a[:, None, :] + t[None, :, None] * (b - a)[:, None, :]).reshape(-1, a.shape[1])
    out = union_sdf(shapes, pts).reshape(len(a), samples).min(axis=1) - radius
    slack = np.linalg.norm(b - a, axis=1) / (samples - 1) / 2
    return out, slack


@pytest.mark.parametrize("dim", [2, 3])
def test_segments_clear_against_analytic_truth(dim):
    rng = np.random.default_rng(dim)
    if dim == 3:
        shapes = [*PRIMITIVES, {"type": "prism", "vertices": [[-60, -60], [-20, -60], [-20, -50], [-50, -50], [-50, -20], [-60, -20]], "z_min": -50, "z_max": 50}]
        no_fly = [{"type": "annulus", "center": [50, -50], "r_inner": 10, "r_outer": 20, "z_min": -40, "z_max": 40}]
        lo, hi = [-100] * 3, [100] * 3
    else:
        shapes = [{"type": "prism", "vertices": [[-60, -60], [-20, -60], [-20, -50], [-50, -50], [-50, -20], [-60, -20]]},
                  {"type": "circle", "center": [10, 20], "radius": 25}, {"type": "box", "min": [30, 30], "max": [60, 45]}]
        no_fly = [{"type": "annulus", "center": [50, -50], "r_inner": 10, "r_outer": 20}, {"type": "ellipsoid", "center": [-50, 50], "radii": [20, 10]}]
        lo, hi = [-100] * 2, [100] * 2
    radius = 2.0
    w = world(shapes, lo, hi, no_fly=no_fly, radius=radius)
    exact = [*w.scenario.obstacles, *w.scenario.no_fly]
    a = rng.uniform(-90, 90, (400, dim))
    b = a + rng.normal(0, 25, (400, dim))
    c, slack = _min_clearance_along(exact, a, b, radius)
    margin = w.tessellation_error + 1e-6
    clearly_clear = c - slack > margin
    clearly_hit = c < -1e-6
    assert clearly_clear.sum() > 100 and clearly_hit.sum() > 50
    ok = w.segments_clear(a, b)
    assert np.all(ok[clearly_clear])
    assert not np.any(ok[clearly_hit])
    # first_hit names the segment and the shape
    k = int(np.flatnonzero(clearly_hit)[0])
    hit = w.first_hit(np.array([a[k], b[k]]))
    assert hit is not None and hit.segment == 0
    j = [i for i, s in enumerate(exact) if float(_min_clearance_along([s], a[k : k + 1], b[k : k + 1], radius)[0][0]) < 0]
    group, index, _ = w.tag(j[0])
    assert (hit.group, hit.index) in [w.tag(i)[:2] for i in j] and group in ("obstacles", "no_fly") and index >= 0


def test_touching_is_clear_entering_is_not():
    w2 = world([{"type": "box", "min": [0, 0], "max": [1, 1]}, {"type": "prism", "vertices": [[3, 0], [4, 0], [4, 1], [3, 1]]}], [-5, -5], [5, 5])
    touching = [((-1, 0), (2, 0)), ((0, -1), (0, 2)), ((-1, -1), (0, 0)), ((-1, -0.5), (0, 0.5)), ((2, 0.5), (3, 0.5)), ((3, -1), (3, 2)), ((2, 1), (5, 1))]
    entering = [((-1, 1e-4), (2, 1e-4)), ((0.5, -1), (0.5, 2)), ((2, 0.5), (3.001, 0.5)), ((3.5, -1), (3.5, 0.01)), ((-1, -1), (2, 2))]
    a = np.array([p for p, _ in touching + entering], float)
    b = np.array([q for _, q in touching + entering], float)
    assert w2.segments_clear(a, b).tolist() == [True] * len(touching) + [False] * len(entering)
    # with a radius: a capsule tangent to a face is clear, one reaching in is not
    w3 = world([{"type": "box", "min": [0, 0, 0], "max": [1, 1, 1]}], [-5, -5, -5], [5, 5, 5], radius=0.5)
    a3 = np.array([[-1, 0.5, 1.5], [-1, 0.5, 1.499], [0.5, 0.5, 1.5]])
    b3 = np.array([[2, 0.5, 1.5], [2, 0.5, 1.499], [0.5, 0.5, 3.0]])
    assert w3.segments_clear(a3, b3).tolist() == [True, False, True]
    assert w3.path_clear(np.array([[-1, 0.5, 1.5], [2, 0.5, 1.5], [2, 3, 1.5]]))
    assert w3.first_hit(np.array([[-1, 0.5, 1.5], [2, 0.5, 1.5], [0.5, 0.5, 1.2]])).segment == 1


def test_a_face_on_the_map_edge_leaves_no_passage():
    # A box and a prism standing on the bottom edge: sliding along the edge under them is a passage of
    # zero width (blocked); along their faces inside the world, or along the edge beside them, touching.
    w = world([{"type": "box", "min": [2, 0], "max": [4, 3]}, {"type": "prism", "vertices": [[6, 0], [8, 0], [8, 2], [6, 2]]}],
              [0, 0], [10, 10])
    blocked = [((1, 0), (5, 0)), ((2.5, 0), (3.5, 0)), ((6, 0), (8, 0)), ((0, 0), (10, 0))]
    touching = [((1, 3), (5, 3)), ((4, 0), (4, 5)), ((4, 0), (6, 0)), ((0, 0), (2, 0)), ((5, 2), (9, 2)), ((8, 0), (8, 4))]
    a = np.array([p for p, _ in blocked + touching], float)
    b = np.array([q for _, q in blocked + touching], float)
    assert w.segments_clear(a, b).tolist() == [False] * len(blocked) + [True] * len(touching)
    # and the lattice's shortest path between two points of the edge goes over the box, not under it
    data = {"bounds": {"min": [0, 0], "max": [10, 10]}, "start": {"position": [0, 0]}, "goal": {"position": [5, 0]},
            "obstacles": [{"type": "box", "min": [2, 0], "max": [4, 3]}]}
    plan = skyroute.plan(scenario_from_dict(data), "lattice", weights={"length": 1.0})
    assert plan and plan.length == pytest.approx(5 + 3 * math.sqrt(2), abs=1e-6)  # (2, 2), (2, 3), (4, 3), (4, 1)
    assert CollisionWorld(plan.problem.scenario).path_clear(plan.waypoints) and plan.waypoints[:, 1].max() == pytest.approx(3.0)


def test_round_shapes_are_tessellated_conservatively():
    # A segment just outside the exact circle of an annulus, within the 96-gon, counts as a hit: FCL errs
    # on the safe side by at most the tessellation error.
    w = world([], [-10, -10], [10, 10], no_fly=[{"type": "annulus", "center": [0, 0], "r_inner": 1, "r_outer": 3}])
    assert w.tessellation_error == pytest.approx(3 * TESS)
    r_vertex = 3 / math.cos(math.pi / SEGMENTS)  # a polygon vertex sits on +x
    a = np.array([[3 + 0.5 * (r_vertex - 3), -1.0], [r_vertex + 1e-6, -1.0], [0.0, 0.0]])
    b = np.array([[3 + 0.5 * (r_vertex - 3), 1.0], [r_vertex + 1e-6, 1.0], [0.0, 0.5]])
    assert w.segments_clear(a, b).tolist() == [False, True, True]


def test_segments_inside_a_solid_are_not_clear():
    # FCL meshes are surfaces: a capsule wholly inside a prism, an annulus wall, a mesh or under the
    # terrain touches no triangle, and must still count as a hit.
    w2 = world([{"type": "prism", "vertices": [[2, 2], [8, 2], [8, 8], [2, 8]]}], [0, 0], [10, 10],
               no_fly=[{"type": "annulus", "center": [5, 5], "r_inner": 0.5, "r_outer": 1.5}])
    a = np.array([[3.0, 3.0], [5.0, 4.0], [0.5, 0.5], [4.9, 5.0]])
    b = np.array([[7.0, 3.5], [5.5, 4.2], [1.5, 9.5], [5.1, 5.0]])  # in the prism, in the ring wall, outside, in the hole
    assert w2.segments_clear(a, b).tolist() == [False, False, True, False]
    assert w2.segment_hits(a[0], b[0]) == [0] and w2.first_hit(np.array([a[2], b[2], b[1]])).segment == 1
    hills = {"bounds": {"min": [0, 0, 0], "max": [100, 100, 100]}, "start": {"position": [1, 1, 50]}, "goal": {"position": [99, 99, 50]},
             "terrain": {"hills": [{"center": [50, 50], "height": 40, "sigma": 15}]}}
    wt = CollisionWorld(scenario_from_dict(hills))
    under, over, through = ([40, 50, 10], [60, 50, 10]), ([40, 50, 60], [60, 50, 60]), ([20, 50, 30], [50, 50, 30])
    got = wt.segments_clear(np.array([under[0], over[0], through[0]], float), np.array([under[1], over[1], through[1]], float))
    assert got.tolist() == [False, True, False]
    d, _, which = wt.distance(np.array([[50.0, 50.0, 20.0], [50.0, 50.0, 70.0]]))
    assert d[0] < 0 < d[1] and which.tolist() == [0, 0]


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("seed", range(5))
def test_union_of_many_cheap_shapes_at_once_equals_the_minimum_of_each(dim, seed):
    """union_sdf evaluates boxes and balls of one kind together (``batch``); the values are bit for bit
    each shape's own sdf, minimised, for boxes with and without z bounds, inside and outside, and the
    same again from the grouping it caches for a tuple of shapes (a scenario's)."""
    rng = np.random.default_rng(seed)
    shapes = []
    for _ in range(int(rng.integers(2, 40))):
        c = rng.uniform(0, 50, dim)
        if rng.random() < 0.5:
            half = rng.uniform(0.5, 5, dim)
            lo, hi = (c - half).tolist(), (c + half).tolist()
            if dim == 3 and rng.random() < 0.3:
                lo, hi = lo[:2], hi[:2]  # extruded over all heights
            shapes.append(Box(min=lo, max=hi))
        else:
            shapes.append((Circle if dim == 2 else Sphere)(center=c.tolist(), radius=float(rng.uniform(0.5, 5))))
    p = rng.uniform(-5, 55, (3000, dim))
    expected = np.min([s.sdf(p) for s in shapes], axis=0)
    assert np.array_equal(union_sdf(shapes, p), expected)
    frozen = tuple(shapes)
    assert np.array_equal(union_sdf(frozen, p), expected) and np.array_equal(union_sdf(frozen, p), expected)
    capped = union_sdf(shapes, p, cap=2.0)
    assert np.array_equal(capped[expected < 2.0], expected[expected < 2.0])
    assert np.all(capped[expected >= 2.0] >= 2.0 - 1e-12)
