"""Figure defects left after the issue-19 review (docs/review/figures.md, "Defects left"): shape tags that
touched a route (geo_valley), reference lines drawn over each other (mesh_box's 30 deg turn and climb
limits), event markers hidden under one another or under the goal, a moving obstacle's ghost cut by the
map's edge, the 3D view's pale terrain, and long functions in the plotting code."""

from __future__ import annotations

import ast
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from conftest import EXAMPLES
from matplotlib.patches import Polygon as PolygonPatch
from shapely.geometry import LineString, box

from skyroute.io import load_scenario
from skyroute.viz.style import LIMIT, PLAN, TRAJECTORY, contrast_ratio, new_figure, plt, reference_lines
from skyroute.viz.world import draw_route, draw_world, place_markers, spread_labels

# geo_valley's refined route (every fifth waypoint of `plan --refine`, x, y, z in m): it passes the corner of
# Nature reserve (1), whose tag (wider than the zone) touched it.
GEO_ROUTE = np.array([[-2511, -2168, 126], [-2043, -1713, 162], [-1519, -1201, 194], [-1250, -759, 197],
                      [-859, -21, 200], [-640, 390, 222], [-364, 814, 211], [154, 1362, 202], [635, 1860, 226],
                      [1182, 2083, 229], [1994, 2161, 239], [2661, 2224, 234]], float)
GEO_PLAN = np.array([[-2511, -2168, 150], [-1000, -700, 150], [-1000, 200, 150], [1000, 2200, 150],
                     [2661, 2224, 150]], float)


@pytest.fixture
def one_axes():
    """A one-panel figure's (fig, ax), closed after the test."""
    fig, axes = new_figure(1)
    yield fig, axes[0][0]
    plt.close(fig)


def test_geo_valley_tags_keep_off_the_route_lines():
    """Every tag's box (its drawn patch) stays at least half a line width plus a pixel from the route and the
    plan, the lines' own width counted, not only their centre lines."""
    s = load_scenario(EXAMPLES / "geo_valley.toml")
    fig, axes = new_figure(1, width=5.2, height=4.6)
    ax = axes[0][0]
    try:
        texts = draw_world(ax, s)
        draw_route(ax, GEO_PLAN, PLAN, "plan")
        texts += draw_route(ax, GEO_ROUTE, TRAJECTORY, "refined", markers=True, altitude_tags=5)
        spread_labels(ax, texts)
        fig.canvas.draw()
        r = fig.canvas.get_renderer()
        for w, role in ((GEO_ROUTE, TRAJECTORY), (GEO_PLAN, PLAN)):
            line = LineString(ax.transData.transform(w[:, :2]))
            half = 0.5 * role["lw"] * fig.dpi / 72.0
            for t in texts:
                b = t.get_bbox_patch().get_window_extent(r)
                gap = line.distance(box(b.x0, b.y0, b.x1, b.y1))
                assert gap >= half + 1.0, f"{t.get_text()!r} {gap:.1f} px from the {role['color']} line"
        reserve = next(t for t in texts if t.get_text().startswith("Nature reserve (1)"))
        assert "\n(top " in reserve.get_text()  # wider than its zone: broken before the altitude
    finally:
        plt.close(fig)


def test_coincident_reference_lines_are_one_line_naming_both(one_axes):
    _, ax = one_axes
    ax.plot([0, 10], [0.0, 3.0])
    drawn = reference_lines(ax, [(30.0, "max_turn_deg 30", LIMIT), (30.0, "max_climb_deg 30", {"color": "tab:green", "ls": ":"}),
                                 (-30.0, "-max_dive_deg 30", {"color": "tab:olive", "ls": ":"})])
    labels = ax.get_legend_handles_labels()[1]
    assert len(drawn) == 2
    assert labels == ["max_turn_deg 30 and max_climb_deg 30", "-max_dive_deg 30"]  # in the order given
    both = drawn[0]
    assert both.get_color() == LIMIT["color"] and both.get_gapcolor() == "tab:green"
    # Apart by more than the tolerance: two lines again.
    assert len(reference_lines(ax, [(10.0, "a", LIMIT), (12.0, "b", LIMIT)], tol=1.0)) == 2


def test_mesh_box_turn_panel_draws_its_equal_limits_once():
    from skyroute.viz.refine import plot_trajectory

    s = load_scenario(EXAMPLES / "mesh_box.toml")
    veh = s.vehicle
    assert veh.max_turn_deg == veh.climb_limit_deg  # the case: 30 and 30
    w = np.array([s.start_point, [50.0, 52.0, 30.0], s.goal_point])
    plan = SimpleNamespace(problem=SimpleNamespace(scenario=s), waypoints=w, planner="lattice", length=100.0)
    traj = SimpleNamespace(plan=plan, waypoints=w, length=96.0, status=SimpleNamespace(value="SUCCESS"))
    fig = plot_trajectory(traj)
    try:
        labels = fig.axes[1].get_legend_handles_labels()[1]
        assert f"max_turn_deg {veh.max_turn_deg:g} and max_climb_deg {veh.max_climb_deg:g}" in labels, labels
        assert not any(lab == f"max_climb_deg {veh.max_climb_deg:g}" for lab in labels)
    finally:
        plt.close(fig)


