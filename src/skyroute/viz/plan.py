"""Figures of a global plan: world and path, cost breakdown, convergence curves."""

from __future__ import annotations

import numpy as np

from ..core.terms import TERMS
from .world import draw_world, new_figure, save


def plot_plan(plan, path, *, others=()) -> None:
    """Write ``path`` (PNG): the world with the plan's path, its weighted cost terms and, for iterative
    planners, best/mean cost per iteration. ``others`` are extra plans drawn for comparison."""
    scenario = plan.problem.scenario
    has_history = len(plan.history_best) > 0 or any(len(o.history_best) for o in others)
    fig, axes = new_figure(3 if has_history else 2, width=5.2, height=4.8)
    ax = axes[0][0]
    draw_world(ax, scenario)
    for other in others:
        if len(other.waypoints):
            w = other.waypoints
            ax.plot(w[:, 0], w[:, 1], "-", lw=1.2, alpha=0.7, label=other.planner)
    if len(plan.waypoints):
        w = plan.waypoints
        ax.plot(w[:, 0], w[:, 1], "-", color="tab:blue", lw=2, label=f"{plan.planner} ({plan.length:.1f} m)")
        ax.plot(w[:, 0], w[:, 1], ".", color="tab:blue", ms=3)
    ax.set_title(f"{scenario.name}: {plan.planner} — {plan.status.value}")
    ax.legend(loc="best", fontsize=7)
    ax = axes[0][1]
    if plan.cost is not None:
        vals = [plan.cost.weighted[t] for t in TERMS]
        ax.barh(TERMS, vals, color="tab:blue")
        ax.invert_yaxis()
        ax.set_xlabel("weighted normalised cost")
        ax.set_title(f"total {plan.cost.total:.4f}" + (f", penalty {plan.cost.penalty:.3g}" if plan.cost.penalty else ""))
    if has_history:
        ax = axes[0][2]
        for p in (plan, *others):
            if len(p.history_best):
                it = np.arange(1, len(p.history_best) + 1)
                line, = ax.plot(it, p.history_best, label=f"{p.planner} best")
                ax.plot(it, p.history_mean, ls="--", color=line.get_color(), alpha=0.6, label=f"{p.planner} mean")
        ax.set_xlabel("iteration")
        ax.set_yscale("log")  # penalties of early, violating ants sit orders of magnitude above the final cost
        ax.set_ylabel("objective (total + penalty)")
        ax.set_title("convergence")
        ax.legend(fontsize=7)
    save(fig, path)
