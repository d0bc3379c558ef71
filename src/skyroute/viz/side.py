"""Side view of a 3D route: altitude against distance along the path, over the ground sampled at the
terrain's own resolution, with the floor and ceiling of the altitude band, the climb limit, and the
vertical section of every obstacle and no-fly zone the route passes over or through."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.polyline import arc_length, climb_angles_deg
from .ground import along_path
from .style import (
    BAND,
    FONT_SMALL,
    FONT_TITLE,
    LIMIT,
    NO_FLY,
    OBSTACLE,
    PLAN,
    TERRAIN,
    TRAJECTORY,
    legend,
    new_figure,
    save,
)


@dataclass(frozen=True)
class SideProfile:
    """A route's vertical profile: ``s`` (n,) m along the path (horizontal), ``points`` (n, 3), ``ground`` (n,) m,
    ``floor`` and ``ceiling`` (n,) m of the altitude band (None without a band)."""

    s: np.ndarray
    points: np.ndarray
    ground: np.ndarray
    floor: np.ndarray | None
    ceiling: np.ndarray | None


def side_profile(scenario, waypoints) -> SideProfile:
    """The profile of ``waypoints`` (n, 3) over ``scenario``'s ground (terrain, else z = 0)."""
    s, pts = along_path(scenario, waypoints)
    ground = scenario.terrain.height(pts) if scenario.terrain is not None else np.zeros(len(pts))
    band = scenario.vehicle.altitude
    floor = ceiling = None
    if band is not None:
        floor = ground + band.min
        ceiling = np.minimum(ground + band.max, scenario.bounds.hi[2])
    return SideProfile(s, pts, ground, floor, ceiling)


def _inside(shape, points: np.ndarray, zlim) -> np.ndarray:
    # Only points in the shape's box are tested; a mesh by winding number (its distance is an FCL query).
    lo, hi = shape.aabb(3, zlim)
    box = np.all((points >= np.asarray(lo) - 1e-9) & (points <= np.asarray(hi) + 1e-9), axis=1)
    out = np.zeros(len(points), bool)
    if box.any():
        p = points[box]
        out[box] = np.abs(shape.winding_number(p)) > 0.5 if shape.type == "mesh" else shape.sdf(p) < 0
    return out


def _section(scenario, xy: np.ndarray, group: str, levels: int = 160) -> tuple[np.ndarray, np.ndarray] | None:
    shapes = getattr(scenario, group)
    if not shapes:
        return None
    z = np.linspace(*scenario.zlim, levels)
    grid = np.column_stack([np.repeat(xy, levels, axis=0), np.tile(z, len(xy))])
    inside = np.zeros(len(grid), bool)
    for shape in shapes:
        inside |= _inside(shape, grid, scenario.zlim)
    inside = inside.reshape(len(xy), levels).T
    return (z, inside) if inside.any() else None


def draw_side(ax, scenario, waypoints, *, plan=None, label: str = "trajectory") -> SideProfile:
    """Draw the side view of ``waypoints`` (and the ``plan``'s waypoints, dashed) on ``ax``."""
    prof = side_profile(scenario, waypoints)
    zlo = scenario.zlim[0]
    # Sections on their own fine columns: a shape's flank is drawn smooth even where the ground is flat.
    w = np.asarray(waypoints, float)
    s_fine = np.linspace(0.0, float(prof.s[-1]) if len(prof.s) else 0.0, 320)
    xy_fine = np.column_stack([np.interp(s_fine, prof.s, prof.points[:, k]) for k in (0, 1)])
    for group, colour, alpha in (("obstacles", OBSTACLE, 0.75), ("no_fly", NO_FLY, 0.35)):
        sec = _section(scenario, xy_fine, group)
        if sec is not None:
            z, inside = sec
            ax.contourf(s_fine, z, inside.astype(float), levels=[0.5, 1.5], colors=[colour], alpha=alpha, zorder=1)
            ax.plot([], [], "s", color=colour, alpha=alpha, label="obstacle section" if group == "obstacles" else "no-fly section")
    # Flat ground at z = 0 draws nothing: no legend entry for it.
    ax.fill_between(prof.s, zlo, prof.ground, color=TERRAIN, alpha=0.85, lw=0, zorder=2,
                    label="ground (terrain)" if scenario.terrain is not None else None)
    band = scenario.vehicle.altitude
    if prof.floor is not None:
        ax.fill_between(prof.s, prof.floor, prof.ceiling, zorder=0.5, lw=0, label="altitude band", **BAND)
        ax.plot(prof.s, prof.floor, color=BAND["color"], lw=0.9, ls="-.", zorder=3, label=f"floor {band.min:g} m AGL")
        ax.plot(prof.s, prof.ceiling, color=LIMIT["color"], lw=0.9, ls="-.", zorder=3, label=f"ceiling {band.max:g} m AGL")
    if plan is not None and len(plan):
        pw = np.asarray(plan, float)
        ax.plot(arc_length(pw[:, :2]), pw[:, 2], zorder=4, label="plan", **PLAN)
    sw = arc_length(w[:, :2])
    ax.plot(sw, w[:, 2], zorder=5, label=label, **TRAJECTORY)
    _climb_limit(ax, scenario, w, sw)
    ax.set_xlim(0.0, max(float(sw[-1]) if len(sw) else 1.0, 1e-9))
    # A little headroom: a ceiling at the top of the world is drawn, not hidden under the frame.
    ax.set_ylim(zlo, scenario.zlim[1] + 0.03 * (scenario.zlim[1] - zlo))
    ax.set_xlabel("horizontal distance along the path (m)")
    ax.set_ylabel("altitude z (m)")
    return prof


def _climb_limit(ax, scenario, w: np.ndarray, sw: np.ndarray) -> None:
    # Segments steeper than the limits in red, and the limit's slope drawn from the steepest climb.
    veh = scenario.vehicle
    if len(w) < 2:
        return
    angle = climb_angles_deg(w)
    climb = veh.climb_limit_deg  # a climb-rate limit binds before max_climb_deg at speed
    over = (angle > climb + 1e-6) | (angle < -veh.max_dive_deg - 1e-6)
    for k in np.flatnonzero(over):
        ax.plot(sw[k : k + 2], w[k : k + 2, 2], color=LIMIT["color"], lw=3.0, zorder=6,
                label="beyond climb/dive limit" if k == np.flatnonzero(over)[0] else None)
    k = int(np.argmax(angle))
    run = 0.12 * float(sw[-1])
    if angle[k] > 0 and run > 0:
        x0, z0 = sw[k], w[k, 2]
        slope = np.tan(np.radians(climb))
        what = (f"max climb {climb:g}°" if climb == veh.max_climb_deg else f"climb-rate limit {climb:.1f}°")
        ax.plot([x0, x0 + run], [z0, z0 + slope * run], color=LIMIT["color"], ls=":", lw=1.2, zorder=6,
                label=f"{what} (steepest {angle[k]:.1f}°)")


def plot_side(scenario, waypoints, path=None, *, plan=None, title: str | None = None):
    """Write the side view (PNG) to ``path``; returns the figure when ``path`` is None."""
    fig, axes = new_figure(1, width=8.0, height=3.6)
    ax = axes[0][0]
    draw_side(ax, scenario, waypoints, plan=plan)
    ax.set_title(title or f"{scenario.name}: side view", fontsize=FONT_TITLE)
    legend(ax, fontsize=FONT_SMALL, loc="upper left", bbox_to_anchor=(1.01, 1.0))  # beside the profile, not over it
    if path is None:
        return fig
    save(fig, path)
    return None
