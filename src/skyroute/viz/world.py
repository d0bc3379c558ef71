"""Drawing a scenario's world from the top: bounds, terrain (hillshade), obstacles, no-fly zones, threats,
start and goal. In 3D each shape's label gives its top altitude, so a route drawn across a footprint is
read as passing over it (the side view and the 3D view show it)."""

from __future__ import annotations

import numpy as np
from matplotlib.patches import Circle as CirclePatch
from matplotlib.patches import Polygon as PolygonPatch
from matplotlib.patches import Rectangle

from ..core.geometry import outline_xy as shape_outline
from .ground import ground_grid
from .style import (
    BOUNDS,
    GOAL,
    NO_FLY,
    OBSTACLE,
    START,
    THREAT,
    composite,
    legend,
    legend_below,
    new_figure,
    plt,
    save,
    tag,
)

__all__ = ["NO_FLY", "OBSTACLE", "THREAT", "draw_world", "draw_hillshade", "new_figure", "plt", "save",
           "legend", "shape_top", "label_point", "spread_labels"]

_ALPHA = {"obstacles": 0.75, "no_fly": 0.35}


def shape_top(shape, zlim: tuple[float, float]) -> float | None:
    """Highest altitude (m) of a 3D shape, or None when it spans the whole height."""
    lo, hi = shape.aabb(3, zlim)
    top = float(np.asarray(hi, float)[2])
    return None if top >= zlim[1] else top


def label_point(outline: np.ndarray) -> np.ndarray:
    """A point well inside a footprint (its pole of inaccessibility), where its label goes.

    The mean of the outline lies outside a U-shaped footprint, so the label would float on white.
    """
    from shapely.geometry import Polygon
    from shapely.ops import polylabel

    poly = Polygon(outline)
    if not poly.is_valid or poly.area <= 0:
        return outline.mean(axis=0)
    size = float(np.sqrt(poly.area))
    p = polylabel(poly, tolerance=max(size * 1e-3, 1e-9))
    return np.array([p.x, p.y])


def draw_hillshade(ax, scenario) -> bool:
    """Shade the terrain under the world (light from the north-west); False when there is none."""
    g = ground_grid(scenario, max_cells=200)
    if g is None:
        return False
    from matplotlib.colors import LightSource, LinearSegmentedColormap

    x, y, z = g
    dx = float(x[1] - x[0]) if len(x) > 1 else 1.0
    dy = float(y[1] - y[0]) if len(y) > 1 else 1.0
    ls = LightSource(azdeg=315, altdeg=45)
    # Light paper-like lowlands to light brown heights: the shapes drawn over it keep their contrast.
    cmap = LinearSegmentedColormap.from_list("ground", ["#f4f1ea", "#e3d6bd", "#c9ab7e"])
    rgb = ls.shade(z, cmap=cmap, vert_exag=3.0, dx=dx, dy=dy, blend_mode="soft")
    ax.imshow(rgb, extent=(x[0], x[-1], y[0], y[-1]), origin="lower", zorder=0, interpolation="bilinear")
    levels = np.linspace(float(z.min()), float(z.max()), 7)[1:-1]
    if np.ptp(z) > 1e-6:
        cs = ax.contour(x, y, z, levels=levels, colors="#6b5434", linewidths=0.4, alpha=0.6, zorder=0.5)
        ax.clabel(cs, fmt="%.0f m", fontsize=5.5, inline=True)
    return True


def _shape_label(shape, dim: int, zlim) -> str:
    if dim != 3:
        return shape.name
    top = shape_top(shape, zlim)
    return shape.name + (f" (top {top:.0f} m)" if top is not None else "")


def draw_world(ax, scenario, *, labels: bool = True) -> list:
    """Top view of ``scenario`` on ``ax`` (x east, y north, metres); returns the label artists."""
    lo, hi = scenario.bounds.lo, scenario.bounds.hi
    dim, zlim = scenario.dim, scenario.zlim
    if dim == 3:
        draw_hillshade(ax, scenario)
    ax.add_patch(Rectangle(lo[:2], *(hi - lo)[:2], fill=False, lw=0.8, ec=BOUNDS))
    texts = []
    for group, colour in (("obstacles", OBSTACLE), ("no_fly", NO_FLY)):
        alpha = _ALPHA[group]
        for shape in getattr(scenario, group):
            outline = shape_outline(shape)
            if shape.type == "annulus":
                ax.add_patch(CirclePatch(shape.center, shape.r_outer, fc=colour, alpha=alpha, ec=colour, zorder=2))
                ax.add_patch(CirclePatch(shape.center, shape.r_inner, fc="white", ec=colour, zorder=2))
            else:
                ax.add_patch(PolygonPatch(outline, closed=True, fc=colour, ec=colour, alpha=alpha, zorder=2))
            if dim == 3 and shape.type == "cone":
                _cone_rings(ax, shape, colour)
            # In 3D an unnamed shape still gets its top: a route drawn over it is then read as passing above.
            text = _shape_label(shape, dim, zlim) if shape.name else (
                f"top {shape_top(shape, zlim):.0f} m" if dim == 3 and shape_top(shape, zlim) is not None else None)
            if labels and text:
                at = outline.mean(axis=0) if shape.type == "annulus" else label_point(outline)
                if shape.type == "annulus":  # the hole is white: put the tag on the ring itself
                    at = np.asarray(shape.center) + [0.0, 0.5 * (shape.r_inner + shape.r_outer)]
                texts.append(tag(ax, at[0], at[1], text, composite(colour, alpha)))
    for th in scenario.threats:
        ax.add_patch(CirclePatch(th.position[:2], th.radius, fc=THREAT, alpha=0.22, ec=THREAT, ls="--", zorder=1.5))
        ax.plot(*th.position[:2], marker="^", color=THREAT, ms=6, mec="k", mew=0.5, ls="none", zorder=3)
        if labels:
            texts.append(tag(ax, th.position[0], th.position[1] - 0.06 * th.radius, th.name or th.kind,
                             composite(THREAT, 0.22), va="top"))
    s, g = scenario.start_point, scenario.goal_point
    ax.plot(*s[:2], label="start", zorder=8, clip_on=False, **START)  # a start on the edge is drawn whole
    ax.plot(*g[:2], label="goal", zorder=8, clip_on=False, **GOAL)
    if scenario.goal.attack_course_deg is not None:
        c = np.radians(scenario.goal.attack_course_deg)
        L = 0.08 * float(np.min(hi[:2] - lo[:2]))
        ax.annotate("", xy=g[:2], xytext=g[:2] - L * np.array([np.sin(c), np.cos(c)]),
                    arrowprops={"arrowstyle": "->", "color": GOAL["color"]})
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_xlabel("x east (m)")
    ax.set_ylabel("y north (m)")
    return texts


