"""Analyses of a study's rows: route distances, stability intervals per weight, Monte-Carlo statistics
per planner (Paper A, Tables 5-7) and tornado data.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..core.polyline import path_length
from ..core.terms import TERMS
from ..errors import ScenarioError
from .results import USABLE_STATUSES, decode_path, resample_path

# Kept under its former name for callers that filter rows themselves (``viz.study``).
SUCCESS = USABLE_STATUSES


def route_distance(a: np.ndarray, b: np.ndarray, *, metric: str = "hausdorff", spacing: float | None = None) -> float:
    """Distance (m) between two routes (polylines): symmetric Hausdorff or discrete Fréchet.

    Parameters
    ----------
    a, b : (n, dim) waypoints
    metric : {"hausdorff", "frechet"}
        Hausdorff ignores direction and order: the largest distance from a point of either route to
        the other route (its segments, not only its vertices). Fréchet also requires the two to be
        walked in step ("dog leash"), on points resampled along both.
    spacing : resampling step (m); default 1/200 of the longer route. Either value is then within
        ``spacing / 2`` of the continuous one (Hausdorff is exact, 0, for two copies of one route).
    """
    a, b = np.asarray(a, float), np.asarray(b, float)
    if metric not in ("hausdorff", "frechet"):
        raise ScenarioError(f'must be "hausdorff" or "frechet", got {metric!r}', field="metric")
    if len(a) == 0 or len(b) == 0:
        return math.inf
    if spacing is None:
        longest = max(path_length(p) for p in (a, b))
        spacing = longest / 200 if longest > 0 else 1.0
    ra, rb = resample_path(a, spacing), resample_path(b, spacing)
    if metric == "frechet":
        return _discrete_frechet(ra, rb)
    return max(_farthest_from(ra, b), _farthest_from(rb, a))


def _farthest_from(points: np.ndarray, polyline: np.ndarray) -> float:
    """max over ``points`` of the distance to the polyline's segments."""
    if len(polyline) == 1:
        return float(np.linalg.norm(points - polyline[0], axis=1).max())
    p0, seg = polyline[:-1], np.diff(polyline, axis=0)
    len2 = np.maximum(np.einsum("ij,ij->i", seg, seg), 1e-300)
    rel = points[:, None, :] - p0[None, :, :]
    t = np.clip(np.einsum("nmj,mj->nm", rel, seg) / len2, 0.0, 1.0)
    d = np.linalg.norm(rel - t[..., None] * seg[None, :, :], axis=2)
    return float(d.min(axis=1).max())


def _discrete_frechet(a: np.ndarray, b: np.ndarray) -> float:
    # Eiter & Mannila's recurrence, one anti-diagonal at a time: cells i + j = k depend only on the
    # diagonals k-1 and k-2, so each diagonal is one vectorised step.
    from scipy.spatial.distance import cdist

    d = cdist(a, b)
    n, m = d.shape
    ca = np.full((n, m), np.inf)
    ca[0, 0] = d[0, 0]
    for k in range(1, n + m - 1):
        i = np.arange(max(0, k - m + 1), min(n, k + 1))
        j = k - i
        prev = np.full(len(i), np.inf)
        up = i > 0
        prev[up] = ca[i[up] - 1, j[up]]
        left = j > 0
        prev[left] = np.minimum(prev[left], ca[i[left], j[left] - 1])
        diag = up & left
        prev[diag] = np.minimum(prev[diag], ca[i[diag] - 1, j[diag] - 1])
        ca[i, j] = np.maximum(prev, d[i, j])
    return float(ca[-1, -1])


@dataclass(frozen=True)
class StabilityInterval:
    """How far one weight can move, one at a time, before the chosen route changes.

    The route counts as changed when its distance to the base route exceeds ``threshold`` (m) or it
    has no usable path. ``factor_low``..``factor_high`` is the widest tested range of scale factors
    around 1 in which every tested factor kept the route, and ``weight_low``..``weight_high`` the
    renormalised weight there. ``changed_low`` / ``changed_high`` are the nearest tested factors that
    changed it (None: no tested factor did, so the interval is open on that side); the true limit lies
    between ``factor_low`` and ``changed_low`` (likewise above).
    """

    scenario: str
    planner: str
    seed: int
    refine: bool
    term: str
    base_weight: float
    weight_low: float
    weight_high: float
    factor_low: float
    factor_high: float
    changed_low: float | None
    changed_high: float | None
    metric: str
    threshold: float

    def to_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


