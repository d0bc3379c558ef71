"""Drawing a scenario's world: bounds, obstacles, no-fly zones, threats, start and goal."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")  # files, never windows: plotting runs in CLIs, tests and notebooks alike
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Circle as CirclePatch  # noqa: E402
from matplotlib.patches import Polygon as PolygonPatch  # noqa: E402
from matplotlib.patches import Rectangle  # noqa: E402

from ..core.geometry import outline_xy as shape_outline  # noqa: E402

OBSTACLE = "#555b66"
NO_FLY = "#d9534f"
THREAT = "#f0ad4e"


def draw_world(ax, scenario, *, labels: bool = True) -> None:
    """Top view of ``scenario`` on ``ax`` (x east, y north, metres)."""
    lo, hi = scenario.bounds.lo, scenario.bounds.hi
    ax.add_patch(Rectangle(lo[:2], *(hi - lo)[:2], fill=False, lw=0.8, ec="k"))
    for group, color, alpha in (("obstacles", OBSTACLE, 0.75), ("no_fly", NO_FLY, 0.35)):
        for shape in getattr(scenario, group):
            if shape.type == "annulus":
                ax.add_patch(CirclePatch(shape.center, shape.r_outer, fc=color, alpha=alpha, ec=color))
                ax.add_patch(CirclePatch(shape.center, shape.r_inner, fc="white", ec=color))
                continue
            outline = shape_outline(shape)
            if outline is not None:
                ax.add_patch(PolygonPatch(outline, closed=True, fc=color, ec=color, alpha=alpha))
            if labels and shape.name:
                c = outline.mean(axis=0)
                ax.text(c[0], c[1], shape.name, fontsize=7, ha="center", va="center", color="white" if group == "obstacles" else "k")
    for th in scenario.threats:
        ax.add_patch(CirclePatch(th.position[:2], th.radius, fc=THREAT, alpha=0.25, ec=THREAT, ls="--"))
        ax.plot(*th.position[:2], marker="^", color=THREAT, ms=6)
    s, g = scenario.start_point, scenario.goal_point
    ax.plot(*s[:2], "o", color="tab:green", ms=8, label="start")
    ax.plot(*g[:2], "*", color="tab:red", ms=12, label="goal")
    if scenario.goal.attack_course_deg is not None:
        c = np.radians(scenario.goal.attack_course_deg)
        L = 0.08 * float(np.min(hi[:2] - lo[:2]))
        ax.annotate("", xy=g[:2], xytext=g[:2] - L * np.array([np.sin(c), np.cos(c)]),
                    arrowprops={"arrowstyle": "->", "color": "tab:red"})
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_xlabel("x east (m)")
    ax.set_ylabel("y north (m)")


def new_figure(ncols: int = 1, width: float = 6.0, height: float = 5.0):
    return plt.subplots(1, ncols, figsize=(width * ncols, height), squeeze=False)


def save(fig, path) -> None:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
