"""Figures of a weight study: tornado of one-at-a-time effects, scatter of weights against a result, routes."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..core.terms import TERMS
from ..studies.analysis import SUCCESS, decode_path, tornado_data
from .style import FONT_SMALL, FONT_TITLE, legend, legend_below, series
from .world import draw_world, new_figure, save, spread_labels


def plot_tornado(
    rows: Sequence[Mapping[str, Any]],
    path,
    *,
    metric: str = "length",
    scenario: str | None = None,
    planner: str | None = None,
    refine: bool | None = None,
) -> list[dict[str, Any]]:
    """Write a tornado chart (PNG) of ``metric`` at each weight's lowest and highest one-at-a-time factor.

    Bars start at the base value and are sorted by span, widest on top. Arguments as for
    :func:`skyroute.studies.tornado_data`, whose entries are returned.
    """
    data = tornado_data(rows, metric=metric, scenario=scenario, planner=planner, refine=refine)
    fig, axes = new_figure(1, width=6.4, height=0.45 * max(len(data), 3) + 1.4)
    ax = axes[0][0]
    if not data:
        ax.text(0.5, 0.5, "no one-at-a-time runs with a successful base", ha="center", va="center",
                transform=ax.transAxes)
        save(fig, path)
        return data
    base = data[0]["base"] or 0.0
    base = 0.0 if abs(base) < 1e-12 else base  # a route's distance to itself prints as 1e-15
    y = np.arange(len(data))[::-1]
    for yi, e in zip(y, data, strict=True):
        for key, color in (("low", series(0)), ("high", series(5))):
            if e[key] is not None:
                ax.barh(yi, e[key] - base, left=base, color=color, alpha=0.75, height=0.6,
                        label={"low": "lowest factor", "high": "highest factor"}[key] if yi == y[0] else None)
    ax.axvline(base, color="k", lw=0.8)
    ax.set_yticks(y, [f"{e['term']} (x{e['factor_low']:g} / x{e['factor_high']:g})" for e in data])
    ax.set_xlabel(f"{metric} (base {base:.4g})")
    ax.set_title(f"one weight at a time (renormalised): {metric}", fontsize=FONT_TITLE)
    legend(ax, loc="lower right")
    save(fig, path)
    return data


def plot_scatter(
    rows: Sequence[Mapping[str, Any]],
    path,
    *,
    y: str = "length",
    x: Sequence[str] | str | None = None,
    hue: str = "planner",
    kinds: Sequence[str] | None = None,
) -> None:
    """Write scatter plots (PNG) of ``y`` against each weight (default all seven ``w_*`` columns).

    Points are coloured by ``hue`` (a column); ``kinds`` restricts the variant kinds shown (default
    all). Runs without a path are left out.
    """
    xs = [f"w_{t}" for t in TERMS] if x is None else ([x] if isinstance(x, str) else list(x))
    sel = [r for r in rows if r["status"] in SUCCESS and r.get(y) is not None
           and (kinds is None or r["variant_kind"] in kinds)]
    ncols = min(4, len(xs))
    nrows = -(-len(xs) // ncols)
    fig, axes = new_figure(ncols, width=3.2, height=2.8, nrows=nrows)
    groups = sorted({str(r[hue]) for r in sel})
    for k, col in enumerate(xs):
        ax = axes[k // ncols][k % ncols]
        for gi, g in enumerate(groups):
            pts = [(r[col], r[y]) for r in sel if str(r[hue]) == g and r.get(col) is not None]
            if pts:
                a = np.asarray(pts, float)
                ax.scatter(a[:, 0], a[:, 1], s=10, alpha=0.7, label=g, color=series(gi))
        ax.set_xlabel(col)
        ax.set_ylabel(y)
    for k in range(len(xs), nrows * ncols):
        axes[k // ncols][k % ncols].set_visible(False)
    if groups:
        axes[0][0].legend(fontsize=FONT_SMALL, title=hue, title_fontsize=FONT_SMALL)
    save(fig, path)


def plot_routes(rows: Sequence[Mapping[str, Any]], scenario, path, *, column: str = "path", max_routes: int = 12) -> None:
    """Write the distinct routes of ``rows`` over the world (PNG), the base route bold.

    Routes are drawn once per distinct path (most frequent first, at most ``max_routes``), labelled
    with how many runs chose them.
    """
    fig, axes = new_figure(1)
    ax = axes[0][0]
    texts = draw_world(ax, scenario)
    counts: dict[str, int] = {}
    base_paths = set()
    for r in rows:
        p = r.get(column)
        if r["status"] in SUCCESS and p:
            counts[p] = counts.get(p, 0) + 1
            if r["variant_kind"] == "base":
                base_paths.add(p)
    ranked = sorted(counts, key=lambda p: (p not in base_paths, -counts[p]))[:max_routes]
    for k, p in enumerate(ranked):
        w = decode_path(p)
        bold = p in base_paths
        ax.plot(w[:, 0], w[:, 1], lw=2.4 if bold else 1.2, alpha=1.0 if bold else 0.7, color=series(k), zorder=4,
                label=f"{'base, ' if bold else ''}{counts[p]} run{'s' if counts[p] > 1 else ''}")
    legend_below(ax)
    ax.set_title(f"{scenario.name}: {len(counts)} distinct route{'s' if len(counts) != 1 else ''}", fontsize=FONT_TITLE)
    spread_labels(ax, texts)
    save(fig, path)
