"""Drawing a scenario's world from the top: bounds, terrain (hillshade), obstacles, no-fly zones, threats,
start and goal. In 3D each shape's label gives its top altitude, so a route drawn across a footprint is
read as passing over it (the side view and the 3D view show it)."""

from __future__ import annotations

import numpy as np
from matplotlib.patches import Circle as CirclePatch
from matplotlib.patches import Polygon as PolygonPatch
from matplotlib.patches import Rectangle

from ..core.outline import outline_xy as shape_outline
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
           "legend", "shape_top", "label_point", "spread_labels", "place_markers"]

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
                t = tag(ax, at[0], at[1], text, composite(colour, alpha))
                t.footprint = (*outline.min(axis=0), *outline.max(axis=0))  # spread_labels: a tag too big goes above
                texts.append(t)
    for th in scenario.threats:
        ax.add_patch(CirclePatch(th.position[:2], th.radius, fc=THREAT, alpha=0.22, ec=THREAT, ls="--", zorder=1.5))
        ax.plot(*th.position[:2], marker="^", color=THREAT, ms=6, mec="k", mew=0.5, ls="none", zorder=3, gid="anchor")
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


def _is_none_style(v) -> bool:
    return v is None or str(v).lower() in ("none", "", " ")


def drawn_points(ax, *, step: float = 2.0) -> np.ndarray:
    """Display-space points (px, (n, 2)) along every visible line of ``ax`` and round every marker, so that a
    label can be kept off the routes, tracks and start/goal markers. Lines with gid ``"anchor"`` are left out:
    they mark the point their own label describes (a threat's position)."""
    pts = [np.empty((0, 2))]
    scale = ax.figure.dpi / 72.0
    ring = np.column_stack([np.cos(np.linspace(0, 2 * np.pi, 8, endpoint=False)),
                            np.sin(np.linspace(0, 2 * np.pi, 8, endpoint=False))])
    for ln in ax.get_lines():
        if not ln.get_visible() or ln.get_gid() == "anchor":
            continue
        xy = np.asarray(ln.get_xydata(), float)
        if xy.ndim != 2 or len(xy) == 0:
            continue
        d = ln.get_transform().transform(xy)
        d = d[np.all(np.isfinite(d), axis=1)]
        if len(d) == 0:
            continue
        if not _is_none_style(ln.get_linestyle()) and len(d) > 1:
            seg = np.diff(d, axis=0)
            n = np.maximum(1, np.ceil(np.linalg.norm(seg, axis=1) / step).astype(int))
            for a, v, k in zip(d[:-1], seg, n, strict=True):
                pts.append(a + np.linspace(0.0, 1.0, k + 1)[:, None] * v)
        if not _is_none_style(ln.get_marker()):
            r = 0.5 * ln.get_markersize() * scale
            pts.append(d)
            pts += [d + r * u for u in ring]
    return np.vstack(pts)


def place_markers(ax, points, sizes, *, fixed=(), rings: int = 3, gap: float = 3.5) -> list[tuple[float, float]]:
    """Offsets (points) for markers at ``points`` (data, (n, 2)) of diameters ``sizes`` (pt), so that none is
    drawn on another or on a ``fixed`` one (``(xy, size)`` pairs, e.g. start and goal), ``gap`` pt apart. A
    marker that would be moves onto rings around its place (one, two, ... of the pair's half sizes and the gap
    out), to the free spot with the fewest drawn lines; the caller draws a leader back to the true place."""
    to_pt = 72.0 / ax.figure.dpi
    lines = drawn_points(ax) * to_pt
    placed = [(ax.transData.transform(np.asarray(xy, float)[:2]) * to_pt, float(sz)) for xy, sz in fixed]
    angles = np.radians([90, 45, 135, 0, 180, 315, 225, 270])  # up first: the tags below a path stay clear
    units = np.column_stack([np.cos(angles), np.sin(angles)])

    def hits(c, size: float) -> list[float]:
        return [sq for q, sq in placed if np.hypot(*(c - q)) < 0.5 * (size + sq) + gap]

    offsets = []
    for xy, size in zip(np.asarray(points, float).reshape(-1, 2), sizes, strict=True):
        c = ax.transData.transform(xy) * to_pt
        off = np.zeros(2)
        first = hits(c, size)
        for ring in range(1, rings + 1) if first else ():
            r = ring * (0.5 * (size + max(first)) + gap)
            cands = [u * r for u in units if not hits(c + u * r, size)]
            if cands:
                near = [int(np.sum(np.hypot(*(lines - (c + o)).T) < 0.5 * size)) for o in cands]
                off = cands[int(np.argmin(near))]
                break
        placed.append((c + off, float(size)))
        offsets.append((float(off[0]), float(off[1])))
    return offsets


