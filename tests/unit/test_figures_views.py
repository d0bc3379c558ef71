"""The 3D view, the side view, moving obstacles along their tracks, the repulsion plot's spike cap, the GIF."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import EXAMPLES

from skyroute.core.polyline import arc_length
from skyroute.io import load_scenario, scenario_from_dict
from skyroute.viz.ground import along_path, ground_grid, ground_spacing
from skyroute.viz.side import plot_side, side_profile
from skyroute.viz.style import new_figure, plt
from skyroute.viz.view3d import figure_3d, shape_mesh, write_view


@pytest.fixture(scope="module")
def shapes3d():
    return load_scenario(EXAMPLES / "shapes_3d.toml")


def test_every_solid_mesh_lies_on_its_shape(shapes3d):
    s = shapes3d
    for shape in (*s.obstacles, *s.no_fly):
        verts, tris = shape_mesh(shape, s.zlim)
        assert tris.min() >= 0 and tris.max() < len(verts)
        size = float(np.max(np.ptp(verts, axis=0)))
        # Vertices sit on the analytic surface (inscribed polygons and parametric grids are exact there).
        assert np.max(np.abs(shape.sdf(verts))) <= 1e-6 * size + 1e-9, shape.label()


def test_3d_view_has_a_trace_for_every_shape_threat_and_route(shapes3d, tmp_path):
    s = shapes3d
    w = np.array([s.start_point, [2000, 2800, 300], s.goal_point])
    fig = figure_3d(s, plan=w, trajectory=w + [0, 0, 10])
    names = [t.name for t in fig.data]
    for i, shape in enumerate(s.obstacles):
        assert shape.label(i) in names
    assert any(n.startswith("no-fly") and "ring" in n for n in names)
    assert sum(n.startswith("threat") for n in names) == len(s.threats)
    assert {"terrain", "plan", "trajectory", "start", "goal"} <= set(names)
    surface = next(t for t in fig.data if t.name == "terrain")
    x, y, z = np.asarray(surface.x), np.asarray(surface.y), np.asarray(surface.z)
    gx, gy = np.meshgrid(x, y)
    assert np.allclose(z, s.terrain.height(np.column_stack([gx.ravel(), gy.ravel()])).reshape(gx.shape))
    traj = next(t for t in fig.data if t.name == "trajectory")
    assert np.allclose(np.asarray(traj.z), w[:, 2] + 10)
    path = write_view(s, tmp_path / "view3d.html", trajectory=w)
    html = path.read_text()
    assert "<script src=" not in html.replace('<script src="https://cdn.plot.ly', "")  # nothing to fetch
    assert "plotly" in html and "Plotly.newPlot" in html
    for shape in s.obstacles:
        assert shape.name in html


def test_side_view_ground_is_sampled_at_terrain_resolution(shapes3d):
    s = shapes3d
    hill = s.terrain.hills[1]
    a, b = np.r_[hill.center[0] - 900.0, hill.center[1], 300.0], np.r_[hill.center[0] + 500.0, hill.center[1] + 10, 300.0]
    prof = side_profile(s, np.array([a, b]))
    step = ground_spacing(s.terrain, 4000.0)
    assert step == pytest.approx(min(h.sigma for h in s.terrain.hills) / 10)
    assert np.max(np.diff(np.linalg.norm(prof.points[:, :2] - a[:2], axis=1))) <= step + 1e-9
    assert np.allclose(prof.ground, s.terrain.height(prof.points))
    # The peak is drawn at its height: a Gaussian sampled at sigma/10 is within 0.2 % of its top.
    assert prof.ground.max() >= 0.998 * (hill.height + s.terrain.base)
    band = s.vehicle.altitude
    assert np.allclose(prof.floor, prof.ground + band.min)
    assert np.allclose(prof.ceiling, np.minimum(prof.ground + band.max, s.bounds.hi[2]))


def test_side_view_on_a_heightmap_uses_its_grid(tmp_path):
    x, y = np.linspace(0, 1000, 51), np.linspace(0, 800, 41)  # 20 m cells
    gx, gy = np.meshgrid(x, y)
    z = 129.0 * np.exp(-((gx - 500) ** 2 + (gy - 400) ** 2) / (2 * 40.0**2))  # a narrow 129 m peak
    np.savez(tmp_path / "dem.npz", x=x, y=y, z=z)
    s = scenario_from_dict({"bounds": {"min": [0, 0, 0], "max": [1000, 800, 600]},
                            "start": {"position": [20, 400, 300]}, "goal": {"position": [980, 400, 300]},
                            "terrain": {"file": str(tmp_path / "dem.npz")}})
    prof = side_profile(s, np.array([s.start_point, s.goal_point]))
    assert np.max(np.diff(prof.points[:, 0])) <= 20.0 + 1e-9
    assert prof.ground.max() == pytest.approx(129.0, rel=1e-9)  # a sample falls on the grid node of the peak
    g = ground_grid(s)
    assert np.allclose(np.diff(g[0]), 20.0) and np.allclose(np.diff(g[1]), 20.0)
    fig = plot_side(s, np.array([s.start_point, s.goal_point]))
    assert fig is not None
    plt.close(fig)


def test_along_path_keeps_every_waypoint(shapes3d):
    w = np.array([[100, 100, 200], [1500, 200, 250], [1600, 2500, 300.0]])
    s_along, pts = along_path(shapes3d, w)
    for p in w:
        assert np.min(np.linalg.norm(pts - p, axis=1)) < 1e-9
    assert s_along[-1] == pytest.approx(arc_length(w[:, :2])[-1])  # horizontal: slopes read as tan(climb)
    assert np.all(np.diff(s_along) > 0)


def test_moving_obstacle_is_drawn_along_its_track_with_time_marks():
    from skyroute.viz.online import draw_tracks

    s = load_scenario(EXAMPLES / "moving_obstacle.toml")
    ev = next(e for e in s.events if e.velocity is not None)
    fig, axes = new_figure(1)
    ax = axes[0][0]
    try:
        draw_tracks(ax, s, 20.0, marks=4)
        line = ax.lines[0]
        xy = np.column_stack(line.get_data())
        c0, c1 = (np.asarray(ev.shape_at(t).center, float)[:2] for t in (0.0, 20.0))
        assert np.allclose(xy[0], c0) and np.allclose(xy[-1], c1)
        marks = [t.get_text() for t in ax.texts]
        assert marks == ["t=0s", "t=5s", "t=10s", "t=15s", "t=20s"]
        for t in ax.texts:  # each time mark is at the centre of the obstacle at that time
            tm = float(t.get_text()[2:-1])
            assert np.allclose(t.xy, np.asarray(ev.shape_at(tm).center, float)[:2])
        ax.cla()
        draw_tracks(ax, s, 20.0, marks=4, upto=7.0)  # the animation: only what has happened by t = 7 s
        assert [t.get_text() for t in ax.texts] == ["t=0s", "t=5s"]
        assert np.allclose(np.column_stack(ax.lines[0].get_data())[-1], np.asarray(ev.shape_at(7.0).center)[:2])
    finally:
        plt.close(fig)


def test_repulsion_spikes_are_capped_and_labelled():
    from skyroute.viz.local import cap_spikes

    t = np.linspace(0, 10, 200)
    v = 1.0 + np.sin(t) ** 2
    v[120] = 5e4
    fig, axes = new_figure(1)
    ax = axes[0][0]
    try:
        ax.plot(t, v)
        assert cap_spikes(ax, t, v) == pytest.approx(5e4)
        assert ax.get_ylim()[1] == pytest.approx(20 * np.percentile(v, 95))
        assert any("5e+04" in a.get_text() for a in ax.texts)
        assert cap_spikes(ax, t, 1.0 + np.sin(t) ** 2) is None
    finally:
        plt.close(fig)


def test_flight_gif_is_larger_than_before(tmp_path):
    from PIL import Image

    from skyroute.online import fly
    from skyroute.viz.online import animate

    f = fly(load_scenario(EXAMPLES / "moving_obstacle.toml"), strategy="none", resolution=1.0, seed=0)
    n = animate(f, tmp_path / "flight.gif", max_frames=4)
    with Image.open(tmp_path / "flight.gif") as im:
        assert im.n_frames == n == 4
        assert im.size[0] > 512 and im.size[1] > 416, im.size  # was 512 x 416


def test_moving_obstacle_is_drawn_where_the_vehicle_met_it():
    from skyroute.online import fly
    from skyroute.viz.online import closest_approach, draw_flight

    s = load_scenario(EXAMPLES / "moving_obstacle.toml")
    f = fly(s, strategy="local", resolution=1.0, seed=0)
    i, ev = next((i, e) for i, e in enumerate(s.events) if e.velocity is not None)
    tm, d = closest_approach(f, ev)
    # Independent: the distance from every flown point to the obstacle's centre at that point's time.
    dist = np.array([np.linalg.norm(p[:2] - np.asarray(ev.shape_at(t).center)[:2]) for p, t in zip(f.path, f.times, strict=True)])
    assert d == pytest.approx(dist.min()) and tm == pytest.approx(f.times[int(np.argmin(dist))])
    fig, axes = new_figure(1)
    try:
        draw_flight(axes[0][0], f)
        solid = [p for p in axes[0][0].patches if p.get_hatch() == "//"]
        assert len(solid) == 1
        centre = solid[0].get_xy()[:-1].mean(axis=0)
        assert np.allclose(centre, np.asarray(ev.shape_at(tm).center)[:2], atol=1e-6)
    finally:
        plt.close(fig)