def test_markers_at_one_place_fan_out(one_axes):
    fig, ax = one_axes
    ax.set_xlim(0, 10)
    ax.set_ylim(0, 10)
    fig.canvas.draw()
    offs = place_markers(ax, [[5, 5], [5, 5], [5.01, 5], [2, 2]], [7, 7, 7, 7], fixed=[([5, 5], 13)])
    assert offs[3] == (0.0, 0.0)  # alone: left where it is
    to_pt = 72.0 / fig.dpi
    centres = [ax.transData.transform([5, 5]) * to_pt] + [
        ax.transData.transform(p) * to_pt + o for p, o in zip([[5, 5], [5, 5], [5.01, 5]], offs[:3], strict=True)]
    sizes = [13, 7, 7, 7]
    for i in range(len(centres)):
        for j in range(i + 1, len(centres)):
            assert np.hypot(*(centres[i] - centres[j])) >= 0.5 * (sizes[i] + sizes[j]), (i, j)


@pytest.fixture(scope="module")
def moving_flight():
    from skyroute.online import fly

    return fly(load_scenario(EXAMPLES / "moving_obstacle.toml"), strategy="local", resolution=1.0, seed=0)


def _marker_centres(ax, fig):
    # Event markers, start and goal (size 7 pt and up), where they are drawn (px), with their sizes (px).
    scale = fig.dpi / 72.0
    out = []
    for ln in ax.get_lines():
        if str(ln.get_marker()) in ("None", "none", "") or ln.get_markersize() < 7 or len(ln.get_xydata()) != 1:
            continue
        out.append((ln.get_transform().transform(ln.get_xydata())[0], ln.get_markersize() * scale, ln.get_label()))
    return out


def test_flight_event_markers_are_not_drawn_on_each_other(moving_flight, one_axes):
    """moving_obstacle: the replan starts where the obstacle is detected, the rejoin is at the goal."""
    from skyroute.viz.online import draw_flight

    f = moving_flight
    kinds = [e.kind.value for e in f.events]
    assert "rejoin" in kinds and "detection" in kinds and "replan_start" in kinds
    fig, ax = one_axes
    draw_flight(ax, f)
    fig.canvas.draw()
    marks = _marker_centres(ax, fig)
    assert len(marks) >= 5, marks
    for i in range(len(marks)):
        for j in range(i + 1, len(marks)):
            (a, sa, la), (b, sb, lb) = marks[i], marks[j]
            assert np.hypot(*(a - b)) >= 0.5 * (sa + sb), (la, lb)
    # Each marker moved off its place has a leader back to it.
    moved = sum(1 for ln in ax.get_lines() if ln.get_transform() != ax.transData and ln.get_markersize() == 7)
    leaders = [a for a in ax.texts if a.get_text() == "" and getattr(a, "arrow_patch", None) is not None]
    assert moved >= 2 and len(leaders) == moved


def test_moving_obstacle_ghosts_lie_inside_the_map(moving_flight, one_axes):
    """The flight reaches y = 30 m, the top of the world, where the t = 14 s ghost was cut by the frame."""
    from skyroute.viz.online import draw_flight

    _, ax = one_axes
    draw_flight(ax, moving_flight)
    ghosts = [p for p in ax.patches if isinstance(p, PolygonPatch) and p.get_linestyle() == ":"]
    assert len(ghosts) >= 4
    xy = np.vstack([p.get_xy() for p in ghosts])
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    assert x0 <= xy[:, 0].min() and xy[:, 0].max() <= x1 and y0 <= xy[:, 1].min() and xy[:, 1].max() <= y1
    assert y1 > moving_flight.scenario.bounds.hi[1]  # widened past the world for it


def test_3d_terrain_colours_read_on_the_white_page():
    from skyroute.viz.view3d import figure_3d

    s = load_scenario(EXAMPLES / "shapes_3d.toml")
    fig = figure_3d(s)
    surface = next(t for t in fig.data if t.type == "surface")
    colours = [c for _, c in surface.colorscale]
    lightest = min(contrast_ratio(c, "white") for c in colours)
    assert lightest >= 3.0, f"lightest terrain colour {lightest:.2f}:1 on white"  # WCAG 1.4.11, graphics
    contour = surface.contours.z.color
    assert surface.contours.z.show and min(contrast_ratio(contour, c) for c in colours) >= 3.0


def test_no_plotting_function_is_longer_than_sixty_lines():
    import skyroute.viz

    long = []
    for path in sorted(Path(skyroute.viz.__file__).parent.glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef) and node.end_lineno - node.lineno + 1 > 60:
                long.append(f"{path.name}:{node.name} ({node.end_lineno - node.lineno + 1} lines)")
    assert not long, long