def draw_event_markers(ax, scenario, events, size: float, **style) -> None:
    """Markers for ``events``, ``(xy, marker, colour, legend name)`` each, placed by :func:`place_markers`
    clear of one another and of the start and goal; a moved one gets a leader back to its true place.
    Each name enters the legend once; ``style`` goes to ``ax.plot`` (e.g. ``mec``, ``mew``)."""
    from matplotlib.transforms import offset_copy

    from .style import GOAL, START

    fixed = [(scenario.start_point[:2], START["ms"]), (scenario.goal_point[:2], GOAL["ms"])]
    offsets = place_markers(ax, [xy[:2] for xy, *_ in events], [size] * len(events), fixed=fixed)
    named = {h.get_label() for h in ax.get_lines()}
    for (xy, marker, colour, name), off in zip(events, offsets, strict=True):
        kw = {}
        if off != (0.0, 0.0):
            kw["transform"] = offset_copy(ax.transData, fig=ax.figure, x=off[0], y=off[1], units="points")
            ax.annotate("", xy=xy[:2], xytext=off, textcoords="offset points", zorder=4.9,
                        arrowprops={"arrowstyle": "-", "color": "0.2", "lw": 0.7, "shrinkA": 0.5 * size, "shrinkB": 0})
        ax.plot(xy[0], xy[1], marker, color=colour, ms=size, zorder=5, label=None if name in named else name,
                **style, **kw)
        named.add(name)


def _covers(box, points: np.ndarray, pad: float = 0.0) -> int:
    # How many drawn points fall in ``box`` grown by ``pad`` px: a line's own width reaches past its centre.
    if len(points) == 0:
        return 0
    x, y = points[:, 0], points[:, 1]
    return int(np.sum((x > box.x0 - pad) & (x < box.x1 + pad) & (y > box.y0 - pad) & (y < box.y1 + pad)))


def _offsets(w: float, h: float, steps: int) -> list[tuple[float, float]]:
    # Shifts of a label (px) by half heights up and down and quarter widths sideways, nearest first: coarser
    # steps miss the gap beside a route that a wide tag fits in.
    cand = {(i * 0.25 * w, j * 0.5 * h) for i in range(-2 * steps, 2 * steps + 1) for j in range(-2 * steps, 2 * steps + 1)}
    cand.discard((0.0, 0.0))
    return sorted(cand, key=lambda o: (np.hypot(o[0], o[1]), abs(o[0])))


def _line_pad(ax) -> float:
    # Half the widest drawn line (px) plus a gap of 2 px: a tag that only touches a route's edge still hides it.
    widths = [ln.get_linewidth() for ln in ax.get_lines()
              if ln.get_visible() and ln.get_gid() != "anchor" and not _is_none_style(ln.get_linestyle())]
    return 0.5 * max(widths, default=0.0) * ax.figure.dpi / 72.0 + 2.0