def _cone_rings(ax, cone, colour) -> None:
    # Rings at thirds of the height: a cone reads as a peak, not as a disc of full height.
    b = np.asarray(cone.base, float)
    for f in (1 / 3, 2 / 3):
        ax.add_patch(CirclePatch(b[:2], cone.radius * (1 - f), fill=False, ec="white", lw=0.6, alpha=0.7, zorder=2.1))


def spread_labels(ax, texts, *, steps: int = 8) -> int:
    """Move labels apart until no two overlap (display space); returns how many were moved.

    Each label that overlaps one already placed is shifted up or down by its own height until it is
    clear (up to ``steps`` tries each way).
    """
    if len(texts) < 2:
        return 0
    fig = ax.figure
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    from matplotlib.text import Annotation

    # Annotations sit at an offset from their point: they stay, and the tags move around them.
    placed: list = [t.get_window_extent(renderer).expanded(1.05, 1.1) for t in texts if isinstance(t, Annotation)]
    moved = 0
    inv = ax.transData.inverted()
    frame = ax.get_window_extent(renderer)
    for t in (t for t in texts if not isinstance(t, Annotation)):
        box = t.get_window_extent(renderer).expanded(1.05, 1.1)
        # A tag near the map's edge is pulled inside it first.
        dx = max(0.0, frame.x0 - box.x0) - max(0.0, box.x1 - frame.x1)
        dy = max(0.0, frame.y0 - box.y0) - max(0.0, box.y1 - frame.y1)
        if dx or dy:
            x0, y0 = ax.transData.transform(t.get_position())
            t.set_position(inv.transform((x0 + dx, y0 + dy)))
            box = box.translated(dx, dy)
        if not any(box.overlaps(p) for p in placed):
            placed.append(box)
            continue
        x0, y0 = ax.transData.transform(t.get_position())
        best = None
        for k in range(1, steps + 1):
            for sign in (1, -1):
                dy = sign * k * box.height
                trial = box.translated(0, dy)
                if not any(trial.overlaps(p) for p in placed):
                    best = (dy, trial)
                    break
            if best:
                break
        if best is not None:
            t.set_position(inv.transform((x0, y0 + best[0])))
            placed.append(best[1])
            moved += 1
        else:
            placed.append(box)
    return moved


def plot_world(scenario, path) -> None:
    """Write ``path`` (PNG): the world alone, from the top."""
    fig, axes = new_figure(1, width=6.0, height=5.0)
    ax = axes[0][0]
    texts = draw_world(ax, scenario)
    ax.set_title(scenario.name, fontsize=9)
    legend_below(ax)
    spread_labels(ax, texts)
    save(fig, path)


def draw_route(ax, waypoints, role: dict, label: str | None = None, *, altitude_tags: int = 0,
               markers: bool = False) -> list:
    """Draw a path (n, 2|3) in a line ``role`` of :mod:`.style`; in 3D, ``altitude_tags`` tags of its
    altitude (m) at evenly spaced waypoints. Returns the tag artists."""
    w = np.asarray(waypoints, float)
    if len(w) == 0:
        return []
    ax.plot(w[:, 0], w[:, 1], label=label, zorder=4, **role)
    if markers:
        ax.plot(w[:, 0], w[:, 1], ".", color=role["color"], ms=3, zorder=4)
    tags = []
    if altitude_tags and w.shape[1] == 3 and len(w) > 2:
        for k in np.unique(np.linspace(1, len(w) - 2, altitude_tags).round().astype(int)):
            tags.append(ax.annotate(f"{w[k, 2]:.0f} m", w[k, :2], xytext=(4, 4), textcoords="offset points",
                                    fontsize=6, color="black", zorder=7,
                                    bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": role["color"], "lw": 0.5}))
    return tags
