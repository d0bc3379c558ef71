"""Stage 2 of refinement: a convex QP (OSQP, set up once per size) that smooths the resampled path.

With ``R`` the resampled waypoints and ``X = R + Y`` the smoothed ones (both (N, dim), scaled by a
length ``S`` so the QP is well conditioned), the QP is

    minimise    sum_i |X_{i+1} - 2 X_i + X_{i-1}|^2  +  w sum_i |Y_i|^2
    subject to  lo_i <= X_i <= hi_i           (per-waypoint free-space box, convex)
                lo_0 = hi_0 = R_0, lo_{N-1} = hi_{N-1} = R_{N-1}   (fixed endpoints)

The box of waypoint ``i`` is centred on ``R_i`` with half-width ``h_i = min(c_{i-1}, c_i) / sqrt(dim)``,
``c_k`` a certified lower bound on the clearance of reference segment ``k`` (exact signed distances at
samples ``delta`` apart, minus ``delta / 2`` because distance is 1-Lipschitz, minus the margin). Any point
of a new segment is within ``max(|Y_i|, |Y_{i+1}|) <= sqrt(dim) h`` of the matching point of its
reference segment, so every smoothed segment keeps at least the margin: the boxes make the QP safe by
construction, not by a later check. OSQP is set up once per (N, dim) and cached; a new path updates its
linear term and bounds only (the Hessian, and so the factorisation, never changes).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from ..core.scenario import Scenario
from ..errors import BackendUnavailableError

_CACHE: dict[tuple[int, int, float], SmoothingQP] = {}
_CACHE_SIZE = 16


@dataclass(frozen=True)
class SmoothResult:
    """Output of :func:`smooth`: waypoints (N, dim) m, backend status string, solve time (s), iterations."""

    waypoints: np.ndarray
    status: str
    solve_time_s: float
    iterations: int
    ok: bool


class SmoothingQP:
    """The QP of this module for ``n`` waypoints in ``dim`` dimensions, set up in OSQP once; see :meth:`solve`.

    The Hessian ``2 (D2^T D2 + w I)`` (block-diagonal over coordinates) is fixed, so a new path only
    updates OSQP's linear term and bounds: no re-factorisation, no modelling layer.
    """

    def __init__(self, n: int, dim: int, weight: float):
        try:
            import osqp
            import scipy.sparse as sp
        except ImportError as exc:  # pragma: no cover - osqp is a core dependency
            raise BackendUnavailableError("the smoothing QP needs osqp: pip install osqp") from exc
        self.n, self.dim, self.weight = n, dim, float(weight)
        d2 = sp.diags([np.ones(n - 2), -2 * np.ones(n - 2), np.ones(n - 2)], [0, 1, 2], shape=(n - 2, n))
        self._d2 = sp.kron(sp.eye(dim), d2, format="csc")  # acts on y stacked coordinate by coordinate
        hess = 2.0 * (self._d2.T @ self._d2 + self.weight * sp.eye(n * dim))
        self._solver = osqp.OSQP()
        self._solver.setup(P=sp.triu(hess, format="csc"), q=np.zeros(n * dim), A=sp.eye(n * dim, format="csc"),
                           l=np.zeros(n * dim), u=np.zeros(n * dim), eps_abs=1e-7, eps_rel=1e-7, max_iter=20000,
                           polishing=True, verbose=False)
        self._raise = {"raise_error": False}

    def solve(self, ref: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, str, int, bool]:
        """Smooth ``ref`` (n, dim) inside ``[lo, hi]`` (absolute, same units); returns (X, status, iterations, ok)."""
        c = (ref[2:] - 2 * ref[1:-1] + ref[:-2]).T.ravel()  # second differences of the reference
        lo_y = np.minimum(lo - ref, 0.0).T.ravel()
        hi_y = np.maximum(hi - ref, 0.0).T.ravel()
        self._solver.update(q=2.0 * (self._d2.T @ c), l=lo_y, u=hi_y)
        res = self._solver.solve(**self._raise)
        status = str(res.info.status)
        ok = res.info.status_val in (1, 2) and res.x is not None and np.all(np.isfinite(res.x))  # solved (inaccurate)
        if not ok:
            return ref.copy(), status, int(res.info.iter), False
        # OSQP meets the bounds to eps_abs only: clip so the safety argument holds exactly.
        y = np.clip(np.asarray(res.x, float), lo_y, hi_y).reshape(self.dim, self.n).T
        return ref + y, status, int(res.info.iter), True


def qp_for(n: int, dim: int, weight: float) -> SmoothingQP:
    """The cached QP for (n, dim, weight), set up on first use."""
    key = (n, dim, float(weight))
    if key not in _CACHE:
        if len(_CACHE) >= _CACHE_SIZE:
            _CACHE.pop(next(iter(_CACHE)))
        _CACHE[key] = SmoothingQP(n, dim, weight)
    return _CACHE[key]


def segment_clearance_bounds(scenario: Scenario, path: np.ndarray, *, cap: float | None = None,
                             samples: int = 16) -> np.ndarray:
    """Certified lower bound (m) on each segment's clearance (vehicle radius removed), (N-1,).

    ``samples`` evenly spaced points per segment, exact signed distances, minus half the sample spacing
    (distance is 1-Lipschitz). Values are exact below ``cap`` and at least ``cap`` above it.
    """
    p = np.asarray(path, float)
    seg = np.diff(p, axis=0)
    L = np.linalg.norm(seg, axis=1)
    t = np.linspace(0.0, 1.0, samples + 1)
    pts = (p[:-1, None, :] + t[None, :, None] * seg[:, None, :]).reshape(-1, p.shape[1])
    c = scenario.clearance(pts, None if cap is None else cap + scenario.vehicle.radius)
    c = c.reshape(len(seg), samples + 1).min(axis=1)
    return c - 0.5 * L / samples


def free_boxes(scenario: Scenario, path: np.ndarray, *, margin: float, max_half_width: float | None = None
               ) -> tuple[np.ndarray, np.ndarray]:
    """Per-waypoint convex free-space boxes ``(lo, hi)`` (N, dim), m, around ``path``.

    Half-width ``min(c_{i-1}, c_i) / sqrt(dim)`` from :func:`segment_clearance_bounds` less ``margin``,
    at most ``max_half_width``, intersected with the bounds (and, in 3D without terrain, with the
    altitude band); endpoints get zero width.
    """
    p = np.asarray(path, float)
    n, dim = p.shape
    cap = None if max_half_width is None else max_half_width * math.sqrt(dim) + margin
    c = np.maximum(segment_clearance_bounds(scenario, p, cap=cap) - margin, 0.0)
    h = np.minimum(np.r_[c[0], c], np.r_[c, c[-1]]) / math.sqrt(dim)
    if max_half_width is not None:
        h = np.minimum(h, max_half_width)
    h[0] = h[-1] = 0.0
    lo, hi = p - h[:, None], p + h[:, None]
    blo, bhi = scenario.bounds.lo.copy(), scenario.bounds.hi.copy()
    band = scenario.vehicle.altitude
    if dim == 3 and band is not None and scenario.terrain is None:
        blo[2], bhi[2] = max(blo[2], band.min), min(bhi[2], band.max)
    lo = np.minimum(np.maximum(lo, blo), p)  # never exclude the reference itself
    hi = np.maximum(np.minimum(hi, bhi), p)
    return lo, hi


def smooth(scenario: Scenario, path: np.ndarray, *, margin: float, weight: float = 0.05) -> SmoothResult:
    """Smooth ``path`` (N, dim) inside its free-space boxes (see the module docstring).

    Parameters
    ----------
    scenario : Scenario
    path : (N, dim) float array, m
        The resampled path (N >= 3).
    margin : float, m
        Clearance every smoothed segment keeps beyond the vehicle radius.
    weight : float
        ``w``, closeness to the reference relative to the second differences (scaled units).

    Returns
    -------
    SmoothResult
        ``ok`` False (and the input returned) when OSQP does not report an optimum.
    """
    t0 = time.perf_counter()
    p = np.asarray(path, float)
    n, dim = p.shape
    if n < 3:
        return SmoothResult(p.copy(), "nothing to smooth", 0.0, 0, True)
    spacing = float(np.mean(np.linalg.norm(np.diff(p, axis=0), axis=1)))
    lo, hi = free_boxes(scenario, p, margin=margin, max_half_width=0.5 * spacing)
    scale = max(spacing, 1e-12)
    origin = p[0]
    qp = qp_for(n, dim, weight)
    x, status, iters, ok = qp.solve((p - origin) / scale, (lo - origin) / scale, (hi - origin) / scale)
    out = x * scale + origin
    out[0], out[-1] = p[0], p[-1]
    return SmoothResult(out, status, time.perf_counter() - t0, iters, ok)
