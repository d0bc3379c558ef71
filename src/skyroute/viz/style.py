"""One colour and line language for every figure (plan, refine, simulate, fly, study, 3D view).

A reader learns it once: the world in muted fills (obstacles slate, no-fly red, threats amber, terrain
brown), the discrete plan grey and dashed, a refined or flown trajectory blue and solid, start a green
disc, goal a red star; several runs compared in the Okabe-Ito palette (distinct under the common colour
blindnesses). Labels sit on a tag of their patch's colour, in black or white, whichever has the higher
WCAG contrast (always >= 4.58:1, above the 4.5:1 AA rule for normal text).
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")  # files, never windows: plotting runs in CLIs, tests and notebooks alike
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.colors import to_rgba  # noqa: E402

OBSTACLE = "#555b66"
NO_FLY = "#d9534f"
THREAT = "#f0ad4e"
TERRAIN = "#8c6d46"
BOUNDS = "#222222"
# The 3D view's terrain, low green to brown to dark brown: every stop at 3:1 or more against the white page
# (WCAG's rule for graphics; the top view's paper-like ramp vanished there), light contour lines on it.
TERRAIN_3D = ((0.0, "#6f8f4e"), (0.5, "#9c7c4c"), (1.0, "#7a5a3a"))
TERRAIN_3D_CONTOUR = "#f4f1ea"

# Line roles: keyword arguments for ``ax.plot`` (matplotlib) and the colours the 3D view reuses.
PLAN = {"color": "#6c757d", "ls": "--", "lw": 1.4}
TRAJECTORY = {"color": "#1f5fa8", "ls": "-", "lw": 2.0}
FLOWN = {"color": "#1f5fa8", "ls": "-", "lw": 1.6}
GLOBAL = {"color": "#6c757d", "ls": "--", "lw": 1.2}
TRACK = {"color": "#b03a2e", "ls": ":", "lw": 1.2}  # a moving obstacle's or target's track
START = {"marker": "o", "color": "#2e8b57", "ms": 8, "ls": "none", "mec": "k", "mew": 0.6}
GOAL = {"marker": "*", "color": "#c0392b", "ms": 13, "ls": "none", "mec": "k", "mew": 0.6}
LIMIT = {"color": "#c0392b", "ls": "--", "lw": 1.0}  # a hard limit (turn, climb, ceiling)
BAND = {"color": "#2e8b57", "alpha": 0.10}  # the allowed altitude band

# Okabe & Ito (2008): comparison runs, pieces of a flight, groups in a scatter.
SERIES = ("#0072B2", "#E69F00", "#009E73", "#CC79A7", "#56B4E9", "#D55E00", "#F0E442", "#000000")
MODES = {"APF": "#0072B2", "BUG2": "#E69F00"}

FONT_SMALL = 7
FONT_TITLE = 9
DPI = 110


def series(k: int) -> str:
    """The ``k``-th comparison colour (cycling)."""
    return SERIES[k % len(SERIES)]


def relative_luminance(colour) -> float:
    """WCAG 2.1 relative luminance of an opaque colour (any matplotlib colour spec), in [0, 1]."""
    r, g, b, _ = to_rgba(colour)

    def lin(c: float) -> float:
        return c / 12.92 if c <= 0.04045 else ((c + 0.055) / 1.055) ** 2.4

    return 0.2126 * lin(r) + 0.7152 * lin(g) + 0.0722 * lin(b)


def contrast_ratio(fg, bg) -> float:
    """WCAG contrast ratio (1 to 21) of two opaque colours."""
    a, b = relative_luminance(fg), relative_luminance(bg)
    return (max(a, b) + 0.05) / (min(a, b) + 0.05)


def composite(colour, alpha: float | None = None, under="white") -> tuple[float, float, float]:
    """The opaque colour a translucent ``colour`` (its own alpha, or ``alpha``) shows over ``under``."""
    r, g, b, a = to_rgba(colour)
    a = a if alpha is None else alpha
    ur, ug, ub, _ = to_rgba(under)
    return (a * r + (1 - a) * ur, a * g + (1 - a) * ug, a * b + (1 - a) * ub)


def text_colour_on(bg) -> str:
    """Black or white, whichever reads better on the opaque ``bg``."""
    return "black" if contrast_ratio("black", bg) >= contrast_ratio("white", bg) else "white"


def tag(ax, x: float, y: float, text: str, bg, *, fontsize: float = FONT_SMALL, **kw):
    """A label on a small rounded tag of colour ``bg`` (opaque), its text in the better of black and white."""
    bg = composite(bg)
    return ax.text(x, y, text, fontsize=fontsize, ha=kw.pop("ha", "center"), va=kw.pop("va", "center"),
                   color=text_colour_on(bg), zorder=kw.pop("zorder", 6),
                   bbox={"boxstyle": "round,pad=0.2", "fc": bg, "ec": "none", "alpha": 1.0}, **kw)


def new_figure(ncols: int = 1, width: float = 6.0, height: float = 5.0, nrows: int = 1):
    """A figure of ``nrows`` x ``ncols`` panels (inches per panel), constrained layout."""
    return plt.subplots(nrows, ncols, figsize=(width * ncols, height * nrows), squeeze=False, layout="constrained")


def save(fig, path) -> None:
    """Write ``fig`` to ``path`` cropped to its content (no empty margins), then close it."""
    fig.savefig(path, dpi=DPI, bbox_inches="tight", pad_inches=0.05)
    plt.close(fig)


def legend(ax, **kw):
    """A small legend outside nothing important: the best corner, framed, translucent."""
    handles, labels = ax.get_legend_handles_labels()
    if not handles:
        return None
    return ax.legend(fontsize=kw.pop("fontsize", FONT_SMALL), loc=kw.pop("loc", "best"), framealpha=0.85, **kw)


def legend_below(ax, ncols: int = 3):
    """The legend of a map panel, under the map: it never covers the start, the goal or a shape."""
    handles, labels = ax.get_legend_handles_labels()
    if not handles:
        return None
    from matplotlib.transforms import offset_copy

    # A fixed distance in points under the axes: clear of the tick labels and the x label at any panel size.
    below = offset_copy(ax.transAxes, fig=ax.figure, y=-34, units="points")
    return ax.legend(handles, labels, fontsize=FONT_SMALL, loc="upper center", bbox_to_anchor=(0.5, 0.0),
                     bbox_transform=below, ncols=min(ncols, len(handles)), framealpha=0.9)


def reference_lines(ax, lines, *, tol: float | None = None) -> list:
    """Draw horizontal reference lines, each ``(value, label, style)`` (``style``: ``ax.axhline`` keywords).

    Lines closer than ``tol`` (data units; default 1% of the span of the drawn data and the values) would
    be drawn over each other and only the top one seen: they become one line, dashed in the first one's
    colour with its gaps in the second's, under one legend entry naming all of them. Returns the lines drawn.
    """
    if not lines:
        return []
    values = [float(v) for v, _, _ in lines]
    lo, hi = ax.dataLim.intervaly if ax.has_data() else (min(values), max(values))
    span = max(hi, *values) - min(lo, *values)
    tol = 0.01 * span if tol is None else tol
    groups: list[list] = []
    for item in lines:  # in the order given, so the legend keeps it
        group = next((g for g in groups if abs(float(item[0]) - float(g[0][0])) <= tol), None)
        if group is None:
            groups.append([item])
        else:
            group.append(item)
    drawn = []
    for group in groups:
        value, label, style = group[0]
        if len(group) == 1:
            drawn.append(ax.axhline(value, label=label, **style))
            continue
        style = {**style, "ls": (0, (4.0, 4.0)), "lw": max(1.4, style.get("lw", 1.0)),  # wide enough to see both
                 "gapcolor": group[1][2].get("color", "0.5")}
        drawn.append(ax.axhline(value, label=" and ".join(lab for _, lab, _ in group), **style))
    return drawn
