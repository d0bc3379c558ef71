"""The boundary fence (issue 14) on random worlds and segments: zero cost a margin inside, the exact
integral of the ramp toward the edge, and the edge share against dense sampling."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from skyroute.core.cost import CostModel
from skyroute.core.fence import length_near_boundary
from skyroute.core.scenario import Scenario
from skyroute.errors import ScenarioError


def _empty(w: float, h: float, margin: float | None = None, radius: float = 0.0, **extra) -> Scenario:
    bounds = {"min": [0.0, 0.0], "max": [w, h]}
    if margin is not None:
        bounds["margin"] = margin
    return Scenario(bounds=bounds, start={"position": [0.5 * w, 0.5 * h]}, goal={"position": [0.5 * w + 1e-3, 0.5 * h]},
                    vehicle={"radius": radius}, **extra)


def _fence_reference(w: float, h: float, r: float, m: float, a: np.ndarray, b: np.ndarray) -> float:
    """Exact integral (ramp * m) of clip(1 - (d - r) / m, 0, 1) along a-b, d the distance to the nearest
    side of [0, w] x [0, h]: the integrand is linear between the points where two wall distances cross or
    the ramp meets 0 or 1, so the trapezoid rule between those points is exact."""
    def walls(t):
        p = a + t * (b - a)
        return np.array([p[0], w - p[0], p[1], h - p[1]])

    d0, d1 = walls(0.0), walls(1.0)
    slope = d1 - d0
    ts = {0.0, 1.0}
    for i in range(4):
        for level in (r, r + m):  # the ramp's kinks at 1 and 0
            if slope[i] != 0:
                ts.add((level - d0[i]) / slope[i])
        for j in range(i + 1, 4):  # where the nearest wall changes
            if slope[i] != slope[j]:
                ts.add((d0[j] - d0[i]) / (slope[i] - slope[j]))
    ts = sorted(t for t in ts if 0.0 <= t <= 1.0)

    def f(t):
        return float(np.clip(1.0 - (walls(t).min() - r) / m, 0.0, 1.0))

    L = float(np.linalg.norm(b - a))
    return sum(0.5 * (f(t0) + f(t1)) * (t1 - t0) * L for t0, t1 in zip(ts[:-1], ts[1:], strict=True))


# ---- cost model: zero inside, analytic ramp toward the edge ------------------------------------


@given(st.data())
def test_fence_is_zero_for_paths_at_least_margin_inside(data):
    """On random worlds (circles and boxes, random margin and radius), a path that keeps at least
    ``margin + r`` from every side wall costs exactly what it costs with the fence off."""
    w = data.draw(st.floats(20, 80))
    h = data.draw(st.floats(20, 80))
    m = data.draw(st.floats(0.5, 5.0))
    r = data.draw(st.floats(0.0, 0.5))
    shapes = []
    for _ in range(data.draw(st.integers(0, 4))):
        c = [data.draw(st.floats(0, w)), data.draw(st.floats(0, h))]
        if data.draw(st.booleans()):
            shapes.append({"type": "circle", "center": c, "radius": data.draw(st.floats(0.5, 4))})
        else:
            half = data.draw(st.floats(0.5, 4))
            shapes.append({"type": "box", "min": [c[0] - half, c[1] - half], "max": [c[0] + half, c[1] + half]})
    try:
        s = Scenario(bounds={"min": [0, 0], "max": [w, h], "margin": m}, start={"position": [0.5 * w, 0.5 * h]},
                     goal={"position": [0.5 * w + 1, 0.5 * h]}, vehicle={"radius": r}, obstacles=shapes)
    except ScenarioError:  # a shape over the start or goal
        assume(False)
    inner = (m + r) * (1 + 1e-9)  # exactly at the margin the ramp is 0 up to rounding
    k = data.draw(st.integers(2, 6))
    pts = np.array([[data.draw(st.floats(inner, w - inner)), data.draw(st.floats(inner, h - inner))] for _ in range(k)])
    on, off = CostModel(s), CostModel(s, boundary_margin=0.0)
    assert on.influence == off.influence
    assert on.evaluate(pts).raw["obstacle"] == off.evaluate(pts).raw["obstacle"]
    assert np.all(on.boundary_ramp(pts) == 0.0)


@given(st.data())
def test_fence_integral_matches_the_analytic_ramp(data):
    """Any segment in an empty box: the obstacle term (then only the fence) equals the exact integral of
    the clipped ramp, within the midpoint rule's error at the ramp's kinks."""
    w, h = data.draw(st.floats(5, 60)), data.draw(st.floats(5, 60))
    m = data.draw(st.floats(0.2, 0.4 * min(w, h)))
    r = data.draw(st.floats(0.0, 0.3))
    s = _empty(w, h, margin=m, radius=r)
    a = np.array([data.draw(st.floats(0, w)), data.draw(st.floats(0, h))])
    b = np.array([data.draw(st.floats(0, w)), data.draw(st.floats(0, h))])
    L = float(np.linalg.norm(b - a))
    if L < 1e-6:
        return
    cost = CostModel(s)
    got = cost.evaluate(np.vstack([a, b])).raw["obstacle"]
    want = _fence_reference(w, h, r, m, a, b)
    piece = L / max(2, math.ceil(L / cost.sample_spacing))
    # The midpoint rule is exact on linear pieces; each of the <= 12 kinks costs at most piece^2 / (4 m).
    assert got == pytest.approx(want, abs=12 * piece**2 / (4 * m) + 1e-9)


@given(st.floats(2.0, 6.0), st.floats(0.0, 0.5), st.lists(st.floats(0.0, 8.0).map(lambda d: round(d, 3)), min_size=2,
                                                           max_size=6, unique=True))
def test_fence_grows_toward_the_edge(m, r, offsets):
    """A segment parallel to the south wall at distance d costs L * clip(1 - (d - r) / m, 0, 1): exact,
    and larger the closer it runs (1 from contact, d <= r, to the wall)."""
    s = _empty(60, 40, margin=m, radius=r)
    cost = CostModel(s)
    values = []
    for d in sorted(offsets):
        path = np.array([[20.0, d], [40.0, d]])
        got = cost.evaluate(path).raw["obstacle"]
        assert got == pytest.approx(20.0 * min(1.0, max(0.0, 1.0 - (d - r) / m)), abs=1e-9)
        values.append(got)
    assert all(x >= y for x, y in zip(values[:-1], values[1:], strict=True))
    # Strictly between contact (the clip at 1, within the radius) and the margin.
    inside = [v for d, v in zip(sorted(offsets), values, strict=True) if r <= d < m + r]
    assert all(x > y for x, y in zip(inside[:-1], inside[1:], strict=True))


# ---- the edge share measure ---------------------------------------------------------------------


@given(st.data())
def test_edge_share_matches_dense_sampling(data):
    w, h = data.draw(st.floats(5, 50)), data.draw(st.floats(5, 50))
    s = _empty(w, h)
    within = data.draw(st.floats(0.1, 3.0))
    pts = np.array([[data.draw(st.floats(0, w)), data.draw(st.floats(0, h))] for _ in range(data.draw(st.integers(2, 5)))])
    near, total = length_near_boundary(s, pts, within)
    t = (np.arange(20000) + 0.5) / 20000
    ref = 0.0
    for p, q in zip(pts[:-1], pts[1:], strict=True):
        x = p + t[:, None] * (q - p)
        d = np.minimum.reduce([x[:, 0], w - x[:, 0], x[:, 1], h - x[:, 1]])
        ref += float(np.linalg.norm(q - p)) * float(np.mean(d < within))
    assert total == pytest.approx(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)))
    assert near == pytest.approx(ref, abs=2e-4 * total + 1e-9)
