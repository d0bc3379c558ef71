"""Figures of a refined trajectory: path over the plan, turn and climb angles against their limits, altitude profile."""

from __future__ import annotations

import numpy as np

from ..core import ground
from ..core.polyline import arc_length, climb_angles_deg, turn_angles_deg
from .style import FONT_TITLE, LIMIT, PLAN, TRAJECTORY, legend_below
from .world import draw_route, draw_world, new_figure, save, spread_labels


def plot_trajectory(trajectory, plan=None, path=None):
    """Draw ``trajectory`` (a ``skyroute.refine.Trajectory``) and write it to ``path`` (PNG) if given.

    Panels: the world (top view) with the plan and the refined path; the heading change per waypoint
    and, in 3D, the climb angle per segment against the vehicle's limits; in 3D, the altitude (AGL)
    along the path with the altitude band. Returns the figure when ``path`` is None.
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
    ax.plot(np.arange(1, len(turns) + 1), turns, ".-", color=TRAJECTORY["color"], label="heading change")
    ax.axhline(veh.max_turn_deg, label=f"max_turn_deg {veh.max_turn_deg:g}", **LIMIT)
    if three_d:
        climb = climb_angles_deg(w)
        ax.plot(np.arange(len(climb)) + 0.5, climb, ".-", color="tab:green", label="climb (segment)")
        climb_label = (f"max_climb_deg {veh.max_climb_deg:g}" if veh.climb_limit_deg == veh.max_climb_deg
                       else f"climb-rate limit {veh.climb_limit_deg:.1f}")
        ax.axhline(veh.climb_limit_deg, color="tab:green", ls=":", label=climb_label)
        ax.axhline(-veh.max_dive_deg, color="tab:olive", ls=":", label=f"-max_dive_deg {veh.max_dive_deg:g}")
    ax.set_xlabel("waypoint")
    ax.set_ylabel("angle (deg)")
    ax.set_title("turn" + (" and climb" if three_d else "") + " against limits")
    ax.legend(fontsize=7)

    if three_d:
        ax = axes[0][2]
        terrain = scenario.terrain
        if terrain is not None:  # the ground at its own cells, not just under the waypoints
            s_along, points, ground_h = ground.profile(terrain, w)
        else:
            s_along, points = arc_length(w), w
        ax.plot(s_along, scenario.altitude_agl(points), "-", color="tab:blue", label="refined (AGL)")
        if plan is not None and len(plan.waypoints):
            pw = plan.waypoints
            ps, pp = ground.profile(terrain, pw)[:2] if terrain is not None else (arc_length(pw), pw)
            ax.plot(ps, scenario.altitude_agl(pp), "--", color="0.45", label="plan (AGL)")
        band = veh.altitude
        if band is not None:
            ax.axhspan(band.min, band.max, color="tab:green", alpha=0.08, label="altitude band")
            ax.axhline(band.cruise, color="tab:green", ls=":", label=f"cruise {band.cruise:g} m")
        if terrain is not None:
            ax.plot(s_along, ground_h, color="tab:brown", label="terrain height under the path")
        ax.set_xlabel("distance along path (m)")
        ax.set_ylabel("altitude (m)")
        ax.set_title("altitude profile")
        ax.legend(fontsize=7)
    if path is None:
        return fig
    save(fig, path)
    return None
