"""Figures of an online flight (``skyroute.online.fly``): the global plan, the flown path, each replanned
piece, clearance against time, and an animation (GIF through matplotlib's ``PillowWriter``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.animation import PillowWriter
from matplotlib.patches import Circle as CirclePatch
from matplotlib.patches import Polygon as PolygonPatch

from ..core.outline import outline_xy
from .style import (
    FLOWN,
    FONT_SMALL,
    FONT_TITLE,
    GLOBAL,
    TRACK,
    composite,
    legend,
    legend_below,
    series,
)
from .world import (
    NO_FLY,
    OBSTACLE,
    THREAT,
    draw_event_markers,
    draw_world,
    new_figure,
    plt,
    save,
    spread_labels,
)

_PIECE_COLOURS = tuple(series(k) for k in (1, 3, 2, 5, 4, 6))
_MARKERS = {"detection": ("o", "#F0E442"), "replan_start": ("D", "#CC79A7"), "rejoin": ("^", "#009E73"),
            "fault_start": ("v", "#D55E00"), "fault_end": ("^", "#D55E00"), "collision": ("X", "#c0392b"),
            "loiter": ("s", "#c0392b")}
_EVENT_NAMES = {"detection": "detection", "replan_start": "replan starts", "rejoin": "rejoin", "fault_start": "sensor fault starts",
                "fault_end": "sensor fault ends", "collision": "collision", "loiter": "loiter"}


def _centre(obj) -> np.ndarray | None:
    for attr in ("position", "center", "base"):
        c = getattr(obj, attr, None)
        if c is not None:
            return np.asarray(c, float)[:2]
    return None


def draw_tracks(ax, scenario, t_end: float, *, marks: int = 4, upto: float | None = None) -> list:
    """Each moving event's track from t = 0 to ``t_end`` (s): a dotted line of its centre, ghost outlines
    with time marks at ``marks`` evenly spaced times, and (with ``upto``) only the part flown by then."""
    artists = []
    stop = t_end if upto is None else min(upto, t_end)
    for ev in scenario.events:
        if ev.velocity is None:
            continue
        obj_at = ev.threat_at if ev.threat is not None else ev.shape_at
        ts = np.linspace(0.0, stop, 32)
        c = np.array([_centre(obj_at(float(t))) for t in ts])
        artists += ax.plot(c[:, 0], c[:, 1], zorder=3, **TRACK)
        for tm in np.linspace(0.0, t_end, marks + 1):
            if tm > stop + 1e-9:
                break
            obj = obj_at(float(tm))
            if ev.threat is None:
                outline = outline_xy(obj)
                artists.append(ax.add_patch(PolygonPatch(outline, closed=True, fill=False, ec=TRACK["color"],
                                                         ls=":", lw=0.8, alpha=0.8, zorder=3)))
            p = _centre(obj)
            artists.append(ax.annotate(f"t={tm:.0f}s", p, xytext=(-14, 0), textcoords="offset points", ha="right",
                                       va="center", fontsize=6, color=TRACK["color"], zorder=6))
    return artists


def draw_events(ax, scenario, t: float, *, known: set[int] | None = None, at: dict[int, float] | None = None,
                labels: bool = False) -> list:
    """Draw the scenario's events as they are at time ``t`` (s) (moving ones where they are then); events not
    yet appeared are left out. With ``known`` (event indices), unknown ones are drawn dashed and faint;
    ``at`` maps event indices to their own time (s) instead of ``t``; with ``labels`` each is named in the legend
    (pop-up obstacle, no-fly zone or threat and the time it appears)."""
    artists = []
    for i, ev in enumerate(scenario.events):
        t_ev = t
        t = (at or {}).get(i, t_ev)
        if t < ev.appear_s:
            t = t_ev
            continue
        seen = known is None or i in known
        style = {"alpha": 0.7 if seen else 0.25, "ls": "-" if seen else "--", "lw": 1.2}
        what = "threat" if ev.threat is not None else ("obstacle" if ev.kind == "obstacle" else "no-fly zone")
        moving = " moving" if ev.velocity is not None else ""
        name = f"pop-up{moving} {what} (from t = {ev.appear_s:g} s)" if labels else None
        if ev.threat is not None:
            # Hatched like every event, and as translucent as the threats known before take-off.
            th = ev.threat_at(t)
            artists.append(ax.add_patch(CirclePatch(th.position[:2], th.radius, fc=composite(THREAT, 0.35), ec=THREAT,
                                                    hatch="//", label=name, **{**style, "alpha": 0.8 if seen else 0.3})))
            t = t_ev
            continue
        colour = OBSTACLE if ev.kind == "obstacle" else NO_FLY
        outline = outline_xy(ev.shape_at(t))
        if outline is not None:
            artists.append(ax.add_patch(PolygonPatch(outline, closed=True, fc=colour, ec="k", hatch="//", label=name,
                                                     **style)))
        t = t_ev
    return artists


def include(ax, artists, margin: float = 0.02) -> None:
    """Widen ``ax``'s limits to the lines and polygons among ``artists`` (data units), ``margin`` of the span
    beyond them: a moving obstacle's ghosts leave the world (a flight at the world's edge meets them there)."""
    pts = [np.asarray(a.get_xy(), float) for a in artists if isinstance(a, PolygonPatch)]
    pts += [np.asarray(a.get_xydata(), float) for a in artists if hasattr(a, "get_xydata")]
    pts = [p for p in pts if p.ndim == 2 and len(p)]
    if not pts:
        return
    xy = np.vstack(pts)
    for k, (get, put) in enumerate(((ax.get_xlim, ax.set_xlim), (ax.get_ylim, ax.set_ylim))):
        lo, hi = get()
        pad = margin * (hi - lo)
        a, b = float(xy[:, k].min()), float(xy[:, k].max())
        put(min(lo, a - pad) if a < lo else lo, max(hi, b + pad) if b > hi else hi)


def closest_approach(flight, event) -> tuple[float, float]:
    """``(time (s), distance (m))`` at which the flown path came closest to a moving event's centre."""
    p = _flown(flight)[:, :2]
    obj_at = event.threat_at if event.threat is not None else event.shape_at
    c = np.array([_centre(obj_at(float(t))) for t in flight.times])
    d = np.linalg.norm(p - c, axis=1)
    k = int(np.argmin(d))
    return float(flight.times[k]), float(d[k])


