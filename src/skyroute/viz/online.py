"""Figures of an online flight (``skyroute.online.fly``): the global plan, the flown path, each replanned
piece, clearance against time, and an animation (GIF through matplotlib's ``PillowWriter``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.animation import PillowWriter
from matplotlib.patches import Circle as CirclePatch
from matplotlib.patches import Polygon as PolygonPatch

from ..core.geometry import outline_xy
from .world import NO_FLY, OBSTACLE, THREAT, draw_world, new_figure, plt, save

_PIECE_COLOURS = ("tab:orange", "tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:cyan")
_MARKERS = {"detection": ("o", "gold"), "replan_start": ("D", "tab:purple"), "rejoin": ("^", "tab:green"),
            "fault_start": ("v", "tab:red"), "fault_end": ("^", "tab:red"), "collision": ("X", "red"),
            "loiter": ("s", "red")}


def draw_events(ax, scenario, t: float, *, known: set[int] | None = None) -> list:
    """Draw the scenario's events as they are at time ``t`` (s) (moving ones where they are then); events not
    yet appeared are left out. With ``known`` (event indices), unknown ones are drawn dashed and faint."""
    artists = []
    for i, ev in enumerate(scenario.events):
        if t < ev.appear_s:
            continue
        seen = known is None or i in known
        style = {"alpha": 0.7 if seen else 0.25, "ls": "-" if seen else "--", "lw": 1.2}
        if ev.threat is not None:
            th = ev.threat_at(t)
            artists.append(ax.add_patch(CirclePatch(th.position[:2], th.radius, fc=THREAT, ec=THREAT, **style)))
            continue
        colour = OBSTACLE if ev.kind == "obstacle" else NO_FLY
        outline = outline_xy(ev.shape_at(t))
        if outline is not None:
            artists.append(ax.add_patch(PolygonPatch(outline, closed=True, fc=colour, ec="k", hatch="//", **style)))
    return artists


def draw_flight(ax, flight, *, events: bool = True) -> None:
    """The world, the events at the end of the flight, the global trajectory (dashed), the flown path,
    every accepted piece in its own colour, and the flight's event markers (top view, m)."""
    s = flight.scenario
    draw_world(ax, s)
    if events:
        draw_events(ax, s, flight.flight_time_s)
    g = flight.global_path
    if len(g):
        ax.plot(g[:, 0], g[:, 1], "--", color="0.35", lw=1.2, label=f"global ({flight.global_length:.1f} m)")
    for k, r in enumerate(flight.pieces):
        w = r.waypoints
        ax.plot(w[:, 0], w[:, 1], "-", color=_PIECE_COLOURS[k % len(_PIECE_COLOURS)], lw=2.4, alpha=0.8,
                label=f"piece #{r.number} ({r.trigger}, {r.wall_time_s:.2f} s)")
    p = flight.path
    if len(p):
        ax.plot(p[:, 0], p[:, 1], "-", color="tab:blue", lw=1.3, label=f"flown ({flight.length:.1f} m)")
    for e in flight.events:
        if e.kind.value in _MARKERS:
            m, c = _MARKERS[e.kind.value]
            ax.plot(e.position[0], e.position[1], m, color=c, ms=7, mec="k", mew=0.6)


def plot_flight(flight, path) -> None:
    """Write ``path`` (PNG): the global plan, the flown path and each replanned piece over the world."""
    fig, axes = new_figure(1, width=7.0, height=5.6)
    ax = axes[0][0]
    draw_flight(ax, flight)
    ax.set_title(f"{flight.scenario_name}: {flight.strategy} — {flight.status.value}, flown {flight.length:.1f} m, "
                 f"min clearance {flight.min_clearance:.2f} m", fontsize=9)
    ax.legend(loc="best", fontsize=7)
    save(fig, path)