class _Placer:
    """Puts labels one by one where they overlap no label placed before and cover no drawn line (display px)."""

    def __init__(self, ax, avoid_lines: bool):
        from matplotlib.text import Annotation

        self.ax, self.fig = ax, ax.figure
        self.fig.draw_without_rendering()  # the layout and text extents, without rasterising the map
        self.renderer = self.fig.canvas.get_renderer()
        self.lines = drawn_points(ax) if avoid_lines else np.empty((0, 2))
        self.pad = _line_pad(ax)
        self.frame = ax.get_window_extent(self.renderer)
        self.placed: list = []
        self.Annotation = Annotation

    def box(self, t):
        return t.get_window_extent(self.renderer).expanded(1.05, 1.1)

    def shift(self, t, dx: float, dy: float) -> None:
        if isinstance(t, self.Annotation):
            ox, oy = t.xyann
            t.xyann = (ox + dx * 72.0 / self.fig.dpi, oy + dy * 72.0 / self.fig.dpi)
        else:
            x0, y0 = self.ax.transData.transform(t.get_position())
            t.set_position(self.ax.transData.inverted().transform((x0 + dx, y0 + dy)))

    def footprint(self, t):
        foot = getattr(t, "footprint", None)
        if foot is None:
            return None
        (fx0, fy0), (fx1, fy1) = self.ax.transData.transform([foot[:2], foot[2:]])
        return fx0, fy0, fx1, fy1

    def fit_footprint(self, t, box):
        """A tag wider than its shape first breaks before its altitude; one still larger goes above the shape."""
        f = self.footprint(t)
        if f is None:
            return box, False
        fx0, fy0, fx1, fy1 = f
        if box.width > 0.95 * (fx1 - fx0) and " (top " in t.get_text():
            t.set_text(t.get_text().replace(" (top ", "\n(top ", 1))
            box = self.box(t)
        if box.width > 0.95 * (fx1 - fx0) or box.height > 0.95 * (fy1 - fy0):
            dx, dy = 0.5 * (fx0 + fx1) - 0.5 * (box.x0 + box.x1), fy1 + 2.0 - box.y0
            self.shift(t, dx, dy)
            return box.translated(dx, dy), True
        return box, False

    def pull_inside(self, t, box):
        fr = self.frame
        dx = max(0.0, fr.x0 - box.x0) - max(0.0, box.x1 - fr.x1)
        dy = max(0.0, fr.y0 - box.y0) - max(0.0, box.y1 - fr.y1)
        if dx or dy:
            self.shift(t, dx, dy)
            box = box.translated(dx, dy)
        return box

    def near(self, t, b, reach: float) -> bool:
        """True when ``b`` lies within ``reach`` px of its tag's shape (or the tag has none)."""
        f = self.footprint(t)
        if f is None:
            return True
        fx0, fy0, fx1, fy1 = f
        return max(0.0, fx0 - b.x1, b.x0 - fx1) <= reach and max(0.0, fy0 - b.y1, b.y0 - fy1) <= reach

    def best_offset(self, t, box, steps: int) -> tuple[float, float]:
        """The nearest shift to a usable place clear of lines near the shape (within two, then four tag
        heights); failing that, the usable place covering the fewest drawn points, near ones first."""
        cands = [(0.0, 0.0), *_offsets(box.width, box.height, steps)]
        ok = [cands[k] for k in np.flatnonzero(self._usable_all(box, np.array(cands)))]
        covers: dict = {}

        def cover(o):  # counted only for the candidates looked at: most tags stop at one of the first few
            if o not in covers:
                covers[o] = _covers(box.translated(*o), self.lines, self.pad)
            return covers[o]

        for reach in (2.0, 4.0):
            hit = next((o for o in ok if self.near(t, box.translated(*o), reach * box.height) and not cover(o)), None)
            if hit is not None:
                return hit
        if not ok:
            return (0.0, 0.0)
        return min(ok, key=lambda o: (cover(o), not self.near(t, box.translated(*o), 2.0 * box.height)))

    def _usable_all(self, box, off: np.ndarray) -> np.ndarray:
        """Whether ``box`` shifted by each row of ``off`` (px) lies inside the map and overlaps no label
        placed before (inclusive, as ``Bbox.overlaps``), for all shifts at once."""
        fr = self.frame
        x0, x1, y0, y1 = box.x0 + off[:, 0], box.x1 + off[:, 0], box.y0 + off[:, 1], box.y1 + off[:, 1]
        good = (fr.x0 <= x0) & (x1 <= fr.x1) & (fr.y0 <= y0) & (y1 <= fr.y1)
        if self.placed:
            P = np.array([[p.x0, p.y0, p.x1, p.y1] for p in self.placed])
            hit = ((x0[:, None] <= P[:, 2]) & (P[:, 0] <= x1[:, None]) & (y0[:, None] <= P[:, 3]) & (P[:, 1] <= y1[:, None]))
            good &= ~hit.any(axis=1)
        return good

    def place(self, t, steps: int) -> int:
        box, moved = self.fit_footprint(t, self.box(t))
        box = self.pull_inside(t, box)  # a tag near the map's edge is pulled inside it first
        o = self.best_offset(t, box, steps)
        if o != (0.0, 0.0):
            self.shift(t, *o)
            box = box.translated(*o)
            moved = True
        self.placed.append(box)
        return int(moved)


def spread_labels(ax, texts, *, steps: int = 8, avoid_lines: bool = True) -> int:
    """Move labels until no two overlap and none covers a drawn line or marker (display space, the lines'
    width included); returns how many were moved.

    A shape's tag wider than the shape breaks before its altitude; one still larger goes above the shape
    (it would hide it). Each tag then goes to the nearest place inside the map clear of the labels placed
    before and of every route, track and start/goal marker, within two (then four) tag heights of its
    shape; failing that, to the place clear of labels that covers the least line. Altitude tags
    (annotations at an offset from their waypoint) move at most two steps, so they stay beside their point.
    """
    if not texts:
        return 0
    placer = _Placer(ax, avoid_lines)
    notes = [t for t in texts if isinstance(t, placer.Annotation)]
    # Altitude tags first: they belong to their waypoint, the shape tags have more room to move.
    return sum(placer.place(t, 2 if t in notes else steps) for t in notes + [t for t in texts if t not in notes])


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