def draw_flight(ax, flight, *, events: bool = True) -> None:
    """The world, the events at the end of the flight, the global trajectory (dashed), the flown path,
    every accepted piece in its own colour, and the flight's event markers (top view, m)."""
    s = flight.scenario
    texts = draw_world(ax, s)
    if events:
        # A moving obstacle is drawn where it was when the vehicle came closest, not where it ended up:
        # at its final place the route would seem to pass through it.
        moving = {i: closest_approach(flight, ev) for i, ev in enumerate(s.events)
                  if ev.velocity is not None and len(flight.times)}
        draw_events(ax, s, flight.flight_time_s, at={i: tm for i, (tm, _) in moving.items()}, labels=True)
        from matplotlib.text import Annotation

        # Time marks join the labels spread apart at the end: the track's and the vehicle's may meet.
        tracks = draw_tracks(ax, s, flight.flight_time_s)
        include(ax, tracks)
        texts += [a for a in tracks if isinstance(a, Annotation)]
        if moving:
            texts += _vehicle_marks(ax, flight)
        for i, (tm, _) in moving.items():
            c = _centre(s.events[i].threat_at(tm) if s.events[i].threat is not None else s.events[i].shape_at(tm))
            ax.annotate(f"here at t={tm:.1f}s (closest)", c, xytext=(12, 0), textcoords="offset points", ha="left",
                        va="center", fontsize=6, color=TRACK["color"], zorder=6,
                        bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.8})
    g = flight.global_path
    if len(g):
        ax.plot(g[:, 0], g[:, 1], label=f"global ({flight.global_length:.1f} m)", zorder=4, **GLOBAL)
    for k, r in enumerate(flight.pieces):
        w = r.waypoints
        # A wide translucent band under the flown line: where the vehicle flew a piece the line stays blue and
        # the band keeps the piece's own colour (a thin line over an opaque one mixed into a third colour).
        ax.plot(w[:, 0], w[:, 1], "-", color=_PIECE_COLOURS[k % len(_PIECE_COLOURS)], lw=6.0, alpha=0.45, zorder=4,
                solid_capstyle="round", label=f"piece #{r.number} ({r.trigger}, {r.wall_time_s:.2f} s)")
    p = _flown(flight)
    if len(p):
        ax.plot(p[:, 0], p[:, 1], label=f"flown ({flight.length:.1f} m)", zorder=4.5, **FLOWN)
    _event_markers(ax, flight)
    return texts