def plot_pieces(flight, path) -> None:
    """Write ``path`` (PNG): one panel per replanned piece, zoomed on it, with the flown path and the
    events as they were when it was planned. Nothing is written when there was no piece."""
    pieces = flight.pieces
    if not pieces:
        return
    fig, axes = new_figure(len(pieces), width=4.6, height=4.2)
    for ax, r in zip(axes[0], pieces, strict=True):
        draw_world(ax, flight.scenario, labels=False)
        draw_events(ax, flight.scenario, r.time_s)
        g, p, w = flight.global_path, flight.path, r.waypoints
        ax.plot(g[:, 0], g[:, 1], "--", color="0.35", lw=1.0)
        ax.plot(p[:, 0], p[:, 1], "-", color="tab:blue", lw=1.0)
        ax.plot(w[:, 0], w[:, 1], ".-", color="tab:orange", lw=1.6, ms=3)
        lo, hi = w.min(axis=0)[:2], w.max(axis=0)[:2]
        pad = 0.25 * float(np.max(hi - lo)) + 1.0
        ax.set_xlim(lo[0] - pad, hi[0] + pad)
        ax.set_ylim(lo[1] - pad, hi[1] + pad)
        ax.set_title(f"piece #{r.number} at t = {r.time_s:.2f} s ({r.trigger}), {r.wall_time_s:.2f} s to plan",
                     fontsize=8)
    save(fig, path)


def plot_clearance(flight, path) -> None:
    """Write ``path`` (PNG): true clearance (m) against time (s), with the margin, detections and replans."""
    fig, axes = new_figure(1, width=7.0, height=3.6)
    ax = axes[0][0]
    c = np.where(np.isfinite(flight.clearance), flight.clearance, np.nan)
    ax.plot(flight.times, c, color="tab:blue", lw=1.3, label=f"clearance (min {flight.min_clearance:.3f} m)")
    ax.axhline(0.0, color="red", lw=1.0)
    ax.axhline(flight.margin_m, color="0.4", ls=":", lw=1.0, label=f"margin {flight.margin_m:.2f} m")
    for e in flight.events:
        if e.kind.value == "detection":
            ax.axvline(e.time_s, color="gold", lw=1.0)
        elif e.kind.value == "replan_start":
            ax.axvline(e.time_s, color="tab:purple", lw=1.0, ls="--")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("true clearance (m)")
    ax.set_title(f"{flight.scenario_name}: {flight.strategy} — {flight.status.value}", fontsize=9)
    ax.legend(loc="best", fontsize=7)
    save(fig, path)


def write_figures(flight, out_dir) -> list[Path]:
    """Write ``flight.png``, ``pieces.png`` (when there are pieces) and ``clearance.png`` in ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = [out / "flight.png", out / "clearance.png"]
    plot_flight(flight, written[0])
    plot_clearance(flight, written[1])
    if flight.pieces:
        written.insert(1, out / "pieces.png")
        plot_pieces(flight, written[1])
    return written


def animate(flight, path, *, fps: int = 10, max_frames: int = 120) -> int:
    """Write ``path`` (GIF): the vehicle flying, events appearing (faint until detected, moving ones where
    they are), pieces drawn once planned. At most ``max_frames`` frames, evenly spaced in flight time.

    Returns the number of frames written.
    """
    if len(flight.path) == 0:
        raise ValueError("the flight has no flown path to animate (status NO_PLAN)")
    s = flight.scenario
    t_end = flight.flight_time_s
    n = int(max(2, min(max_frames, len(flight.path))))
    frame_times = np.linspace(0.0, t_end, n)
    detected = {e.event: e.time_s for e in flight.events if e.kind.value == "detection" and e.event is not None}
    fig, axes = new_figure(1, width=6.4, height=5.2)
    ax = axes[0][0]
    draw_world(ax, s)
    g = flight.global_path
    ax.plot(g[:, 0], g[:, 1], "--", color="0.35", lw=1.0)
    trail, = ax.plot([], [], "-", color="tab:blue", lw=1.4)
    dot, = ax.plot([], [], "o", color="tab:blue", ms=6)
    title = ax.set_title("", fontsize=9)
    dynamic: list = []
    writer = PillowWriter(fps=fps)
    with writer.saving(fig, str(path), dpi=80):
        for t in frame_times:
            for a in dynamic:
                a.remove()
            dynamic = draw_events(ax, s, float(t), known={i for i, td in detected.items() if td <= t})
            for k, r in enumerate(flight.pieces):
                if r.time_s <= t:
                    w = r.waypoints
                    dynamic += ax.plot(w[:, 0], w[:, 1], "-", color=_PIECE_COLOURS[k % len(_PIECE_COLOURS)], lw=2.0,
                                       alpha=0.7)
            upto = int(np.searchsorted(flight.times, t, side="right"))
            p = flight.path[: max(upto, 1)]
            trail.set_data(p[:, 0], p[:, 1])
            dot.set_data([p[-1, 0]], [p[-1, 1]])
            title.set_text(f"{flight.scenario_name}: {flight.strategy}, t = {t:.1f} s")
            writer.grab_frame()
    plt.close(fig)
    return n
