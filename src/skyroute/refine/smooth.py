"""Stage 2 of refinement: a convex QP (cvxpy, solved by OSQP) that smooths the resampled path.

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
construction, not by a later check. The problem is built once per (N, dim) with ``cp.Parameter``s
(it is DPP, so re-solves skip canonicalisation) and cached.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from ..core.scenario import Scenario
from ..errors import BackendUnavailableError

_CACHE: dict[tuple[int, int], SmoothingQP] = {}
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
    """The QP of this module for ``n`` waypoints in ``dim`` dimensions, built once; see :meth:`solve`."""

    def __init__(self, n: int, dim: int):
        try:
            import cvxpy as cp
        except ImportError as exc:  # pragma: no cover - cvxpy is a core dependency
            raise BackendUnavailableError("the smoothing QP needs cvxpy and osqp: pip install cvxpy osqp") from exc
        self.n, self.dim = n, dim
        self._y = cp.Variable((n, dim))
        self._c = cp.Parameter((n - 2, dim))  # second differences of the reference path
        self._lo = cp.Parameter((n, dim))  # box bounds relative to the reference
        self._hi = cp.Parameter((n, dim))
        self._w = cp.Parameter(nonneg=True)
        y = self._y
        d2 = y[2:] - 2 * y[1:-1] + y[:-2] + self._c
        objective = cp.sum_squares(d2) + self._w * cp.sum_squares(y)
        self._problem = cp.Problem(cp.Minimize(objective), [y >= self._lo, y <= self._hi])

    def solve(self, ref: np.ndarray, lo: np.ndarray, hi: np.ndarray, weight: float) -> tuple[np.ndarray, str, int, bool]:
        """Smooth ``ref`` (n, dim) inside ``[lo, hi]`` (absolute, same units); returns (X, status, iterations, ok)."""
        import cvxpy as cp

        self._c.value = ref[2:] - 2 * ref[1:-1] + ref[:-2]
        self._lo.value = np.minimum(lo - ref, 0.0)
        self._hi.value = np.maximum(hi - ref, 0.0)
        self._w.value = float(weight)
        try:
            self._problem.solve(solver=cp.OSQP, warm_start=False, eps_abs=1e-7, eps_rel=1e-7, max_iter=20000)
        except cp.error.SolverError as exc:
            return ref.copy(), f"solver error: {exc}", 0, False
        status = str(self._problem.status)
        ok = status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) and self._y.value is not None
        stats = self._problem.solver_stats
        iters = int(stats.num_iters) if stats is not None and stats.num_iters is not None else 0
        if not ok:
            return ref.copy(), status, iters, False
        # OSQP meets the bounds to eps_abs only: clip so the safety argument holds exactly.
        y = np.clip(np.asarray(self._y.value, float), self._lo.value, self._hi.value)
        return ref + y, status, iters, True


def qp_for(n: int, dim: int) -> SmoothingQP:
    """The cached QP for (n, dim), built on first use."""
    key = (n, dim)
    if key not in _CACHE:
        if len(_CACHE) >= _CACHE_SIZE:
            _CACHE.pop(next(iter(_CACHE)))
        _CACHE[key] = SmoothingQP(n, dim)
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
    qp = qp_for(n, dim)
    x, status, iters, ok = qp.solve((p - origin) / scale, (lo - origin) / scale, (hi - origin) / scale, weight)
    out = x * scale + origin
    out[0], out[-1] = p[0], p[-1]
    return SmoothResult(out, status, time.perf_counter() - t0, iters, ok)