def _event_markers(ax, flight, size: float = 7.0) -> None:
    # Events often share a place (a detection starts the replan there; the rejoin is at the goal): the later
    # marker moves aside on a leader, or the first one hides under it.
    events = [(e.position, *_MARKERS[e.kind.value], _EVENT_NAMES[e.kind.value])
              for e in flight.events if e.kind.value in _MARKERS]
    draw_event_markers(ax, flight.scenario, events, size, mec="k", mew=0.6)


def _vehicle_marks(ax, flight, marks: int = 4) -> list:
    # The vehicle at the times marked on the moving tracks: a reader pairs "t=7s" on the track with the
    # vehicle's own "7s" and sees how far apart they were.
    p = _flown(flight)
    times = np.asarray(flight.times, float)
    if len(p) < 2 or len(times) != len(p):
        return []
    notes = []
    for tm in np.linspace(0.0, flight.flight_time_s, marks + 1)[1:-1]:
        xy = np.array([np.interp(tm, times, p[:, k]) for k in (0, 1)])
        ax.plot(*xy, "o", ms=3.5, color="white", mec=FLOWN["color"], mew=1.0, zorder=5, gid="anchor")
        notes.append(ax.annotate(f"{tm:.0f}s", xy, xytext=(3, -3), textcoords="offset points", ha="left", va="top",
                                 fontsize=FONT_SMALL - 1, color=FLOWN["color"], zorder=6))
    return notes


def _flown(flight) -> np.ndarray:
    p = getattr(flight, "waypoints", None)
    return np.asarray(flight.path if p is None else p, float)


def plot_flight(flight, path) -> None:
    """Write ``path`` (PNG): the global plan, the flown path and each replanned piece over the world."""
    s = flight.scenario
    span = s.bounds.hi[:2] - s.bounds.lo[:2]
    fig, axes = new_figure(1, width=7.0, height=max(2.6, 7.0 * float(span[1] / span[0]) + 0.9))
    ax = axes[0][0]
    texts = draw_flight(ax, flight)
    ax.set_title(f"{flight.scenario_name}: {flight.strategy} — {flight.status.value}, flown {flight.length:.1f} m, "
                 f"min clearance {flight.min_clearance:.2f} m", fontsize=FONT_TITLE)
    # The world is often wide and low: the legend goes below it instead of over the route.
    legend_below(ax)
    spread_labels(ax, texts)
    save(fig, path)


