"""Interactive 3D view of a world and its routes (plotly), written as one self-contained HTML file.

Terrain as a surface, every obstacle as a solid, no-fly zones and threat ranges as translucent
volumes, the plan dashed and the trajectory solid, moving obstacles along their tracks with time marks.
Colours are those of :mod:`.style`. Each shape is its own trace, named by its label, so the legend
toggles it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..core.fcl_shapes import circle_polygon, extrude_polygon
from .ground import ground_grid
from .style import (
    GOAL,
    NO_FLY,
    OBSTACLE,
    PLAN,
    START,
    TERRAIN_3D,
    TERRAIN_3D_CONTOUR,
    THREAT,
    TRACK,
    TRAJECTORY,
)

_RING = 48  # facets of a round solid's circle: smooth on screen, small in the file


def _grid_mesh(xyz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    # A (nu, nv, 3) parametric grid closed in v: two triangles per cell.
    nu, nv, _ = xyz.shape
    idx = np.arange(nu * nv).reshape(nu, nv)
    a, b = idx[:-1, :], idx[1:, :]
    c, d = np.roll(a, -1, axis=1), np.roll(b, -1, axis=1)
    tris = np.concatenate([np.stack([a, b, d], -1).reshape(-1, 3), np.stack([a, d, c], -1).reshape(-1, 3)])
    return xyz.reshape(-1, 3), tris


def _ellipsoid(center, radii, z_floor: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    lat = np.linspace(-np.pi / 2, np.pi / 2, _RING // 2 + 1)
    if z_floor is not None:  # a dome: the part above the ground only
        lat = lat[lat >= -1e-9]
    lon = np.linspace(0, 2 * np.pi, _RING, endpoint=False)
    la, lo = np.meshgrid(lat, lon, indexing="ij")
    unit = np.stack([np.cos(la) * np.cos(lo), np.cos(la) * np.sin(lo), np.sin(la)], -1)
    return _grid_mesh(np.asarray(center, float) + unit * np.asarray(radii, float))


def _cone(base, radius: float, height: float) -> tuple[np.ndarray, np.ndarray]:
    b = np.asarray(base, float)
    flat = circle_polygon(b[:2], radius, inscribed=True)[::2]
    ring = np.column_stack([flat, np.full(len(flat), b[2])])
    n = len(ring)
    verts = np.vstack([ring, [b[0], b[1], b[2] + height], b])
    tris = [[i, (i + 1) % n, n] for i in range(n)] + [[(i + 1) % n, i, n + 1] for i in range(n)]
    return verts, np.asarray(tris)


def _ring_mesh(center, r_in: float, r_out: float, z0: float, z1: float) -> tuple[np.ndarray, np.ndarray]:
    t = np.linspace(0, 2 * np.pi, _RING, endpoint=False)
    c = np.asarray(center, float)
    rings = [c + r * np.column_stack([np.cos(t), np.sin(t)]) for r in (r_out, r_in)]
    verts = np.vstack([np.column_stack([r, np.full(_RING, z)]) for z in (z0, z1) for r in rings])
    m = _RING
    tris = []
    for i in range(m):
        j = (i + 1) % m
        for a, b in ((0, 2 * m), (m, 3 * m), (0, m), (2 * m, 3 * m)):  # outer wall, inner wall, bottom, top
            tris += [[a + i, a + j, b + j], [a + i, b + j, b + i]]
    return verts, np.asarray(tris)


def shape_mesh(shape, zlim: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """A closed triangle mesh ``(vertices (n, 3), triangles (m, 3))`` of a 3D shape, clipped to ``zlim``."""
    kind = shape.type
    z0, z1 = zlim
    if kind == "sphere":
        return _ellipsoid(shape.center, [shape.radius] * 3)
    if kind == "ellipsoid":
        return _ellipsoid(shape.center, shape.radii)
    if kind == "cone":
        return _cone(shape.base, shape.radius, shape.height)
    if kind == "mesh":
        return np.asarray(shape.vertices, float), np.asarray(shape.triangles, int)
    if kind == "annulus":
        lo = z0 if shape.z_min is None else shape.z_min
        hi = z1 if shape.z_max is None else shape.z_max
        return _ring_mesh(shape.center, shape.r_inner, shape.r_outer, lo, hi)
    if kind == "box":
        lo, hi = shape.aabb(3, zlim)
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        square = np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])
        return extrude_polygon(square, lo[2], hi[2])
    if kind == "cylinder":
        top = z1 if shape.z_max is None else shape.z_max
        return extrude_polygon(circle_polygon(shape.center, shape.radius, inscribed=True)[::2], shape.z_min, top)
    if kind == "prism":
        lo = z0 if shape.z_min is None else shape.z_min
        hi = z1 if shape.z_max is None else shape.z_max
        v = np.asarray(shape.vertices, float)
        area = 0.5 * np.sum(v[:, 0] * np.roll(v[:, 1], -1) - np.roll(v[:, 0], -1) * v[:, 1])
        return extrude_polygon(v if area > 0 else v[::-1], lo, hi)
    raise TypeError(f"no 3D mesh for a {kind}")


def _mesh_trace(go, verts, tris, *, name: str, colour: str, opacity: float, group: str, hover: str):
    return go.Mesh3d(x=verts[:, 0], y=verts[:, 1], z=verts[:, 2], i=tris[:, 0], j=tris[:, 1], k=tris[:, 2],
                     color=colour, opacity=opacity, name=name, showlegend=True, legendgroup=group,
                     flatshading=True, hovertext=hover, hoverinfo="text", lighting={"ambient": 0.55, "diffuse": 0.7})


def _line_trace(go, w: np.ndarray, role: dict, name: str, width: float | None = None):
    dash = "dash" if role.get("ls") == "--" else ("dot" if role.get("ls") == ":" else "solid")
    return go.Scatter3d(x=w[:, 0], y=w[:, 1], z=w[:, 2], mode="lines", name=name,
                        line={"color": role["color"], "width": width or 2.5 * role.get("lw", 1.5), "dash": dash})


def _as_3d(w, z: float = 0.0) -> np.ndarray:
    w = np.asarray(w, float)
    return w if w.shape[1] == 3 else np.column_stack([w, np.full(len(w), z)])


def figure_3d(scenario, *, plan=None, trajectory=None, flown=None, tracks_until: float | None = None,
              title: str | None = None):
    """A plotly figure of ``scenario`` with optional waypoint arrays ``plan``, ``trajectory``, ``flown``
    ((n, 3) m). Moving events are drawn along their tracks from 0 to ``tracks_until`` s (default: the
    flight time of the trajectory at the vehicle's speed)."""
    import plotly.graph_objects as go

    zlim = scenario.zlim
    traces = []
    g = ground_grid(scenario, max_cells=120)
    if g is not None:
        x, y, z = g
        traces.append(go.Surface(x=x, y=y, z=z, colorscale=[list(stop) for stop in TERRAIN_3D], opacity=0.9,
                                 showscale=False, name="terrain", showlegend=True, hoverinfo="skip",
                                 contours={"z": {"show": True, "width": 1, "color": TERRAIN_3D_CONTOUR}}))
    for group, colour, opacity in (("obstacles", OBSTACLE, 0.85), ("no_fly", NO_FLY, 0.30)):
        for i, shape in enumerate(getattr(scenario, group)):
            verts, tris = shape_mesh(shape, zlim)
            name = shape.label(i) if group == "obstacles" else f"no-fly {shape.label(i)}"
            top = float(verts[:, 2].max())
            traces.append(_mesh_trace(go, verts, tris, name=name, colour=colour, opacity=opacity, group=group,
                                      hover=f"{name}, top {top:.0f} m"))
    for i, th in enumerate(scenario.threats):
        c = _as_3d([th.position])[0]
        verts, tris = _ellipsoid(c, [th.radius] * 3, z_floor=c[2])
        traces.append(_mesh_trace(go, verts, tris, name=f"threat {th.label(i)} range {th.radius:g} m", colour=THREAT,
                                  opacity=0.25, group="threats", hover=f"{th.label(i)}: range {th.radius:g} m"))
    traces += _event_traces(go, scenario, plan, trajectory, tracks_until)
    for w, role, name in ((plan, PLAN, "plan"), (trajectory, TRAJECTORY, "trajectory"), (flown, TRAJECTORY, "flown")):
        if w is not None and len(w):
            traces.append(_line_trace(go, _as_3d(w), role, name))
    s, gl = _as_3d([scenario.start_point])[0], _as_3d([scenario.goal_point])[0]
    for p, m, name, sym in ((s, START, "start", "circle"), (gl, GOAL, "goal", "diamond")):
        traces.append(go.Scatter3d(x=[p[0]], y=[p[1]], z=[p[2]], mode="markers", name=name,
                                   marker={"color": m["color"], "size": 6, "symbol": sym, "line": {"color": "black", "width": 1}}))
    lo, hi = scenario.bounds.lo, scenario.bounds.hi
    span = hi - lo
    zr = float(max(span[2] / max(span[0], span[1]), 0.35)) if len(span) == 3 else 0.35
    fig = go.Figure(traces)
    fig.update_layout(
        title={"text": title or f"{scenario.name}: 3D view", "x": 0.02},
        scene={"xaxis": {"title": "x east (m)", "range": [lo[0], hi[0]]},
               "yaxis": {"title": "y north (m)", "range": [lo[1], hi[1]]},
               "zaxis": {"title": "altitude z (m)", "range": list(zlim)},
               "aspectmode": "manual", "aspectratio": {"x": span[0] / max(span[0], span[1]), "y": span[1] / max(span[0], span[1]), "z": zr}},
        legend={"itemsizing": "constant", "font": {"size": 11}}, margin={"l": 0, "r": 0, "t": 40, "b": 0},
        template="plotly_white")
    return fig


def _event_traces(go, scenario, plan, trajectory, tracks_until):
    traces = []
    if not scenario.events:
        return traces
    ref = trajectory if trajectory is not None else plan
    if tracks_until is None:
        length = float(np.sum(np.linalg.norm(np.diff(np.asarray(ref, float), axis=0), axis=1))) if ref is not None and len(ref) > 1 else 0.0
        tracks_until = length / scenario.vehicle.speed if length > 0 else 10.0
    times = np.linspace(0.0, tracks_until, 5)
    for i, ev in enumerate(scenario.events):
        name = ev.label(i)
        if ev.velocity is None:
            shape = ev.shape_at(ev.appear_s) if ev.shape is not None else None
            if shape is not None and 3 in shape.dims and scenario.dim == 3:
                verts, tris = shape_mesh(shape, scenario.zlim)
                colour = OBSTACLE if ev.kind == "obstacle" else NO_FLY
                traces.append(_mesh_trace(go, verts, tris, name=f"{name} (from t = {ev.appear_s:g} s)", colour=colour,
                                          opacity=0.5, group="events", hover=name))
            continue
        centres = []
        for t in times:
            obj = ev.threat_at(t) if ev.threat is not None else ev.shape_at(t)
            # The first of these the object has (an array's truth value is ambiguous, so no `or` chain).
            c = next(v for v in (getattr(obj, k, None) for k in ("position", "center", "base")) if v is not None)
            centres.append(list(c)[:3])
        w = _as_3d(np.asarray(centres, float), z=float(scenario.zlim[0]))
        traces.append(go.Scatter3d(x=w[:, 0], y=w[:, 1], z=w[:, 2], mode="lines+markers+text", name=f"{name} track",
                                   text=[f"t = {t:.0f} s" for t in times], textposition="top center",
                                   line={"color": TRACK["color"], "width": 3, "dash": "dot"},
                                   marker={"size": 3, "color": TRACK["color"]}))
    return traces


def write_html(fig, path) -> Path:
    """Write ``fig`` as one self-contained HTML file (plotly.js inlined, works offline)."""
    path = Path(path)
    fig.write_html(str(path), include_plotlyjs=True, full_html=True, config={"displaylogo": False})
    return path


def write_view(scenario, path, **kw) -> Path:
    """Write the 3D view of ``scenario`` (arguments of :func:`figure_3d`) to ``path`` (HTML)."""
    return write_html(figure_3d(scenario, **kw), path)
