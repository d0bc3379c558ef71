"""Figures of local-planner simulations (Paper B Figs. 3-7): the flown path over the world, and the
repulsion and distance to an obstacle against time."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from .style import FONT_SMALL, FONT_TITLE, LIMIT, MODES, TRACK, legend, legend_below, series
from .world import draw_event_markers, draw_world, new_figure, save, spread_labels

_EVENT_MARKERS = {"hit": ("x", "k"), "leave": ("+", "k"), "switch": ("D", "#CC79A7"),
                  "fault_start": ("v", "#D55E00"), "fault_end": ("^", "#D55E00")}
EVENT_NAMES = {"hit": "hit point", "leave": "leave point", "switch": "mode switch", "fault_start": "sensor fault starts",
               "fault_end": "sensor fault ends"}


def flown_path(sim) -> np.ndarray:
    """The positions a simulation flew (m): ``waypoints`` on unified results, ``path`` on older ones."""
    p = getattr(sim, "waypoints", None)
    return np.asarray(sim.path if p is None else p, float)


def run_label(sim) -> str:
    """A legend name that says what differs between runs: the planner and, with faults, the fault rule."""
    sensor = getattr(sim, "sensor", None) or {}
    if not sensor.get("faults"):
        return sim.planner
    rule = sensor.get("dead_reckoning")
    return f"{sim.planner}, {'expanded-range rule' if rule else 'without rule'}"


def draw_simulation(ax, scenario, sim, *, label: str | None = None, colour: str | None = None,
                    by_mode: bool = True, influence: float | None = None) -> None:
    """Draw ``sim``'s path on ``ax`` (top view, m): by mode (APF blue, Bug2 orange) unless ``colour``
    is given, with events, the target's track when it moves and, with ``influence``, that radius (m)
    around each obstacle's outline."""
    p = flown_path(sim)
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
            ax.plot(p[a : b + 1, 0], p[a : b + 1, 1], "-", lw=1.8, color=MODES.get(m, "k"), label=tag, zorder=4)
    else:
        ax.plot(p[:, 0], p[:, 1], "-", lw=1.6, color=colour, label=f"{label or sim.planner} ({sim.length:.1f} m)", zorder=4)
    _event_markers(ax, scenario, sim)
    if np.ptp(sim.targets[:, :2], axis=0).max(initial=0.0) > 1e-9:
        ax.plot(sim.targets[:, 0], sim.targets[:, 1], label="target track", zorder=3, **TRACK)
        _time_marks(ax, sim.times, sim.targets)
    if influence is not None:
        from matplotlib.patches import Circle

        for shape in scenario.obstacles:
            if shape.type in ("circle", "sphere", "cylinder"):
                ax.add_patch(Circle(shape.center[:2], shape.radius + influence, fill=False, ls="--", lw=0.7, ec="0.5"))


def _event_markers(ax, scenario, sim, size: float = 6.0) -> None:
    # A hit and the switch it causes share a place, and so do a leave and the goal: the later marker moves
    # aside on a leader rather than hiding under the first. Each kind once in the legend: a reader is not
    # left to guess what a diamond means.
    events = [(e.position, *_EVENT_MARKERS[e.kind.value], EVENT_NAMES[e.kind.value])
              for e in sim.events if e.kind.value in _EVENT_MARKERS]
    draw_event_markers(ax, scenario, events, size, mew=1.5)


def plot_simulation(scenario, sim, path, *, others: Mapping[str, object] | None = None,
                    influence: float | None = None) -> None:
    """Write ``path`` (PNG): the world and ``sim``'s path by mode (Paper B Figs. 3, 4 and 6).

    ``others`` maps labels to further simulations drawn in plain colours for comparison.
    """
    fig, axes = new_figure(1, width=6.4, height=5.6)
    ax = axes[0][0]
    texts = draw_world(ax, scenario)
    for k, (name, other) in enumerate((others or {}).items()):
        draw_simulation(ax, scenario, other, label=name, colour=series(k + 2), by_mode=False)
    draw_simulation(ax, scenario, sim, influence=influence)
    ax.set_title(f"{scenario.name}: {sim.planner} — {sim.status.value}, {sim.length:.1f} m, "
                 f"min clearance {sim.min_clearance:.2f} m", fontsize=FONT_TITLE)
    legend_below(ax)
    spread_labels(ax, texts)
    save(fig, path)