def plot_pieces(flight, path) -> None:
    """Write ``path`` (PNG): one panel per replanned piece, zoomed on it, with the flown path and the
    events as they were when it was planned. Nothing is written when there was no piece."""
    pieces = flight.pieces
    if not pieces:
        return
    ncols = min(3, len(pieces))
    nrows = -(-len(pieces) // ncols)
    fig, axes = new_figure(ncols, width=4.2, height=4.0, nrows=nrows)
    flat = [a for row in axes for a in row]
    for k, (ax, r) in enumerate(zip(flat, pieces, strict=False)):
        draw_world(ax, flight.scenario, labels=False)
        draw_events(ax, flight.scenario, r.time_s)
        draw_tracks(ax, flight.scenario, flight.flight_time_s, upto=r.time_s)
        g, p, w = flight.global_path, _flown(flight), r.waypoints
        ax.plot(g[:, 0], g[:, 1], **{**GLOBAL, "lw": 1.0})
        ax.plot(p[:, 0], p[:, 1], **{**FLOWN, "lw": 1.0})
        ax.plot(w[:, 0], w[:, 1], ".-", color=_PIECE_COLOURS[k % len(_PIECE_COLOURS)], lw=1.6, ms=3)
        # Zoom on the piece with the same margin both ways, keeping the world's aspect (no crop of the piece).
        lo, hi = w.min(axis=0)[:2], w.max(axis=0)[:2]
        half = 0.5 * float(np.max(hi - lo)) * 1.35 + 1.0
        mid = 0.5 * (lo + hi)
        ax.set_xlim(mid[0] - half, mid[0] + half)
        ax.set_ylim(mid[1] - half, mid[1] + half)
        for ln in ax.get_lines():  # start and goal are drawn unclipped for the full map; not out of a zoom
            ln.set_clip_on(True)
        ax.set_title(f"piece #{r.number} at t = {r.time_s:.2f} s ({r.trigger})\n{r.wall_time_s:.2f} s to plan",
                     fontsize=8)
    for ax in flat[len(pieces):]:
        ax.set_visible(False)
    save(fig, path)


def plot_clearance(flight, path) -> None:
    """Write ``path`` (PNG): true clearance (m) against time (s), with the margin, detections and replans."""
    fig, axes = new_figure(1, width=7.0, height=3.6)
    ax = axes[0][0]
    c = np.where(np.isfinite(flight.clearance), flight.clearance, np.nan)
    ax.plot(flight.times, c, color=FLOWN["color"], lw=1.3, label=f"clearance (min {flight.min_clearance:.3f} m)")
    ax.axhline(0.0, color="#c0392b", lw=1.0, label="contact")
    ax.axhline(flight.margin_m, color="0.4", ls=":", lw=1.0, label=f"margin {flight.margin_m:.2f} m")
    seen: set[str] = set()
    for e in flight.events:
        if e.kind.value == "detection":
            ax.axvline(e.time_s, color="#E69F00", lw=1.0, label="detection" if "detection" not in seen else None)
            seen.add("detection")
        elif e.kind.value == "replan_start":
            ax.axvline(e.time_s, color="#CC79A7", lw=1.0, ls="--", label="replan" if "replan" not in seen else None)
            seen.add("replan")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("true clearance (m)")
    ax.set_title(f"{flight.scenario_name}: {flight.strategy} — {flight.status.value}", fontsize=FONT_TITLE)
    # Beside the axes: inside, "best" still covered the curve's minimum, the one value a reader looks for.
    legend(ax, loc="upper left", bbox_to_anchor=(1.01, 1.0))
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


def animate(flight, path, *, fps: int = 10, max_frames: int = 120, dpi: int = 120) -> int:
    """Write ``path`` (GIF): the vehicle flying, events appearing (faint until detected, moving ones where
    they are), pieces drawn once planned. At most ``max_frames`` frames, evenly spaced in flight time.

    Returns the number of frames written.
    """
    flown = _flown(flight)
    if len(flown) == 0:
        raise ValueError("the flight has no flown path to animate (status NO_PLAN)")
    s = flight.scenario
    t_end = flight.flight_time_s
    n = int(max(2, min(max_frames, len(flown))))
    frame_times = np.linspace(0.0, t_end, n)
    detected = {e.event: e.time_s for e in flight.events if e.kind.value == "detection" and e.event is not None}
    span = s.bounds.hi[:2] - s.bounds.lo[:2]
    fig, axes = new_figure(1, width=7.2, height=max(3.0, 7.2 * float(span[1] / span[0]) + 0.6))
    ax = axes[0][0]
    draw_world(ax, s)
    ghosts = draw_tracks(ax, s, t_end)  # the whole tracks once, for the limits: every frame then fits
    include(ax, ghosts)
    for a in ghosts:
        a.remove()
    g = flight.global_path
    ax.plot(g[:, 0], g[:, 1], **{**GLOBAL, "lw": 1.0})
    trail, = ax.plot([], [], zorder=4.5, **FLOWN)
    dot, = ax.plot([], [], "o", color=FLOWN["color"], ms=6, mec="k", mew=0.6, zorder=6)
    title = ax.set_title("", fontsize=FONT_TITLE)
    dynamic: list = []
    writer = PillowWriter(fps=fps)
    with writer.saving(fig, str(path), dpi=dpi):
        for t in frame_times:
            for a in dynamic:
                a.remove()
            dynamic = draw_events(ax, s, float(t), known={i for i, td in detected.items() if td <= t})
            dynamic += draw_tracks(ax, s, t_end, upto=float(t))
            for k, r in enumerate(flight.pieces):
                if r.time_s <= t:
                    w = r.waypoints
                    # The band of the still figure under the flown line: a thin piece over the trail mixed into olive.
                    dynamic += ax.plot(w[:, 0], w[:, 1], "-", color=_PIECE_COLOURS[k % len(_PIECE_COLOURS)], lw=6.0,
                                       alpha=0.45, zorder=4, solid_capstyle="round")
            upto = int(np.searchsorted(flight.times, t, side="right"))
            p = flown[: max(upto, 1)]
            trail.set_data(p[:, 0], p[:, 1])
            dot.set_data([p[-1, 0]], [p[-1, 1]])
            title.set_text(f"{flight.scenario_name}: {flight.strategy}, t = {t:.1f} s")
            writer.grab_frame()
    plt.close(fig)
    return n
