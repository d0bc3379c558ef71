"""Figures of local-planner simulations (Paper B Figs. 3-7): the flown path over the world, and the
repulsion and distance to an obstacle against time."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from .world import draw_world, new_figure, save

_MODE_COLOURS = {"APF": "tab:blue", "BUG2": "tab:orange"}
_PLAIN = ("tab:green", "tab:purple", "tab:brown", "tab:gray", "tab:cyan")  # comparison paths
_EVENT_MARKERS = {"hit": ("x", "k"), "leave": ("+", "k"), "switch": ("D", "tab:purple"),
                  "fault_start": ("v", "tab:red"), "fault_end": ("^", "tab:red")}


def draw_simulation(ax, scenario, sim, *, label: str | None = None, colour: str | None = None,
                    by_mode: bool = True, influence: float | None = None) -> None:
    """Draw ``sim``'s path on ``ax`` (top view, m): by mode (APF blue, Bug2 orange) unless ``colour``
    is given, with events, the target's track when it moves and, with ``influence``, that radius (m)
    around each obstacle's outline."""
    p = sim.path
    if len(p) == 0:
        return
    if by_mode and colour is None:
        modes = np.asarray(sim.modes)
        # One polyline per run of equal modes; each shares its first point with the previous run.
        starts = np.flatnonzero(np.r_[True, modes[1:] != modes[:-1]])
        ends = np.r_[starts[1:], len(p) - 1]
        seen = set()
        for a, b in zip(starts, ends, strict=True):
            m = str(modes[a])
            tag = None if m in seen else f"{label + ' ' if label else ''}{m}"
            seen.add(m)
            ax.plot(p[a : b + 1, 0], p[a : b + 1, 1], "-", lw=1.8, color=_MODE_COLOURS.get(m, "k"), label=tag)
    else:
        ax.plot(p[:, 0], p[:, 1], "-", lw=1.6, color=colour, label=f"{label or sim.planner} ({sim.length:.1f} m)")
    for e in sim.events:
        if e.kind.value in _EVENT_MARKERS:
            marker, c = _EVENT_MARKERS[e.kind.value]
            ax.plot(e.position[0], e.position[1], marker, color=c, ms=6, mew=1.5)
    if np.ptp(sim.targets[:, :2], axis=0).max(initial=0.0) > 1e-9:
        ax.plot(sim.targets[:, 0], sim.targets[:, 1], ":", color="tab:red", lw=1.2, label="target track")
    if influence is not None:
        from matplotlib.patches import Circle

        for shape in scenario.obstacles:
            if shape.type in ("circle", "sphere", "cylinder"):
                ax.add_patch(Circle(shape.center[:2], shape.radius + influence, fill=False, ls="--", lw=0.7, ec="0.5"))


def plot_simulation(scenario, sim, path, *, others: Mapping[str, object] | None = None,
                    influence: float | None = None) -> None:
    """Write ``path`` (PNG): the world and ``sim``'s path by mode (Paper B Figs. 3, 4 and 6).

    ``others`` maps labels to further simulations drawn in plain colours for comparison.
    """
    fig, axes = new_figure(1, width=6.4, height=5.6)
    ax = axes[0][0]
    draw_world(ax, scenario)
    for k, (name, other) in enumerate((others or {}).items()):
        draw_simulation(ax, scenario, other, label=name, colour=_PLAIN[k % len(_PLAIN)], by_mode=False)
    draw_simulation(ax, scenario, sim, influence=influence)
    ax.set_title(f"{scenario.name}: {sim.planner} — {sim.status.value}, {sim.length:.1f} m, "
                 f"min clearance {sim.min_clearance:.2f} m", fontsize=9)
    ax.legend(loc="best", fontsize=7)
    save(fig, path)


def plot_paths(scenario, sims: Mapping[str, object], path) -> None:
    """Write ``path`` (PNG): several simulations on one world (Paper B Fig. 3, APF vs Bug2 vs improved)."""
    fig, axes = new_figure(1, width=6.4, height=5.6)
    ax = axes[0][0]
    draw_world(ax, scenario)
    for k, (name, sim) in enumerate(sims.items()):
        draw_simulation(ax, scenario, sim, label=f"{name} {sim.status.value}", colour=_PLAIN[k % len(_PLAIN)], by_mode=False)
    ax.set_title(scenario.name, fontsize=9)
    ax.legend(loc="best", fontsize=7)
    save(fig, path)


def draw_repulsion_distance(axes, sim, *, body: int | None = None, rho: float | None = None,
                            rho_b: float | None = None, label: str | None = None) -> None:
    """On two axes: repulsion magnitude, and clearance (m) to body ``body`` (a column of
    ``sim.distances``; None: the nearest body) against time (s), fault intervals shaded, with the
    influence radius ``rho`` and the expanded radius ``rho_b`` as horizontal lines."""
    ax_rep, ax_dist = axes
    t = sim.times
    dist = sim.clearance if body is None else sim.distances[:, body]
    what = "nearest body" if body is None else sim.labels[body]
    line, = ax_rep.plot(t, sim.repulsion, lw=1.4, label=label)
    ax_dist.plot(t, dist, lw=1.4, color=line.get_color(), label=f"{label + ': ' if label else ''}min {np.min(dist):.3f} m")
    for ax in axes:
        _shade_faults(ax, t, sim.fault)
    for value, name, style in ((rho, "rho", "--"), (rho_b, "rho_B", ":")):
        if value is not None:
            ax_dist.axhline(value, color="0.4", ls=style, lw=1.0)
            ax_dist.text(t[0] if len(t) else 0.0, value, f" {name} = {value:g} m", fontsize=7, va="bottom", color="0.3")
    # The fault rule's floor on d - l makes the repulsion jump by orders of magnitude: log above 1.
    ax_rep.set_yscale("symlog", linthresh=1.0)
    ax_rep.set_ylabel("repulsion |F_rep|")
    ax_dist.set_ylabel(f"clearance to {what} (m)")
    ax_dist.set_xlabel("time (s)")


def plot_repulsion_distance(sim, path, *, body: int | None = None, rho: float | None = None,
                            rho_b: float | None = None, others: Mapping[str, object] | None = None) -> None:
    """Write ``path`` (PNG): repulsion and distance to ``body`` against time (Paper B Figs. 5 and 7).

    ``others`` maps labels to simulations overlaid for comparison (e.g. without the fault rule).
    """
    fig, axes = new_figure(1, width=6.4, height=5.6)
    fig.clf()
    ax_rep, ax_dist = fig.subplots(2, 1, sharex=True)
    draw_repulsion_distance((ax_rep, ax_dist), sim, body=body, rho=rho, rho_b=rho_b, label=sim.planner)
    for name, other in (others or {}).items():
        draw_repulsion_distance((ax_rep, ax_dist), other, body=body, label=name)
    ax_rep.set_title(f"{sim.scenario_name}: {sim.planner} — {sim.status.value}", fontsize=9)
    ax_dist.legend(loc="best", fontsize=7)
    if others:
        ax_rep.legend(loc="best", fontsize=7)
    save(fig, path)


def _shade_faults(ax, t: np.ndarray, fault: np.ndarray) -> None:
    if not np.any(fault):
        return
    edges = np.flatnonzero(np.diff(np.r_[0, fault.astype(int), 0]))
    for a, b in zip(edges[::2], edges[1::2], strict=True):
        ax.axvspan(t[a], t[min(b, len(t) - 1)], color="tab:red", alpha=0.08, lw=0)
