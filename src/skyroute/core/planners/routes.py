"""Distinct routes: which of several start-goal polylines are different enough to refine separately."""

from __future__ import annotations

import numpy as np


def distinct_threshold(route: np.ndarray, resolution: float) -> float:
    """The Fréchet distance (m) above which two routes count as distinct: ``max(2 r, 0.05 d)``.

    ``r`` is the lattice resolution and ``d`` the start-goal distance of ``route``: closer than that,
    a route can be morphed into the other while staying within two lattice steps, which for
    refinement is the same corridor. (With ``max(3 r, 0.1 d)`` the colony's alternatives on the random
    2D worlds, 30 x 30 m at 1 m, were mostly merged with the optimum: 6 of 19 worlds had one within
    1.25 x its cost, against 13 of 19 now; routes passing a 1 m obstacle on its other side were
    counted as the same.)
    """
    return max(2.0 * resolution, 0.05 * float(np.linalg.norm(route[-1] - route[0])))


def distinct_routes(candidates: list[tuple[float, np.ndarray]], count: int, resolution: float,
                    kept: list[tuple[float, np.ndarray]] | None = None) -> list[tuple[float, np.ndarray]]:
    """Up to ``count`` (objective, waypoints) of ``candidates``, cheapest first, pairwise distinct.

    Candidates are examined in order of objective; one is kept when its discrete Fréchet distance to
    every route kept so far exceeds :func:`distinct_threshold` of the cheapest. ``kept`` seeds the
    selection (routes already chosen, counted in ``count``).
    """
    out = list(kept or [])
    ranked = sorted(candidates, key=lambda c: c[0])
    if count <= len(out) or not ranked:
        return out[:count]
    thr = distinct_threshold(out[0][1] if out else ranked[0][1], resolution)
    for j, route in ranked:
        if all(frechet_exceeds(route, other, thr) for _, other in out):
            out.append((j, route))
            if len(out) == count:
                break
    return out


def frechet_exceeds(p: np.ndarray, q: np.ndarray, thr: float) -> bool:
    """Whether the discrete Fréchet distance of polylines ``p`` (n, dim) and ``q`` (m, dim) exceeds ``thr`` (m).

    The Hausdorff distance, a lower bound of Fréchet's, settles most pairs; otherwise the decision
    version is solved row by row on the free cells ``d(p_i, q_j) <= thr`` (a monotone path through
    them from (0, 0) to (n-1, m-1) exists iff the distance is at most ``thr``).
    """
    p, q = np.asarray(p, float), np.asarray(q, float)
    d = np.linalg.norm(p[:, None, :] - q[None, :, :], axis=2)
    if d.min(1).max() > thr or d.min(0).max() > thr:
        return True
    # Each row's free cells as the bits of one int (bit j = column j): a cell is reached from below or
    # diagonally (reach | reach << 1), then rightwards along its run of free cells, which one addition
    # does: ok + seed carries through each run from its lowest seed. 8x faster than numpy rows at n ~ 30.
    rows = np.packbits(d <= thr, axis=1, bitorder="little")
    reach = 0
    for i, row in enumerate(rows):
        ok = int.from_bytes(row.tobytes(), "little")
        seed = ok & 1 if i == 0 else ok & (reach | reach << 1)
        reach = (((ok + seed) ^ ok) | seed) & ok
        if not reach:
            return True
    return not (reach >> (len(q) - 1)) & 1