def stability_intervals(
    rows: Sequence[Mapping[str, Any]],
    *,
    metric: str = "hausdorff",
    threshold: float | None = None,
    path_column: str = "path",
) -> list[StabilityInterval]:
    """Per-weight stability intervals from the one-at-a-time runs of a study.

    One interval per (scenario, planner, seed, refine, term) that has a successful ``base`` run and
    one-at-a-time runs of that term.

    Parameters
    ----------
    rows : results rows (:func:`read_results`)
    metric : "hausdorff" or "frechet" (see :func:`route_distance`)
    threshold : distance (m) above which a route has changed; default one lattice cell (the base
        run's resolution)
    path_column : "path" (the planned route) or "refined_path"
    """
    groups: dict[tuple, list[Mapping[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["scenario"], r["planner"], r["seed"], r["refine"]), []).append(r)
    out = []
    for (scenario, planner, seed, refine), group in sorted(groups.items(), key=lambda kv: tuple(map(str, kv[0]))):
        base = [r for r in group if r["variant_kind"] == "base" and r["status"] in USABLE_STATUSES and r.get(path_column)]
        if not base:
            continue
        base = base[0]
        base_path = decode_path(base[path_column])
        limit = float(threshold if threshold is not None else base["resolution"])
        spacing = limit / 4  # resampling error <= limit / 8, well inside the threshold
        for term in TERMS:
            oat = [r for r in group if r["variant_kind"] == "oat" and r["variant_term"] == term]
            if not oat:
                continue

            changed = functools.partial(_route_changed, base_path=base_path, column=path_column, metric=metric,
                                        spacing=spacing, limit=limit)
            below = sorted((r for r in oat if r["variant_factor"] < 1), key=lambda r: -r["variant_factor"])
            above = sorted((r for r in oat if r["variant_factor"] > 1), key=lambda r: r["variant_factor"])
            lo_row, lo_changed = _walk(below, changed)
            hi_row, hi_changed = _walk(above, changed)
            w_base = float(base[f"w_{term}"])
            out.append(StabilityInterval(
                scenario, planner, seed, refine, term, w_base,
                float(lo_row[f"w_{term}"]) if lo_row else w_base, float(hi_row[f"w_{term}"]) if hi_row else w_base,
                float(lo_row["variant_factor"]) if lo_row else 1.0, float(hi_row["variant_factor"]) if hi_row else 1.0,
                lo_changed, hi_changed, metric, limit,
            ))  # fmt: skip
    return out


def _route_changed(r, *, base_path, column: str, metric: str, spacing: float, limit: float) -> bool:
    if r["status"] not in USABLE_STATUSES or not r.get(column):
        return True
    return route_distance(base_path, decode_path(r[column]), metric=metric, spacing=spacing) > limit


def _walk(ordered, changed) -> tuple[Mapping | None, float | None]:
    # Walk away from factor 1: the last row that kept the route, and the first factor that changed it.
    last = None
    for r in ordered:
        if changed(r):
            return last, float(r["variant_factor"])
        last = r
    return last, None


def monte_carlo_stats(
    rows: Sequence[Mapping[str, Any]],
    *,
    by: Sequence[str] = ("scenario", "planner"),
    variant: str | None = "base",
    value: str = "total",
) -> list[dict[str, Any]]:
    """Statistics of ``value`` over runs, per group (Paper A, Tables 5-7: mean, max and best cost).

    Parameters
    ----------
    rows : results rows
    by : columns that define a group
    variant : only rows of this variant (default the base weights, so runs differ only by seed);
        None pools every variant
    value : the numeric column summarised (``total``, ``objective``, ``length``, ...)

    Returns
    -------
    One dict per group, sorted: the ``by`` columns, ``runs``, ``success`` (runs with a path),
    ``mean``, ``std`` (ddof 1; 0 for one run), ``max``, ``best`` (minimum) of ``value`` over the
    successful runs, and the means of ``length``, ``inflection_points``, ``iterations_to_converge``
    and ``plan_time_s``.
    """
    groups: dict[tuple, list[Mapping[str, Any]]] = {}
    for r in rows:
        if variant is not None and r["variant"] != variant:
            continue
        groups.setdefault(tuple(r[c] for c in by), []).append(r)
    out = []
    for key in sorted(groups, key=lambda k: tuple(map(str, k))):
        group = groups[key]
        ok = [r for r in group if r["status"] in USABLE_STATUSES and r.get(value) is not None]
        vals = np.array([r[value] for r in ok], float)
        entry: dict[str, Any] = dict(zip(by, key, strict=True))
        entry.update(runs=len(group), success=len(ok))
        if len(ok):
            entry.update(mean=float(vals.mean()), std=float(vals.std(ddof=1)) if len(ok) > 1 else 0.0,
                         max=float(vals.max()), best=float(vals.min()))
        else:
            entry.update(mean=None, std=None, max=None, best=None)
        for col in ("length", "inflection_points", "iterations_to_converge", "plan_time_s"):
            xs = [r[col] for r in ok if r.get(col) is not None]
            entry[f"mean_{col}"] = float(np.mean(xs)) if xs else None
        out.append(entry)
    return out


def tornado_data(
    rows: Sequence[Mapping[str, Any]],
    *,
    metric: str = "length",
    scenario: str | None = None,
    planner: str | None = None,
    refine: bool | None = None,
    route_metric: str = "hausdorff",
) -> list[dict[str, Any]]:
    """Per weight, ``metric`` at the smallest and largest one-at-a-time factor, widest span first.

    ``metric`` is a numeric column (``length``, ``total``, ``raw_threat``, ...) or ``"route_distance"``
    (distance of the route to the base route of the same seed, see :func:`route_distance`). Values
    are averaged over seeds. With several scenarios, planners or refine settings in ``rows``, choose
    one.

    Returns
    -------
    ``[{"term", "factor_low", "factor_high", "low", "high", "base"}, ...]``

    Raises
    ------
    ScenarioError
        ``rows`` mix several scenarios, planners or refine settings and none was chosen.
    """
    sel = list(rows)
    for col, want in (("scenario", scenario), ("planner", planner), ("refine", refine)):
        if want is not None:
            sel = [r for r in sel if r[col] == want]
        elif len({r[col] for r in sel}) > 1:
            raise ScenarioError(f"rows hold several values {sorted(map(str, {r[col] for r in sel}))}; choose one",
                                field=col)
    base = {r["seed"]: r for r in sel if r["variant_kind"] == "base" and r["status"] in USABLE_STATUSES}
    if not base:
        return []

    def value(r) -> float | None:
        if r["status"] not in USABLE_STATUSES:
            return None
        if metric == "route_distance":
            b = base.get(r["seed"])
            if b is None:
                return None
            return route_distance(decode_path(b["path"]), decode_path(r["path"]), metric=route_metric,
                                  spacing=float(b["resolution"]) / 4)
        return None if r.get(metric) is None else float(r[metric])

    def mean_at(rs) -> float | None:
        vals = [v for v in map(value, rs) if v is not None]
        return float(np.mean(vals)) if vals else None

    out = []
    for term in TERMS:
        oat = [r for r in sel if r["variant_kind"] == "oat" and r["variant_term"] == term]
        if not oat:
            continue
        f_lo = min(r["variant_factor"] for r in oat)
        f_hi = max(r["variant_factor"] for r in oat)
        out.append({"term": term, "factor_low": f_lo, "factor_high": f_hi,
                    "low": mean_at([r for r in oat if r["variant_factor"] == f_lo]),
                    "high": mean_at([r for r in oat if r["variant_factor"] == f_hi]),
                    "base": mean_at(list(base.values()))})
    out.sort(key=lambda e: -abs((e["high"] or 0.0) - (e["low"] or 0.0)))
    return out