def plot_paths(scenario, sims: Mapping[str, object], path) -> None:
    """Write ``path`` (PNG): several simulations on one world (Paper B Fig. 3, APF vs Bug2 vs improved)."""
    fig, axes = new_figure(1, width=6.4, height=5.6)
    ax = axes[0][0]
    texts = draw_world(ax, scenario)
    for k, (name, sim) in enumerate(sims.items()):
        draw_simulation(ax, scenario, sim, label=f"{name} {sim.status.value}", colour=series(k + 2), by_mode=False)
    ax.set_title(scenario.name, fontsize=FONT_TITLE)
    legend_below(ax)
    spread_labels(ax, texts)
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
    # rho's note at the left end, rho_B's at the right: two close radii never print over each other.
    for value, name, style, x, ha in ((rho, "rho", "--", 0, "left"), (rho_b, "rho_B", ":", -1, "right")):
        if value is not None and len(t):
            ax_dist.axhline(value, color="0.35", ls=style, lw=1.0)
            ax_dist.annotate(f"{name} = {value:g} m", (t[x], value), xytext=(0, 2), textcoords="offset points",
                             fontsize=FONT_SMALL, va="bottom", ha=ha, color="0.2")
    # The fault rule's floor on d - l makes the repulsion jump by orders of magnitude: log above 1.
    ax_rep.set_yscale("symlog", linthresh=1.0)
    ax_rep.set_ylabel("repulsion |F_rep|")
    ax_dist.set_ylabel(f"clearance to {what} (m)")
    ax_dist.set_xlabel("time (s)")


def cap_spikes(ax, t: np.ndarray, values: np.ndarray, factor: float = 20.0) -> float | None:
    """Cap ``ax``'s y range when a few samples of ``values`` sit ``factor`` times above the 95th percentile,
    and mark the capped peak with its value; returns the peak, or None when nothing was capped."""
    v = np.asarray(values, float)
    pos = v[np.isfinite(v) & (v > 0)]
    if pos.size < 10:
        return None
    typical = float(np.percentile(pos, 95))
    peak = float(pos.max())
    if peak <= factor * max(typical, 1e-12):
        return None
    top = factor * typical
    ax.set_ylim(top=top)
    k = int(np.nanargmax(v))
    ax.annotate(f"peak {peak:.3g} at t = {t[k]:.1f} s (off scale)", (t[k], top), xytext=(6, -10),
                textcoords="offset points", fontsize=FONT_SMALL, color=LIMIT["color"], va="top",
                arrowprops={"arrowstyle": "-|>", "color": LIMIT["color"], "lw": 0.8})
    return peak


def _time_marks(ax, times: np.ndarray, track: np.ndarray, marks: int = 4) -> None:
    # Where a moving thing was at a few times, so a reader can match it with the vehicle's position.
    if len(times) < 2:
        return
    for tm in np.linspace(times[0], times[-1], marks + 1)[1:]:
        k = int(np.searchsorted(times, tm, side="left").clip(0, len(times) - 1))
        ax.plot(*track[k, :2], "o", ms=3, color=TRACK["color"], zorder=5)
        ax.annotate(f"t={times[k]:.0f}s", track[k, :2], xytext=(3, 3), textcoords="offset points",
                    fontsize=6, color=TRACK["color"], zorder=5)


def plot_repulsion_distance(sim, path, *, body: int | None = None, rho: float | None = None,
                            rho_b: float | None = None, others: Mapping[str, object] | None = None,
                            label: str | None = None) -> None:
    """Write ``path`` (PNG): repulsion and distance to ``body`` against time (Paper B Figs. 5 and 7).

    ``others`` maps labels to simulations overlaid for comparison (e.g. without the fault rule).
    """
    fig, axes = new_figure(1, width=6.4, height=2.8, nrows=2)
    ax_rep, ax_dist = axes[0][0], axes[1][0]
    ax_rep.sharex(ax_dist)
    ax_rep.tick_params(labelbottom=False)  # one time axis, under the lower panel
    draw_repulsion_distance((ax_rep, ax_dist), sim, body=body, rho=rho, rho_b=rho_b, label=label or run_label(sim))
    for name, other in (others or {}).items():
        draw_repulsion_distance((ax_rep, ax_dist), other, body=body, label=name)
    cap_spikes(ax_rep, sim.times, np.concatenate([sim.repulsion] + [o.repulsion for o in (others or {}).values()]))
    ax_rep.set_title(f"{sim.scenario_name}: {sim.planner} — {sim.status.value}", fontsize=FONT_TITLE)
    legend(ax_dist)
    if others:
        legend(ax_rep)
    save(fig, path)


def _shade_faults(ax, t: np.ndarray, fault: np.ndarray) -> None:
    if not np.any(fault):
        return
    edges = np.flatnonzero(np.diff(np.r_[0, fault.astype(int), 0]))
    for a, b in zip(edges[::2], edges[1::2], strict=True):
        ax.axvspan(t[a], t[min(b, len(t) - 1)], color="#D55E00", alpha=0.10, lw=0, label="sensor fault" if a == edges[0] else None)
