"""Figures of a global plan: world and path, cost breakdown, convergence (one run, or bands over seeds)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from ..core.terms import TERMS
from .style import FONT_SMALL, FONT_TITLE, PLAN, legend, legend_below, new_figure, save, series
from .world import draw_route, draw_world, spread_labels


def use_log_axis(values, decades: float = 2.0) -> bool:
    """True when the positive finite ``values`` span at least ``decades`` orders of magnitude."""
    v = np.asarray(values, float).ravel()
    v = v[np.isfinite(v)]
    if v.size == 0 or np.any(v <= 0):
        return False
    return float(np.log10(v.max() / v.min())) >= decades


def _stack(histories: Sequence[np.ndarray], pad_last: bool) -> np.ndarray:
    # Runs stop at different iterations: a best-so-far stays at its last value, a mean is unknown after.
    n = max(len(h) for h in histories)
    out = np.full((len(histories), n), np.nan)
    for k, h in enumerate(histories):
        out[k, : len(h)] = h
        if pad_last and len(h):
            out[k, len(h):] = h[-1]
    return out


def convergence_bands(plans: Sequence) -> dict[str, np.ndarray]:
    """Per-iteration statistics over runs (seeds): ``iteration`` (1-based), ``best_mean``, ``best_lo``,
    ``best_hi`` (min and max over runs), ``mean_mean``, ``mean_lo``, ``mean_hi`` (the iteration mean's)."""
    runs = [p for p in plans if len(p.history_best)]
    if not runs:
        return {}
    best = _stack([np.asarray(p.history_best, float) for p in runs], pad_last=True)
    mean = _stack([np.asarray(p.history_mean, float) for p in runs], pad_last=False)
    with np.errstate(all="ignore"):
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN columns past every run's end
            return {"iteration": np.arange(1, best.shape[1] + 1), "runs": np.array(len(runs)),
                    "best_mean": best.mean(axis=0), "best_lo": best.min(axis=0), "best_hi": best.max(axis=0),
                    "mean_mean": np.nanmean(mean, axis=0), "mean_lo": np.nanmin(mean, axis=0),
                    "mean_hi": np.nanmax(mean, axis=0)}


def draw_convergence(ax, groups: Mapping[str, Sequence]) -> None:
    """Best (solid) and iteration mean (dashed) per iteration, averaged over each group's runs, with the
    min-max spread over runs shaded; a log axis only when the drawn values span two decades."""
    drawn = []
    for k, (name, plans) in enumerate(groups.items()):
        b = convergence_bands(plans)
        if not b:
            continue
        it, c, n = b["iteration"], series(k), int(b["runs"])
        tag = f"{name} ({n} run{'s' if n > 1 else ''})"
        ax.plot(it, b["best_mean"], color=c, lw=1.8, label=f"{tag}: best")
        ax.plot(it, b["mean_mean"], color=c, lw=1.1, ls="--", label=f"{tag}: iteration mean")
        if n > 1:
            ax.fill_between(it, b["best_lo"], b["best_hi"], color=c, alpha=0.25, lw=0)
            ax.fill_between(it, b["mean_lo"], b["mean_hi"], color=c, alpha=0.10, lw=0)
        drawn += [b["best_lo"], b["best_hi"], b["mean_mean"]]
    if drawn and use_log_axis(np.concatenate(drawn)):
        ax.set_yscale("log")  # early ants that break a hard limit carry penalties decades above the optimum
    ax.set_xlabel("iteration")
    ax.set_ylabel("objective (total + penalty)")
    ax.set_title("convergence" + (" (band: min-max over runs)" if any(len(g) > 1 for g in groups.values()) else ""),
                 fontsize=FONT_TITLE)
    legend(ax)


def plot_convergence(groups: Mapping[str, Sequence], path) -> None:
    """Write ``path`` (PNG): convergence of each group of plans (e.g. ``{"aco": [plans over seeds]}``)."""
    fig, axes = new_figure(1, width=6.4, height=4.2)
    draw_convergence(axes[0][0], groups)
    save(fig, path)


def plot_plan(plan, path, *, others=()) -> None:
    """Write ``path`` (PNG): the world with the plan's path, its weighted cost terms and, for iterative
    planners, best/mean cost per iteration. ``others`` are extra plans drawn for comparison."""
    scenario = plan.problem.scenario
    has_history = len(plan.history_best) > 0 or any(len(o.history_best) for o in others)
    fig, axes = new_figure(3 if has_history else 2, width=5.0, height=4.6)
    ax = axes[0][0]
    texts = draw_world(ax, scenario)
    for k, other in enumerate(others):
        draw_route(ax, other.waypoints, {**PLAN, "color": series(k + 1), "ls": "-", "lw": 1.2}, other.planner)
    texts += draw_route(ax, plan.waypoints, {**PLAN, "lw": 1.8},
                        f"{plan.planner} ({plan.length:.1f} m)", markers=True,
                        altitude_tags=5 if scenario.dim == 3 else 0)
    ax.set_title(f"{scenario.name}: {plan.planner} — {plan.status.value}", fontsize=FONT_TITLE)
    legend_below(ax)
    spread_labels(ax, texts)
    ax = axes[0][1]
    if plan.cost is not None:
        vals = [plan.cost.weighted[t] for t in TERMS]
        ax.barh(TERMS, vals, color=PLAN["color"])
        ax.invert_yaxis()
        ax.set_xlabel("weighted normalised cost")
        ax.set_title(f"total {plan.cost.total:.4f}" + (f", penalty {plan.cost.penalty:.3g}" if plan.cost.penalty else ""),
                     fontsize=FONT_TITLE)
        for y, v in enumerate(vals):
            ax.text(v, y, f" {v:.3f}", va="center", fontsize=FONT_SMALL)
        # Room for the value printed after the longest bar: it would cross the frame.
        ax.set_xlim(0.0, 1.15 * max(max(vals), 1e-12))
    if has_history:
        draw_convergence(axes[0][2], {p.planner: [p] for p in (plan, *others) if len(p.history_best)})
    save(fig, path)
