"""Real-world figures: a map-like top view (hillshaded terrain, zones, route) and an interactive 3D view.

``plot_map`` writes a PNG with the terrain as a hillshade (matplotlib's LightSource), the no-fly zones
named, the route and, with an origin, latitude/longitude tick labels. ``plot_3d_html`` writes a plotly
HTML file (terrain surface, zone prisms, route) that loads plotly.js from its CDN to stay small.
"""

from __future__ import annotations

import numpy as np

from .world import draw_world, new_figure, save


def _terrain_grid(scenario, n: int = 160):
    t = scenario.terrain
    if t is None:
        return None
    if t.grid is not None:
        x, y, _ = t.grid
    else:
        lo, hi = scenario.bounds.lo, scenario.bounds.hi
        x, y = np.linspace(lo[0], hi[0], n), np.linspace(lo[1], hi[1], n)
    X, Y = np.meshgrid(x, y)
    return x, y, t.height(np.column_stack([X.ravel(), Y.ravel()])).reshape(X.shape)


def _lat_lon_ticks(ax, scenario) -> None:
    from ..geo import geodetic_waypoints

    xt, yt = ax.get_xticks(), ax.get_yticks()
    y0, x0 = np.mean(ax.get_ylim()), np.mean(ax.get_xlim())
    lon = [g[1] for g in geodetic_waypoints(scenario, np.column_stack([xt, np.full(len(xt), y0)]))]
    lat = [g[0] for g in geodetic_waypoints(scenario, np.column_stack([np.full(len(yt), x0), yt]))]
    ax.set_xticks(xt, [f"{v:.3f}°" for v in lon], fontsize=7)
    ax.set_yticks(yt, [f"{v:.3f}°" for v in lat], fontsize=7)
    ax.set_xlabel("longitude (E)")
    ax.set_ylabel("latitude (N)")


def plot_map(scenario, waypoints, path=None, *, title: str | None = None):
    """Top view of ``waypoints`` (n, 2|3, ENU m) over the hillshaded terrain; PNG at ``path`` if given."""
    from matplotlib import colormaps
    from matplotlib.colors import LightSource

    fig, axes = new_figure(1, width=7.0, height=6.2)
    ax = axes[0][0]
    grid = _terrain_grid(scenario)
    if grid is not None:
        x, y, z = grid
        ls = LightSource(azdeg=315, altdeg=40)
        dx = float(np.mean(np.diff(x))) if len(x) > 1 else 1.0
        rgb = ls.shade(z, cmap=colormaps["gist_earth"], vert_exag=1.5, dx=dx, dy=dx, blend_mode="soft")
        ax.imshow(rgb, extent=(x[0], x[-1], y[0], y[-1]), origin="lower", interpolation="bilinear")
        levels = ax.contour(x, y, z, levels=10, colors="k", linewidths=0.3, alpha=0.5)
        ax.clabel(levels, fontsize=5, fmt="%.0f")
    draw_world(ax, scenario)
    w = np.asarray(waypoints, float)
    ax.plot(w[:, 0], w[:, 1], "-", color="tab:blue", lw=2.2, label="route")
    ax.legend(loc="lower right", fontsize=7)
    if scenario.origin is not None:
        _lat_lon_ticks(ax, scenario)
    ax.set_title(title or f"{scenario.name}: route over terrain and airspace", fontsize=9)
    if path is None:
        return fig
    save(fig, path)
    return None


def _prism_mesh(xy: np.ndarray, z0: float, z1: float):
    """Vertices and triangle indices of the side walls of a prism (no caps: the zone stays see-through)."""
    n = len(xy)
    v = np.vstack([np.column_stack([xy, np.full(n, z0)]), np.column_stack([xy, np.full(n, z1)])])
    i, j, k = [], [], []
    for a in range(n):
        b = (a + 1) % n
        i += [a, b]
        j += [b, b + n]
        k += [a + n, a + n]
    return v, i, j, k


def plot_3d_html(scenario, waypoints, path) -> None:
    """An interactive 3D view (plotly HTML at ``path``): terrain surface, no-fly zones, route, start and goal."""
    import plotly.graph_objects as go

    from ..core.geometry import outline_xy

    w = np.asarray(waypoints, float)
    if w.shape[1] == 2:
        w = np.column_stack([w, np.zeros(len(w))])
    data = []
    grid = _terrain_grid(scenario, 120)
    if grid is not None:
        x, y, z = grid
        data.append(go.Surface(x=x, y=y, z=z, colorscale="Earth", showscale=False, opacity=0.95, name="terrain"))
    zlo, zhi = (scenario.bounds.lo[2], scenario.bounds.hi[2]) if scenario.dim == 3 else (0.0, 1.0)
    for shape in scenario.no_fly:
        xy = outline_xy(shape, segments=48)[:-1]
        z0 = getattr(shape, "z_min", None)
        z1 = getattr(shape, "z_max", None)
        v, i, j, k = _prism_mesh(xy, zlo if z0 is None else z0, zhi if z1 is None else z1)
        data.append(go.Mesh3d(x=v[:, 0], y=v[:, 1], z=v[:, 2], i=i, j=j, k=k, color="#d9534f", opacity=0.3,
                              name=shape.name or shape.type, hoverinfo="name"))
    data.append(go.Scatter3d(x=w[:, 0], y=w[:, 1], z=w[:, 2], mode="lines", line={"color": "#1f77b4", "width": 6}, name="route"))
    ends = np.vstack([w[0], w[-1]])
    data.append(go.Scatter3d(x=ends[:, 0], y=ends[:, 1], z=ends[:, 2], mode="markers+text", text=["start", "goal"],
                             marker={"size": 5, "color": ["green", "red"]}, name="start / goal"))
    span = scenario.bounds.hi[:2] - scenario.bounds.lo[:2]
    fig = go.Figure(data=data)
    fig.update_layout(title=f"{scenario.name} (ENU metres about the origin)",
                      scene={"xaxis_title": "x east (m)", "yaxis_title": "y north (m)", "zaxis_title": "z up (m)",
                             "aspectmode": "manual", "aspectratio": {"x": 1, "y": float(span[1] / span[0]), "z": 0.3}},
                      margin={"l": 0, "r": 0, "t": 40, "b": 0})
    fig.write_html(str(path), include_plotlyjs="cdn")
