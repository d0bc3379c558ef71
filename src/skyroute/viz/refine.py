"""Figures of a refined trajectory: path over the plan, turn and climb angles against their limits, altitude profile."""

from __future__ import annotations

import numpy as np

from ..core.polyline import climb_angles_deg, turn_angles_deg
from .side import draw_side
from .style import FONT_TITLE, LIMIT, PLAN, TRAJECTORY, legend, legend_below, reference_lines
from .world import draw_route, draw_world, new_figure, save, spread_labels


def plot_trajectory(trajectory, plan=None, path=None):
    """Draw ``trajectory`` (a ``skyroute.refine.Trajectory``) and write it to ``path`` (PNG) if given.

    Panels: the world (top view) with the plan and the refined path; the heading change per waypoint
    and, in 3D, the climb angle per segment against the vehicle's limits; in 3D, the side view (altitude
    over the ground along the path, the altitude band, the shapes' sections; :func:`.side.draw_side`). Returns the figure when ``path`` is None.
    """
    plan = plan if plan is not None else trajectory.plan
    scenario = plan.problem.scenario
    three_d = scenario.dim == 3
    fig, axes = new_figure(3 if three_d else 2, width=5.2, height=4.6)
    ax = axes[0][0]
    texts = draw_world(ax, scenario)
    if plan is not None and len(plan.waypoints):
        draw_route(ax, plan.waypoints, PLAN, f"{plan.planner} plan ({plan.length:.1f} m)")
    w = trajectory.waypoints
    texts += draw_route(ax, w, TRAJECTORY, f"refined ({trajectory.length:.1f} m)", markers=True,
                        altitude_tags=5 if three_d else 0)
    ax.set_title(f"{scenario.name}: {trajectory.status.value}", fontsize=FONT_TITLE)
    legend_below(ax)
    spread_labels(ax, texts)

    veh = scenario.vehicle
    ax = axes[0][1]
    turns = turn_angles_deg(w)
    ax.plot(np.arange(1, len(turns) + 1), turns, ".-", color=TRAJECTORY["color"], lw=1.2, label="heading change")
    limits = [(veh.max_turn_deg, f"max_turn_deg {veh.max_turn_deg:g}", LIMIT)]
    if three_d:
        climb = climb_angles_deg(w)
        ax.plot(np.arange(len(climb)) + 0.5, climb, ".-", color="tab:green", label="climb (segment)")
        climb_label = (f"max_climb_deg {veh.max_climb_deg:g}" if veh.climb_limit_deg == veh.max_climb_deg
                       else f"climb-rate limit {veh.climb_limit_deg:.1f}")
        limits += [(veh.climb_limit_deg, climb_label, {"color": "tab:green", "ls": ":"}),
                   (-veh.max_dive_deg, f"-max_dive_deg {veh.max_dive_deg:g}", {"color": "tab:olive", "ls": ":"})]
    # Equal limits (a turn limit of 30 and a climb limit of 30) would hide one another: one two-colour line.
    reference_lines(ax, limits)
    ax.set_xlabel("waypoint")
    ax.set_ylabel("angle (deg)")
    ax.set_title("turn" + (" and climb" if three_d else "") + " against limits", fontsize=FONT_TITLE)
    legend(ax)

    if three_d:
        # The side view's panel: absolute altitude over the ground at terrain resolution, the band's floor and
        # ceiling, the sections of the shapes under the route; an AGL curve next to the ground's height (MSL)
        # would read as a clearance it is not.
        ax = axes[0][2]
        draw_side(ax, scenario, w, plan=plan.waypoints if plan is not None and len(plan.waypoints) else None,
                  label="refined")
        ax.set_title("side view (altitude over the ground)", fontsize=FONT_TITLE)
        legend_below(ax, ncols=2)
    if path is None:
        return fig
    save(fig, path)
    return None
