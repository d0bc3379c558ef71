"""The ground as data: a bilinear heightmap (a ``.npz`` file or a sampled GeoTIFF DEM) plus Gaussian hills.

The exact clearance of segments above it is :mod:`skyroute.core.ground`'s business.
"""

from __future__ import annotations

from contextvars import ContextVar
from pathlib import Path

import numpy as np
from pydantic import PrivateAttr, ValidationInfo, model_validator

from ..errors import ScenarioError
from .fields import BASE_DIR, FiniteFloat, PositiveFloat
from .fields import FrozenModel as _Model

# The local heightmap (x, y, z) that skyroute.geo sampled from a `terrain.dem` GeoTIFF while a scenario
# is validated (a DEM is resampled about the scenario's origin and bounds, which the Terrain table
# alone does not know). A context variable for the reason given at fields.BASE_DIR.
DEM_GRID: ContextVar[tuple | None] = ContextVar("skyroute_dem_grid", default=None)


class Hill(_Model):
    """A Gaussian hill: ``center`` [x, y] (m), ``height`` (m), ``sigma`` (m)."""

    center: tuple[FiniteFloat, FiniteFloat]
    height: FiniteFloat
    sigma: PositiveFloat


def checked_grid(x: np.ndarray, y: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The heightmap with both axes ascending; a ScenarioError naming ``file`` when it is malformed."""
    if x.ndim != 1 or y.ndim != 1 or len(x) < 2 or len(y) < 2:
        raise ScenarioError("heightmap x and y must be 1-D arrays of at least 2 coordinates", field="file")
    for name, axis in (("x", x), ("y", y)):
        if not np.all(np.isfinite(axis)):
            raise ScenarioError(f"heightmap {name} contains NaN or inf; give finite coordinates", field="file")
        step = np.diff(axis)
        if not (np.all(step > 0) or np.all(step < 0)):
            raise ScenarioError(f"heightmap {name} is not strictly monotonic; sort it (and z with it)", field="file")
    if z.shape != (len(y), len(x)):
        raise ScenarioError(f"heightmap z has shape {z.shape}, expected (len(y), len(x)) = {(len(y), len(x))}", field="file")
    if not np.all(np.isfinite(z)):
        bad = np.argwhere(~np.isfinite(z))[0]
        raise ScenarioError(f"heightmap z has NaN or inf (first at row {bad[0]}, column {bad[1]}); fill the gaps", field="file")
    if x[1] < x[0]:
        x, z = x[::-1], z[:, ::-1]
    if y[1] < y[0]:
        y, z = y[::-1], z[::-1, :]
    return np.ascontiguousarray(x), np.ascontiguousarray(y), np.ascontiguousarray(z)


class Terrain(_Model):
    """Ground height (m): a heightmap ``file`` (.npz with arrays x, y, z[len(y), len(x)]), a GeoTIFF
    ``dem`` (needs an [origin]; sampled every ``dem_spacing`` m, default its own pixel size) or ``hills``.

    The heightmap is bilinear in each cell (and extended linearly beyond its edges), which is what every
    consumer evaluates: :meth:`height`, the exact segment checks of :mod:`skyroute.core.ground`, and the
    refinement NLP's interpolant. Strictly decreasing axes are flipped on load.
    """

    file: str | None = None
    dem: str | None = None
    dem_spacing: PositiveFloat | None = None
    hills: tuple[Hill, ...] = ()
    base: FiniteFloat = 0.0
    _grid: tuple | None = PrivateAttr(default=None)  # (x, y, z) of the heightmap file

    @model_validator(mode="after")
    def _load(self, info: ValidationInfo):
        if self.file is None and self.dem is None and not self.hills:
            raise ValueError("give either a heightmap `file`, a GeoTIFF `dem` or a list of `hills`")
        if self.file is not None and self.dem is not None:
            raise ValueError("give a heightmap `file` or a GeoTIFF `dem`, not both")
        if self.dem is not None:
            grid = DEM_GRID.get()
            if grid is None:
                raise ValueError("a `dem` is read by skyroute.load_scenario / scenario_from_dict, about an [origin]")
            self._grid = checked_grid(*(np.asarray(a, float) for a in grid))
        if self.file is not None:
            base = Path((info.context or {}).get("base_dir") or BASE_DIR.get())
            path = Path(self.file) if Path(self.file).is_absolute() else base / self.file
            if not path.is_file():
                raise ValueError(f"heightmap {self.file!r} not found (paths are relative to the scenario file)")
            with np.load(path, allow_pickle=False) as data:
                try:
                    x, y, z = (np.asarray(data[k], float) for k in ("x", "y", "z"))
                except KeyError:
                    raise ValueError("heightmap .npz needs arrays 'x', 'y' and 'z'") from None
            self._grid = checked_grid(x, y, z)
        return self

    @property
    def grid(self) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """The heightmap ``(x (nx,), y (ny,), z (ny, nx))`` in metres, or None for analytic hills only."""
        return self._grid

    def height(self, xy: np.ndarray) -> np.ndarray:
        """Ground height (m) at points ``xy`` (n, >=2)."""
        xy = np.asarray(xy, float).reshape(-1, np.asarray(xy).shape[-1])[:, :2]
        h = np.full(len(xy), self.base)
        grid = getattr(self, "_grid", None)
        if grid is not None:
            from scipy.interpolate import RegularGridInterpolator

            x, y, z = grid
            interp = RegularGridInterpolator((y, x), z, bounds_error=False, fill_value=None)
            h = h + interp(xy[:, ::-1])
        return self._add_hills(h, xy)[0]

    def _add_hills(self, h: np.ndarray, xy: np.ndarray, slopes: bool = False):
        """``h`` plus the hills' heights at ``xy`` (n, >=2), and with ``slopes`` their ``dh/dx``, ``dh/dy``
        (closed form, from the same exponential; else None)."""
        x, y = xy[:, 0], xy[:, 1]
        hx = hy = None
        if slopes:
            hx, hy = np.zeros(len(xy)), np.zeros(len(xy))
        for hill in self.hills:
            # Column arithmetic, the same numbers as a row-wise sum of squares at a quarter of the time
            # (a 3D lattice's edge costs evaluate the ground at 10^7 points).
            dx, dy = x - hill.center[0], y - hill.center[1]
            bump = hill.height * np.exp(-0.5 * (dx * dx + dy * dy) / hill.sigma**2)
            h = h + bump
            if slopes:
                hx -= bump * dx / hill.sigma**2
                hy -= bump * dy / hill.sigma**2
        return h, hx, hy

    def surface(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Ground height (m) and its slopes ``dh/dx``, ``dh/dy`` at points ``xy`` (n, >=2).

        Hills alone: in closed form, one exponential per hill and point (central differences took five
        heights, most of a 3D lattice's edge costs). A heightmap: central differences of :meth:`height`
        (1 mm apart, the cell's slope inside a cell).
        """
        p = np.asarray(xy, float).reshape(-1, np.asarray(xy).shape[-1])
        if getattr(self, "_grid", None) is None:
            return self._add_hills(np.full(len(p), self.base), p, slopes=True)
        eps = 1e-3
        hx = (self.height(p[:, :2] + [eps, 0]) - self.height(p[:, :2] - [eps, 0])) / (2 * eps)
        hy = (self.height(p[:, :2] + [0, eps]) - self.height(p[:, :2] - [0, eps])) / (2 * eps)
        return self.height(p), hx, hy

    def sdf(self, points: np.ndarray, surface: tuple | None = None) -> np.ndarray:
        """First-order signed distance to the ground (m): vertical gap scaled by the slope; ``surface``,
        the points' :meth:`surface` if the caller has it."""
        p = np.asarray(points, float)
        h, hx, hy = self.surface(p) if surface is None else surface
        return (p[:, 2] - h) / np.sqrt(1.0 + hx**2 + hy**2)
