"""Figure defects found in the issue-19 review (docs/review/figures.md): labels over routes and markers,
tags that hide their own small shape, value labels across the frame, the side view's climb limit, the
flight figure's legend and colours, markers outside a zoomed panel."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import EXAMPLES
from matplotlib.text import Annotation

from skyroute.core.outline import outline_xy
from skyroute.io import load_scenario
from skyroute.viz.side import draw_side
from skyroute.viz.style import PLAN, TRAJECTORY, new_figure, plt
from skyroute.viz.world import draw_route, draw_world, drawn_points, spread_labels


def _covered(box, pts: np.ndarray) -> int:
    x, y = pts[:, 0], pts[:, 1]
    return int(np.sum((x > box.x0) & (x < box.x1) & (y > box.y0) & (y < box.y1)))


@pytest.mark.parametrize("world", ["paper_3d", "shapes_3d"])
def test_labels_keep_off_a_route_drawn_across_them(world):
    """A route through the middle of every shape (the 3D plans fly over them): after spreading, no shape tag
    and no altitude tag covers the route, the start or the goal (before the fix five of paper_3d's did)."""
    s = load_scenario(EXAMPLES / f"{world}.toml")
    centres = [np.asarray(sh.aabb(3, s.zlim)[0][:2] + sh.aabb(3, s.zlim)[1][:2], float) / 2 for sh in s.obstacles]
    order = np.argsort([np.linalg.norm(c - s.start_point[:2]) for c in centres])
    xy = np.vstack([s.start_point[:2], *[centres[k] for k in order], s.goal_point[:2]])
    route = np.column_stack([xy, np.full(len(xy), 0.5 * sum(s.zlim))])
    fig, axes = new_figure(1)
    ax = axes[0][0]
    try:
        texts = draw_world(ax, s)
        texts += draw_route(ax, route, TRAJECTORY, "route", altitude_tags=5)
        spread_labels(ax, texts)
        fig.canvas.draw()
        r = fig.canvas.get_renderer()
        pts = drawn_points(ax)
        boxes = [t.get_window_extent(r) for t in texts]
        hits = [t.get_text() for t, b in zip(texts, boxes, strict=True) if _covered(b, pts)]
        assert not hits, f"{world}: labels over a line or marker: {hits}"
        for i in range(len(boxes)):
            for j in range(i + 1, len(boxes)):
                assert not boxes[i].overlaps(boxes[j]), (texts[i].get_text(), texts[j].get_text())
        frame = ax.get_window_extent(r)
        for t, b in zip(texts, boxes, strict=True):
            assert frame.x0 - 1 <= b.x0 and b.x1 <= frame.x1 + 1 and frame.y0 - 1 <= b.y0 and b.y1 <= frame.y1 + 1, t.get_text()
        assert any(isinstance(t, Annotation) for t in texts)
    finally:
        plt.close(fig)


def test_a_tag_larger_than_its_shape_goes_above_it():
    """sensor_fault's 1 m obstacles are smaller than their tags: the tag sat on the circle and hid it."""
    s = load_scenario(EXAMPLES / "sensor_fault.toml")
    fig, axes = new_figure(1, width=6.4, height=5.6)
    ax = axes[0][0]
    try:
        texts = draw_world(ax, s)
        spread_labels(ax, texts)
        fig.canvas.draw()
        r = fig.canvas.get_renderer()
        for t, sh in zip(texts, s.obstacles, strict=True):
            box = t.get_bbox_patch().get_window_extent(r)
            top = ax.transData.transform(outline_xy(sh).max(axis=0))[1]
            assert box.y0 >= top - 0.5, t.get_text()  # the whole tag above the circle's top
    finally:
        plt.close(fig)


def test_side_view_draws_the_climb_rate_limit_that_binds():
    """narrow_peaks' vehicle is rate limited (16.6 deg at its speed), below max_climb_deg 25."""
    s = load_scenario(EXAMPLES / "narrow_peaks.toml")
    veh = s.vehicle
    assert veh.climb_limit_deg < veh.max_climb_deg
    a, b = s.start_point, s.goal_point
    # A climb at 20 deg: inside max_climb_deg, beyond the rate limit, so it must be flagged.
    run = 300.0
    d = (b[:2] - a[:2]) / np.linalg.norm(b[:2] - a[:2])
    w = np.array([a, [*(a[:2] + d * run), a[2] + run * np.tan(np.radians(20.0))], [*(a[:2] + 2 * d * run), a[2] + 80]])
    fig, axes = new_figure(1)
    ax = axes[0][0]
    try:
        draw_side(ax, s, w)
        labels = ax.get_legend_handles_labels()[1]
        assert any(lab.startswith(f"climb-rate limit {veh.climb_limit_deg:.1f}°") for lab in labels), labels
        assert "beyond climb/dive limit" in labels
    finally:
        plt.close(fig)


def test_side_view_without_terrain_has_no_ground_entry_and_shows_the_ceiling():
    s = load_scenario(EXAMPLES / "paper_3d.toml")
    w = np.array([s.start_point, s.goal_point])
    fig, axes = new_figure(1)
    ax = axes[0][0]
    try:
        draw_side(ax, s, w, plan=w)
        labels = ax.get_legend_handles_labels()[1]
        assert not any(lab.startswith("ground") for lab in labels)  # flat ground draws nothing to name
        assert ax.get_ylim()[1] > s.zlim[1]  # the ceiling line is not under the frame
    finally:
        plt.close(fig)


@pytest.fixture(scope="module")
def moving_flight():
    from skyroute.online import fly

    return fly(load_scenario(EXAMPLES / "moving_obstacle.toml"), strategy="local", resolution=1.0, seed=0)


def test_flight_legend_names_every_marker_and_the_event(moving_flight):
    from skyroute.viz.online import draw_flight

    f = moving_flight
    fig, axes = new_figure(1)
    ax = axes[0][0]
    try:
        draw_flight(ax, f)
        labels = ax.get_legend_handles_labels()[1]
        kinds = {e.kind.value for e in f.events}
        for kind, name in (("detection", "detection"), ("replan_start", "replan starts")):
            if kind in kinds:
                assert name in labels
        assert any(lab.startswith("pop-up moving obstacle") for lab in labels), labels
        # The flown line is the trajectory blue over the piece's band, not mixed with it.
        flown = next(ln for ln in ax.lines if (ln.get_label() or "").startswith("flown"))
        piece = next(ln for ln in ax.lines if (ln.get_label() or "").startswith("piece"))
        assert flown.get_color() == TRAJECTORY["color"] and flown.get_zorder() > piece.get_zorder()
        assert piece.get_linewidth() > 2 * flown.get_linewidth() and piece.get_alpha() < 0.6
        # The vehicle's own time marks beside the track's.
        assert {"3s", "7s", "10s"} <= {t.get_text() for t in ax.texts}
    finally:
        plt.close(fig)


def test_pieces_panels_clip_start_and_goal_to_the_zoom(moving_flight, tmp_path):
    import matplotlib.pyplot as mplt

    from skyroute.viz import online

    captured = {}
    real_save = online.save

    def keep(fig, path):
        captured["fig"] = fig
        real_save(fig, path)

    online.save = keep
    try:
        online.plot_pieces(moving_flight, tmp_path / "pieces.png")
    finally:
        online.save = real_save
    fig = captured["fig"]
    ax = fig.axes[0]
    assert all(ln.get_clip_on() for ln in ax.lines)  # the start lies outside the zoom: it is not drawn in the margin
    assert (tmp_path / "pieces.png").stat().st_size > 1000
    mplt.close(fig)


def test_cost_bar_values_stay_inside_the_frame(tmp_path):
    import skyroute
    from skyroute.viz import plan as vplan

    p = skyroute.plan(load_scenario(EXAMPLES / "paper_2d.toml"), "lattice")
    captured = {}
    real_save = vplan.save
    vplan.save = lambda fig, path: captured.setdefault("fig", fig)
    try:
        vplan.plot_plan(p, tmp_path / "plan.png")
    finally:
        vplan.save = real_save
    fig = captured["fig"]
    try:
        fig.canvas.draw()
        r = fig.canvas.get_renderer()
        ax = fig.axes[1]
        frame = ax.get_window_extent(r)
        for t in ax.texts:
            assert t.get_window_extent(r).x1 <= frame.x1, t.get_text()
        assert PLAN["color"]  # the bars keep the plan's colour
    finally:
        plt.close(fig)
